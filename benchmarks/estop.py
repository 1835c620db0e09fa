"""The e-stop on a realtime fleet of 10 cars: how fast every car stands, how fast all track again.

A realtime run of the default scenario with 10 cars (`tidemark run --cars 10 --clock realtime`,
separate processes). At 10 s simulated the benchmark publishes an engage on the fleet's
``estop`` (as `tidemark estop` does, from a session opened beforehand), holds it `HOLD_S`, and
releases it. It follows the world's true poses (``truth/poses``, at the camera's 30 Hz) and
reports:

- stop latency: wall time from the engage's `put` to the arrival of the first true poses in
  which every car's speed is 0 (an upper bound: the poses come once per camera period, 33 ms,
  and after their own transit);
- back on the tape: wall time from the release's `put` to the first true poses from which, to
  the end of a 5 s window, every car moves and is over the tape.

Median of several runs; the host's steal time is printed with each.
"""

from __future__ import annotations

import json
import math
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import msgpack
import numpy as np
import zenoh

from benchmarks.common import DEFAULT_SCENARIO, Row, StealMeter, table
from deploy.estop import stop_message
from scenario.model import load_scenario
from schemas import TruthPoses, encode, keys
from sim_world.build import build_surface
from tidemark.loopback import free_loopback_port
from tidemark.zenoh_config import client_config

N_CARS = 10
ENGAGE_AT_S = 10.0
HOLD_S = 2.0
WINDOW_S = 5.0
DURATION_S = 22.0
RUN_TIMEOUT_S = 180.0
FLEET = "estop-bench"


class TruthLog:
    """Every true-poses message: (arrival [s, perf_counter], sim time, speeds, x, y)."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.rows: list[tuple[float, float, np.ndarray, np.ndarray, np.ndarray]] = []

    def __call__(self, sample: zenoh.Sample) -> None:
        arrived = time.perf_counter()
        try:
            truth = TruthPoses.model_validate(msgpack.unpackb(sample.payload.to_bytes())["d"])
        except Exception:  # not the world's: nothing to log
            return
        cars = truth.cars
        with self.lock:
            self.rows.append(
                (
                    arrived,
                    truth.sim_time_s,
                    np.array([c.speed_mps for c in cars]),
                    np.array([c.x_m for c in cars]),
                    np.array([c.y_m for c in cars]),
                )
            )

    def sim_time_s(self) -> float:
        with self.lock:
            return self.rows[-1][1] if self.rows else -1.0

    def after(self, t: float) -> list:
        with self.lock:
            return [r for r in self.rows if r[0] >= t]


def wait_for(condition, timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            raise TimeoutError(what)
        time.sleep(0.01)


def measure(seed: int) -> dict:
    scenario = load_scenario(DEFAULT_SCENARIO, [], seed=seed, duration_s=DURATION_S)
    surface = build_surface(scenario)
    port = free_loopback_port()
    truth = TruthLog()
    with tempfile.TemporaryDirectory() as out:
        command = [
            *(sys.executable, "-m", "deploy.cli", "run", str(DEFAULT_SCENARIO)),
            *("--cars", str(N_CARS), "--clock", "realtime", "--seed", str(seed)),
            *("--duration", str(DURATION_S), "--no-record", "--out", out),
            *("--zenoh-port", str(port), "--fleet", FLEET),
        ]
        proc = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            with zenoh.open(client_config(connect=f"tcp/127.0.0.1:{port}")) as session:
                session.declare_subscriber(keys.truth_poses(FLEET), truth)
                stop = session.declare_publisher(
                    keys.estop(FLEET), congestion_control=zenoh.CongestionControl.BLOCK
                )
                wait_for(lambda: truth.sim_time_s() >= ENGAGE_AT_S, RUN_TIMEOUT_S, "the run")
                wait_for(lambda: stop.matching_status.matching, 10.0, "a reader of estop")
                engage = encode(stop_message("bench", "benchmark", engaged=True))
                engaged_at = time.perf_counter()
                stop.put(engage)
                time.sleep(HOLD_S)
                release = encode(stop_message("bench", "benchmark", engaged=False))
                released_at = time.perf_counter()
                stop.put(release)
                time.sleep(WINDOW_S + 0.5)
            code = proc.wait(timeout=RUN_TIMEOUT_S)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        metrics = json.loads((Path(out) / "metrics.json").read_text())
    if code != 0:
        raise RuntimeError(f"the run failed with exit code {code}")
    held = [r for r in truth.after(engaged_at) if r[0] < released_at]
    stopped = next((r[0] - engaged_at for r in held if np.all(r[2] == 0.0)), math.inf)
    window = [r for r in truth.after(released_at) if r[0] < released_at + WINDOW_S]
    good = [
        bool(np.all(r[2] > 0.0) and np.all(surface.on_tape(signed_of(surface, r)))) for r in window
    ]
    back = math.inf
    for i in range(len(good)):
        if all(good[i:]):
            back = window[i][0] - released_at
            break
    fleet = metrics["fleet"]
    return {
        "stop_s": stopped,
        "back_s": back,
        "misses": fleet["deadline_miss_rate"],
        "lost": sum(c["lost_events"] for c in metrics["cars"].values()),
    }


def signed_of(surface, row) -> np.ndarray:
    signed, _ = surface.locate(np.stack([row[3], row[4]], axis=-1))
    return signed


def main(repeats: int) -> list[Row]:
    repeats = max(1, min(repeats, 3))  # each repeat is a realtime fleet of 12 processes
    runs = []
    for seed in range(1, repeats + 1):
        meter = StealMeter()
        run = measure(seed)
        runs.append(run)
        print(
            f"  run {seed}: all stopped {1000 * run['stop_s']:.0f} ms after the engage, all on "
            f"the tape and moving {run['back_s']:.2f} s after the release; deadline misses "
            f"{100 * run['misses']:.2f} %, lost events {run['lost']}, host steal "
            f"{meter.percent():.1f} %",
            flush=True,
        )

    def median(key: str) -> float:
        return statistics.median(r[key] for r in runs)

    rows = [
        Row(
            "all cars stopped after the engage",
            1000 * median("stop_s"),
            "ms",
            floor=100,
            higher_is_better=False,
            digits=0,
        ),
        Row(
            "all cars on the tape and moving after the release",
            median("back_s"),
            "s",
            floor=5,
            higher_is_better=False,
            digits=2,
        ),
        Row("deadline-miss rate", 100 * median("misses"), "%", digits=2),
        Row("lost events (all cars)", median("lost"), "events", digits=0),
    ]
    print(table(f"e-stop, {N_CARS} realtime cars (median of {repeats})", rows))
    return rows
