"""The convoy as separate processes: the same run as in one process, and cars that drop out.

Real processes over a real router (the launcher's). In a lockstep run of convoy3 (front to
back: cars 3, 2, 1) a car's agent ends abruptly at a set tick (``--agent-outage``: the process
exits without a word, as a crash would), and a new agent for it may join at a set second; the
run is the same every time (tidemark/membership.py), so each outcome is pinned, without retries.
The test reads the world's trajectory and metrics afterwards.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from rrd_reading import load, points, sim_time_s, temporal
from zenoh_procs import REPO_ROOT, start_process, tidemark

from scenario.model import load_scenario
from sim_world.build import build_surface
from sim_world.metrics import convoy_gaps
from vehicle_agent.build import gap_band

CONVOY3 = REPO_ROOT / "deploy" / "scenarios" / "convoy3.toml"
STOP_WITHIN_S = 5.0
"""A car stops behind a car that stands this soon after that car's agent left (it slows at
slow_gap_m and stops at stop_gap_m, about a second from the band) [s]."""


def read_columns(path: Path) -> np.ndarray:
    return np.genfromtxt(path, delimiter=",", names=True)


def by_car(columns: np.ndarray, name: str, car: int) -> np.ndarray:
    return columns[name][columns["car"] == car]


def true_gap(columns: np.ndarray, scenario, ahead: int, behind: int) -> np.ndarray:
    """The true gap along the boundary from car `behind` forward to car `ahead`, per step [m]."""
    surface = build_surface(scenario)
    arcs = [
        surface.locate(np.column_stack([by_car(columns, "x", c), by_car(columns, "y", c)]))[1]
        for c in (ahead, behind)
    ]
    return convoy_gaps(np.column_stack(arcs), surface.curve.length_m)[:, 0]


def test_the_convoy_as_processes_matches_the_in_process_run(processes, tmp_path):
    common = [str(CONVOY3), "--duration", "20", "--no-record"]
    for mode, out in (([], "procs"), (["--in-process"], "inproc")):
        proc = processes.add(
            start_process(tidemark("run", *common, *mode, "--out", str(tmp_path / out)))
        )
        assert proc.wait(timeout=180) == 0, proc.output
        proc.close_output()
    separate = (tmp_path / "procs" / "trajectory.csv").read_bytes()
    assert separate == (tmp_path / "inproc" / "trajectory.csv").read_bytes()
    speeds = read_columns(tmp_path / "procs" / "trajectory.csv")["speed"]
    assert speeds.max() > 0.33  # the law sped a car up (nominal 0.30, bias ±10 %)


def run_with_an_outage(
    processes, out: Path, duration_s: int, outage: str, record: bool = False
) -> dict:
    """convoy3 in lockstep for `duration_s` with ``--agent-outage OUTAGE``; its metrics."""
    launcher = processes.add(
        start_process(
            tidemark(
                "run",
                str(CONVOY3),
                "--duration",
                str(duration_s),
                "--tick-timeout",
                "0.5",
                *([] if record else ["--no-record"]),
                "--agent-outage",
                outage,
                "--out",
                str(out),
            )
        )
    )
    assert launcher.wait(timeout=240) == 0, launcher.output  # planned: not degraded
    launcher.close_output()
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["outcome"] == "finished"
    [fault] = manifest["faults"]
    assert fault["part"] == f"agent-{outage.split(':')[0]}" and fault["planned"], fault
    metrics = json.loads((out / "metrics.json").read_text())
    for name, part in metrics["processes"].items():
        assert part["handler_errors"] == 0, (name, part)  # e.g. a recorder call that failed
    return metrics


def presence(metrics: dict) -> list[tuple[str, str, float]]:
    return [(e["part"], e["event"], e["sim_time_s"]) for e in metrics["fleet"]["presence_events"]]


def lost_events(metrics: dict, cars: tuple[int, ...]) -> dict[int, int]:
    return {c: metrics["cars"][str(c)]["lost_events"] for c in cars}


WORLD_COLUMNS = 7
"""trajectory.csv's first columns, t to z_raw, are the world's; the rest its agents' telemetry."""
TELEMETRY_LOST_S = 1.0
"""An agent that ends itself (`--agent-outage`) leaves at once: its last telemetry batch, up
to this long before, may or may not have reached the world [s]."""


def same_but_the_last_telemetry(a: Path, b: Path, car_id: int, left_s: float) -> bool:
    """Whether two runs' trajectory.csv are the same row for row: the world's columns always,
    the agents' too but where one run lacks the telemetry (nan) of the car that left, in the
    last `TELEMETRY_LOST_S` before it did."""
    rows_a = (a / "trajectory.csv").read_text().splitlines()
    rows_b = (b / "trajectory.csv").read_text().splitlines()
    assert len(rows_a) == len(rows_b)
    for row_a, row_b in zip(rows_a, rows_b, strict=True):
        if row_a == row_b:
            continue
        fa, fb = row_a.split(","), row_b.split(",")
        assert fa[:WORLD_COLUMNS] == fb[:WORLD_COLUMNS], (row_a, row_b)
        t_s, car = float(fa[0]), int(fa[1])
        lost = "nan" in (fa[WORLD_COLUMNS], fb[WORLD_COLUMNS])
        assert lost and car == car_id and left_s - TELEMETRY_LOST_S <= t_s < left_s, (row_a, row_b)
    return True


def closest_to(columns: np.ndarray, car: int, others: tuple[int, ...]) -> np.ndarray:
    """Each step's straight-line distance from `car` to the nearest of `others` [m]."""
    xy = {c: np.column_stack([by_car(columns, "x", c), by_car(columns, "y", c)]) for c in others}
    mine = np.column_stack([by_car(columns, "x", car), by_car(columns, "y", car)])
    return np.min([np.hypot(*(xy[c] - mine).T) for c in others], axis=0)


@pytest.mark.timeout(600)
def test_a_car_that_drops_out_is_stopped_waited_behind_and_rejoins_the_same_every_time(
    processes, tmp_path
):
    runs = [tmp_path / "first", tmp_path / "second"]
    first, second = (run_with_an_outage(processes, out, 70, "2:10-56") for out in runs)
    left_s, joined_s = 10.0, 56.0
    # The drop-out and the rejoin happen at the ticks they are set for, whatever the wall
    # clock did: the two runs are the same, step for step.
    assert same_but_the_last_telemetry(runs[0], runs[1], car_id=2, left_s=left_s)
    expected = [("car/2", "left", left_s), ("car/2", "joined", joined_s)]
    assert presence(first) == presence(second) == expected
    assert lost_events(first, (1, 3)) == {1: 0, 3: 0}
    out = runs[0]

    columns = read_columns(out / "trajectory.csv")
    t = by_car(columns, "t", 1)
    speed_1, speed_2 = by_car(columns, "speed", 1), by_car(columns, "speed", 2)
    scenario = load_scenario(CONVOY3)
    timeout_s = scenario.car.cmd_timeout_s
    gone = (t > left_s + timeout_s + 0.5) & (t < joined_s)
    assert gone.any() and np.all(speed_2[gone] == 0.0)  # the world's watchdog stopped it
    assert speed_2[t > joined_s + 10.0].max() > 0.2  # and it drives again once rejoined

    # Car 2 stands on the one lane: car 1 stops behind it, and no car drives through it
    # (closer than the convoy's min_gap_m); car 1 drives on once car 2 does.
    assert np.all(closest_to(columns, 2, (1, 3))[gone] >= scenario.convoy.min_gap_m)
    waits = (t > left_s + STOP_WITHIN_S) & (t < joined_s)
    assert np.all(speed_1[waits] == 0.0)
    assert speed_1[t > joined_s + 10.0].max() > 0.2
    before = t < left_s
    gap = true_gap(columns, scenario, ahead=3, behind=1)
    low, _ = gap_band(scenario)
    assert np.all(gap[before] > 2 * low)  # two cars' gaps apart while car 2 drove between


@pytest.mark.timeout(600)
def test_when_the_lead_drops_out_the_next_car_leads_up_to_it_and_the_convoy_stops_behind(
    processes, tmp_path
):
    out = tmp_path / "run"
    metrics = run_with_an_outage(processes, out, 45, "3:10", record=True)
    assert presence(metrics) == [("car/3", "left", 10.0)]
    assert lost_events(metrics, (1, 2)) == {1: 0, 2: 0}
    left = metrics["fleet"]["presence_events"][0]
    columns = read_columns(out / "trajectory.csv")
    t = by_car(columns, "t", 2)
    scenario = load_scenario(CONVOY3)
    gap = true_gap(columns, scenario, ahead=2, behind=1)
    low, high = gap_band(scenario)
    after = t > left["sim_time_s"]
    # Car 2 leads on to where car 3 stands and stops behind it, car 1 behind car 2: no car
    # drives through another, and the pair keeps off each other as a convoy.
    assert np.all(closest_to(columns, 3, (1, 2))[after] >= scenario.convoy.min_gap_m)
    assert np.all(gap[after] > scenario.convoy.min_gap_m) and np.all(gap[after] < high)
    waits = t > left["sim_time_s"] + STOP_WITHIN_S
    assert waits.sum() > 1000  # over 20 s of it
    for car in (1, 2):
        assert np.all(by_car(columns, "speed", car)[waits] == 0.0), car

    # The recording shows car 3 as an obstacle from its agent's leaving to the end, where the
    # car stands.
    ring = temporal(load(out / "run.rrd"))["/world/cars/3/obstacle"]
    ring_t = sim_time_s(ring)
    assert ring_t.min() == pytest.approx(left["sim_time_s"], abs=0.05)
    assert ring_t.max() == pytest.approx(t[-1], abs=0.05)
    stands = by_car(columns, "t", 3) >= left["sim_time_s"]
    xy_3 = np.column_stack([by_car(columns, "x", 3), by_car(columns, "y", 3)])[stands]
    np.testing.assert_allclose(points(ring), xy_3[: len(ring)], atol=1e-5)
