"""A tracking car that reads grey asphalt on the black side for longer than the edge allows is
off the tape, and searches for the edge (`agent.grey_dwell_arcs`, vehicle_agent/acquisition.py;
docs/acquisition.md, "Off the strip while tracking")."""

from pathlib import Path

import numpy as np
import pytest

from benchmarks.acquisition import time_to_edge_s
from deploy.inprocess import InProcessRun
from scenario.agent_params import AgentParams
from scenario.model import load_scenario
from vehicle_agent import acquisition
from vehicle_agent.cusum import BLACK, TEAL
from vehicle_agent.state import initial_state, params_record

DEFAULT = Path(__file__).resolve().parents[1] / "deploy" / "scenarios" / "default.toml"
P = AgentParams()
GREY_STEP_M = P.speed_mps * P.sample_period_s
"""Path a noise-free grey sample weighs: it reads (grey − black)/2 above halfway between them."""


def tracking_on_black():
    p, c = params_record(P)[0], initial_state(P, 1)[0]
    c["acq_phase"] = acquisition.OVER
    c["side"] = BLACK
    return p, c


def samples_to_trip(p, c, z: float, limit: int = 1000) -> int:
    for n in range(1, limit + 1):
        if acquisition.off_the_strip(p, c, z):
            return n
    return limit + 1


def test_grey_over_the_dwell_trips_it_and_the_black_strip_never_does():
    p, c = tracking_on_black()
    dwell_m = P.grey_dwell_arcs * P.speed_mps / P.turn_rate_rad_s
    assert samples_to_trip(p, c, P.level_grey) == int(np.ceil(dwell_m / GREY_STEP_M - 1e-9))
    p, c = tracking_on_black()
    assert samples_to_trip(p, c, P.level_black) > 1000
    p, c = tracking_on_black()
    c["side"] = TEAL  # a flip to teal starts the walk afresh
    assert samples_to_trip(p, c, P.level_grey, limit=50) == 51
    assert c["grey_walk_m"] == 0.0


def test_a_car_that_holds_a_closed_map_is_left_to_the_maps_homing_and_inner_check():
    p, c = tracking_on_black()
    c["mapped"] = True
    assert samples_to_trip(p, c, P.level_grey) > 1000


ON_THE_EDGE = "cars=[{id = 1, start = {x_m = 0.8, y_m = 0.0, heading_deg = 270.0}}]"
"""On the default ellipse's edge facing clockwise, against the tracking sense."""


def _against_its_way(seed: int, grey_dwell_arcs: float) -> tuple[float, InProcessRun]:
    overrides = ["convoy.enabled=false", ON_THE_EDGE, f"agent.grey_dwell_arcs={grey_dwell_arcs}"]
    run = InProcessRun(load_scenario(DEFAULT, overrides, seed=seed, duration_s=20.0))
    run.run()
    n = run.log.n_steps
    xy = np.stack([run.log.column("x")[:n, 0], run.log.column("y")[:n, 0]], axis=-1)
    return time_to_edge_s(run.log.t[:n], run.surface.signed_distance_m(xy)), run


def test_a_car_set_down_against_its_way_that_loops_on_the_asphalt_searches_and_takes_the_edge():
    """Seed 3 loops on the inner asphalt for the whole run without the check (the seed is one
    where it does); with it the car is declared off the strip and takes the edge."""
    without, _ = _against_its_way(3, 0.0)
    assert without == np.inf
    with_check, run = _against_its_way(3, P.grey_dwell_arcs)
    assert with_check <= 15.0
    counts = run.metrics()["cars"]["1"]
    assert counts["off_strip_events"] >= 1
    assert counts["lost_events"] >= counts["off_strip_events"]


def test_a_car_off_the_strip_searches_round_where_it_is_on_the_tighter_first_circle():
    """The edge is a short path behind a car found off the strip: its search starts from its
    pose at `acquire_again_radius_m`, not at a set-down start's `acquire_radius_m`."""
    assert P.acquire_again_radius_m < P.acquire_radius_m
    overrides = ["convoy.enabled=false", ON_THE_EDGE]
    run = InProcessRun(load_scenario(DEFAULT, overrides, seed=3, duration_s=20.0))
    while not run.done and run.agent.states[0]["off_strip_events"] == 0:
        run.step()
    c = run.agent.states[0]
    assert c["off_strip_events"] == 1
    assert c["acq_phase"] == acquisition.SEARCH
    assert c["acq_radius_m"] == P.acquire_again_radius_m
    assert c["acq_from_m"] > 0.0  # from where it was found, not from where it was set down


@pytest.mark.parametrize("prefilter", [True, False], ids=["pre-filter", "raw"])
@pytest.mark.parametrize(
    "boundary",
    [
        "world.boundary={}",
        'world.boundary={kind = "generated", family = "polygon", shape_seed = 1, radius_m = 0.3}',
    ],
    ids=["default ellipse", "rounded polygon"],
)
def test_a_car_that_holds_the_edge_is_never_taken_for_off_the_strip(boundary, prefilter):
    overrides = [boundary, f"agent.prefilter={str(prefilter).lower()}", "cars=[{id = 1}]"]
    run = InProcessRun(load_scenario(DEFAULT, overrides, seed=21, duration_s=90.0))
    run.run()
    counts = run.metrics()["cars"]["1"]
    assert counts["lost_events"] == 0, counts
    assert counts["off_strip_events"] == 0
