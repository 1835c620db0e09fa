"""`python -m benchmarks tracking [OPTIONS]`: the boundary suite, as `tidemark suite [OPTIONS]`
runs it (deploy/suite_command.py; docs/boundary-suite.md)."""

from __future__ import annotations

import argparse

from deploy.suite_command import configure, run


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks tracking",
        description="The boundary suite: families x seeds x speeds x pre-filter x starts.",
    )
    configure(parser)
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, or argparse's own usage errors
        return exc.code if isinstance(exc.code, int) else 2
    return run(args, prog="python -m benchmarks tracking")
