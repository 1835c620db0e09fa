"""``tidemark run``: a scenario run as separate processes (the launcher) or in this one
process, its options checked against the scenario before anything starts, and its summary
printed (exit codes: deploy/cli.py)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import TYPE_CHECKING

from deploy import live_viewer, part_cli
from deploy.cli_numbers import agent_outage, seconds, tcp_port
from deploy.cli_parser import EXIT_USAGE
from deploy.run_summary import format_summary
from scenario.part_args import add_fleet_argument, add_scenario_arguments, scenario_from_args
from tidemark.error_line import print_error
from tidemark.scenario_error import ScenarioError

if TYPE_CHECKING:
    from deploy.hosts import HostsPlan

EXIT_OK = 0


def configure(parser: argparse.ArgumentParser) -> None:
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


def run(args: argparse.Namespace) -> int:
    try:
        scenario = scenario_from_args(args)
    except ScenarioError as exc:
        print_error(str(exc))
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
        print_error(problem)
        return EXIT_USAGE
    if args.world == "sim":
        from deploy.turn_check import turn_warnings  # lazy: the boundary's geometry

        for warning in turn_warnings(scenario):
            print_error(f"warning: {warning}")
    if args.world == "radio":
        problem = None
        if args.in_process:
            problem = "--world radio runs separate processes; it cannot be --in-process"
        elif not args.port:
            problem = "--world radio needs --port DEV, the radio's serial port"
        elif args.clock == "lockstep":
            problem = "--world radio runs on the realtime clock; --clock lockstep is not possible"
        if problem:
            print_error(problem)
            return EXIT_USAGE
    port = None
    if live_viewer.wanted(args):
        if args.no_record:
            print_error("--viewer shows the recording live; it cannot go with --no-record")
            return EXIT_USAGE
        try:
            port = live_viewer.viewer_port(args)
        except ValueError as exc:
            print_error(str(exc))
            return EXIT_USAGE

    if args.in_process:
        from deploy.inprocess import RunStopped, run_in_process  # lazy: the whole simulator

        try:
            metrics = run_in_process(scenario, out_dir, record=not args.no_record, viewer_port=port)
        except RunStopped as stopped:
            print(format_summary(stopped.metrics, out_dir))
            print_error(f"run {stopped}; the outputs cover the part run")
            return stopped.exit_code
        print(format_summary(metrics, out_dir))
        return EXIT_OK

    from deploy.launcher import run_fleet

    code = run_fleet(scenario, args, out_dir, viewer_port=port, hosts=hosts)
    metrics_path = out_dir / "metrics.json"
    if metrics_path.exists():
        print(format_summary(json.loads(metrics_path.read_text()), out_dir))
    return code
