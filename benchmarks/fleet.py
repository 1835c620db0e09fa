"""The fleet as separate processes over Zenoh (`tidemark run` without ``--in-process``).

- Lockstep speed: simulated seconds per wall second of the world's tick loop (the world's own
  figure, `real_time_factor` in metrics.json; start-up not included) for 1, 3 and 10 cars.
- The bare chain (benchmarks/bare_chain.py): the same shape of tick with no tidemark work, its
  ticks per second, and how much longer the fleet's 3-car tick is than its.
- Realtime latency: sample arrival to command sent, measured inside each agent, for 3 cars over
  20 s (p50 the median over agents, p99 the worst agent's).
- Realtime capacity: the most car processes that run 10 s in real time (the world keeps the
  wall clock) with under 1 % deadline misses (a car's command for a sample missing one sample
  period after the sample went out).
- Memory per part (benchmarks/part_memory.py): resident, proportional and private, and the
  least a process with numba's compiled code can be resident.
"""

from __future__ import annotations

import json
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from benchmarks import bare_chain, part_memory
from benchmarks.common import DEFAULT_SCENARIO, Row, StealMeter, table
from scenario.model import load_scenario

LOCKSTEP_S = 30.0
REALTIME_S = 20.0
CAPACITY_S = 10.0
CAPACITY_STEPS = (5, 10, 15, 20, 25, 30, 40)
KEPT_PACE = 0.99  # real time: the world fell no more than 1 % behind the wall clock
RUN_TIMEOUT_S = 600.0


def run_fleet(*args: str) -> dict:
    """One `tidemark run` of the default scenario as separate processes; its metrics.json."""
    return run_fleet_of(DEFAULT_SCENARIO, "--no-record", *args)


def run_fleet_of(scenario: Path, *args: str) -> dict:
    """One `tidemark run` of `scenario` as separate processes; its metrics.json."""
    with tempfile.TemporaryDirectory() as out:
        command = [sys.executable, "-m", "deploy.cli", "run", str(scenario), *args]
        done = subprocess.run(
            [*command, "--out", out], capture_output=True, text=True, timeout=RUN_TIMEOUT_S
        )
        if done.returncode != 0:
            raise RuntimeError(f"{' '.join(command)} failed:\n{done.stderr[-2000:]}")
        return json.loads((Path(out) / "metrics.json").read_text())


def lockstep_speed(n_cars: int, repeats: int) -> float:
    speeds = [
        run_fleet("--cars", str(n_cars), "--duration", str(LOCKSTEP_S))["fleet"]["real_time_factor"]
        for _ in range(repeats)
    ]
    runs = ", ".join(f"{s:.1f}" for s in speeds)
    print(f"  lockstep, {n_cars} cars: {runs} x real time", flush=True)
    return statistics.median(speeds)


def realtime_latency(repeats: int) -> tuple[float, float, float]:
    p50s, p99s, misses = [], [], []
    for _ in range(repeats):
        m = run_fleet("--clock", "realtime", "--duration", str(REALTIME_S))
        agents = [p for name, p in m["processes"].items() if name.startswith("agent-")]
        p50s.append(statistics.median(a["latency_p50_ms"] for a in agents))
        p99s.append(max(a["latency_p99_ms"] for a in agents))
        misses.append(m["fleet"]["deadline_miss_rate"])
    return statistics.median(p50s), statistics.median(p99s), statistics.median(misses)


def realtime_capacity() -> int:
    """The largest car count of `CAPACITY_STEPS` run in real time (the world kept the wall
    clock: at least `KEPT_PACE` of it) with < 1 % deadline misses (0 if none)."""
    best = 0
    for n in CAPACITY_STEPS:
        fleet = run_fleet("--cars", str(n), "--clock", "realtime", "--duration", str(CAPACITY_S))
        rate = fleet["fleet"]["deadline_miss_rate"]
        pace = fleet["fleet"]["real_time_factor"]
        print(
            f"  realtime, {n} cars: deadline-miss rate {100 * rate:.2f} %, "
            f"{pace:.3f}x real time, {fleet['fleet']['world_overruns']} world overruns",
            flush=True,
        )
        if rate >= 0.01 or pace < KEPT_PACE:
            break
        best = n
    return best


def chain_rows(speeds: dict[int, float], repeats: int) -> list[Row]:
    """The bare chain's ticks per second beside the fleet's, and the 3-car ratio of tick times."""
    rate_hz = load_scenario(DEFAULT_SCENARIO).sensor.rate_hz
    rows = []
    for n in speeds:
        bare = statistics.median(bare_chain.ticks_per_s(n) for _ in range(repeats))
        cars = "1 car" if n == 1 else f"{n} cars"
        print(f"  bare chain, {cars}: {bare:.0f} ticks/s", flush=True)
        rows.append(Row(f"bare chain, {cars}", bare, "ticks/s", digits=0))
        if n == 3:
            ratio = bare / (rate_hz * speeds[n])  # fleet tick [s] / bare tick [s]
            rows.append(
                Row("3-car tick / bare chain's", ratio, "x", floor=1.5, higher_is_better=False)
            )
    return rows


def memory_rows() -> list[Row]:
    """Each part's memory in a 3-car realtime run; numba's floor."""
    parts = part_memory.fleet_memory(3)
    rows = []
    for kind in ("agent", "world", "station", "router"):
        figures = parts.get(kind)
        if figures is None:
            continue
        floor = 100.0 if kind == "agent" else None
        rows.append(
            Row(f"{kind}: resident", figures["resident"], "MB", floor, higher_is_better=False)
        )
        rows.append(Row(f"{kind}: proportional", figures["proportional"], "MB"))
        rows.append(Row(f"{kind}: private", figures["private"], "MB"))
    rows.append(Row("numba's floor: one cached kernel called", part_memory.numba_floor_mb(), "MB"))
    return rows


def main(repeats: int) -> list[Row]:
    repeats = max(1, min(repeats, 3))  # each repeat is a whole fleet run
    steal = StealMeter()
    speeds = {n: lockstep_speed(n, repeats) for n in (1, 3, 10)}
    rows = [
        Row("lockstep, 1 car", speeds[1], "x real time", floor=30.0),
        Row("lockstep, 3 cars", speeds[3], "x real time", floor=20.0),
        Row("lockstep, 10 cars", speeds[10], "x real time", floor=8.0),
    ]
    rows += chain_rows(speeds, repeats)
    p50, p99, miss = realtime_latency(repeats)
    rows += [
        Row("realtime 3 cars: sample-to-command p50", p50, "ms", digits=2),
        Row(
            "realtime 3 cars: sample-to-command p99",
            p99,
            "ms",
            floor=5.0,
            higher_is_better=False,
            digits=2,
        ),
        Row(
            "realtime 3 cars: deadline-miss rate",
            100 * miss,
            "%",
            floor=1.0,
            higher_is_better=False,
            digits=2,
        ),
        Row("realtime capacity (< 1 % misses)", realtime_capacity(), "cars", floor=30.0, digits=0),
        *memory_rows(),
        # A VM's speed drifts with its host's load: the figures above are worth what this is.
        Row("host's steal of this machine's CPU", steal.percent(), "%", digits=1),
    ]
    print(table(f"fleet as separate processes (median of {repeats})", rows))
    return rows
