"""``tidemark estop --fleet NAME [--release]``: engage or release a fleet's emergency stop.

Publishes one `EStop` on ``tidemark/<fleet>/estop`` once some part reads it (up to
``--wait``), stamped with this host's monotonic clock in microseconds as its ``seq`` and
``--source`` (default ``operator``) as its sender. The world, the radio bridge and every agent
hold the stop per source (`tidemark.estop_latch`): cars stop at the next world step, agents
hold their state and answer with stops; ``--release`` from the same source lets them go on
where they stood. Exit code 0 when some part was reading, 1 when none was (the stop was
published all the same), 2 for bad arguments.
"""

from __future__ import annotations

import argparse
import sys
import time

import zenoh

from deploy.cli_numbers import seconds_or_none
from schemas import EStop, SchemaError, encode, keys
from tidemark.zenoh_config import ZenohConfigError, add_zenoh_arguments, config_from_args

WAIT_S = 2.0
"""Default wait for a reader of the e-stop key before publishing [s wall]."""


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--fleet", required=True, metavar="NAME", help="the fleet to stop")
    parser.add_argument("--release", action="store_true", help="release this source's stop instead")
    parser.add_argument(
        "--source",
        default="operator",
        metavar="NAME",
        help="who stops: a source releases only its own stop (default: operator)",
    )
    parser.add_argument("--reason", default="", metavar="TEXT", help="why, for the parts' logs")
    parser.add_argument(
        "--wait",
        type=seconds_or_none,
        default=WAIT_S,
        dest="wait_s",
        metavar="S",
        help=f"longest wait for a part reading the e-stop [s wall] (default {WAIT_S:g})",
    )
    add_zenoh_arguments(parser)


def stop_message(source: str, reason: str, engaged: bool) -> EStop:
    """The e-stop to send now: its seq is this host's monotonic clock [µs]."""
    return EStop(
        sim_time_s=0.0,
        seq=time.monotonic_ns() // 1000,
        source=source,
        reason=reason or ("released" if not engaged else "operator e-stop"),
        engaged=engaged,
    )


def run(args: argparse.Namespace) -> int:
    try:
        key = keys.estop(args.fleet)
        msg = stop_message(args.source, args.reason, not args.release)
        config = config_from_args(args)
    except (SchemaError, ZenohConfigError, ValueError) as exc:
        print(f"tidemark: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    try:
        with zenoh.open(config) as session:
            publisher = session.declare_publisher(
                key, congestion_control=zenoh.CongestionControl.BLOCK, express=True
            )
            deadline = time.monotonic() + max(0.0, args.wait_s)
            while not publisher.matching_status.matching and time.monotonic() < deadline:
                time.sleep(0.005)
            heard = publisher.matching_status.matching
            msg = msg.model_copy(update={"seq": time.monotonic_ns() // 1000})
            publisher.put(encode(msg))
    except zenoh.ZError as exc:
        hint = "" if args.secure else " (a secured fleet admits only --secure DIR)"
        reason = " ".join(str(exc).split())
        print(f"tidemark: cannot reach the fleet's router{hint}: {reason}", file=sys.stderr)
        return 1
    what = "engaged" if msg.engaged else "released"
    if not heard:
        print(f"tidemark: e-stop {what} on {args.fleet}, but no part reads it", file=sys.stderr)
        return 1
    print(f"tidemark: e-stop {what} on fleet {args.fleet} by {msg.source} (seq {msg.seq})")
    return 0
