"""Options that `tidemark suite` and `tidemark sweep` share — they run many in-process runs over
worker processes — and the check of their numbers: a bad value is one line on stderr and exit
code 2, before any run."""

from __future__ import annotations

import argparse
import os
import shlex
import sys

EXIT_USAGE = 2


class UsageError(ValueError):
    """A bad option value: one line for stderr."""


def add_batch_options(parser: argparse.ArgumentParser, out_default: str) -> None:
    """--jobs, --out (defaulting to `out_default`), --set and --no-progress."""
    parser.add_argument(
        "--jobs",
        default=str(os.cpu_count() or 1),
        metavar="N",
        help="processes running the runs (default: the cores, %(default)s)",
    )
    parser.add_argument("--out", metavar="DIR", help=f"output folder (default: {out_default})")
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a scenario key in every run (repeatable), e.g. agent.gain=0.6",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")


def positive(name: str, text: str, *, integer: bool = False, zero: bool = False) -> float:
    """`text` as a finite number > 0 (or ≥ 0 with `zero`); UsageError naming the option."""
    try:
        value = int(text) if integer else float(text)
    except ValueError:
        kind = "an integer" if integer else "a number"
        raise UsageError(f"{name}: expected {kind}, got {text!r}") from None
    if not (value > 0 or (zero and value == 0)) or value != value or value == float("inf"):
        raise UsageError(f"{name}: expected a value {'>= 0' if zero else '> 0'}, got {text!r}")
    return value


def usage_failure(prog: str, message: str) -> int:
    """Print `message` as one line on stderr, after `prog`; the usage exit code (2)."""
    print(f"{prog}: {' '.join(message.split())}", file=sys.stderr)
    return EXIT_USAGE


def command_line(prog: str) -> str:
    """The command as typed: `prog` and the words after its last one in sys.argv."""
    last = prog.split()[-1]
    words = sys.argv[1:]
    tail = words[words.index(last) + 1 :] if last in words else words
    return " ".join([prog, shlex.join(tail)]).strip()
