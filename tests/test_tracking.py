"""Tracking in closed loop: eq. 2 flattens the path, speed costs accuracy, cars keep and regain the
tape (the paper's Figs. 6–9 and its reliability claim), all through whole in-process runs.

Every run of this module is submitted to the worker pool at once (`PLANS`), so both workers stay
busy; each test waits for its own runs only.
"""

from __future__ import annotations

import numpy as np
import pytest

from scenario.model import load_scenario
from sim_world.build import build_surface

pytestmark = pytest.mark.slow  # twenty-seed sweeps in a pool: about 40 s on 2 cores

SEEDS = (1, 2, 3)
"""The seeds every comparison is made over."""
BANG_BANG = "agent.controller=bang-bang"
STRAIGHT = "world.boundary.kind=straight"
NO_PREFILTER = "agent.prefilter=false"

RELIABILITY_SEEDS = tuple(range(20))
RELIABILITY_DURATION_S = 170.0
"""Ten laps of the 4.28 m ellipse take about 150 s at 0.3 m/s and 0.97 progress efficiency."""

RECOVERY_SEEDS = tuple(range(1, 9))
RECOVERY_DURATION_S = 150.0
TRACKING_WINDOW_S = 20.0
TAKEN_WITHIN_S = 30.0
"""Issue 14's floor for a car set down within 1 m of the edge: every start tracks within 30 s."""
LATE_SEEDS: dict[str, set[int]] = {"centre": set(), "outside": set()}
"""The seeds that do not yet track within `TAKEN_WITHIN_S` (docs/acquisition.md, what limits
it). The runs are deterministic, so the set is pinned: a seed that joins or leaves it is a
change of behaviour, to be made here on purpose. With the search's sense, spiral and speed
(docs/acquisition.md, "The search's sense"): outside seeds 1 and 2 left the set (28.8 s and
12.0 s), outside seed 5 joined it (43.4 s) and centre seed 6 (31.1 s). Tracking in either
sense (docs/acquisition.md, "Tracking in either sense"): centre seed 6 left it (24.7 s). The
off-strip check (docs/acquisition.md, "Off the strip while tracking"): outside seed 5 left it
(9.0 s)."""
RECOVERY_STARTS = {
    # name: (x_m, y_m, heading_deg, signed distance from the edge [m])
    "centre": (0.0, 0.0, 0.0, 0.55),  # the ellipse's centre: grey asphalt, 0.5 m inside the teal
    "outside": (1.05, 0.0, 90.0, -0.25),  # outside the edge at the long axis, heading along it
}


def _placed(x_m: float, y_m: float, heading_deg: float) -> list[str]:
    return [f"cars=[{{id = 1, start = {{x_m = {x_m}, y_m = {y_m}, heading_deg = {heading_deg}}}}}]"]


# name: (variants, keyword arguments of SeedRuns.submit), in the order the tests need them
PLANS = {
    # the straight runs share one worker, which then builds the 20 m surface once
    "straight": (
        ([STRAIGHT], [STRAIGHT, BANG_BANG]),
        {"seeds": SEEDS, "duration_s": 60.0, "one_worker": True},
    ),
    "ellipse": (([], [BANG_BANG]), {"seeds": SEEDS, "duration_s": 120.0}),
    "speed": (
        ([NO_PREFILTER, "agent.speed=0.3"], [NO_PREFILTER, "agent.speed=0.48"]),
        {"seeds": SEEDS, "duration_s": 120.0, "columns": ("x", "y")},
    ),
    "reliability": (([],), {"seeds": RELIABILITY_SEEDS, "duration_s": RELIABILITY_DURATION_S}),
    **{
        f"recovery-{name}": (
            (_placed(*start[:3]),),
            {"seeds": RECOVERY_SEEDS, "duration_s": RECOVERY_DURATION_S, "columns": ("x", "y")},
        )
        for name, start in RECOVERY_STARTS.items()
    },
}


@pytest.fixture(scope="module")
def runs(run_seeds):
    """name in PLANS -> a function waiting for that plan's results (per variant, per seed)."""
    return {
        name: run_seeds.submit(*variants, **kwargs) for name, (variants, kwargs) in PLANS.items()
    }


def _table(rows: list[tuple]) -> str:
    return "\n".join("  " + ", ".join(str(v) for v in row) for row in rows)


@pytest.mark.parametrize("boundary", ["straight", "ellipse"])
def test_improved_law_flattens_the_trajectory(runs, boundary):
    improved, bang_bang = runs[boundary]()
    rows, worse = [], []
    for seed, imp, bb in zip(SEEDS, improved, bang_bang, strict=True):
        i, b = imp["metrics"], bb["metrics"]
        row = (
            f"seed {seed}",
            f"efficiency improved {i['progress_efficiency']:.3f} vs bang-bang "
            f"{b['progress_efficiency']:.3f}",
            f"rms improved {i['rms_cross_track_m']:.4f} m vs bang-bang "
            f"{b['rms_cross_track_m']:.4f} m",
        )
        rows.append(row)
        if not (
            i["progress_efficiency"] > b["progress_efficiency"]
            and i["rms_cross_track_m"] < b["rms_cross_track_m"]
        ):
            worse.append(row)
    assert not worse, "eq. 2 does not beat bang-bang on every seed:\n" + _table(rows)


def test_departures_grow_with_speed(runs, empty_scenario):
    """Figs. 6–9: the faster car departs further from the edge.

    Compared on the median distance from the edge, which measures the tracking itself: on raw
    data a car now and then loses the tape (the paper's Fig. 6 "veers off occasionally"), and
    one such excursion would decide an rms or a maximum.
    """
    surface = build_surface(load_scenario(empty_scenario))
    slow, fast = runs["speed"]()
    rows, wrong = [], []
    for seed, s, f in zip(SEEDS, slow, fast, strict=True):
        median_m = []
        for r in (s, f):
            signed, _ = surface.locate(np.stack([r["x"], r["y"]], axis=-1))
            median_m.append(float(np.median(np.abs(signed))))
        row = (
            f"seed {seed}",
            f"median distance 0.30 m/s {median_m[0]:.4f} m vs 0.48 m/s {median_m[1]:.4f} m",
            f"lost events {s['metrics']['lost_events']} vs {f['metrics']['lost_events']}",
        )
        rows.append(row)
        if not median_m[1] > median_m[0]:
            wrong.append(row)
    assert not wrong, "departures at 0.48 m/s are not larger than at 0.3 m/s:\n" + _table(rows)


def test_ten_laps_without_getting_lost_on_twenty_seeds(runs):
    (results,) = runs["reliability"]()
    failed = [
        (f"seed {seed}", f"laps {m['laps']}", f"lost events {m['lost_events']}")
        for seed, m in zip(RELIABILITY_SEEDS, (r["metrics"] for r in results), strict=True)
        if m["laps"] < 10 or m["lost_events"] != 0
    ]
    assert not failed, f"{len(failed)} of 20 seeds fall short:\n" + _table(failed)


@pytest.mark.parametrize("start", list(RECOVERY_STARTS))
def test_a_car_off_the_tape_is_brought_back(runs, empty_scenario, start):
    """Placed on the asphalt, a car takes the edge and tracks it for a 20 s stretch within 30 s,
    on every seed but the pinned late ones (from the centre seed 1 left the set when eq. 2
    began to aim at `theta_ref_map_deg` on the estimate: 18.8 s, 117 s before)."""
    x_m, y_m, heading_deg, signed_distance_m = RECOVERY_STARTS[start]
    surface = build_surface(load_scenario(empty_scenario, _placed(x_m, y_m, heading_deg)))
    assert surface.locate(np.array([x_m, y_m]))[0] == pytest.approx(signed_distance_m, abs=1e-3)

    (results,) = runs[f"recovery-{start}"]()
    rows, times = [], []
    for seed, r in zip(RECOVERY_SEEDS, results, strict=True):
        signed, _ = surface.locate(np.stack([r["x"], r["y"]], axis=-1))
        on_tape = surface.on_tape(signed)
        window = int(round(TRACKING_WINDOW_S / (r["t"][1] - r["t"][0])))
        on_share = np.convolve(on_tape, np.ones(window) / window, mode="valid")
        crossings = np.convolve(r["crossed"].astype(float), np.ones(window), mode="valid")
        # Tracking: the sensor stays over the tape and crosses the edge several times a second.
        tracking = np.flatnonzero((on_share >= 0.95) & (crossings >= TRACKING_WINDOW_S))
        t_track = float(r["t"][tracking[0]]) if len(tracking) else np.inf
        times.append(t_track)
        rows.append(
            (f"seed {seed}", f"recoveries {r['metrics']['recoveries']}", f"tracking at {t_track} s")
        )
    late = {seed for seed, t in zip(RECOVERY_SEEDS, times, strict=True) if t > TAKEN_WITHIN_S}
    assert late == LATE_SEEDS[start], "the late seeds changed:\n" + _table(rows)
