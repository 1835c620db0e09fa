"""The convoy (eq. 7) as separate processes: gap statistics and lockstep speed of 10 and 30 cars.

The scenario of the in-process `convoy` benchmark (convoy3 grown to N cars with speed errors
uniform in ±10 %, on an ellipse at least twice the convoy's length), handed to `tidemark run`
as a scenario file of its own and ``--set`` overrides, so every part resolves it the same way.
Gap figures come from the world's `metrics.json` (the true trajectory), pooled over the pairs
whose cars held the tape, as in `benchmarks/convoy.py`; speed is the world's
`real_time_factor`.
"""

from __future__ import annotations

import re
import statistics
import tempfile
from pathlib import Path

from benchmarks.common import Row, table
from benchmarks.convoy import CONVOY3, TAPE_M, convoy_scenario
from benchmarks.fleet import run_fleet_of
from scenario.model import resolved_dict

SIZES = {10: 60.0, 30: 20.0}
"""Cars → simulated seconds per run."""


def scenario_file(n_cars: int, seed: int, duration_s: float, folder: Path) -> Path:
    """The benchmark's scenario as a file of its own: convoy3's text with its cars and order
    replaced (``--set`` cannot reach cars that ``--cars`` adds)."""
    raw = resolved_dict(convoy_scenario(n_cars, seed, duration_s))
    text = CONVOY3.read_text(encoding="utf-8").split("[[cars]]")[0]
    text = re.sub(r"(?m)^order\s*=.*$", "", text)
    cars = "".join(
        f"\n[[cars]]\nid = {car['id']}\nspeed_bias = {car['speed_bias']!r}\n" for car in raw["cars"]
    )
    path = folder / f"convoy{n_cars}.toml"
    path.write_text(text + cars, encoding="utf-8")
    return path


def overrides(n_cars: int, seed: int, duration_s: float) -> list[str]:
    raw = resolved_dict(convoy_scenario(n_cars, seed, duration_s))
    boundary = raw["world"]["boundary"]
    sets = [f"world.boundary.a_m={boundary['a_m']!r}", f"world.boundary.b_m={boundary['b_m']!r}"]
    args = ["--seed", str(seed), "--duration", str(duration_s), "--no-record"]
    return args + [arg for s in sets for arg in ("--set", s)]


def measure(n_cars: int, seed: int, duration_s: float) -> dict:
    with tempfile.TemporaryDirectory() as folder:
        path = scenario_file(n_cars, seed, duration_s, Path(folder))
        metrics = run_fleet_of(path, *overrides(n_cars, seed, duration_s))
    cars, fleet = metrics["cars"], metrics["fleet"]
    held = {c for c, m in cars.items() if m["lost_events"] == 0 and m["max_cross_track_m"] < TAPE_M}
    gaps = [g for pair, g in fleet["gaps"].items() if set(pair.split("_")) <= held]
    return {
        "pairs": len(fleet["gaps"]),
        "held": len(gaps),
        "mean_m": statistics.fmean(g["mean_m"] for g in gaps),
        "std_m": statistics.fmean(g["std_m"] for g in gaps),
        "min_m": min(g["min_m"] for g in gaps),
        "max_m": max(g["max_m"] for g in gaps),
        "in_band": statistics.fmean(g["in_band_fraction"] for g in gaps),
        "speed": fleet["real_time_factor"],
        "misses": fleet["deadline_miss_rate"],
    }


def main(repeats: int) -> list[Row]:
    repeats = max(1, min(repeats, 3))  # each repeat is a whole fleet of processes
    rows = []
    for n_cars, duration_s in SIZES.items():
        runs = [measure(n_cars, seed, duration_s) for seed in range(1, repeats + 1)]

        def median(key: str, runs=runs) -> float:
            return statistics.median(r[key] for r in runs)

        held = sum(r["held"] for r in runs)
        pairs = sum(r["pairs"] for r in runs)
        print(
            f"convoy as processes: {n_cars} cars, {duration_s:g} s simulated; pairs whose "
            f"cars held the tape: {held} of {pairs}"
        )
        rows += [
            Row(f"{n_cars} cars: mean gap", median("mean_m"), "m", digits=3),
            Row(f"{n_cars} cars: gap std", median("std_m"), "m", digits=3),
            Row(f"{n_cars} cars: smallest gap", median("min_m"), "m", digits=3),
            Row(f"{n_cars} cars: largest gap", median("max_m"), "m", digits=3),
            Row(f"{n_cars} cars: time in band", median("in_band"), "fraction", digits=4),
            Row(f"{n_cars} cars: lockstep speed", median("speed"), "x real time", digits=2),
            Row(f"{n_cars} cars: deadline-miss rate", 100 * median("misses"), "%", digits=2),
        ]
    print(table(f"convoy as separate processes, lockstep (median of {repeats})", rows))
    return rows
