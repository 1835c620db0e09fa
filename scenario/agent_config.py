"""A scenario's `[agent]`: one car's on-board algorithm, with `AgentParams`' defaults."""

from __future__ import annotations

import math
from typing import Literal

from pydantic import (
    BaseModel,
    Field,
)

from scenario.agent_params import AgentParams
from scenario.section import SECTION

_AGENT = AgentParams()
"""The on-board algorithm's defaults: [agent]'s defaults are these, written once."""


def _deg(angle_rad: float) -> float:
    """An angle of `AgentParams` in the scenario's degrees, as written there (15.0, not
    15.000000000000002) [deg]."""
    return round(math.degrees(angle_rad), 9)


class AgentConfig(BaseModel):
    """One car's on-board brain: pre-filter, CUSUM, crossing decision, steering, recovery."""

    model_config = SECTION

    speed: float = Field(_AGENT.speed_mps, gt=0, description="Nominal speed [m/s].")
    controller: Literal["improved", "bang-bang"] = Field(
        _AGENT.controller, description="Steering law: eq. 2 ('improved') or eq. 1 ('bang-bang')."
    )
    decision: Literal["cusum", "threshold"] = Field(
        _AGENT.decision,
        description="Crossing decision: CUSUM (eqs. 3–4) or a plain threshold at B.",
    )
    prefilter: bool = Field(
        _AGENT.prefilter, description="Fixed-gain pre-filter (eqs. 5–6) on or off."
    )
    gain: float = Field(_AGENT.gain, gt=0, le=1, description="Pre-filter gain G (eq. 6).")
    threshold_b: float = Field(_AGENT.threshold_b, ge=0, le=1023, description="B [ADC counts].")
    drift_up: float = Field(_AGENT.drift_up, ge=0, description="c_u (eq. 3) [ADC counts].")
    drift_low: float = Field(_AGENT.drift_low, ge=0, description="c_l (eq. 4) [ADC counts].")
    flip_threshold: float = Field(
        _AGENT.flip_threshold, gt=0, description="CUSUM level declaring a crossing."
    )
    theta_ref_deg: float = Field(
        _deg(_AGENT.theta_ref_rad), gt=0, lt=90, description="Crossing angle eq. 2 aims for."
    )
    theta_ref_map_deg: float = Field(
        _deg(_AGENT.theta_ref_map_rad),
        gt=0,
        lt=90,
        description="Crossing angle where the fleet's estimate gives the bend ahead.",
    )
    turn_rate_rad_s: float = Field(
        _AGENT.turn_rate_rad_s, gt=0, description="ω, the arc's turning rate [rad/s]."
    )
    control_hz: float = Field(
        _AGENT.control_hz, gt=0, description="Slow loop rate: the lost check [Hz]."
    )
    step_rate_rad_s: float = Field(
        _AGENT.step_rate_rad_s, gt=0, description="Slew rate of heading steps [rad/s]."
    )
    max_step_deg: float = Field(
        _deg(_AGENT.max_step_rad), gt=0, le=180, description="Largest heading step [deg]."
    )
    detection_delay_samples: float | None = Field(
        _AGENT.detection_delay_samples,
        ge=0,
        description="Expected detection delay [samples]; None = derived.",
    )
    lost_after_s: float | None = Field(
        _AGENT.lost_after_s,
        gt=0,
        description="Declare the boundary lost after this long [s]; None = derived.",
    )
    recovery_radius_growth: float = Field(
        _AGENT.recovery_radius_growth,
        gt=1,
        description="Recovery spiral's radius growth per turn [factor].",
    )
    hold: Literal["curvature", "edge-model"] = Field(
        _AGENT.hold, description="What eq. 2's law steers by between crossings."
    )
    circling_share: float = Field(
        _AGENT.circling_share,
        ge=0,
        description="Lost when the path's mean curvature over the window passes this share "
        "of eq. 1's ω/v; 0: no circling check.",
    )
    circling_window_turns: float = Field(
        _AGENT.circling_window_turns,
        gt=0,
        description="The circling check's window, in circles of eq. 1's arc [count].",
    )
    acquire_speed: float = Field(
        _AGENT.acquire_speed_mps,
        gt=0,
        description="Speed of the search for the edge off the tape, when above the car's "
        "setpoint [m/s].",
    )
    grey_dwell_arcs: float = Field(
        _AGENT.grey_dwell_arcs,
        ge=0,
        description="A tracking car that has read grey asphalt over this many radii of eq. "
        "1's arc since its last flip to black is off the tape and searches for the edge; "
        "0: never [count].",
    )
    either_sense: bool = Field(
        _AGENT.either_sense,
        description="A car that meets the edge going clockwise off the tape tracks it "
        "clockwise instead of turning round; not in a convoy, whose cars share one sense.",
    )
