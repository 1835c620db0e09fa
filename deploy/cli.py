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
import json
import logging
import sys
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

from deploy import live_viewer, part_cli, part_exit, stop_request
from deploy.cli_numbers import agent_outage, seconds, tcp_port
from deploy.cli_parser import EXIT_USAGE, OneLineErrorParser
from scenario.part_args import add_fleet_argument, add_scenario_arguments, scenario_from_args
from tidemark.scenario_error import ScenarioError

if TYPE_CHECKING:
    from deploy.hosts import HostsPlan

EXIT_OK = 0


class Subcommand(NamedTuple):
    help: str
    configure: Callable[[argparse.ArgumentParser], None]
    handler: Callable[[argparse.Namespace], int]


def _fail(message: str) -> None:
    """One line on stderr, prefixed with the program's name."""
    print(f"tidemark: {' '.join(message.split())}", file=sys.stderr)


# -------------------------------------------------------------------------------------- run


def _configure_run(parser: argparse.ArgumentParser) -> None:
    add_scenario_arguments(parser)
    parser.add_argument("--out", metavar="DIR", help="output folder (default: runs/<name>)")
    parser.add_argument(
        "--in-process", action="store_true", help="run every part in this one process"
    )
    add_fleet_argument(parser)
    parser.add_argument(
        "--tick-timeout",
        type=seconds,
        metavar="S",
        help="lockstep: longest wait for a tick's answers before it proceeds [s wall] (default 1)",
    )
    parser.add_argument(
        "--world",
        choices=("sim", "radio"),
        default="sim",
        help="what the agents drive: the simulated world (default) or real cars through the "
        "radio bridge on --port (realtime clock; run the cars or `tidemark emulate-cars` on the "
        "other end)",
    )
    part_cli.add_port_arguments(parser, required=False)
    parser.add_argument(
        "--zenoh-port",
        type=tcp_port,
        metavar="PORT",
        help="loopback port of the fleet's router (default: a free one)",
    )
    parser.add_argument(
        "--no-record",
        action="store_true",
        help="do not write the Rerun recording run.rrd",
    )
    parser.add_argument(
        "--agent-outage",
        type=agent_outage,
        action="append",
        default=[],
        metavar="CAR:FROM[-UNTIL]",
        help="car CAR's agent ends at FROM seconds of simulated time (as a crash would) and, "
        "with UNTIL (a whole second), a new one joins at UNTIL; repeatable; under lockstep the "
        "run is the same every time (docs/processes.md)",
    )
    parser.add_argument(
        "--restart",
        choices=("none", "agents"),
        default="none",
        help="agents: a car's agent that fails (killed, crashed) is started again, up to 3 "
        "times a car, and rejoins the running fleet (docs/processes.md); the router is always "
        "started again",
    )
    parser.add_argument(
        "--secure",
        metavar="DIR",
        help="run the fleet secured with the identities in DIR (tidemark secure init): the "
        "router lets each part do only its own work and admits no one else (docs/security.md)",
    )
    parser.add_argument(
        "--hosts",
        metavar="FILE",
        help="run the fleet across the hosts FILE lists, each part where FILE puts it, with a "
        "router per host (docs/hosts.md)",
    )
    live_viewer.add_viewer_arguments(parser)


def _hosts_problem(args: argparse.Namespace, scenario) -> tuple[HostsPlan | None, str | None]:
    """The run's hosts plan (None without --hosts), and what is wrong with it, if anything."""
    if args.hosts is None:
        return None, None
    if args.in_process:
        return None, "--hosts runs the parts on several hosts; it cannot be --in-process"
    if args.zenoh_port is not None:
        return None, "--zenoh-port: each host's router port is in the --hosts file (port = ...)"
    from deploy.hosts import load_hosts, placement

    try:
        plan = load_hosts(args.hosts)
        placement(plan, [c.id for c in scenario.cars])
    except ScenarioError as exc:
        return None, str(exc)
    if args.secure is not None:
        from deploy.secure_certs import subject_names
        from tidemark.secure_folder import PARTS, ROUTER_USER

        path = Path(args.secure) / PARTS / f"{ROUTER_USER}.pem"
        try:
            names = subject_names(path.read_bytes())
        except (OSError, ValueError) as exc:
            return None, f"--secure: {path}: cannot read the routers' certificate ({exc})"
        if len(plan.hosts) > 1 and plan.hub.address not in names:
            return None, (
                f"--secure: {path}: the routers' certificate does not name the hub's address "
                f"{plan.hub.address} (make the folder with --router-host {plan.hub.address})"
            )
    return plan, None


def _secure_problem(args: argparse.Namespace, scenario) -> str | None:
    """What is wrong with the run's --secure folder for this scenario, if anything."""
    if args.secure is None:
        return None
    if args.in_process:
        return "--secure secures the bus between processes; it cannot be --in-process"
    from deploy.secure_dir import check_covers
    from scenario.part_args import fleet_name
    from tidemark.secure_folder import SecureFolderError

    users = ["router", "station"]
    if args.world == "radio":
        users += ["bridge"] + ([] if args.no_record else ["recorder"])
    else:
        users += ["world"]
    cars = [c.id for c in scenario.cars]
    try:
        check_covers(Path(args.secure), fleet_name(args, scenario), cars, users)
    except SecureFolderError as exc:
        return f"--secure: {exc}"
    return None


def _outage_problem(args: argparse.Namespace, scenario) -> str | None:
    """What is wrong with the run's --agent-outage options, if anything."""
    if not args.agent_outage:
        return None
    if args.in_process or args.world == "radio":
        return "--agent-outage ends an agent's process: it needs the simulated fleet as processes"
    ids = [c.id for c in scenario.cars]
    for outage in args.agent_outage:
        if outage.car_id not in ids:
            return f"--agent-outage: no car {outage.car_id} in the scenario (ids: {ids})"
        for at_s in (outage.exit_at_s, outage.join_at_s):
            if at_s is not None and at_s >= scenario.duration_s:
                return f"--agent-outage: {at_s:g} s is not before the run's end"
    if len({o.car_id for o in args.agent_outage}) < len(args.agent_outage):
        return "--agent-outage: one outage a car"
    return None


def _fleet_size_problem(args: argparse.Namespace, scenario) -> str | None:
    """A fleet of processes larger than a camera frame can carry (in process there is no
    frame on the wire, and no limit)."""
    from schemas.camera import MAX_CARS

    if args.in_process or len(scenario.cars) <= MAX_CARS:
        return None
    return (
        f"cars: expected at most {MAX_CARS} cars for a fleet of processes (a camera frame "
        f"carries {MAX_CARS} poses), got {len(scenario.cars)}; --in-process has no limit"
    )


def _run(args: argparse.Namespace) -> int:
    try:
        scenario = scenario_from_args(args)
    except ScenarioError as exc:
        _fail(str(exc))
        return EXIT_USAGE
    out_dir = Path(args.out) if args.out else Path("runs") / scenario.name
    hosts, hosts_problem = _hosts_problem(args, scenario)
    problem = (
        _fleet_size_problem(args, scenario)
        or _outage_problem(args, scenario)
        or _secure_problem(args, scenario)
        or hosts_problem
    )
    if args.in_process and args.restart != "none":
        problem = "--restart agents starts agent processes again: it needs the fleet as processes"
    if problem:
        _fail(problem)
        return EXIT_USAGE
    if args.world == "sim":
        from deploy.turn_check import turn_warnings  # lazy: the boundary's geometry

        for warning in turn_warnings(scenario):
            _fail(f"warning: {warning}")
    if args.world == "radio":
        problem = None
        if args.in_process:
            problem = "--world radio runs separate processes; it cannot be --in-process"
        elif not args.port:
            problem = "--world radio needs --port DEV, the radio's serial port"
        elif args.clock == "lockstep":
            problem = "--world radio runs on the realtime clock; --clock lockstep is not possible"
        if problem:
            _fail(problem)
            return EXIT_USAGE
    port = None
    if live_viewer.wanted(args):
        if args.no_record:
            _fail("--viewer shows the recording live; it cannot go with --no-record")
            return EXIT_USAGE
        try:
            port = live_viewer.viewer_port(args)
        except ValueError as exc:
            _fail(str(exc))
            return EXIT_USAGE

    if args.in_process:
        from deploy.inprocess import RunStopped, run_in_process  # lazy: the whole simulator

        try:
            metrics = run_in_process(scenario, out_dir, record=not args.no_record, viewer_port=port)
        except RunStopped as stopped:
            print(format_summary(stopped.metrics, out_dir))
            _fail(f"run {stopped}; the outputs cover the part run")
            return stopped.exit_code
        print(format_summary(metrics, out_dir))
        return EXIT_OK

    from deploy.launcher import run_fleet

    code = run_fleet(scenario, args, out_dir, viewer_port=port, hosts=hosts)
    metrics_path = out_dir / "metrics.json"
    if metrics_path.exists():
        print(format_summary(json.loads(metrics_path.read_text()), out_dir))
    return code


def format_summary(metrics: Mapping[str, Any], out_dir: Path) -> str:
    """A few lines for the terminal: per car laps, RMS cross-track error, lost events; per
    convoy pair its gap statistics, and the closest two cars.

    Accepts per-car metrics under ``"cars"`` (or ``"per_car"``) either as a mapping
    ``car id -> metrics`` or as a list of metrics each carrying ``"id"`` (or ``"car"``).
    """
    lines = [f"run written to {out_dir}"]
    for car_id, car in _per_car(metrics):
        lines.append(
            f"  car {car_id}: laps {_number(car.get('laps'))}, "
            f"rms cross-track {_number(car.get('rms_cross_track_m'), '.4f')} m, "
            f"lost events {_number(car.get('lost_events'))}"
            + (
                f"; no agent for {_number(car.get('without_agent_s'), '.1f')} s: an obstacle"
                if car.get("obstacle")
                else ""
            )
        )
    fleet = metrics.get("fleet")
    gaps = fleet.get("gaps") if isinstance(fleet, Mapping) else None
    if isinstance(gaps, Mapping):
        for pair, g in gaps.items():
            lines.append(
                f"  gap {pair.replace('_', ' -> ')}: mean {_number(g.get('mean_m'), '.3f')} m, "
                f"min {_number(g.get('min_m'), '.3f')} m, max {_number(g.get('max_m'), '.3f')} m, "
                f"in band {_number(g.get('in_band_fraction'), '.1%')}"
            )
        lines.append(f"  closest two cars: {_number(fleet.get('min_gap_m'), '.3f')} m")
    recording = out_dir / "run.rrd"
    if recording.exists():
        lines.append(f"recording: {recording}")
    return "\n".join(lines)


def _per_car(metrics: Mapping[str, Any]) -> list[tuple[Any, Mapping[str, Any]]]:
    cars = metrics.get("cars", metrics.get("per_car"))
    if isinstance(cars, Mapping):
        items = [(key, value) for key, value in cars.items() if isinstance(value, Mapping)]
        return sorted(items, key=lambda item: _sort_key(item[0]))
    if isinstance(cars, list):
        return [
            (car.get("id", car.get("car", "?")), car) for car in cars if isinstance(car, Mapping)
        ]
    return []


def _sort_key(key: Any) -> tuple[int, Any]:
    try:
        return (0, int(key))
    except (TypeError, ValueError):
        return (1, str(key))


def _number(value: Any, spec: str = "g") -> str:
    if isinstance(value, bool) or not isinstance(value, int | float):
        return "n/a" if value is None else str(value)
    return format(value, spec)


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
        _fail(f"{args.out}: cannot write the schemas: {exc.strerror or exc}")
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
    "run": Subcommand("run a scenario and write its outputs", _configure_run, _run),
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
        _fail(f"{stopped}: stopped")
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
