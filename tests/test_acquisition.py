"""Taking the edge from a start off the tape (vehicle_agent/acquisition.py), in process, and the
rule that turns a car back when no crossing comes for longer than the geometry allows."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from benchmarks.acquisition import NO_CAMERA, time_to_edge_s
from deploy import inprocess
from deploy.inprocess import InProcessRun
from scenario.agent_build import build_agent
from scenario.agent_params import AgentParams
from scenario.model import load_scenario
from vehicle_agent import acquisition
from vehicle_agent.agent import AgentCore

DEFAULT = Path(__file__).resolve().parents[1] / "deploy" / "scenarios" / "default.toml"
ROUND = "world.boundary={a_m = 0.9, b_m = 0.8}"
"""A boundary with room for a car 0.7 m inside its edge."""
INSIDE = (0.0, 0.1)
"""0.7 m inside ROUND's edge (its nearest point is (0, 0.8))."""
OUTSIDE = (1.6, 0.0)
"""0.7 m outside it (nearest point (0.9, 0))."""
HEADINGS_DEG = (0.0, 90.0, 180.0, 270.0)


def _run(xy, camera: bool, duration_s: float):
    """One car per heading of HEADINGS_DEG set down at xy; the run and each car's signed
    distance from the edge [m] per step."""
    cars = ", ".join(
        f"{{id = {i + 1}, start = {{x_m = {xy[0]}, y_m = {xy[1]}, heading_deg = {h}}}}}"
        for i, h in enumerate(HEADINGS_DEG)
    )
    overrides = [ROUND, "convoy.enabled=false", f"cars=[{cars}]"]
    scenario = load_scenario(
        DEFAULT, overrides + ([] if camera else [NO_CAMERA]), seed=14, duration_s=duration_s
    )
    run = InProcessRun(scenario)
    run.run()
    n = run.log.n_steps
    x, y = run.log.column("x")[:n], run.log.column("y")[:n]
    signed = [
        run.surface.signed_distance_m(np.stack([x[:, i], y[:, i]], axis=-1))
        for i in range(len(HEADINGS_DEG))
    ]
    return run.log.t[:n], signed


@pytest.mark.parametrize("camera", [True, False], ids=["camera", "no camera"])
def test_set_down_0p7_m_inside_holds_the_edge_within_15_s(camera):
    t, signed = _run(INSIDE, camera, duration_s=20.0)
    assert abs(signed[0][0] - 0.7) < 0.01
    times = [time_to_edge_s(t, s) for s in signed]
    assert all(time <= 15.0 for time in times), f"times to the edge: {times}"


@pytest.mark.xfail(
    strict=True,
    reason="issue 14's floor is not reached from outside: the search takes most of the 15 s "
    "and the first crossings overrun (docs/acquisition.md)",
)
@pytest.mark.parametrize("camera", [True, False], ids=["camera", "no camera"])
def test_set_down_0p7_m_outside_holds_the_edge_within_15_s(camera):
    t, signed = _run(OUTSIDE, camera, duration_s=20.0)
    assert abs(signed[0][0] + 0.7) < 0.01
    times = [time_to_edge_s(t, s) for s in signed]
    assert all(time <= 15.0 for time in times), f"times to the edge: {times}"


def _steep_start(
    monkeypatch,
    seed: int,
    turn_back_after_s: float,
    run_out: list | None = None,
    grey_dwell_arcs: float = AgentParams().grey_dwell_arcs,
):
    """A car on the default ellipse's edge at (0.8, 0) heading 45° into it (135°): it runs over
    the teal strip onto the inner asphalt. Returns (time of the first lost event or None, time
    it first turned back while tracking or None); the run is appended to `run_out`."""
    plain = build_agent
    monkeypatch.setattr(
        inprocess,
        "build_agent",
        lambda s: dataclasses.replace(
            plain(s), turn_back_after_s=turn_back_after_s, grey_dwell_arcs=grey_dwell_arcs
        ),
    )
    cars = "cars=[{id = 1, start = {x_m = 0.8, y_m = 0.0, heading_deg = 135.0}}]"
    # At the nominal speed from the start: at the slower first lap's speed (the default,
    # estimate.unmapped_speed_factor) seeds 2 and 4 no longer overrun the strip.
    nominal = "estimate.unmapped_speed_factor=1.0"
    run = InProcessRun(
        load_scenario(DEFAULT, ["convoy.enabled=false", cars, nominal], seed=seed, duration_s=20)
    )
    lost_t = turned_t = None
    phase = acquisition.IDLE
    while not run.done:
        run.step()
        state = run.agent.states[0]
        t = float(run.log.t[run.log.n_steps - 1])
        if lost_t is None and state["lost_events"] > 0:
            lost_t = t
        if (
            turned_t is None
            and phase == acquisition.OVER
            and state["acq_phase"] == acquisition.TURN_BACK
        ):
            turned_t = t
        phase = state["acq_phase"]
    if run_out is not None:
        run_out.append(run)
    return lost_t, turned_t


def _off_edge_s(run, last_s: float) -> float:
    """Time the car's sensor spent over 10 cm from the edge in the run's last `last_s` [s]."""
    xy = np.stack([run.log.column("x")[:, 0], run.log.column("y")[:, 0]], axis=-1)
    signed = run.surface.locate(xy)[0]
    steps = int(round(last_s * 50))
    return float(np.sum(np.abs(signed[-steps:]) > 0.10)) / 50


def test_a_steep_start_into_the_teal_is_held_without_the_no_crossing_rule(monkeypatch):
    """With the defaults (the rule off) seed 1 takes the steep start without a lost event and
    holds the edge."""
    runs = []
    lost_s, turned_s = _steep_start(monkeypatch, 1, float("inf"), runs)
    assert lost_s is None, f"lost at {lost_s} s"
    assert turned_s is None
    assert _off_edge_s(runs[0], 10.0) == 0.0


def test_the_loop_a_steep_start_can_fall_into_is_declared_by_the_circling_check(monkeypatch):
    """Seed 2 overruns the strip and loops across the tape at the same place, crossing every
    second or so, so the lost check never fires. The circling check declares it lost (before
    it, the loop passed for tracking: no lost event in 20 s, 9.8 s of them off the edge). The
    off-strip check, which takes this loop first, is off here."""
    runs = []
    lost_s, _ = _steep_start(monkeypatch, 2, float("inf"), runs, grey_dwell_arcs=np.inf)
    assert lost_s is not None and lost_s < 12.0
    assert runs[0].agent.states["circling_events"][0] >= 1


def test_a_steep_start_that_looped_holds_the_edge_by_the_end(monkeypatch):
    """After the circling check's search alone seed 2 took the edge and looped again; the
    off-strip check takes it off the inner asphalt sooner, and it holds the edge."""
    runs = []
    _steep_start(monkeypatch, 2, float("inf"), runs)
    assert _off_edge_s(runs[0], 5.0) == 0.0


def test_no_crossing_rule_turns_back_before_the_car_would_be_lost(monkeypatch):
    """Seed 4 runs over the strip and is lost without the rule; with it (1.4 s) the car turns
    back before the lost check would have fired (whether it then finds the teal is the lost
    check's to decide: docs/acquisition.md). The off-strip check, which would take the car off
    the inner asphalt first, is off here."""
    off = np.inf
    lost_without_s, turned_without_s = _steep_start(monkeypatch, 4, np.inf, grey_dwell_arcs=off)
    assert lost_without_s is not None, "the case is not lost without the rule"
    assert turned_without_s is None
    _, turned_with_s = _steep_start(monkeypatch, 4, 1.4, grey_dwell_arcs=off)
    assert turned_with_s is not None and turned_with_s < lost_without_s


def test_a_flip_of_noise_before_the_asphalt_test_is_not_a_boundary_seen():
    """A car set down on the asphalt that reads teal for a moment (noise) makes a crossing, and
    the camera's pose there was kept as a boundary point; once the asphalt test says grey, that
    point is forgotten, so its search is one from a start off the tape, not cut short after one
    turn as a search near a seen boundary is (on the suite it ended in a recovery that drove the
    car back to where it was set down)."""
    p = AgentParams()
    agent = AgentCore(p, 1)
    rng = np.random.default_rng(4)
    t, seen_before_search = 0.0, 0
    for k in range(200):
        t += p.sample_period_s
        if k % 3 == 0:
            agent.on_camera(t, [0.5], [0.2], [0.0])
        z = 900.0 if 2 <= k < 4 else 400.0 + rng.normal(0.0, 20.0)
        agent.on_sample(t, [z])
        c = agent.states[0]
        if c["acq_phase"] == acquisition.SEARCH:
            break
        seen_before_search = max(seen_before_search, int(c["seen_n"]))
    assert c["acq_phase"] == acquisition.SEARCH
    assert seen_before_search > 0  # the flip was taken for a crossing, and its point kept
    assert c["seen_n"] == 0 and not np.isfinite(c["fix_t_s"])
    assert c["acq_give_up_m"] == np.inf


ON_THE_EDGE = (0.8, 0.0)
"""A point of the default ellipse's edge, where the tracking sense (counter-clockwise) heads
+y (90°)."""
ON_TAPE_SEEDS = range(1, 11)


def _on_tape_times_s(heading_deg: float) -> list[float]:
    """Seconds to the edge of a car set down on it at `heading_deg`, one run per seed."""
    start = f"cars=[{{id = 1, start = {{x_m = {ON_THE_EDGE[0]}, y_m = {ON_THE_EDGE[1]}, "
    start += f"heading_deg = {heading_deg}}}}}]"
    times = []
    for seed in ON_TAPE_SEEDS:
        scenario = load_scenario(
            DEFAULT, ["convoy.enabled=false", start], seed=seed, duration_s=20.0
        )
        run = InProcessRun(scenario)
        run.run()
        n = run.log.n_steps
        xy = np.stack([run.log.column("x")[:n, 0], run.log.column("y")[:n, 0]], axis=-1)
        times.append(time_to_edge_s(run.log.t[:n], run.surface.signed_distance_m(xy)))
    return times


def test_set_down_on_the_tape_facing_its_way_holds_it_at_once():
    times = _on_tape_times_s(90.0)
    assert all(time <= 1.0 for time in times), f"times to the edge: {times}"


def test_set_down_on_the_tape_facing_against_its_way_holds_it_within_15_s():
    """Eq. 1 has a sense: a car facing against it runs off the tape, inside or outside, and
    loops there; reading grey asphalt for longer than the edge allows, it searches for the edge
    (docs/acquisition.md, "Off the strip while tracking")."""
    times = _on_tape_times_s(270.0)
    assert sum(time <= 15.0 for time in times) >= 9, f"times to the edge: {times}"
