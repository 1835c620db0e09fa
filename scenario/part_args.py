"""Command-line options every fleet process shares: the scenario, its overrides, the fleet name.

`tidemark run` and each part it starts (`sim`, `station`, `agent`) read the same scenario the same
way, so the launcher passes its own scenario options on unchanged (`forwarded`) and every part
resolves the very same parameters.
"""

from __future__ import annotations

import argparse
import re
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from scenario.model import Scenario

_NOT_IN_FLEET_NAME = re.compile(r"[^A-Za-z0-9_-]+")


def add_scenario_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenario", metavar="SCENARIO.toml", help="scenario file")
    parser.add_argument("--clock", choices=("lockstep", "realtime"), help="override the clock")
    parser.add_argument("--seed", type=int, metavar="N", help="override the seed")
    parser.add_argument("--duration", type=float, metavar="S", help="override duration_s")
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY.PATH=VALUE",
        help="override one scenario key (TOML value; repeatable), e.g. agent.gain=0.5",
    )
    parser.add_argument("--cars", type=int, metavar="N", help="run with N cars")


def add_fleet_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--fleet",
        metavar="NAME",
        help="fleet name in the key expressions tidemark/<fleet>/... (default: the scenario's)",
    )


def scenario_from_args(args: argparse.Namespace) -> Scenario:
    """The scenario the options describe; raises `ScenarioError` naming file and key."""
    from scenario.model import load_scenario  # lazy: the router needs no scenario

    return load_scenario(
        args.scenario,
        args.set,
        seed=args.seed,
        duration_s=args.duration,
        clock=args.clock,
        cars=args.cars,
    )


def fleet_name(args: argparse.Namespace, scenario: Scenario) -> str:
    """``--fleet``, or the scenario's name with anything but ``[A-Za-z0-9_-]`` made ``-``."""
    if getattr(args, "fleet", None):
        return args.fleet
    return _NOT_IN_FLEET_NAME.sub("-", scenario.name)[:64] or "fleet"


def forwarded(args: argparse.Namespace) -> list[str]:
    """The scenario options of `args` as arguments for a part's command line."""
    out = [str(args.scenario)]
    if args.clock:
        out += ["--clock", args.clock]
    if args.seed is not None:
        out += ["--seed", str(args.seed)]
    if args.duration is not None:
        out += ["--duration", repr(float(args.duration))]
    for override in args.set:
        out += ["--set", override]
    if args.cars is not None:
        out += ["--cars", str(args.cars)]
    return out
