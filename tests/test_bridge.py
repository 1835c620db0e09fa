"""The radio bridge and the car emulator as real processes, over a serial cable made of ptys.

A whole run goes agents ↔ Zenoh ↔ ``tidemark bridge`` ↔ pty ↔ relay ↔ pty ↔ ``tidemark
emulate-cars``, with no ``tidemark sim``; the relay (tests/pty_relay.py) is a thread of the
test that can inject line noise and unplug a port. Realtime runs of the default scenario's three
cars; every process is ended by its PID and every wait is bounded.

The reference is the in-process run of the same scenario and duration (which a lockstep
``tidemark sim`` run matches bit for bit). A radio run adds the radio's delays — a sample waits
up to one 1/30 s slot to go up, a command up to one 1/50 s step to act — and the wall clock's
jitter, so it is not the same run; it must track as well: no lost events, the fleet on the tape
at least 95 % of the time and every car at least 90 %, the fleet's mean RMS cross-track within
2× the reference's and every car's within 4×, and at least the reference's laps minus one.

One car per run may fall short of the per-car floors without a lost event: the overrun at the
teal strip that the radio's latency brings on now and then (docs/radio.md, "What the wider
swing is": 5 of about 40 runs here, always one car, never a lost event) is a weakness of the
follower (issue 14), not of the radio path; it is printed, and the fleet's floors are judged on
the other two. Two such cars, or a lost event, fail.

These are realtime runs of seven processes on what may be a shared machine. Every check holds
whatever the load, tracking too: nothing is skipped. A tracking failure says how late the
emulator and the agents were (`load`) beside what was wrong.
"""

from __future__ import annotations

import json
import math
import signal
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import zenoh
from pty_relay import PtyRelay
from radio_cars import emulate_cars, radio_run, started_relay, trajectory_rows
from zenoh_procs import Processes, endpoint, free_loopback_port, start_process, tidemark, wait_until

from deploy.estop import stop_message
from scenario.model import load_scenario
from schemas import Command, SensorSamples, decode, encode, keys
from tidemark.trust import command_limits
from tidemark.zenoh_config import client_config

REPO = Path(__file__).resolve().parents[1]
DEFAULT = REPO / "deploy" / "scenarios" / "default.toml"
CARS = (1, 2, 3)
FLEET = "radio-test"
COMMAND_TIMEOUT_S = 0.5
STEP_S = 0.02
TURN_TIMEOUT_S = 0.1
FALSE_CROSSINGS_AT_MOST = 5
ON_TAPE_FLEET_AT_LEAST = 0.95
ON_TAPE_CAR_AT_LEAST = 0.90
"""Share of a run on the tape, the fleet's and each car's. One car's single swing a centimetre
past the black strip for 0.4–0.9 s costs it 3–5 % of a 16 s run: in process (seeds 0–39, 120
car-runs) the least was 0.973, over the radio with line noise 0.946 once in about 25 runs (a
swing to 6 cm, no lost event). The fleet's share, three times as long, carries the 95 %."""
RMS_FLEET_AT_MOST = 2.0
RMS_CAR_AT_MOST = 4.0
"""RMS cross-track against the in-process reference's, the fleet's mean and each car's. In
process (seeds 0–59, 20 s, 180 car-runs) no car exceeded 1.5 cm (median 1.0 cm); over the
radio one car in about 25 runs swings further than the simulator ever does (4.1 cm rms over a
20 s run once, car 2, no lost event, the link's load normal): a difference of the radio path
that is written in docs/radio.md and not yet explained. A car that tracks badly throughout
still fails here, as does a fleet whose mean is off."""
"""A car tracks like the simulated one with this many false crossings in 20 s at most: the most
any car made in process, default scenario, 20 s, seeds 0–99 (300 car-runs: 0–5, mean 0.9; with
the corner defaults of docs/algorithm.md §8 a car declares teal sooner, and noise more often;
before them, seeds 0–39: 0–3, mean 0.2)."""
BACK_WITHIN_S = 2.5
"""After an outage a car counts as back if it tracks again this long after its firmware drives
again [s]."""
BACK_P = 59 / 78
"""... and a car-outage is back so with this probability: 59 of 78 over thirteen realtime runs
of this test (docs/radio.md, "Looking before moving"; 84–89 % on the virtual clock)."""
FALSE_FAILURE = 0.01
"""The test's share of failing runs when the bridge comes back as well as measured."""


def fewest_back(outages: int, p: float = BACK_P, false_failure: float = FALSE_FAILURE) -> int:
    """The most car-outages of `outages` that can be required back, each back with probability
    `p`, so that fewer are back in at most `false_failure` of runs: the largest k with
    P(X < k) ≤ false_failure, X ~ Binomial(outages, p). Six at p = 0.76: 2 (fewer than 2 in
    0.4 % of runs; the former bound, 3, failed 3.4 % of them)."""
    k, below = 0, 0.0
    while k < outages:
        below += math.comb(outages, k) * p**k * (1.0 - p) ** (outages - k)  # P(X < k + 1)
        if below > false_failure:
            break
        k += 1
    return k


JUDGED_FOR_S = 2.0
"""... judged over this long: on the tape, crossing it at half its rate before the outage [s]."""

pytestmark = [pytest.mark.timeout(120), pytest.mark.realtime]


@pytest.fixture
def relay(tmp_path) -> Iterator[PtyRelay]:
    with started_relay(tmp_path, seed=11) as cable:
        yield cable


_REFERENCES: dict[float, dict] = {}


def reference(duration_s: float) -> dict:
    """Per car (by id string), the in-process run's metrics."""
    if duration_s not in _REFERENCES:
        from deploy.inprocess import InProcessRun
        from scenario.model import load_scenario

        run = InProcessRun(load_scenario(DEFAULT, [], duration_s=duration_s, clock="realtime"))
        run.run()
        _REFERENCES[duration_s] = run.metrics()["cars"]
    return _REFERENCES[duration_s]


def tracks_like_the_reference(metrics: dict, duration_s: float) -> dict[str, list[str]]:
    """Per car, what is not as in the reference run, and for the fleet what is not (nothing:
    it tracks like it). One car short of the per-car floors without a lost event is the
    overrun of docs/radio.md ("What the wider swing is") and is excused, once a run: it is
    reported under ``excused``, and the fleet's floors are then judged on the other cars."""
    ref = reference(duration_s)
    problems: dict[str, list[str]] = {}
    for car in map(str, CARS):
        got, want = metrics["cars"][car], ref[car]
        checks = {
            f"lost events {got['lost_events']}": got["lost_events"] == want["lost_events"] == 0,
            f"on tape {got['on_tape_fraction']:.3f}": (
                got["on_tape_fraction"] >= ON_TAPE_CAR_AT_LEAST
            ),
            f"rms {got['rms_cross_track_m']:.4f} m, reference {want['rms_cross_track_m']:.4f}": (
                got["rms_cross_track_m"] <= RMS_CAR_AT_MOST * want["rms_cross_track_m"]
            ),
            f"laps {got['laps']}, reference {want['laps']}": got["laps"] >= want["laps"] - 1,
            f"false crossings {got['false_crossings']}": (
                got["false_crossings"] <= FALSE_CROSSINGS_AT_MOST
            ),
        }
        problems[car] = [what for what, ok in checks.items() if not ok]
    short = [car for car in map(str, CARS) if problems[car]]
    excusable = [car for car in short if metrics["cars"][car]["lost_events"] == 0]
    problems["excused"] = []
    if len(short) == 1 and excusable:
        problems["excused"] = [f"car {short[0]}: {', '.join(problems[short[0]])}"]
        problems[short[0]] = []
    judged = [c for c in map(str, CARS) if not problems["excused"] or c != short[0]]
    fleet_on_tape = float(np.mean([metrics["cars"][c]["on_tape_fraction"] for c in judged]))
    fleet_rms = float(np.mean([metrics["cars"][c]["rms_cross_track_m"] for c in judged]))
    ref_rms = float(np.mean([ref[c]["rms_cross_track_m"] for c in judged]))
    problems["fleet"] = []
    if fleet_on_tape < ON_TAPE_FLEET_AT_LEAST:
        problems["fleet"].append(f"on tape {fleet_on_tape:.3f}")
    if fleet_rms > RMS_FLEET_AT_MOST * ref_rms:
        problems["fleet"].append(f"rms {fleet_rms:.4f} m, reference {ref_rms:.4f}")
    return problems


def test_one_car_short_of_the_floors_without_a_lost_event_is_excused_once_a_run():
    """The verdict of the radio runs, on the reference's own figures with cars made worse."""
    duration_s = 20.0
    ref = reference(duration_s)

    def verdict(worse: dict[str, dict]) -> dict[str, list[str]]:
        cars = {car: {**ref[car], **worse.get(car, {})} for car in ref}
        return tracks_like_the_reference({"cars": cars}, duration_s)

    overrun = {"on_tape_fraction": 0.596, "rms_cross_track_m": 0.115}
    assert not any(verdict({}).values())
    one = verdict({"1": overrun})
    assert one["excused"] and not any(v for k, v in one.items() if k != "excused")
    two = verdict({"1": overrun, "3": overrun})
    assert not two["excused"] and two["1"] and two["3"]
    lost = verdict({"2": {**overrun, "lost_events": 1}})
    assert not lost["excused"] and lost["2"]


def crossings(metrics: dict) -> dict[str, dict]:
    """Per car: crossings detected and true, on-tape share, RMS cross-track [m]."""
    return {
        car: {
            "detected": m["crossings_detected"],
            "true": m["true_crossings"],
            "on_tape": round(m["on_tape_fraction"], 3),
            "rms_m": round(m["rms_cross_track_m"], 4),
        }
        for car, m in metrics["cars"].items()
    }


def load(metrics: dict, bridge_report: Path) -> dict:
    """How late the emulator and the agents' answers were: a busy machine shows here."""
    bridge = json.loads(bridge_report.read_text())
    return {
        "world_overruns": metrics["fleet"]["world_overruns"],
        "world_max_late_s": metrics["fleet"]["world_max_late_s"],
        "emulator_clock_slipped_s": metrics["emulator"]["clock_slipped_s"],
        **{k: v for k, v in bridge.items() if k.startswith("agent_round_trip")},
    }


def check_tracking(ok: bool, problems: dict, metrics: dict, bridge_report: Path) -> None:
    """Fail on a tracking shortfall, with the load figures beside it."""
    assert ok, f"tracking: {problems}; load {load(metrics, bridge_report)}"


class Fleet:
    """Router, station and agents started by hand, plus the bridge and the emulator."""

    def __init__(self, processes: Processes, relay: PtyRelay, folder: Path, duration_s: float):
        self.processes = processes
        self.relay = relay
        self.folder = folder
        self.port = free_loopback_port()
        self.common = [
            str(DEFAULT),
            "--clock",
            "realtime",
            "--duration",
            str(duration_s),
            "--fleet",
            FLEET,
            "--connect",
            endpoint(self.port),
        ]
        processes.router(self.port)
        self.part("station", "station")
        for car in CARS:
            self.part(f"agent-{car}", "agent", "--car", str(car))
        self.bridge = self.start_bridge()
        # the cars' first bytes find the bridge reading (pyserial drops what waits at an open)
        self.bridge.wait_for_line(" open at ", 30)
        self.emulator = self.part(
            "emulator",
            "emulate-cars",
            "--port",
            relay.path("cars"),
            "--out",
            str(folder / "emulator"),
        )

    def part(self, name: str, command: str, *args: str):
        report = self.folder / f"{name}.json"
        return self.processes.add(
            start_process(tidemark(command, *self.common, *args, "--report", str(report)))
        )

    def start_bridge(self, name: str = "bridge"):
        return self.part(name, "bridge", "--port", self.relay.path("bridge"))

    def report(self, name: str) -> dict:
        report = json.loads((self.folder / f"{name}.json").read_text())
        assert report["health"]["handler_errors"] == 0, (name, report)
        return report

    def wait_until_running(self, timeout_s: float = 60.0) -> None:
        for car in CARS:
            self.emulator.wait_for_line(f"car {car} at", timeout_s)
            self.emulator.wait_for_line("-> running", timeout_s)

    def finish(self, timeout_s: float) -> dict:
        """Wait for the emulator's end, stop the rest; the emulator's metrics."""
        code = self.emulator.wait(timeout=timeout_s)
        assert code == 0, self.emulator.output
        self.relay.wait_until_read("bridge")  # the cars' last bytes, before it stops
        self.processes.stop_all()
        return json.loads((self.folder / "emulator" / "metrics.json").read_text())


def trajectory(folder: Path) -> dict[int, list[dict[str, float]]]:
    """Per car, every step of the emulator's trajectory.csv."""
    return trajectory_rows(folder / "emulator" / "trajectory.csv", CARS)


# ------------------------------------------------------------------------------ the tests


@pytest.mark.parametrize("secured", [False, True], ids=["open", "secured"])
def test_a_run_over_the_radio_tracks_like_the_simulated_one(tmp_path, processes, relay, secured):
    """``tidemark run --world radio`` on one end of the cable, the emulator on the other;
    secured, every part (the bridge, the emulator, the recorder among them) with its own
    identity from `tidemark secure init` (docs/security.md)."""
    duration_s = 20.0
    zenoh_port = free_loopback_port()
    run_dir, emulator_dir = tmp_path / "run", tmp_path / "emulator"
    common = [str(DEFAULT), "--duration", str(duration_s), "--fleet", "radio-run"]
    if secured:
        folder = tmp_path / "secure"
        made = subprocess.run(
            tidemark("secure", "init", str(folder), *common[:1], "--fleet", "radio-run"),
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert made.returncode == 0, made.stderr
        common += ["--secure", str(folder)]
    launcher = processes.add(
        start_process(radio_run(common, relay.path("bridge"), zenoh_port, run_dir))
    )
    emulator = processes.add(
        start_process(emulate_cars(common, relay.path("cars"), zenoh_port, emulator_dir))
    )
    assert emulator.wait(timeout=duration_s + 60) == 0, emulator.output
    assert launcher.wait(timeout=30) == 0, launcher.output

    metrics = json.loads((emulator_dir / "metrics.json").read_text())
    problems = tracks_like_the_reference(metrics, duration_s)
    print(f"over the radio: {problems}")
    tracking_ok = not any(v for k, v in problems.items() if k != "excused")
    steps = round(duration_s * 50)
    assert metrics["fleet"]["steps"] == steps
    # The last rows may trail. A sample the agent never got has no row either: the emulated
    # world fell behind the wall clock (its overruns: a stall of the host, for every car at
    # once) and the agent drove through the gap on dead reckoning (its samples_missed).
    overran = metrics["fleet"]["world_overruns"] > 0
    for car in map(str, CARS):
        agent = json.loads((run_dir / "parts" / f"agent-{car}.json").read_text())
        missed = agent["samples_missed"] if overran else 0
        print(f"car {car}: {metrics['cars'][car]['telemetry_rows']} rows, {missed} samples missed")
        assert metrics["cars"][car]["telemetry_rows"] >= steps - 5 - missed
        assert metrics["cars"][car]["watchdog_stops"] == 0

    # The launcher's own outputs: the link as the bridge saw it, the agents' counters.
    fleet = json.loads((run_dir / "metrics.json").read_text())
    assert fleet["fleet"]["world"] == "radio"
    assert fleet["radio"]["frames_rejected"] == 0
    assert relay.up.bytes_dropped == relay.down.bytes_dropped == 0
    for car in map(str, CARS):
        link = fleet["cars"][car]["link"]
        assert link["frames_missed"] == 0 and link["lost_events"] == 0, link
        assert link["car_status"]["watchdog_state"] in ("running", "watchdog")
        assert fleet["cars"][car]["lost_events"] == 0
    for name, part in fleet["processes"].items():
        assert part["handler_errors"] == 0 and part["exit_code"] == 0, (name, part)
    manifest = json.loads((run_dir / "manifest.json").read_text())
    assert manifest["world"] == "radio" and manifest["outcome"] == "finished"
    assert manifest["scenario"]["clock"] == "realtime"
    assert manifest["secured_by"] == (str(tmp_path / "secure") if secured else None)
    roles = {p["role"] for p in manifest["processes"]}
    assert roles == {"router", "station", "agent", "bridge", "recorder"}
    assert manifest["recording"] == "complete"  # run.rrd: docs/recording.md, "Radio runs"
    check_tracking(tracking_ok, problems, metrics, run_dir / "parts" / "bridge.json")


def side_flips(rows: list[dict[str, float]], t0_s: float, t1_s: float) -> int:
    """Detected crossings of a car in [t0_s, t1_s): flips of its agent's declared side."""
    sides = [r["side"] for r in rows if t0_s <= r["t"] < t1_s and r["side"] in (-1.0, 1.0)]
    return sum(a != b for a, b in zip(sides, sides[1:], strict=False))


def on_tape(rows: list[dict[str, float]], t0_s: float, t1_s: float) -> float:
    """Share of a car's steps in [t0_s, t1_s) with its sensor over either strip (the truth)."""
    from scenario.model import load_scenario
    from sim_world.build import build_surface

    surface = build_surface(load_scenario(DEFAULT, []))
    xy = [(r["x"], r["y"]) for r in rows if t0_s <= r["t"] < t1_s]
    signed, _ = surface.locate(np.array(xy))
    return float(np.mean(surface.on_tape(signed)))


def back_on_tape_s(rows, from_s: float, rate_hz: float, until_s: float) -> float | None:
    """How long after ``from_s`` the car first tracks for `JUDGED_FOR_S`: ≥ 90 % of the steps
    on the tape and side flips at half ``rate_hz`` or more (None: not by ``until_s``)."""
    t = from_s
    while t + JUDGED_FOR_S <= until_s:
        end = t + JUDGED_FOR_S
        crossing = side_flips(rows, t, end) >= 0.5 * rate_hz * JUDGED_FOR_S
        if crossing and on_tape(rows, t, end) >= 0.9:
            return t - from_s
        t += 0.1
    return None


def test_the_cars_stop_when_the_bridge_dies_and_track_again_when_it_is_back(
    tmp_path, processes, relay
):
    """SIGKILL the bridge: each car's firmware straightens its wheel 100 ms after its last
    command and stops it at 500 ms; a new bridge brings the fleet back. Then the port is
    unplugged and plugged back: the bridge reopens it and the fleet goes on again.

    "Back" is: every car commanded and driving again, its agent acting on its samples again.
    How soon each car tracks again — on the tape ≥ 90 % of `JUDGED_FOR_S`, crossing it at half
    its rate before the outage or more — is measured and printed; at least `fewest_back` of the
    car-outages are back within `BACK_WITHIN_S`. That every car is, is not yet true
    (docs/radio.md, "Not done yet")."""
    fleet = Fleet(processes, relay, tmp_path, duration_s=22.0)
    fleet.wait_until_running()
    time.sleep(4.0)
    fleet.bridge.send_signal(signal.SIGKILL)
    killed_unix_s = time.time()
    fleet.bridge.wait(timeout=5)
    time.sleep(1.0)
    restarted_unix_s = time.time()
    fleet.bridge = fleet.start_bridge("bridge-again")
    fleet.bridge.wait_for_line("first samples published", 20)
    time.sleep(5.0)
    relay.unplug("bridge")
    unplugged_unix_s = time.time()
    fleet.bridge.wait_for_line("lost", 5)
    time.sleep(1.0)
    relay.plug("bridge")
    fleet.bridge.wait_for_line("open again", 5)
    metrics = fleet.finish(timeout_s=40)

    end_s = metrics["fleet"]["steps"] * STEP_S
    changes = metrics["emulator"]["firmware_changes"]
    rows = trajectory(tmp_path)
    figures = {}
    for car in CARS:
        mine = [c for c in changes if c["car_id"] == car]
        stops = [c for c in mine if c["after"] == "watchdog"]
        assert len(stops) == 2, mine  # the bridge killed, then the port unplugged
        for stop, cut_unix_s in zip(stops, (killed_unix_s, unplugged_unix_s), strict=True):
            # The car had commands until the cut, and its watchdog stopped it 500 ms after the
            # last (on the emulator's clock, seen at the next step: up to one step later).
            last_command_unix_s = stop["seen_unix_s"] - stop["command_age_s"]
            assert cut_unix_s - 0.25 <= last_command_unix_s <= cut_unix_s + 0.01, (stop, cut_unix_s)
            assert COMMAND_TIMEOUT_S <= stop["command_age_s"] <= COMMAND_TIMEOUT_S + STEP_S + 0.01
            # 100 ms after its last command the car stopped turning (its servo straightens the
            # wheel within 0.1 s more): straight on, then still
            last_s = stop["t_s"] - stop["command_age_s"]  # on the emulator's clock
            headings = [
                r["heading"]
                for r in rows[car]
                if last_s + TURN_TIMEOUT_S + 0.1 < r["t"] < stop["t_s"] - STEP_S
            ]
            assert headings and max(headings) - min(headings) < 0.01, (car, headings)
        resumes = [c for c in mine if c["before"] == "watchdog" and c["after"] == "running"]
        assert len(resumes) == 2, mine
        assert restarted_unix_s < resumes[0]["seen_unix_s"] < unplugged_unix_s
        assert resumes[0]["t_s"] < stops[1]["t_s"] < resumes[1]["t_s"]
        for stop, resume in zip(stops, resumes, strict=True):
            # the step that changed the state is stamped with its end; CSV times are rounded
            during = stop["t_s"] + STEP_S / 2, resume["t_s"] - STEP_S / 2
            still = [r["speed"] for r in rows[car] if during[0] < r["t"] < during[1]]
            assert still and max(still) == 0.0
            going = [r for r in rows[car] if resume["t_s"] + 1.0 < r["t"] < resume["t_s"] + 2.5]
            assert going and min(r["speed"] for r in going) > 0.1  # driving again (at 2/3 speed
            # until the fleet holds a map: estimate.unmapped_speed_factor)
            # ... on its agent's commands: the agent's columns come from its telemetry
            acted = sum(r["z_filt"] == r["z_filt"] for r in going)  # not NaN
            assert acted >= 0.9 * len(going)
        # tracking again: on the tape, crossing it as before the outage
        kill_s = stops[0]["t_s"] - COMMAND_TIMEOUT_S
        rate_hz = side_flips(rows[car], 1.0, kill_s) / (kill_s - 1.0)
        assert rate_hz > 1.0, rate_hz  # tracking before the outage
        ends = (stops[1]["t_s"] - COMMAND_TIMEOUT_S, end_s)
        back = [
            back_on_tape_s(rows[car], resume["t_s"], rate_hz, until_s)
            for resume, until_s in zip(resumes, ends, strict=True)
        ]
        figures[car] = {"crossings_per_s_before": round(rate_hz, 2), "back_after_s": back}
        assert fleet.report(f"agent-{car}")["sample_sender_restarts"] == 1
    print(f"tracking again after the outages: {figures}")
    # Not every car: about one car-outage in seven is not back (docs/radio.md, "Not done yet").
    back = [b for got in figures.values() for b in got["back_after_s"]]
    in_time = sum(b is not None and b <= BACK_WITHIN_S for b in back)
    need = fewest_back(len(back))
    assert need >= 1  # six car-outages: 2
    assert in_time >= need, (need, figures)

    again = fleet.report("bridge-again")["bridge"]
    assert again["port"]["losses"] == 1 and again["port"]["opens"] == 2


REAL_BAUD = 115200
FIVE_CARS = 5
"""docs/radio.md's budget: at 115200 baud a full-duplex line carries 10 cars with POSE."""


def test_five_cars_over_a_line_of_the_real_baud_track(tmp_path, processes):
    """The cable paced at the radio's 115200 baud (tests/pty_relay.py: 11,520 bytes a second
    each way, a 4 KB buffer), five cars: no byte dropped, no frame missed, every car tracks."""
    duration_s = 20.0
    zenoh_port = free_loopback_port()
    run_dir, emulator_dir = tmp_path / "run", tmp_path / "emulator"
    common = [str(DEFAULT), "--duration", str(duration_s), "--fleet", "radio-five"]
    common += ["--cars", str(FIVE_CARS)]
    baud = ["--baud", str(REAL_BAUD)]
    with started_relay(tmp_path, seed=5, baud=REAL_BAUD) as line:
        launcher = processes.add(
            start_process(radio_run(common, line.path("bridge"), zenoh_port, run_dir, *baud))
        )
        emulator = processes.add(
            start_process(
                [*emulate_cars(common, line.path("cars"), zenoh_port, emulator_dir), *baud]
            )
        )
        assert emulator.wait(timeout=duration_s + 60) == 0, emulator.output
        assert launcher.wait(timeout=30) == 0, launcher.output
        up_b_s, down_b_s = line.up.bytes_relayed / duration_s, line.down.bytes_relayed / duration_s
        assert line.up.bytes_dropped == line.down.bytes_dropped == 0
    print(f"line load: up {up_b_s:.0f} B/s, down {down_b_s:.0f} B/s of {REAL_BAUD / 10:.0f}")
    metrics = json.loads((emulator_dir / "metrics.json").read_text())
    fleet = json.loads((run_dir / "metrics.json").read_text())
    assert fleet["radio"]["frames_rejected"] == 0
    short = []
    for car in map(str, range(1, FIVE_CARS + 1)):
        m, link = metrics["cars"][car], fleet["cars"][car]["link"]
        assert link["frames_missed"] == 0 and link["lost_events"] == 0, (car, link)
        assert m["lost_events"] == 0 and m["watchdog_stops"] == 0, (car, m)
        assert m["telemetry_rows"] >= round(duration_s * 50) - 5, (car, m)
        if m["on_tape_fraction"] < ON_TAPE_CAR_AT_LEAST:
            short.append((car, m["on_tape_fraction"]))
    assert len(short) <= 1, short  # one swing past a strip a run is excused (as above)


def test_line_noise_is_counted_and_tracking_holds(tmp_path, processes, relay):
    """Bytes changed at a rate of 1e-3 both ways once the cars are tracking: every frame that
    was hit is counted as rejected (and missing from its car's sequence), the agents drive
    through the samples lost, and the fleet tracks as without noise."""
    duration_s = 16.0
    fleet = Fleet(processes, relay, tmp_path, duration_s)
    fleet.wait_until_running()
    time.sleep(1.0)  # the first crossings: the agent's start is not what is tested here
    relay.byte_error_rate = 1e-3
    metrics = fleet.finish(timeout_s=duration_s + 40)
    bridge = fleet.report("bridge")["bridge"]

    up, down = relay.up, relay.down
    assert up.bytes_flipped > 0 and down.bytes_flipped > 0, (up, down)
    assert up.bytes_dropped == down.bytes_dropped == 0
    frames = bridge["frames"]
    assert bridge["frames_rejected"] > 0 and frames["resyncs"] > 0, frames
    # every intact frame decoded, every damaged one rejected
    assert frames["frames_good"] == up.frames_intact, (frames, up)
    cars = bridge["uplink"]["cars"]
    missed = sum(cars[str(c)]["frames_missed"] for c in CARS)
    assert up.frames_damaged - len(CARS) <= missed <= up.frames_damaged, (missed, up)
    assert frames["bytes_fed"] == bridge["port"]["bytes_read"] == up.bytes_relayed
    # the cars' own counters: every car hears every downlink byte, and tells the bridge
    for car in map(str, CARS):
        firmware = metrics["emulator"]["cars"][car]
        assert firmware["frames_bad"] > 0, firmware
        assert cars[car]["car_status"]["frames_bad"] > 0, cars[car]
    # the agents drove through the samples lost with their frames (when the repeats were lost
    # too), and the repeats filled the gaps of the others
    for car in CARS:
        assert fleet.report(f"agent-{car}")["samples_missed"] == cars[str(car)]["samples_missed"]
        assert cars[str(car)]["frames_missed_samples_kept"] > 0
    # About 2 % of the frames each way are lost, but a lost SENSOR frame's samples come with
    # the next: almost none are missing. Every car tracks as without noise.
    samples = sum(cars[str(c)]["samples_received"] for c in CARS)
    assert sum(cars[str(c)]["samples_missed"] for c in CARS) <= 0.001 * samples
    problems = tracks_like_the_reference(metrics, duration_s)
    print(f"under noise: {problems}, crossings {crossings(metrics)}")
    tracking_ok = not any(v for k, v in problems.items() if k != "excused")
    check_tracking(tracking_ok, problems, metrics, tmp_path / "bridge.json")


def test_the_bridge_refuses_cars_the_radio_cannot_carry(tmp_path, processes):
    bad = tmp_path / "big.toml"
    bad.write_text("[[cars]]\nid = 300\n", encoding="utf-8")
    port = free_loopback_port()
    processes.router(port)
    bridge = processes.add(
        start_process(
            tidemark(
                "bridge", str(bad), "--port", str(tmp_path / "none"), "--connect", endpoint(port)
            )
        )
    )
    assert bridge.wait(timeout=30) == 2
    bridge.close_output()
    assert "ids [300] cannot run over the radio" in bridge.output


def test_the_bridge_holds_what_it_is_sent_to_its_clock_and_the_cars_limits(
    tmp_path, processes, relay
):
    """Once the cars track: a command for car 1 stamped 10⁶ s ahead, one in car 2's name on
    car 1's key, and one at 20 m/s; then an e-stop, its stale release (`seq` 0) and the real
    release 1.5 s later. The bridge refuses the first two and the stale release, counted,
    clamps the third to the scenario's limit (no car drives faster), and every car stands from
    the engage until the real release, then drives again."""
    fleet = Fleet(processes, relay, tmp_path, duration_s=16.0)
    fleet.wait_until_running()
    time.sleep(2.0)
    session = zenoh.open(client_config(connect=endpoint(fleet.port)))
    latest_s = [0.0]

    def on_samples(sample: zenoh.Sample) -> None:
        msg = decode(sample.payload.to_bytes(), SensorSamples)
        latest_s[0] = max(latest_s[0], msg.sim_time_s)

    try:
        session.declare_subscriber(keys.car_sensor(FLEET, 1), on_samples)
        wait_until(lambda: latest_s[0] > 0.0, 10.0, message="car 1's samples")
        commands = session.declare_publisher(keys.car_cmd(FLEET, 1))
        estop = session.declare_publisher(keys.estop(FLEET))
        wait_until(lambda: commands.matching_status.matching, 10.0, message="the bridge")
        lie = {"seq": 1, "turn_rate_rad_s": 0.0, "for_tick": None}
        commands.put(encode(Command(sim_time_s=latest_s[0] + 1e6, car_id=1, speed_mps=0.3, **lie)))
        commands.put(encode(Command(sim_time_s=latest_s[0], car_id=2, speed_mps=0.3, **lie)))
        commands.put(encode(Command(sim_time_s=latest_s[0], car_id=1, speed_mps=20.0, **lie)))
        time.sleep(0.5)
        engaged_unix_s = time.time()
        estop.put(encode(stop_message("test", "", engaged=True)))
        time.sleep(0.5)
        stale = stop_message("test", "stale", engaged=False).model_copy(update={"seq": 0})
        estop.put(encode(stale))
        time.sleep(1.5)
        released_unix_s = time.time()
        estop.put(encode(stop_message("test", "", engaged=False)))
    finally:
        session.close()
    metrics = fleet.finish(timeout_s=40)

    health = fleet.report("bridge")["health"]
    dropped = health["dropped_by_reason"]
    assert dropped.get("command ahead of the samples sent", 0) >= 1, dropped
    assert dropped.get("car id differs from the key's", 0) >= 1, dropped
    assert dropped.get("e-stop not newer than the last from its source", 0) == 1, dropped
    assert health["clamped_by_reason"].get("speed above the car's limit", 0) >= 1, health
    limit_mps = command_limits(load_scenario(DEFAULT)).max_speed_mps
    rows = trajectory(tmp_path)
    for car in CARS:
        fastest = max(r["speed"] for r in rows[car])
        assert fastest < 1.2 * limit_mps, (car, fastest, limit_mps)
        changes = [c for c in metrics["emulator"]["firmware_changes"] if c["car_id"] == car]
        stopped = [c for c in changes if c["after"] == "estopped"]
        resumed = [c for c in changes if c["before"] == "estopped"]
        assert len(stopped) == len(resumed) == 1, changes
        assert engaged_unix_s < stopped[0]["seen_unix_s"] < engaged_unix_s + 0.5, changes
        # Not at the stale release: at the real one.
        assert released_unix_s < resumed[0]["seen_unix_s"] < released_unix_s + 0.5, changes
