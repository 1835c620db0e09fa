"""The ``tidemark`` command (DESIGN §5).

Each subcommand is one entry in `SUBCOMMANDS`: a help line, a function adding its arguments to
its parser, and a handler ``(args) -> exit code``. Exit codes: 0 success, 1 a run failed, 2 bad
usage or a bad scenario (the message, one line prefixed ``tidemark: ``, goes to stderr), 3 a
run that finished degraded (a part died on the way: `deploy.launcher.EXIT_DEGRADED`), 128 + N
a run stopped early by signal N (143 for SIGTERM, 130 for SIGINT; its outputs cover the part
run). A fleet part ends on a signal as its normal stop: exit 0.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, NamedTuple

from deploy import part_cli, part_exit, stop_request
from deploy.cli_parser import EXIT_USAGE, OneLineErrorParser
from tidemark.error_line import print_error

if TYPE_CHECKING:
    pass

EXIT_OK = 0


class Subcommand(NamedTuple):
    help: str
    configure: Callable[[argparse.ArgumentParser], None]
    handler: Callable[[argparse.Namespace], int]


# ----------------------------------------------------------------------------------- schema


def _configure_schema(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--out", metavar="DIR", required=True, help="folder to write into (created if missing)"
    )


def _schema(args: argparse.Namespace) -> int:
    from schemas.export import export_json_schemas

    try:
        paths = export_json_schemas(args.out)
    except OSError as exc:
        print_error(f"{args.out}: cannot write the schemas: {exc.strerror or exc}")
        return EXIT_USAGE
    for path in paths:
        print(path)
    return EXIT_OK


# ----------------------------------------------------------------------------------- router


def _configure_router(parser: argparse.ArgumentParser) -> None:
    from deploy.router import configure

    configure(parser)


# ---------------------------------------------------------------------------------- figures


def _configure_figures(parser: argparse.ArgumentParser) -> None:
    from deploy.figures.command import configure

    configure(parser)


def _figures(args: argparse.Namespace) -> int:
    from deploy.figures.command import run

    return run(args)


# ------------------------------------------------------------------------------------ suite


def _configure_suite(parser: argparse.ArgumentParser) -> None:
    from deploy.suite_command import configure

    configure(parser)


def _suite(args: argparse.Namespace) -> int:
    from deploy.suite_command import run

    return run(args)


# ------------------------------------------------------------------------------------ sweep


def _configure_sweep(parser: argparse.ArgumentParser) -> None:
    from deploy.sweep_command import configure

    configure(parser)


def _sweep(args: argparse.Namespace) -> int:
    from deploy.sweep_command import run

    return run(args)


# ------------------------------------------------------------------------------------ parts


def _configure(module: str) -> Callable[[argparse.ArgumentParser], None]:
    """The arguments of a command whose module configures its own parser (``configure``)."""

    def configure(parser: argparse.ArgumentParser) -> None:
        importlib.import_module(module).configure(parser)

    return configure


def _part(module: str) -> Callable[[argparse.Namespace], int]:
    """The handler of a fleet part: its module's ``run(args)``, imported only when used."""

    def handler(args: argparse.Namespace) -> int:
        return importlib.import_module(module).run(args)

    return handler


def _fleet_part(module: str) -> Callable[[argparse.Namespace], int]:
    """The handler of a part the launcher starts: as `_part`, and the process may then end
    without the interpreter's teardown (`deploy.part_exit`)."""
    run = _part(module)

    def handler(args: argparse.Namespace) -> int:
        part_exit.note_part()
        return run(args)

    return handler


# -------------------------------------------------------------------------------------- main

SUBCOMMANDS: dict[str, Subcommand] = {
    "run": Subcommand(
        "run a scenario and write its outputs",
        _configure("deploy.run_command"),
        _part("deploy.run_command"),
    ),
    "schema": Subcommand(
        "write the wire contract's JSON Schema files and their index", _configure_schema, _schema
    ),
    "figures": Subcommand(
        "run the seeded scenarios and write the paper's Figs. 3-11 and a table of metrics",
        _configure_figures,
        _figures,
    ),
    "suite": Subcommand(
        "run the boundary suite (families x seeds x speeds x pre-filter x starts) and write "
        "its tables and plot",
        _configure_suite,
        _suite,
    ),
    "sweep": Subcommand(
        "run a grid of scenario settings x seeds in process and write a table and plots "
        "(resumable)",
        _configure_sweep,
        _sweep,
    ),
    "analyze": Subcommand(
        "the detector's performance analysis: false-crossing run lengths and delays, in "
        "theory beside Monte Carlo, and the geometry they feed (docs/analysis.md)",
        _configure("deploy.analyze_command"),
        _part("deploy.analyze_command"),
    ),
    "calibrate": Subcommand(
        "each car's sensor levels, noise and spikes from a recorded run, and the CUSUM "
        "settings they call for (docs/analysis.md)",
        _configure("deploy.calibrate_command"),
        _part("deploy.calibrate_command"),
    ),
    "secure": Subcommand(
        "make a fleet's identities and access rules (tidemark secure init DIR SCENARIO)",
        _configure("deploy.secure_command"),
        _part("deploy.secure_command"),
    ),
    "router": Subcommand(
        "run the fleet's Zenoh router (loopback by default)",
        _configure_router,
        _fleet_part("deploy.router"),
    ),
    "sim": Subcommand(
        "run the simulated testbed (world) of a fleet",
        part_cli.configure_sim,
        _fleet_part("sim_world.process"),
    ),
    "station": Subcommand(
        "run the base station (overhead camera) of a fleet",
        part_cli.configure_station,
        _fleet_part("base_station.process"),
    ),
    "agent": Subcommand(
        "run one car's agent", part_cli.configure_agent, _fleet_part("vehicle_agent.process")
    ),
    "bridge": Subcommand(
        "run the radio bridge to real cars on a serial port (in place of sim)",
        part_cli.configure_bridge,
        _fleet_part("radio_bridge.process"),
    ),
    "emulate-cars": Subcommand(
        "run emulated cars at the far end of a serial radio link (the bridge's counterpart)",
        part_cli.configure_emulator,
        _part("radio_bridge.emulator_process"),
    ),
    "record": Subcommand(
        "record a fleet nobody simulates (a radio run) into run.rrd, from its messages",
        part_cli.configure_recorder,
        _fleet_part("sim_world.recorder_process"),
    ),
    "status": Subcommand(
        "list the live parts of a fleet", part_cli.configure_status, _part("deploy.status")
    ),
    "estop": Subcommand(
        "engage or release a fleet's emergency stop",
        _configure("deploy.estop"),
        _part("deploy.estop"),
    ),
}


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineErrorParser(
        prog="tidemark",
        description="Cooperative environmental boundary tracking: run a fleet or its parts.",
    )
    parser.add_argument(
        "--log-level",
        default="warning",
        choices=("debug", "info", "warning", "error"),
        help="logging threshold (default: warning)",
    )
    commands = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, command in SUBCOMMANDS.items():
        command.configure(commands.add_parser(name, help=command.help, description=command.help))
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``tidemark`` console script; returns the exit code."""
    try:
        with stop_request.raising():
            return _main(argv)
    except stop_request.Stopped as stopped:
        print_error(f"{stopped}: stopped")
        return stopped.exit_code


def _main(argv: Sequence[str] | None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse exits on --help and on usage errors
        return exc.code if isinstance(exc.code, int) else EXIT_USAGE
    if args.command is None:
        parser.print_help(sys.stderr)
        return EXIT_USAGE
    logging.basicConfig(
        level=args.log_level.upper(), format="%(asctime)s %(name)s %(levelname)s %(message)s"
    )
    return SUBCOMMANDS[args.command].handler(args)


if __name__ == "__main__":
    code = main()
    if part_exit.part_ran():
        part_exit.end_now(code)
    raise SystemExit(code)
