"""``tidemark router``: a Zenoh router in a Python process (DESIGN §4).

Every other part of the fleet is a Zenoh client of this router. It listens on loopback by default
(`tidemark/zenoh/router.json5`), prints one line ``tidemark router listening on <endpoint>`` once it
accepts connections, and runs until SIGTERM or SIGINT, on which it closes its session and exits 0.
Exit codes: 0 stopped by a signal, 1 the session could not be opened (e.g. the port is taken),
2 a bad config or endpoint. With ``--rate-limit`` it counts the puts its caps drop, per key
(`deploy.router_drops`), into its ``--report``.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import signal
import time
from collections.abc import Sequence
from pathlib import Path

import zenoh

from deploy.cli_parser import EXIT_USAGE, ROUTER_LISTENING, OneLineErrorParser
from deploy.rate_limits import downsampling_section, parse_limit
from deploy.router_drops import DropCounter, OutputTap, log_filter
from tidemark.error_line import print_error
from tidemark.stop_signals import STOP_SIGNALS
from tidemark.zenoh_config import (
    ZenohConfigError,
    add_zenoh_arguments,
    config_endpoints,
    config_from_args,
)

EXIT_OK = 0
EXIT_FAILED = 1
STARTED_UNIX_S = time.time()

log = logging.getLogger(__name__)


def configure(parser: argparse.ArgumentParser) -> None:
    """Add the router's options (``--zenoh-config``, ``--listen``, ``--rate-limit``) to
    `parser`."""
    add_zenoh_arguments(parser, mode="router")
    parser.add_argument(
        "--rate-limit",
        action="append",
        default=[],
        metavar="KEY=HZ",
        help="drop a session's puts on KEY beyond HZ a second (repeatable; tidemark run sets "
        "one per car key on a realtime run: deploy/rate_limits.py)",
    )
    parser.add_argument(
        "--report",
        metavar="FILE",
        help="write the router's report (JSON: the puts its caps dropped, per key) here when "
        "it ends",
    )


def run(args: argparse.Namespace) -> int:
    """Run the router described by parsed `args` until SIGTERM/SIGINT; the exit code."""
    try:
        config = config_from_args(args)
        limits = dict(parse_limit(text) for text in args.rate_limit)
        if limits:
            config.insert_json5("downsampling", json.dumps(downsampling_section(limits)))
    except (ZenohConfigError, ValueError) as exc:
        print_error(str(exc))
        return EXIT_USAGE
    if not limits:
        code = serve(config)
        drops = None
    else:
        os.environ["RUST_LOG"] = log_filter(os.environ.get("RUST_LOG"))
        drops = DropCounter()
        tap = OutputTap(drops)
        try:
            code = serve(config)
        finally:
            tap.close()
    if args.report:
        _write_report(Path(args.report), code, drops)
    return code


def _write_report(path: Path, code: int, drops: DropCounter | None) -> None:
    """The router's part report: as every part's, with the puts its caps dropped as its
    health (`messages_capped`, and per key)."""
    by_key = {} if drops is None else dict(sorted(drops.by_key.items()))
    health = {"messages_capped": 0 if drops is None else drops.total, "capped_by_key": by_key}
    report = {  # as `tidemark.parts.PartReport` writes, whose imports would slow the start
        "role": "router",
        "car_id": None,
        "pid": os.getpid(),
        "exit_code": code,
        "started_unix_s": STARTED_UNIX_S,
        "ended_unix_s": time.time(),
        "cpu_s": time.process_time(),
        "health": health,
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(report, indent=2, sort_keys=True) + "\n")


def serve(config: zenoh.Config) -> int:
    """Open a router session with `config`, announce it, and wait for SIGTERM or SIGINT.

    The stop signals are blocked before `zenoh.open`, so every thread Zenoh starts inherits the
    mask and the signal can only be taken here, by `signal.sigwait` (a Python handler would run
    late or never if the signal landed on one of Zenoh's threads). Call from the main thread.
    """
    endpoints = config_endpoints(config, "listen")
    zenoh.try_init_log_from_env()  # RUST_LOG=debug shows Zenoh's own log
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
    try:
        try:
            session = zenoh.open(config)
        except zenoh.ZError as exc:
            print_error(f"cannot start the router on {', '.join(endpoints) or '?'}: {exc}")
            return EXIT_FAILED
        with session:
            print(f"{ROUTER_LISTENING} {', '.join(endpoints)}", flush=True)
            received = signal.sigwait(STOP_SIGNALS)
            log.info("%s received, closing the router session", signal.Signals(received).name)
        # A second signal sent while closing would kill the process once unblocked: drop it.
        while signal.sigtimedwait(STOP_SIGNALS, 0) is not None:
            pass
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)
    return EXIT_OK


def main(argv: Sequence[str] | None = None) -> int:
    """``tidemark router [--zenoh-config FILE] [--listen ENDPOINT]`` as a standalone program."""
    parser = OneLineErrorParser(
        prog="tidemark router", description="Run the fleet's Zenoh router (loopback by default)."
    )
    configure(parser)
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse exits on --help and on usage errors
        return exc.code if isinstance(exc.code, int) else EXIT_USAGE
    return run(args)


if __name__ == "__main__":
    raise SystemExit(main())
