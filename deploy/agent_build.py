"""From a validated Scenario to what a car's agent process needs: its algorithm's parameters,
the convoy law's, and the estimate schedule. Apart from `deploy.build` so that an agent starts
without importing the world, the camera or the station's estimator."""

import numpy as np

from scenario.agent_params import AgentParams
from scenario.model import Scenario, convoy_order
from tidemark.estimate_schedule import EstimateSchedule
from vehicle_agent.convoy import ConvoyParams, gap_band_m


def use_estimate(core, scenario: Scenario) -> None:
    """What the agents' core (`vehicle_agent.agent.AgentCore`) does with the fleet's estimate,
    from the scenario's `[estimate]` keys, and the prior it holds from the start."""
    e = scenario.estimate
    core.home_lost = e.home_lost
    core.home_set_down = e.home_set_down
    core.inner_check = e.inner_check
    core.curvature_ahead = e.curvature_ahead
    if e.agents_use:  # otherwise no map ever comes
        core.unmapped_speed_factor = e.unmapped_speed_factor
    if e.prior is not None and (e.home_lost or e.home_set_down or e.inner_check):
        from scenario.boundary import polyline_file

        curve = polyline_file(e.prior)
        core.on_prior(curve.points_m[:, 0], curve.points_m[:, 1])


def build_agent(scenario: Scenario) -> AgentParams:
    a = scenario.agent
    return AgentParams(
        speed_mps=a.speed,
        controller=a.controller,
        decision=a.decision,
        prefilter=a.prefilter,
        gain=a.gain,
        threshold_b=a.threshold_b,
        drift_up=a.drift_up,
        drift_low=a.drift_low,
        flip_threshold=a.flip_threshold,
        theta_ref_rad=float(np.deg2rad(a.theta_ref_deg)),
        theta_ref_map_rad=float(np.deg2rad(a.theta_ref_map_deg)),
        turn_rate_rad_s=a.turn_rate_rad_s,
        control_hz=a.control_hz,
        step_rate_rad_s=a.step_rate_rad_s,
        max_step_rad=float(np.deg2rad(a.max_step_deg)),
        sample_period_s=1.0 / scenario.sensor.rate_hz,
        detection_delay_samples=a.detection_delay_samples,
        lost_after_s=a.lost_after_s,
        recovery_radius_growth=a.recovery_radius_growth,
        hold=a.hold,
        circling_share=a.circling_share,
        circling_window_turns=a.circling_window_turns,
        acquire_speed_mps=a.acquire_speed,
        either_sense=a.either_sense,
        grey_dwell_arcs=a.grey_dwell_arcs if a.grey_dwell_arcs > 0 else np.inf,
        **_turn_limits(scenario),
    )


def build_estimate_schedule(scenario: Scenario) -> EstimateSchedule:
    """When estimates are made and taken, on the lockstep tick (`tidemark.estimate_schedule`)."""
    return EstimateSchedule(scenario.estimate.period_s, 1.0 / scenario.sensor.rate_hz)


def build_convoy(scenario: Scenario) -> ConvoyParams | None:
    """The convoy law's parameters; None when it is off or there is only one car."""
    c = scenario.convoy
    if not c.enabled or len(scenario.cars) < 2:
        return None
    return ConvoyParams(
        order=tuple(convoy_order(scenario)),
        speed_nominal_mps=scenario.agent.speed,
        speed_low_mps=c.speed_low,
        speed_high_mps=c.speed_high,
        d_critical_m=c.d_critical_m,
        hysteresis_m=c.hysteresis_m,
        slow_gap_m=c.slow_gap_m,
        stop_gap_m=c.stop_gap_m,
        min_gap_m=c.min_gap_m,
        rate_hz=c.rate_hz,
        stale_after_s=c.stale_after_s,
        coast_s=scenario.car.cmd_timeout_s,
    )


def gap_band(scenario: Scenario) -> tuple[float, float]:
    """The band the convoy law keeps each gap in [m] (docs/convoy.md)."""
    c = scenario.convoy
    return gap_band_m(c.min_gap_m, c.d_critical_m, c.hysteresis_m)


def _turn_limits(scenario: Scenario) -> dict:
    """What the car's steering allows at the nominal speed, as the agent's firmware knows it
    (the agent scales both with its speed setpoint: they are limits of curvature and of its
    rate of change along the path)."""
    c = scenario.car
    v = scenario.agent.speed
    return {
        "max_turn_rate_rad_s": 0.95 * v * np.tan(np.deg2rad(c.max_steer_deg)) / c.wheelbase_m,
        "turn_slew_rad_s2": v * np.deg2rad(c.steer_rate_deg_s) / c.wheelbase_m,
        "contrast": 0.5 * (scenario.sensor.adc.teal - scenario.sensor.adc.black),
    }
