"""The on-edge follower holds one fixed shape of each boundary family for two laps at 0.30 m/s
with the pre-filter (docs/algorithm.md §8, "The boundary families"): no lost event, and the
sensor never more than 10 cm from the edge.

Each run is in process (the world, the camera and the agent stepped in lockstep), with a fixed
shape seed and noise seed; the parameters are the families' feasible ones at 0.30 m/s (a bend
radius of at least 2·v/ω = 0.30 m, docs/algorithm.md §3).
"""

from __future__ import annotations

import pytest

from deploy.inprocess import InProcessRun
from scenario.model import load_scenario

pytestmark = pytest.mark.timeout(60)

SCENARIO = "deploy/scenarios/fig7_improved_prefilter_030.toml"
SHAPE_SEED = 0
NOISE_SEED = 0
LAPS = 2
EFFICIENCY_FLOOR = 0.85
"""Progress per distance driven below which two laps would not fit in the run's time."""
STRAIGHT_DRIVE_M = 6.0
"""The straight has no lap: the car drives this far along it (two laps of the ellipse's length)."""
MAX_CROSS_TRACK_M = 0.10

FAMILIES = {
    "smooth": "radius_m = 0.36",
    "polygon": "radius_m = 0.30",
    "polygon-concave": "radius_m = 0.30",
    "stadium": "radius_m = 0.30",
    "ellipse": "eccentricity = 0.75",
    "straight": "length_m = 20.0",
}


def _scenario(family: str, duration_s: float):
    boundary = (
        f'{{ kind = "generated", family = "{family}", shape_seed = {SHAPE_SEED},'
        f" {FAMILIES[family]} }}"
    )
    return load_scenario(
        SCENARIO, [f"world.boundary={boundary}"], seed=NOISE_SEED, duration_s=duration_s
    )


def _laps_s(scenario, length_m: float) -> float:
    """Time for LAPS laps of `length_m` at the floor's efficiency: the first at the speed of a
    car that holds no map yet (`estimate.unmapped_speed_factor`), the rest at the nominal."""
    first_s = 1.0 / scenario.estimate.unmapped_speed_factor
    return (first_s + LAPS - 1) * length_m / (scenario.agent.speed * EFFICIENCY_FLOOR)


def _two_laps_s(family: str) -> float:
    """Time for two laps (or the straight's drive)."""
    scenario = _scenario(family, 1.0)
    if family == "straight":
        length_m = STRAIGHT_DRIVE_M
    else:
        length_m = InProcessRun(scenario).surface.curve.length_m
    return _laps_s(scenario, length_m)


KNOWN_LOSSES: dict[str, str] = {}
"""Families whose fixed seed is known to lose the edge (strict xfail), with the reason."""


@pytest.mark.parametrize(
    "family",
    [
        pytest.param(f, marks=pytest.mark.xfail(strict=True, reason=KNOWN_LOSSES[f]))
        if f in KNOWN_LOSSES
        else f
        for f in FAMILIES
    ],
)
def test_the_follower_holds_the_edge_for_two_laps(family):
    run = InProcessRun(_scenario(family, _two_laps_s(family)))
    run.run()
    car = run.metrics()["cars"]["1"]
    assert car["lost_events"] == 0, car
    assert car["max_cross_track_m"] < MAX_CROSS_TRACK_M, car
    if family == "straight":
        assert car["progress_m"] >= STRAIGHT_DRIVE_M, car
    else:
        assert car["laps"] >= LAPS, car


def test_the_edge_model_hold_tracks_the_default_ellipse_tighter():
    """`agent.hold = "edge-model"` (docs/algorithm.md §3): on the default ellipse, two laps
    without a lost event and a smaller rms cross-track than the curvature hold's, same seed."""
    rms_m = {}
    for hold in ("curvature", "edge-model"):
        plain = load_scenario(SCENARIO, [f"agent.hold={hold}"], seed=NOISE_SEED)
        duration_s = _laps_s(plain, InProcessRun(plain).surface.curve.length_m)
        scenario = load_scenario(
            SCENARIO, [f"agent.hold={hold}"], seed=NOISE_SEED, duration_s=duration_s
        )
        run = InProcessRun(scenario)
        run.run()
        car = run.metrics()["cars"]["1"]
        assert car["lost_events"] == 0, (hold, car)
        assert car["laps"] >= LAPS, (hold, car)
        rms_m[hold] = car["rms_cross_track_m"]
    assert rms_m["edge-model"] < rms_m["curvature"], rms_m
