"""``tidemark run SCENARIO.toml``: the fleet as separate OS processes (DESIGN §1, §5).

The launcher starts a Zenoh router on a free loopback port, then the base station, one agent per
car and the world, each with `subprocess` in its own process group (never a fork once Zenoh is
open: the launcher itself never opens Zenoh). It supervises them until the world has run the
scenario, then stops every child — SIGTERM, a grace period, SIGKILL of its process group — and
writes ``manifest.json`` (every child's PID and exit code) and ``metrics.json`` (the world's
metrics plus every part's health counters). Ctrl-C or SIGTERM stops the whole fleet the same way.

Each child writes its output to ``logs/<part>.log`` and its report to ``parts/<part>.json`` in
the output folder.

With ``--world radio`` the bridge (``tidemark bridge --port DEV``) takes the world's place, on the
realtime clock: the run ends the scenario's duration after the bridge published its first
samples, and ``metrics.json`` holds what the parts know without ground truth — the agents'
counters and the radio link's health per car (the car emulator, if it is the other end, writes
the ground-truth metrics into its own folder). ``run.rrd`` is written by ``tidemark record``,
started before the bridge, from the fleet's messages (docs/recording.md, "Radio runs").
"""

from __future__ import annotations

import argparse
import json
import logging
import signal
import sys
import time
from collections.abc import Callable
from contextlib import suppress
from pathlib import Path

from deploy import live_viewer, stop_request
from deploy.fleet_children import (
    POLL_S,
    Child,
    Fleet,
    Replacements,
    StartUpStopped,
    accepts,
    planned_exit,
    stop_starting,
)
from deploy.hosts import STATION, WORLD, Host, HostsPlan, RouterSeat, placement, router_seats
from deploy.outputs import manifest
from deploy.rate_limits import limit_arguments, realtime_limits_hz
from deploy.warm_up import warm_compiled_code
from scenario.model import Scenario
from scenario.part_args import fleet_name, forwarded
from tidemark.json_file import write_json
from tidemark.loopback import free_loopback_port

log = logging.getLogger(__name__)

EXIT_DEGRADED = 3
"""`tidemark run`'s exit code for a run that finished with a part that died on the way
(`outcome: "degraded"`; `manifest.json`'s `faults` say which and when)."""
RECORDER_START_S = 60.0
"""Longest wait for a radio run's recorder to open run.rrd [s]."""


def run_fleet(
    scenario: Scenario,
    args: argparse.Namespace,
    out_dir: Path,
    viewer_port: int | None = None,
    hosts: HostsPlan | None = None,
) -> int:
    """Run `scenario` as separate processes into `out_dir`; the exit code (0 success, 1 failed,
    `EXIT_DEGRADED` finished with a part that died, 128 + N stopped by signal N). With
    `viewer_port` the process that records serves the recording live on 127.0.0.1 there, and
    the command that opens a viewer on it is printed once it is up. A stop signal before the
    first child starts raises `stop_request.Stopped`. With `hosts` each part runs on the host
    the plan places it on, with a router per host (`deploy.hosts`)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    started = time.time()
    radio = getattr(args, "world", "sim") == "radio"
    if radio:
        scenario = scenario.model_copy(update={"clock": "realtime"})
    log.info("warming the compiled kernels")
    warm_compiled_code(scenario)
    with stop_request.noting() as stop:
        outcome = _run_children(scenario, args, out_dir, viewer_port, started, radio, stop, hosts)
        log.info("the fleet has stopped: %s", outcome)
    if outcome == "stopped":
        return stop_request.exit_code(stop.signal)
    if not (out_dir / "metrics.json").exists():
        return 1
    return {"finished": 0, "degraded": EXIT_DEGRADED}.get(outcome, 1)


def _run_children(
    scenario: Scenario,
    args: argparse.Namespace,
    out_dir: Path,
    viewer_port: int | None,
    started: float,
    radio: bool,
    stop: stop_request.StopRequest,
    hosts: HostsPlan | None,
) -> str:
    """Start the fleet, supervise it, stop every child, write the outputs; the outcome."""
    fleet_id = fleet_name(args, scenario)
    if hosts is None:
        port = getattr(args, "zenoh_port", None) or free_loopback_port()
        routers = [RouterSeat.alone(port)]
        where: dict[str, Host] = {}
    else:
        routers = router_seats(hosts)
        where = placement(hosts, [car.id for car in scenario.cars])
    connect = {seat.host.name if seat.host else None: seat.parts_connect for seat in routers}
    common = [*forwarded(args), "--fleet", fleet_id]
    if radio:
        common += ["--clock", "realtime"]
    secure = ["--secure", str(args.secure)] if getattr(args, "secure", None) else []
    common += secure

    def part_args(host: Host | None) -> list[str]:
        return [*common, "--connect", connect[host.name if host else None]]

    router_args = list(secure)
    if scenario.clock == "realtime":
        router_args += limit_arguments(realtime_limits_hz(scenario, fleet_id))
    fleet = Fleet(out_dir)
    outcome = "failed"
    faults: list[dict] = []
    restart_agents = getattr(args, "restart", "none") == "agents"
    car_hosts = {car.id: where.get(f"car/{car.id}") for car in scenario.cars}
    replacements = Replacements(
        fleet, routers, part_args, car_hosts, restart_agents, stop, router_args
    )
    world_host = where.get(WORLD)
    try:
        replacements.start_routers()
        station_host = where.get(STATION)
        fleet.start("station", "station", ["station", *part_args(station_host)], host=station_host)
        outages = {o.car_id: o for o in getattr(args, "agent_outage", [])}
        for car in scenario.cars:
            stop_starting(stop)  # one car at a time: a fleet of many stops between two
            host = car_hosts[car.id]
            agent_args = ["agent", "--car", str(car.id), *part_args(host)]
            outage = outages.get(car.id)
            if outage is not None:
                agent_args += ["--exit-at-s", repr(outage.exit_at_s)]
            fleet.start(f"agent-{car.id}", "agent", agent_args, car_id=car.id, host=host)
            if outage is not None and outage.join_at_s is not None:
                rejoin = ["agent", "--car", str(car.id), *part_args(host)]
                rejoin += ["--join-at-s", str(outage.join_at_s)]
                fleet.start(f"agent-{car.id}-rejoin", "agent", rejoin, car_id=car.id, host=host)
        stop_starting(stop)
        world_args = part_args(world_host)
        if radio:
            if not getattr(args, "no_record", False):
                _start_recorder(fleet, world_args, out_dir, viewer_port, stop, world_host)
            bridge_args = _bridge_args(args, world_args, scenario)
            world = fleet.start("bridge", "bridge", bridge_args, host=world_host)
            print(
                f"tidemark: the bridge is on {args.port}; start the cars, or on the port's other "
                f"end: tidemark emulate-cars {args.scenario} --port OTHER_END --fleet {fleet_id} "
                f"--connect {connect[world_host.name if world_host else None]} --clock realtime "
                "--out DIR" + (f" --secure {args.secure}" if getattr(args, "secure", None) else ""),
                file=sys.stderr,
                flush=True,
            )
        else:
            sim_args = ["sim", *world_args, "--out", str(out_dir)]
            if getattr(args, "tick_timeout", None) is not None:
                sim_args += ["--tick-timeout", str(args.tick_timeout)]
            if getattr(args, "no_record", False):
                sim_args += ["--no-record"]
            if viewer_port is not None:
                sim_args += ["--viewer-port", str(viewer_port)]
            world = fleet.start("world", "world", sim_args, host=world_host)
        log.info("the fleet is running")
        outcome = _supervise(fleet, world, replacements.replace, stop, viewer_port, faults)
    except StartUpStopped:
        outcome = "stopped"
    except RuntimeError as exc:
        print(f"tidemark: {exc}", file=sys.stderr)
    finally:
        if outcome == "stopped":
            name = signal.Signals(stop.signal).name
            print(f"tidemark: {name}: stopping the fleet", file=sys.stderr, flush=True)
        # The recorder last but the router: it still takes what the others send as they stop.
        for roles in (("station", "agent", "bridge", "world"), ("recorder",), ("router",)):
            fleet.stop([c for c in fleet.children if c.role in roles])

    recording = out_dir / "run.rrd"
    extra_recording = finish_recording(recording) if recording.exists() else {}
    reports = _read_reports(out_dir / "parts")
    metrics_path = out_dir / "metrics.json"
    if radio and "bridge" in reports:
        write_json(metrics_path, radio_metrics(scenario, reports))
    if metrics_path.exists():
        metrics = json.loads(metrics_path.read_text())
        add_part_health(metrics, reports)
        write_json(metrics_path, metrics)
    hub = routers[0].parts_connect
    extra = {
        "mode": "processes",
        "world": "radio" if radio else "sim",
        "clock": scenario.clock,
        "fleet": fleet_id,
        "router_endpoint": hub.replace("tcp/", "tls/", 1) if secure else hub,
        "hosts": hosts.model_dump(mode="json")["hosts"] if hosts is not None else None,
        "secured_by": str(args.secure) if getattr(args, "secure", None) else None,
        "outcome": outcome,
        "faults": faults,
        "wall_time_s": time.time() - started,
        **extra_recording,
    }
    if viewer_port is not None:
        extra["viewer_url"] = live_viewer.viewer_url(viewer_port)
    write_json(out_dir / "manifest.json", manifest(scenario, fleet.records(), extra))
    return outcome


def _start_recorder(
    fleet: Fleet,
    part_args: list[str],
    out_dir: Path,
    viewer_port: int | None,
    stop: stop_request.StopRequest,
    host: Host | None = None,
) -> Child:
    """``tidemark record`` (a radio run's recording), waited for until it has subscribed and
    opened ``run.rrd``, so that it misses nothing the cars' side publishes."""
    args = ["record", *part_args, "--out", str(out_dir)]
    if viewer_port is not None:
        args += ["--viewer-port", str(viewer_port)]
    (out_dir / "run.rrd").unlink(missing_ok=True)  # a former run's: the wait is for this one's
    recorder = fleet.start("recorder", "recorder", args, host=host)
    deadline = time.monotonic() + RECORDER_START_S
    while not (out_dir / "run.rrd").exists():
        if stop.signal is not None:
            raise StartUpStopped
        if recorder.proc.poll() is not None or time.monotonic() > deadline:
            raise RuntimeError("the recorder did not open run.rrd; see logs/recorder.log")
        time.sleep(POLL_S)
    return recorder


def finish_recording(path: Path) -> dict:
    """A recording whose writer was killed has no footer: repair it (what was flushed stays)."""
    from sim_world.rrd_files import RecordingError, repair_recording, verify_recording

    try:
        if verify_recording(path).ok:
            return {"recording": "complete"}
        repair_recording(path)
        print(f"tidemark: {path} was not closed by its writer; repaired", file=sys.stderr)
        return {"recording": "repaired"}
    except RecordingError as exc:
        print(f"tidemark: {path}: {exc}", file=sys.stderr)
        return {"recording": f"broken: {exc}"}


def _bridge_args(args: argparse.Namespace, part_args: list[str], scenario: Scenario) -> list[str]:
    return [
        "bridge",
        *part_args,
        "--port",
        str(args.port),
        "--baud",
        str(args.baud),
        "--end-after",
        repr(float(scenario.duration_s)),
    ]


def radio_metrics(scenario: Scenario, reports: dict[str, dict]) -> dict:
    """metrics.json of a run over the radio: per car the agent's counters and the link's
    health as the bridge saw it; the bridge's figures under ``radio``."""
    bridge = reports["bridge"].get("bridge", {})
    links = bridge.get("uplink", {}).get("cars", {})
    cars = {}
    for car in scenario.cars:
        agent = reports.get(f"agent-{car.id}", {})
        counters = (
            "crossings_detected",
            "lost_events",
            "circling_events",
            "off_strip_events",
            "recoveries",
            "samples_rejected",
        )
        cars[str(car.id)] = {k: agent[k] for k in counters if k in agent}
        cars[str(car.id)]["link"] = links.get(str(car.id), {})
    fleet = {
        "cars": len(cars),
        "world": "radio",
        "lost_events": sum(c.get("lost_events", 0) for c in cars.values()),
        "cars_lost_on_the_radio": sum(link.get("lost_events", 0) for link in links.values()),
        "radio_frames": bridge.get("frames", {}),
    }
    return {"cars": cars, "fleet": fleet, "radio": bridge}


def _supervise(
    fleet: Fleet,
    world: Child,
    restart: Callable[[Child], Child | None],
    stop: stop_request.StopRequest,
    viewer_port: int | None = None,
    faults: list[dict] | None = None,
) -> str:
    """Wait for the world to finish; 'finished', 'degraded' (it finished, but a part had died
    before: each in `faults`, with its exit code and when; an agent that ended as its
    ``--agent-outage`` asked is listed as `planned` and degrades nothing), 'stopped' (a
    signal) or 'failed'.
    A part that exits is replaced by what `restart` gives (None: nothing); a router that
    cannot be ends the run 'failed'. Once the live recording's port (if any) accepts
    connections, say how to watch it."""
    faults = [] if faults is None else faults
    started = time.monotonic()
    reported: set[str] = set()
    viewer_pending = viewer_port is not None
    while True:
        if viewer_pending and accepts(viewer_port):
            viewer_pending = False
            live_viewer.announce(live_viewer.viewer_url(viewer_port))
        if stop.signal is not None:
            return "stopped"
        code = world.proc.poll()
        if code is not None:
            if code != 0:
                return "failed"
            unplanned = [f for f in faults if not f.get("planned")]
            if unplanned:
                parts = ", ".join(f"{f['part']} at {f['after_s']:.1f} s" for f in unplanned)
                print(f"tidemark: the run ended degraded: {parts} died", file=sys.stderr)
            return "degraded" if unplanned else "finished"
        for child in list(fleet.children):
            # The world's own end is read above, at the next poll: one that exited between
            # the two polls is not a fault.
            if child is world or child.name in reported or child.proc.poll() is None:
                continue
            reported.add(child.name)
            fault = {
                "part": child.name,
                "exit_code": child.proc.returncode,
                "after_s": round(time.monotonic() - started, 3),
            }
            if planned_exit(child):
                fault["planned"] = True
            faults.append(fault)
            print(
                f"tidemark: {child.name} (pid {child.pid}) exited with "
                f"{child.proc.returncode}; the fleet goes on",
                file=sys.stderr,
            )
            replacement = restart(child)
            if replacement is not None:
                fault["replaced_by"] = replacement.name
            elif child.role == "router":
                print("tidemark: no router; stopping the fleet", file=sys.stderr)
                return "stopped" if stop.signal is not None else "failed"
        time.sleep(POLL_S)


def _read_reports(parts_dir: Path) -> dict[str, dict]:
    reports = {}
    for path in sorted(parts_dir.glob("*.json")):
        with suppress(OSError, json.JSONDecodeError):
            reports[path.stem] = json.loads(path.read_text())
    return reports


def _health(report: dict) -> dict:
    """A part's (or router's) PID, exit code and health counters, from its report."""
    health = report.get("health", {})
    return {"pid": report.get("pid"), "exit_code": report.get("exit_code"), **health}


PART_FIGURES = ("stalls", "stall_count")
"""A part's own figures that `metrics.json` repeats under ``processes`` (with its latency's):
a realtime agent's stalls (tidemark/stall_watch.py)."""


def add_part_health(metrics: dict, reports: dict[str, dict]) -> None:
    """Every part's health under ``metrics["processes"]``, each router's (the puts its caps
    dropped) under ``routers``, the fleet's totals in ``fleet``."""
    routers = {name: r for name, r in reports.items() if r.get("role") == "router"}
    parts = {name: r for name, r in reports.items() if name not in routers}
    metrics["processes"] = {
        name: _health(r)
        | {k: v for k, v in r.items() if k.startswith("latency_") or k in PART_FIGURES}
        for name, r in parts.items()
    }
    metrics["routers"] = {name: _health(r) for name, r in routers.items()}
    fleet = metrics.setdefault("fleet", {})
    fleet["messages_capped"] = sum(r.get("messages_capped", 0) for r in metrics["routers"].values())
    health = [r.get("health", {}) for r in parts.values()]
    fleet["messages_invalid"] = sum(h.get("messages_invalid", 0) for h in health)
    fleet["messages_dropped"] = sum(h.get("messages_dropped", 0) for h in health)
    fleet["messages_shed"] = sum(h.get("messages_shed", 0) for h in health)
    fleet["messages_received"] = sum(h.get("messages_received", 0) for h in health)
