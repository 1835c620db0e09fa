"""From a validated Scenario to the agent's parameter record (`AgentParams`) and the estimate
schedule, which the agent and the station both take (vehicle_agent/build.py builds the rest of
the agent's objects)."""

import numpy as np

from scenario.agent_params import AgentParams
from scenario.model import Scenario
from tidemark.estimate_schedule import EstimateSchedule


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
