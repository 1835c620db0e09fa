"""The e-stop (issue 15): `tidemark estop`, held per source, obeyed by the world and the agents.

- the latch itself: a stale release (seq 0, or another source's) never cancels an engage;
- the world alone with a real router, the test playing car 2's agent: `tidemark estop` stops
  the car, a stale release (sim time 0, seq 0) is refused and counted, `--release` lets it go;
- a lockstep convoy3 run: stopped mid-run, every car stands, its agent holds; released, every
  car drives on along the tape without a lost event.
"""

from __future__ import annotations

import json
import sys
import threading
import time

import numpy as np
import pytest
import zenoh
from test_parts import DEFAULT, FLEET, alone_with_a_router, publish_when_matched
from zenoh_procs import endpoint, start_process

from benchmarks.bus_flood import CONVOY3
from deploy import cli
from deploy.suite_figures import OFF_EDGE_M
from scenario.model import load_scenario
from schemas import Command, EStop, SensorSamples, decode, encode, keys
from sim_world.build import build_surface
from tidemark.estop_latch import EStopLatch
from tidemark.flood import Flooder
from tidemark.loopback import free_loopback_port
from tidemark.zenoh_config import client_config

RUN_TIMEOUT_S = 120.0


def test_a_stale_release_never_cancels_a_later_engage():
    latch = EStopLatch()
    assert latch.on_stop("operator", 1_000, engaged=True) is None and latch.engaged
    assert latch.on_stop("operator", 0, engaged=False) is not None  # stale: refused
    assert latch.on_stop("operator", 1_000, engaged=False) is not None  # a replay: refused
    assert latch.on_stop("intruder", 0, engaged=False) is None  # releases nothing of others
    assert latch.engaged
    assert latch.on_stop("world", 5, engaged=True) is None
    assert latch.on_stop("operator", 2_000, engaged=False) is None
    assert latch.engaged and latch.held_by == {"world"}
    assert latch.on_stop("world", 6, engaged=False) is None and not latch.engaged
    assert latch.changes == 2


def estop_cli(port: int, *args: str) -> list[str]:
    return [
        *(sys.executable, "-m", "deploy.cli", "estop", "--fleet", FLEET),
        *("--connect", endpoint(port), *args),
    ]


class Car2:
    """Plays car 2's agent: answers each of its samples with 0.3 m/s straight on."""

    def __init__(self, session: zenoh.Session, port: int):
        self.lock = threading.Lock()
        self.latest_t_s = -1.0
        self.answered_t_s = -1.0
        session.declare_subscriber(keys.car_sensor(FLEET, 2), self._on_sample)
        self.out = publish_when_matched(session, keys.car_cmd(FLEET, 2))

    def _on_sample(self, sample: zenoh.Sample) -> None:
        msg = decode(sample.payload.to_bytes(), SensorSamples)
        with self.lock:
            self.latest_t_s = max(self.latest_t_s, msg.sim_time_s)

    def answer(self) -> float:
        """Answer the latest sample if not yet answered; the latest sample time."""
        with self.lock:
            t_s = self.latest_t_s
        if t_s > self.answered_t_s:
            self.answered_t_s = t_s
            cmd = Command(sim_time_s=t_s, seq=0, car_id=2, turn_rate_rad_s=0.0, speed_mps=0.3)
            self.out.put(encode(cmd.model_copy(update={"seq": int(t_s * 50)})))
        return t_s

    def drive_until(self, t_s: float, timeout_s: float = 30.0) -> float:
        deadline = time.monotonic() + timeout_s
        while (now := self.answer()) < t_s:
            assert time.monotonic() < deadline, f"the world did not reach {t_s} s"
            time.sleep(0.005)
        return now

    def drive_while(self, proc) -> None:
        while proc.poll() is None:
            self.answer()
            time.sleep(0.005)


def test_the_world_obeys_tidemark_estop_and_refuses_a_stale_release(processes, tmp_path):
    world, report, port = alone_with_a_router(
        processes,
        tmp_path,
        "sim",
        "tidemark sim:",
        str(DEFAULT),
        "--duration",
        "9",
        "--startup-timeout",
        "0.5",
        "--out",
        str(tmp_path),
    )
    with zenoh.open(client_config(connect=endpoint(port))) as session:
        car = Car2(session, port)
        car.drive_until(1.0)
        engage = processes.add(start_process(estop_cli(port, "--reason", "test")))
        car.drive_while(engage)
        assert engage.returncode == 0, engage.output
        engaged_s = car.answer()
        stale = EStop(sim_time_s=0.0, seq=0, source="operator", reason="stale", engaged=False)
        publish_when_matched(session, keys.estop(FLEET)).put(encode(stale))
        release_from_s = car.drive_until(engaged_s + 1.5)
        release = processes.add(start_process(estop_cli(port, "--release")))
        car.drive_while(release)
        assert release.returncode == 0, release.output
        released_s = car.answer()
        car.drive_while(world)
    assert world.wait(timeout=30) == 0, world.output
    health = json.loads(report.read_text())["health"]
    assert health["dropped_by_reason"]["e-stop not newer than the last from its source"] == 1

    table = np.genfromtxt(tmp_path / "trajectory.csv", delimiter=",", names=True)
    car2 = table[table["car"] == 2]
    held = (car2["t"] > engaged_s + 0.1) & (car2["t"] < release_from_s)
    assert np.count_nonzero(held) > 50 and np.all(car2["speed"][held] == 0.0)
    after = car2["t"] > released_s + 0.5
    assert np.count_nonzero(after) > 25 and np.all(car2["speed"][after] > 0.2)


@pytest.mark.process
def test_a_stopped_convoy_holds_and_tracks_on_when_released(tmp_path):
    port = free_loopback_port()
    ep = f"tcp/127.0.0.1:{port}"
    fleet = "estop"
    duration_s = 40.0
    command = [
        *(sys.executable, "-m", "deploy.cli", "run", str(CONVOY3), "--duration", str(duration_s)),
        *("--seed", "5", "--zenoh-port", str(port), "--fleet", fleet, "--out", str(tmp_path)),
        "--no-record",
    ]
    run = start_process(command)
    probe = Flooder(client_config(connect=ep), fleet)
    try:
        assert probe.wait_for_sim_time(6.0, RUN_TIMEOUT_S), run.output
        before_s = probe.now_s()
        assert cli.main(["estop", "--fleet", fleet, "--connect", ep]) == 0
        engaged_s = probe.now_s()
        assert probe.wait_for_sim_time(engaged_s + 4.0, RUN_TIMEOUT_S)
        held_until_s = probe.now_s()
        assert cli.main(["estop", "--fleet", fleet, "--connect", ep, "--release"]) == 0
        released_s = probe.now_s()
        assert run.wait(timeout=RUN_TIMEOUT_S) == 0, run.output
    finally:
        probe.close()
        if run.poll() is None:
            run.kill()
            run.wait()
        run.close_output()
    assert released_s + 8.0 < duration_s, "the run went too fast for the test's windows"
    assert before_s < engaged_s

    metrics = json.loads((tmp_path / "metrics.json").read_text())
    scenario = load_scenario(CONVOY3, seed=5, duration_s=duration_s)
    surface = build_surface(scenario)
    length = surface.curve.length_m
    table = np.genfromtxt(tmp_path / "trajectory.csv", delimiter=",", names=True)
    for car in (1, 2, 3):
        rows = table[table["car"] == car]
        held = (rows["t"] > engaged_s + 0.1) & (rows["t"] < held_until_s)
        assert np.count_nonzero(held) > 100 and np.all(rows["speed"][held] == 0.0), car
        after = rows[rows["t"] > released_s + 1.0]
        signed, arc = surface.locate(np.stack([after["x"], after["y"]], axis=-1))
        # It holds the edge (the project's measure: never more than OFF_EDGE_M from it).
        assert np.all(np.abs(signed) < OFF_EDGE_M), (car, np.abs(signed).max())
        moved_m = np.sum((np.diff(arc) + 0.5 * length) % length - 0.5 * length)
        window_s = after["t"][-1] - after["t"][0]
        assert moved_m > 0.5 * scenario.convoy.speed_low * window_s, (car, moved_m)
        assert metrics["cars"][str(car)]["lost_events"] == 0, car
    for part in ("agent-1", "agent-2", "agent-3", "world"):
        assert metrics["processes"][part]["exit_code"] == 0, part
