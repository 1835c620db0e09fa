"""``tidemark secure init DIR SCENARIO``: a fleet's identities and access control in DIR.

The scenario gives the fleet name and its cars (with the same ``--cars``, ``--set`` and
``--fleet`` options as ``tidemark run``); `tidemark run SCENARIO --secure DIR` then runs the
fleet with them (docs/security.md).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from deploy.cli_parser import EXIT_USAGE
from deploy.secure_dir import init_folder
from scenario.part_args import (
    add_fleet_argument,
    add_scenario_arguments,
    fleet_name,
    scenario_from_args,
)
from tidemark.scenario_error import ScenarioError
from tidemark.secure_folder import SecureFolderError

EXIT_OK = 0


def configure(parser: argparse.ArgumentParser) -> None:
    actions = parser.add_subparsers(dest="secure_action", metavar="ACTION", required=True)
    init = actions.add_parser(
        "init",
        help="make the fleet's passwords and access rules in DIR (refuses an existing one)",
        description="Make a secured fleet's identities: a password per part, the router's "
        "password dictionary and its access control, from the scenario's fleet and cars.",
    )
    init.add_argument("folder", metavar="DIR", help="the folder to make (0700; secrets 0600)")
    init.add_argument(
        "--router-host",
        action="append",
        default=[],
        metavar="ADDRESS",
        help="an address or name another host's router dials this fleet's routers at "
        "(repeatable; the routers' certificate names it beside loopback)",
    )
    add_scenario_arguments(init)
    add_fleet_argument(init)


def run(args: argparse.Namespace) -> int:
    try:
        scenario = scenario_from_args(args)
        fleet = fleet_name(args, scenario)
        cars = [c.id for c in scenario.cars]
        identity = init_folder(Path(args.folder), fleet, cars, args.router_host)
    except (ScenarioError, SecureFolderError) as exc:
        print(f"tidemark: {' '.join(str(exc).split())}", file=sys.stderr)
        return EXIT_USAGE
    same = []
    if args.fleet:
        same += ["--fleet", args.fleet]
    if args.cars is not None:
        same += ["--cars", str(args.cars)]
    print(
        f"tidemark: fleet {identity.fleet!r} secured in {args.folder}: "
        f"{len(identity.users)} identities ({', '.join(identity.users)}); "
        f"run it with tidemark run {' '.join([args.scenario, *same])} --secure {args.folder}"
    )
    return EXIT_OK
