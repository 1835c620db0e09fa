"""Scenario files: a TOML document validated by pydantic models (DESIGN §6).

A scenario is everything a run needs to know: the world (boundary and tape), the IR sensor, the
cars' physics, the overhead camera, the agent's filters and steering, the convoy law, and the
list of cars. Every key has a default, so an empty file is a valid scenario; unknown keys, wrong
types and out-of-range values are errors.

`load_scenario` reads a file, applies ``--set key.path=value`` overrides and the command line's
``--seed/--duration/--clock/--cars``, validates, and raises `ScenarioError` naming the file, the
dotted key and what was expected. `resolved_dict` gives every parameter back in the TOML's own
structure, for ``manifest.json["scenario"]``.

Values are checked strictly: TOML has types, so ``speed = "0.3"`` is an error rather than a
float (an integer is accepted where a float is expected).
"""

from __future__ import annotations

import copy
import dataclasses
import difflib
import json
import math
import re
import tomllib
import typing
from collections.abc import Sequence
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Discriminator,
    Field,
    PrivateAttr,
    Strict,
    Tag,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)

from base_station.estimator_settings import EstimatorSettings
from deploy.scenario_error import ScenarioError
from vehicle_agent.params import AgentParams

__all__ = [
    "AdcLevelsConfig",
    "AgentConfig",
    "Boundary",
    "BoundaryMotionConfig",
    "CameraConfig",
    "CarConfig",
    "CarSpec",
    "ConvoyConfig",
    "EllipseBoundary",
    "GeneratedBoundary",
    "PolygonBoundary",
    "PolylineBoundary",
    "Scenario",
    "ScenarioError",
    "SensorConfig",
    "StadiumBoundary",
    "StartPose",
    "StraightBoundary",
    "TapeConfig",
    "WorldConfig",
    "convoy_order",
    "load_scenario",
    "resolved_dict",
]

_CONFIG = ConfigDict(extra="forbid", frozen=True, strict=True, allow_inf_nan=False)

# TOML has no tuples: a pair is written as an array, so pairs are validated leniently on the
# container (list -> tuple) while their items stay strict floats.
XY = Annotated[tuple[float, float], Strict(False)]


class _KeyedValueError(ValueError):
    """A cross-field check's failure, pointing at ``sub_key`` under the validated model."""

    def __init__(self, sub_key: tuple[str | int, ...], message: str):
        super().__init__(message)
        self.sub_key = sub_key


# ---------------------------------------------------------------------------------- [world]


class _BoundaryPlacement(BaseModel):
    model_config = _CONFIG

    kind: str  # each shape narrows it to its Literal; declared here so dumps list it first
    center_m: XY = Field((0.0, 0.0), description="Shape's centre [m; world frame].")
    rotation_deg: float = Field(0.0, description="Rotation about the centre [deg; CCW from +x].")


class EllipseBoundary(_BoundaryPlacement):
    """An ellipse with semi-axes ``a_m`` along x and ``b_m`` along y (before rotation)."""

    kind: Literal["ellipse"] = "ellipse"
    a_m: float = Field(0.80, gt=0, description="Semi-axis along x [m].")
    b_m: float = Field(0.55, gt=0, description="Semi-axis along y [m].")


class StadiumBoundary(_BoundaryPlacement):
    """Two straights of ``straight_m`` joined by half circles of ``radius_m``."""

    kind: Literal["stadium"] = "stadium"
    straight_m: float = Field(0.6, ge=0, description="Length of each straight [m].")
    radius_m: float = Field(0.4, gt=0, description="Radius of the end half circles [m].")


class PolygonBoundary(_BoundaryPlacement):
    """A closed polygon (vertices in order, not repeated) with rounded corners."""

    kind: Literal["polygon"] = "polygon"
    vertices_m: list[XY] = Field(
        min_length=3, description="Vertices [m; shape frame], at least 3, not all collinear."
    )
    corner_radius_m: float = Field(0.1, ge=0, description="Radius of the rounded corners [m].")

    @field_validator("vertices_m")
    @classmethod
    def _has_area(cls, vertices: list[tuple[float, float]]) -> list[tuple[float, float]]:
        # A = ½ |Σ (x_i·y_{i+1} − x_{i+1}·y_i)|  (shoelace)
        twice_area = sum(
            x0 * y1 - x1 * y0
            for (x0, y0), (x1, y1) in zip(vertices, vertices[1:] + vertices[:1], strict=True)
        )
        if abs(twice_area) < 1e-12:
            raise ValueError("expected vertices enclosing an area, got collinear points")
        return vertices


class PolylineBoundary(_BoundaryPlacement):
    """A closed curve read from a file; ``path`` is stored resolved (absolute)."""

    kind: Literal["polyline"] = "polyline"
    path: str = Field(
        min_length=1,
        description="Polyline file; relative paths resolve against the scenario file's folder.",
    )

    @field_validator("path")
    @classmethod
    def _resolve(cls, path: str, info: ValidationInfo) -> str:
        return _resolved_file(path, info)


def _resolved_file(path: str, info: ValidationInfo) -> str:
    """A file named in a scenario, resolved against the scenario file's folder (absolute);
    as given when the scenario was not loaded from a file."""
    base_dir = (info.context or {}).get("base_dir")
    if base_dir is None:  # not loaded from a file: keep as given
        return path
    resolved = (Path(base_dir) / Path(path).expanduser()).resolve()
    if not resolved.is_file():
        raise ValueError(f"expected an existing file, got {path!r} (looked at {resolved})")
    return str(resolved)


class StraightBoundary(_BoundaryPlacement):
    """A straight edge of ``length_m`` along x (the caller closes it as a long thin shape)."""

    kind: Literal["straight"] = "straight"
    length_m: float = Field(20.0, gt=0, description="Length of the straight edge [m].")


GENERATED_FAMILY_KEYS: dict[str, str] = {
    "smooth": "radius_m",
    "polygon": "radius_m",
    "polygon-concave": "radius_m",
    "stadium": "radius_m",
    "ellipse": "eccentricity",
    "straight": "length_m",
}
"""The key of each family of `sim_world.boundary_families` that carries its parameter."""


class GeneratedBoundary(_BoundaryPlacement):
    """A boundary of a family of `sim_world.boundary_families`, drawn from its own seed; the
    family's parameter under its own key, the family's default when left out."""

    kind: Literal["generated"] = "generated"
    family: Literal["smooth", "polygon", "polygon-concave", "stadium", "ellipse", "straight"] = (
        Field("smooth", description="The family of shapes.")
    )
    shape_seed: int = Field(0, ge=0, description="Seed of the shape (not of the noise).")
    radius_m: float | None = Field(
        None,
        gt=0,
        description="smooth: tightest radius of curvature; polygon, polygon-concave: corner "
        "radius; stadium: half circles' radius [m].",
    )
    eccentricity: float | None = Field(None, ge=0, le=0.95, description="ellipse [ratio].")
    length_m: float | None = Field(None, gt=0, description="straight: its length [m].")

    @model_validator(mode="after")
    def _keys_of_the_family(self) -> GeneratedBoundary:
        own = GENERATED_FAMILY_KEYS[self.family]
        for key in sorted(set(GENERATED_FAMILY_KEYS.values()) - {own}):
            if getattr(self, key) is not None:
                raise _KeyedValueError(
                    (key,), f"expected no {key} for family {self.family!r} (its key is {own})"
                )
        return self

    @property
    def parameter(self) -> float | None:
        """The family's parameter (None: the family's default)."""
        return getattr(self, GENERATED_FAMILY_KEYS[self.family])


_BOUNDARY_KINDS: dict[str, type[_BoundaryPlacement]] = {
    "ellipse": EllipseBoundary,
    "stadium": StadiumBoundary,
    "polygon": PolygonBoundary,
    "polyline": PolylineBoundary,
    "straight": StraightBoundary,
    "generated": GeneratedBoundary,
}


def _boundary_kind(value: Any) -> Any:
    """Discriminator: a table without ``kind`` is an ellipse (the default boundary)."""
    if isinstance(value, dict):
        return value.get("kind", "ellipse")
    return getattr(value, "kind", None)


Boundary = Annotated[
    Annotated[EllipseBoundary, Tag("ellipse")]
    | Annotated[StadiumBoundary, Tag("stadium")]
    | Annotated[PolygonBoundary, Tag("polygon")]
    | Annotated[PolylineBoundary, Tag("polyline")]
    | Annotated[StraightBoundary, Tag("straight")]
    | Annotated[GeneratedBoundary, Tag("generated")],
    Discriminator(_boundary_kind),
]


class TapeConfig(BaseModel):
    """The tape pair: black outside, teal inside; the boundary is the black/teal edge."""

    model_config = _CONFIG

    black_width_m: float = Field(0.05, gt=0, description="Black strip width, outside [m].")
    teal_width_m: float = Field(0.05, gt=0, description="Teal strip width, inside [m].")


class BoundaryMotionConfig(BaseModel):
    """The tape's drift over the run: carried at ``velocity_mps`` and turned at
    ``angular_rate_deg_s`` about ``pivot_m`` (`sim_world.boundary_motion`); still by default."""

    model_config = _CONFIG

    velocity_mps: XY = Field((0.0, 0.0), description="Drift velocity (x, y) [m/s; world frame].")
    angular_rate_deg_s: float = Field(0.0, description="Turn rate [deg/s; CCW].")
    pivot_m: XY | None = Field(
        None, description="Point it turns about [m; world frame]; default the edge's centroid."
    )


class WorldConfig(BaseModel):
    model_config = _CONFIG

    boundary: Boundary = Field(default_factory=EllipseBoundary)
    tape: TapeConfig = Field(default_factory=TapeConfig)
    boundary_motion: BoundaryMotionConfig = Field(default_factory=BoundaryMotionConfig)


# --------------------------------------------------------------------------------- [sensor]


class AdcLevelsConfig(BaseModel):
    """Mean IR readings over each surface [ADC counts, 0..1023]; teal high, black low."""

    model_config = _CONFIG

    black: float = Field(250.0, ge=0, le=1023, description="Black tape [ADC counts].")
    teal: float = Field(800.0, ge=0, le=1023, description="Teal tape [ADC counts].")
    grey: float = Field(400.0, ge=0, le=1023, description="Grey asphalt [ADC counts].")

    @model_validator(mode="after")
    def _teal_above_black(self) -> AdcLevelsConfig:
        if not self.black < self.teal:
            raise _KeyedValueError(
                ("teal",), f"expected teal > black ({self.black:g}), got {self.teal:g}"
            )
        return self


class SensorConfig(BaseModel):
    """The on-board IR sensor (QRB1134 on a 10-bit ADC)."""

    model_config = _CONFIG

    rate_hz: float = Field(50.0, gt=0, description="Sample rate [Hz].")
    adc: AdcLevelsConfig = Field(default_factory=AdcLevelsConfig)
    noise_std: float = Field(150.0, ge=0, description="Gaussian noise std [ADC counts].")
    spike_prob: float = Field(0.03, ge=0, le=1, description="Impulse spike probability/sample.")
    spike_amplitude: float = Field(300.0, ge=0, description="Impulse spike amplitude [ADC counts].")
    footprint_diameter_m: float = Field(0.005, gt=0, description="Sensing footprint [m].")


# ------------------------------------------------------------------------------------ [car]


class CarConfig(BaseModel):
    """Kinematic bicycle shared by all cars."""

    model_config = _CONFIG

    wheelbase_m: float = Field(0.04, gt=0, description="Wheelbase [m].")
    max_steer_deg: float = Field(35.0, gt=0, lt=90, description="Steering limit [deg].")
    steer_rate_deg_s: float = Field(600.0, gt=0, description="Servo slew rate [deg/s].")
    speed_noise_std: float = Field(0.03, ge=0, description="Speed noise std [fraction of speed].")
    speed_noise_tau_s: float = Field(1.0, gt=0, description="Speed noise correlation time [s].")
    cmd_timeout_s: float = Field(0.5, gt=0, description="Stop when commands are this stale [s].")
    turn_timeout_s: float = Field(
        0.1, gt=0, description="Drive straight on (turn rate 0) when commands are this stale [s]."
    )
    command_delay_s: float = Field(
        0.0,
        ge=0,
        le=1.0,
        description="Extra time a command takes to act, rounded to whole world steps: a radio "
        "link's latency [s].",
    )


# --------------------------------------------------------------------------------- [camera]


class CameraConfig(BaseModel):
    """The overhead camera (poses of all cars)."""

    model_config = _CONFIG

    rate_hz: float = Field(30.0, gt=0, description="Frame rate [Hz].")
    noise_std_m: float = Field(0.003, ge=0, description="Position noise std [m].")
    heading_noise_std_deg: float = Field(1.0, ge=0, description="Heading noise std [deg].")
    latency_s: float = Field(0.033, ge=0, description="Frame latency [s].")
    dropout_prob: float = Field(
        0.02, ge=0, le=1, description="Probability a car is not found in a frame."
    )


# ---------------------------------------------------------------------------------- [agent]


_AGENT = AgentParams()
"""The on-board algorithm's defaults: [agent]'s defaults are these, written once."""


def _deg(angle_rad: float) -> float:
    """An angle of `AgentParams` in the scenario's degrees, as written there (15.0, not
    15.000000000000002) [deg]."""
    return round(math.degrees(angle_rad), 9)


class AgentConfig(BaseModel):
    """One car's on-board brain: pre-filter, CUSUM, crossing decision, steering, recovery."""

    model_config = _CONFIG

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


# --------------------------------------------------------------------------------- [convoy]


_ESTIMATE = EstimatorSettings()
REACH_S = 1.2
"""A car's longest run between two crossings on a bend: `[estimate] reach_m` by default is
the distance it drives in that time [s] (0.36 m at 0.3 m/s)."""


class EstimateConfig(BaseModel):
    """The fleet's estimate of the boundary from its crossings (docs/estimation.md)."""

    model_config = _CONFIG

    enabled: bool = True
    period_s: float = Field(1.0, gt=0, description="Time between estimates [s].")
    home_lost: bool = Field(
        True,
        description="A car that loses the boundary heads for the estimate's nearest point.",
    )
    home_set_down: bool = Field(
        True,
        description="A car set down off the tape heads for the estimate instead of searching.",
    )
    prior: str | None = Field(
        None,
        min_length=1,
        description="A closed boundary_estimate.csv of an earlier run: set-down and lost cars "
        "head for it until the fleet's own estimate closes (relative to the scenario's folder).",
    )

    @field_validator("prior")
    @classmethod
    def _resolve_prior(cls, path: str | None, info: ValidationInfo) -> str | None:
        if path is None:
            return None
        resolved = _resolved_file(path, info)
        from sim_world.boundary import polyline_file  # lazy: only a scenario with a prior

        polyline_file(resolved)  # a closed estimate, or ValueError saying why not
        return resolved

    inner_check: bool = Field(
        True,
        description="A tracking car that reads black well inside the estimate turns back.",
    )

    curvature_ahead: bool = Field(
        True,
        description="A tracking car bends with the estimate's curvature where it is.",
    )

    unmapped_speed_factor: float = Field(
        0.67,
        gt=0,
        le=1,
        description="A car the camera sees drives at this fraction of its nominal speed until "
        "the agents hold a closed estimate (or a prior); 1: the nominal speed throughout "
        "(not with the convoy, whose law sets the speed).",
    )

    @property
    def agents_use(self) -> bool:
        """Whether the agents hold the estimate (for `home_lost`, `home_set_down`,
        `inner_check` or `curvature_ahead`)."""
        uses = (self.home_lost, self.home_set_down, self.inner_check, self.curvature_ahead)
        return self.enabled and any(uses)

    forget_s: float | None = Field(
        None, gt=0, description="Time constant of a crossing's weight; none: kept for good [s]."
    )
    track_drift: bool = Field(
        True,
        description="Fit the boundary's rigid drift and carry every crossing to the present "
        "with it (a drifting spill).",
    )
    drift_horizon_s: float = Field(
        _ESTIMATE.drift_horizon_s, gt=0, description="Crossings up to this old show the drift [s]."
    )
    knot_m: float = Field(_ESTIMATE.knot_m, gt=0, description="Spline knot spacing [m].")
    smoothing_m: float = Field(
        _ESTIMATE.smoothing_m, gt=0, description="Length the fit averages over [m]."
    )
    reach_m: float | None = Field(
        None,
        gt=0,
        description="Farthest beyond an open estimate's end a crossing joins it; default "
        "the distance the agent drives in 1.2 s [m].",
    )

    def settings(self, speed_mps: float, lost_after_s: float) -> EstimatorSettings:
        """The estimator's settings for cars driving at speed_mps and lost after
        lost_after_s: two crossings of a tracking car lie at most that far apart."""
        reach_m = self.reach_m if self.reach_m is not None else REACH_S * speed_mps
        return dataclasses.replace(
            _ESTIMATE,
            forget_s=math.inf if self.forget_s is None else self.forget_s,
            track_drift=self.track_drift,
            drift_horizon_s=self.drift_horizon_s,
            knot_m=self.knot_m,
            smoothing_m=self.smoothing_m,
            reach_m=reach_m,
            straight_reach_m=max(reach_m, lost_after_s * speed_mps),
        )


class ConvoyConfig(BaseModel):
    """The convoy speed law (eq. 7) from peers' positions along the path (docs/convoy.md)."""

    model_config = _CONFIG

    enabled: bool = True
    order: list[int] = Field(
        default_factory=list, description="Car ids front to back; empty = ids ascending."
    )
    speed_low: float = Field(
        0.25, gt=0, description="Speed of the car ahead of an open gap, or backing off [m/s]."
    )
    speed_high: float = Field(0.36, gt=0, description="Speed of the car behind an open gap [m/s].")
    d_critical_m: float = Field(0.35, gt=0, description="D_critical (eq. 7): the gap kept [m].")
    hysteresis_m: float = Field(
        0.05, gt=0, description="Half-width h of the band around d_critical; guard's bands [m]."
    )
    slow_gap_m: float = Field(
        0.22, gt=0, description="Below it the car behind slows to speed_low [m]."
    )
    stop_gap_m: float = Field(0.17, gt=0, description="Below it the car behind stops [m].")
    min_gap_m: float = Field(0.12, ge=0, description="Gap below which a pair is too close [m].")
    rate_hz: float = Field(1.0, gt=0, description="Convoy law rate [Hz].")
    stale_after_s: float = Field(1.0, gt=0, description="Ignore peer reports older than [s].")

    @model_validator(mode="after")
    def _consistent(self) -> ConvoyConfig:
        if not self.speed_low < self.speed_high:
            raise _KeyedValueError(
                ("speed_high",),
                f"expected speed_high > speed_low ({self.speed_low:g}), got {self.speed_high:g}",
            )
        if not self.min_gap_m < self.d_critical_m:
            raise _KeyedValueError(
                ("min_gap_m",),
                f"expected min_gap_m < d_critical_m ({self.d_critical_m:g}), "
                f"got {self.min_gap_m:g}",
            )
        if not self.min_gap_m < self.stop_gap_m:
            raise _KeyedValueError(
                ("stop_gap_m",),
                f"expected stop_gap_m > min_gap_m ({self.min_gap_m:g}), got {self.stop_gap_m:g}",
            )
        if not self.stop_gap_m < self.slow_gap_m:
            raise _KeyedValueError(
                ("slow_gap_m",),
                f"expected slow_gap_m > stop_gap_m ({self.stop_gap_m:g}), got {self.slow_gap_m:g}",
            )
        closed = self.d_critical_m - self.hysteresis_m
        if not self.slow_gap_m < closed:
            raise _KeyedValueError(
                ("slow_gap_m",),
                f"expected slow_gap_m < d_critical_m - hysteresis_m ({closed:g}), "
                f"got {self.slow_gap_m:g}",
            )
        return self


# --------------------------------------------------------------------------------- [[cars]]


class StartPose(BaseModel):
    model_config = _CONFIG

    x_m: float = Field(description="Start x [m; world frame].")
    y_m: float = Field(description="Start y [m; world frame].")
    heading_deg: float = Field(description="Start heading [deg; CCW from +x].")


class CarSpec(BaseModel):
    """One car: its id and its own imperfections; placed on the boundary unless ``start``."""

    model_config = _CONFIG

    id: int = Field(ge=1, description="Car id, used in Zenoh keys.")
    speed_bias: float = Field(0.0, gt=-1, description="Speed error [fraction of commanded].")
    adc_offset: float = Field(0.0, description="Sensor calibration offset [ADC counts].")
    adc_gain: float = Field(1.0, gt=0, description="Sensor calibration gain [factor].")
    start: StartPose | None = Field(None, description="Start pose; None = on the boundary.")
    start_arc_m: float | None = Field(None, description="Start arc length along the boundary [m].")

    @model_validator(mode="after")
    def _one_start(self) -> CarSpec:
        if self.start is not None and self.start_arc_m is not None:
            raise _KeyedValueError(
                ("start_arc_m",), "expected either start or start_arc_m, got both"
            )
        return self


def _default_cars() -> list[CarSpec]:
    return [CarSpec(id=1)]


# ------------------------------------------------------------------------------- top level


class Scenario(BaseModel):
    """A whole scenario. ``source`` is the file it was loaded from (not in dumps, nor in ==)."""

    model_config = _CONFIG

    name: str = Field("scenario", description="Run name; default output folder runs/<name>.")
    seed: int = Field(0, ge=0, description="Seed of the world's and the station's generators.")
    duration_s: float = Field(120.0, gt=0, description="Simulated duration [s].")
    clock: Literal["lockstep", "realtime"] = "lockstep"
    fleet: str = Field("default", pattern=r"^[A-Za-z0-9_-]+$", description="Zenoh key prefix.")
    world: WorldConfig = Field(default_factory=WorldConfig)
    sensor: SensorConfig = Field(default_factory=SensorConfig)
    car: CarConfig = Field(default_factory=CarConfig)
    camera: CameraConfig = Field(default_factory=CameraConfig)
    agent: AgentConfig = Field(default_factory=AgentConfig)
    convoy: ConvoyConfig = Field(default_factory=ConvoyConfig)
    estimate: EstimateConfig = Field(default_factory=EstimateConfig)
    cars: list[CarSpec] = Field(default_factory=_default_cars, min_length=1)

    _source: str = PrivateAttr("")

    @property
    def source(self) -> str:
        """The scenario file as given to `load_scenario` ("" when built in code)."""
        return self._source

    def __eq__(self, other: object) -> bool:
        """Equal parameters; where a scenario was loaded from does not matter."""
        if not isinstance(other, Scenario):
            return NotImplemented
        return self.__dict__ == other.__dict__

    @field_validator("name")
    @classmethod
    def _usable_as_folder(cls, name: str) -> str:
        if (
            not name.strip()
            or name.strip() in (".", "..")
            or any(c in "/\\" or ord(c) < 32 for c in name)
        ):
            raise ValueError(
                "expected a name usable as a folder (not empty, '.' or '..'; "
                f"no '/', '\\' or control characters), got {_toml_repr(name)}"
            )
        return name

    @field_validator("cars")
    @classmethod
    def _unique_ids(cls, cars: list[CarSpec]) -> list[CarSpec]:
        first_index: dict[int, int] = {}
        for index, car in enumerate(cars):
            if car.id in first_index:
                raise _KeyedValueError(
                    (index, "id"),
                    f"expected unique car ids, got id {car.id} again "
                    f"(first at cars[{first_index[car.id]}])",
                )
            first_index[car.id] = index
        return cars

    @model_validator(mode="after")
    def _order_is_permutation(self) -> Scenario:
        order = self.convoy.order
        ids = sorted(car.id for car in self.cars)
        if order and sorted(order) != ids:
            raise _KeyedValueError(
                ("convoy", "order"),
                f"expected a permutation of the car ids {ids} (or []), got {order}",
            )
        return self

    @model_validator(mode="after")
    def _convoy_speeds_around_nominal(self) -> Scenario:
        """With the convoy law on for two cars or more, speed_low < agent.speed < speed_high."""
        convoy, nominal = self.convoy, self.agent.speed
        if not convoy.enabled or len(self.cars) < 2:
            return self
        if not convoy.speed_low < nominal:
            raise _KeyedValueError(
                ("convoy", "speed_low"),
                f"expected speed_low < agent.speed ({nominal:g}), got {convoy.speed_low:g}",
            )
        if not nominal < convoy.speed_high:
            raise _KeyedValueError(
                ("convoy", "speed_high"),
                f"expected speed_high > agent.speed ({nominal:g}), got {convoy.speed_high:g}",
            )
        return self


# ---------------------------------------------------------------------------------- loading


def load_scenario(
    path: str | Path,
    overrides: Sequence[str] = (),
    *,
    seed: int | None = None,
    duration_s: float | None = None,
    clock: str | None = None,
    cars: int | None = None,
) -> Scenario:
    """Read a scenario file, apply overrides, validate.

    ``overrides`` are ``"a.b.c=value"`` strings (list items as ``cars[0].x`` or ``cars.0.x``);
    the value is parsed as a TOML value (scalar, array, inline table), or taken as a bare string
    when it does not parse. Missing tables on the path are created; a missing list (``cars``)
    starts from its default. Then ``seed``, ``duration_s`` and ``clock`` replace the top-level
    keys, and ``cars=N`` keeps the first N ``[[cars]]`` entries (adding ids max+1, … with
    defaults) and resets ``convoy.order`` to ``[]``.

    Raises `ScenarioError` naming the file and the dotted key.
    """
    file = str(path)
    origins: list[tuple[tuple[str | int, ...], str]] = []  # key path -> where it was set
    try:
        raw = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ScenarioError(file, "", "cannot read the scenario: no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(file, "", f"cannot read the scenario: {exc}") from None
    except tomllib.TOMLDecodeError as exc:
        match = re.search(r"at line (\d+)", str(exc))
        where = f"line {match.group(1)}: " if match else ""
        raise ScenarioError(file, "", f"{where}invalid TOML: {exc}") from None

    for text in overrides:
        key_path, value = _parse_override(file, text)
        _set_path(file, raw, key_path, value, f"--set {text}")
        origins.append((key_path, f"--set {text}"))

    for key, value, flag in (
        ("seed", seed, "--seed"),
        ("duration_s", duration_s, "--duration"),
        ("clock", clock, "--clock"),
    ):
        if value is not None:
            raw[key] = value
            origins.append(((key,), f"{flag} {value}"))

    if cars is not None:
        _resize_cars(file, raw, cars)
        origins.append((("cars",), f"--cars {cars}"))
        origins.append((("convoy", "order"), f"--cars {cars}"))

    try:
        scenario = Scenario.model_validate(raw, context={"base_dir": Path(path).parent})
    except ValidationError as exc:
        errors = [_describe(error, origins) for error in exc.errors(include_url=False)]
        raise ScenarioError(file, *errors[0], errors=errors) from None
    _check_boundary_builds(file, scenario)
    scenario._source = file
    return scenario


def _check_boundary_builds(file: str, scenario: Scenario) -> None:
    """A boundary valid key by key can still be no closed curve (corners that do not fit on
    their edges, a polyline file that crosses itself): say so as a scenario error."""
    from deploy.curve import build_curve  # lazy: deploy.curve imports this module

    try:
        build_curve(scenario)
    except ValueError as exc:
        raise ScenarioError(file, "world.boundary", str(exc)) from None


def resolved_dict(scenario: Scenario) -> dict[str, Any]:
    """Every parameter, after defaults and overrides, in the TOML's structure (JSON-ready).

    ``None`` (JSON null) marks a parameter left to be derived by its user. The source path is
    not included; ``Scenario.model_validate(resolved_dict(s))`` rebuilds ``s``.
    """
    return scenario.model_dump(mode="json")


def convoy_order(scenario: Scenario) -> list[int]:
    """Car ids front to back: ``convoy.order``, or the car ids ascending when it is empty."""
    if scenario.convoy.order:
        return list(scenario.convoy.order)
    return sorted(car.id for car in scenario.cars)


# ------------------------------------------------------------------------------- overrides

_SEGMENT = re.compile(r"^(?P<name>[A-Za-z0-9_-]+)(?P<indices>(?:\[\d+\])*)$")


def _parse_override(file: str, text: str) -> tuple[tuple[str | int, ...], Any]:
    """``"a.b[0].c=value"`` -> (("a", "b", 0, "c"), parsed value)."""
    if "=" not in text:
        raise ScenarioError(file, "", f"--set {text!r}: expected key.path=value, got no '='")
    key_text, value_text = text.split("=", 1)
    key_path: list[str | int] = []
    for segment in key_text.strip().split("."):
        match = _SEGMENT.match(segment.strip())
        if match is None:
            raise ScenarioError(
                file,
                "",
                f"--set {text!r}: expected a dotted key like agent.speed, got {key_text!r}",
            )
        name = match.group("name")
        key_path.append(int(name) if name.isdigit() else name)
        key_path.extend(int(i) for i in re.findall(r"\[(\d+)\]", match.group("indices")))
    if isinstance(key_path[0], int):
        raise ScenarioError(file, "", f"--set {text!r}: expected a key name first, got an index")
    return tuple(key_path), _parse_value(value_text.strip())


def _parse_value(text: str) -> Any:
    """A TOML value (``0.9``, ``false``, ``[1, 2]``, ``{kind = "stadium"}``) or a bare string."""
    try:
        document = tomllib.loads(f"v = {text}")
    except tomllib.TOMLDecodeError:
        return text
    if set(document) != {"v"}:  # e.g. a newline smuggling in another key
        return text
    return document["v"]


def _set_path(
    file: str, raw: dict[str, Any], key_path: tuple[str | int, ...], value: Any, label: str
) -> None:
    node: Any = raw
    for depth, part in enumerate(key_path):
        here = _dotted(key_path[:depth]) or "the top level"
        last = depth == len(key_path) - 1
        if isinstance(node, dict):
            if isinstance(part, int):
                raise ScenarioError(
                    file,
                    _dotted(key_path[:depth]),
                    f"expected a list to index with [{part}], got a table (from {label})",
                )
            if last:
                node[part] = value
                return
            if node.get(part) is None:
                node[part] = (
                    _default_list(key_path[: depth + 1]) if _next_is_index(key_path, depth) else {}
                )
            node = node[part]
        elif isinstance(node, list):
            if not isinstance(part, int):
                raise ScenarioError(
                    file,
                    here,
                    f"expected an index [n] into this list, got key {part!r} (from {label})",
                )
            if not 0 <= part < len(node):
                raise ScenarioError(
                    file,
                    _dotted(key_path[: depth + 1]),
                    f"expected an index below {len(node)}, got {part} (from {label})",
                )
            if last:
                node[part] = value
                return
            node = node[part]
        else:
            raise ScenarioError(
                file,
                here,
                f"expected a table to set {_dotted(key_path)} in, got {_toml_repr(node)} "
                f"(from {label})",
            )


def _next_is_index(key_path: tuple[str | int, ...], depth: int) -> bool:
    return depth + 1 < len(key_path) and isinstance(key_path[depth + 1], int)


def _default_list(key_path: tuple[str | int, ...]) -> Any:
    """The default at ``key_path`` when it is a list (e.g. ``cars``); otherwise an empty table."""
    node: Any = Scenario().model_dump(mode="json")
    for part in key_path:
        if isinstance(node, dict) and part in node:
            node = node[part]
        else:
            return {}
    return copy.deepcopy(node) if isinstance(node, list) else {}


def _resize_cars(file: str, raw: dict[str, Any], count: int) -> None:
    if isinstance(count, bool) or not isinstance(count, int) or count < 1:
        raise ScenarioError(file, "cars", f"--cars expected a count >= 1, got {count!r}")
    cars = raw.get("cars")
    if cars is None:
        cars = [car.model_dump(mode="json") for car in _default_cars()]
    if not isinstance(cars, list):
        return  # validation reports it
    cars = cars[:count]
    ids = [c.get("id") for c in cars if isinstance(c, dict)]
    next_id = max((i for i in ids if isinstance(i, int) and not isinstance(i, bool)), default=0)
    while len(cars) < count:
        next_id += 1
        cars.append({"id": next_id})
    raw["cars"] = cars
    convoy = raw.setdefault("convoy", {})
    if isinstance(convoy, dict):
        convoy["order"] = []


# ---------------------------------------------------------------------------- error report


def _describe(error: Any, origins: Sequence[tuple[tuple[str | int, ...], str]]) -> tuple[str, str]:
    """One pydantic error -> (dotted key, "expected ..., got ...")."""
    raw_loc = tuple(error["loc"])
    loc = _strip_tags(raw_loc)
    kind = error["type"]
    given = error.get("input")
    ctx = error.get("ctx") or {}

    if kind == "extra_forbidden":
        problem = f"unknown key{_suggest(raw_loc)}"
    elif kind == "missing":
        problem = "expected a value for this required key, got none"
    elif kind == "union_tag_invalid":
        loc = (*loc, "kind")
        problem = f"expected one of {ctx.get('expected_tags')}, got {_toml_repr(given.get('kind'))}"
    elif kind == "union_tag_not_found":
        problem = f"expected a table with a kind, got {_toml_repr(given)}"
    elif kind == "value_error" and isinstance(ctx.get("error"), _KeyedValueError):
        loc = (*loc, *ctx["error"].sub_key)
        problem = str(ctx["error"])
    elif kind == "value_error":
        problem = str(ctx.get("error", error["msg"]))
    elif kind in _COMPARISONS:
        bound = ctx.get(_COMPARISONS[kind][0])
        bound_text = f"{bound:g}" if isinstance(bound, int | float) else _toml_repr(bound)
        problem = f"expected {_COMPARISONS[kind][1]} {bound_text}, got {_toml_repr(given)}"
    elif kind in ("too_short", "too_long"):
        bound = ctx.get("min_length") if kind == "too_short" else ctx.get("max_length")
        word = "at least" if kind == "too_short" else "at most"
        problem = f"expected {word} {bound} items, got {ctx.get('actual_length')}"
    elif kind in ("model_type", "model_attributes_type", "dict_type"):
        problem = f"expected a table, got {_toml_repr(given)}"
    elif kind == "string_pattern_mismatch":
        problem = f"expected a string matching {ctx.get('pattern')}, got {_toml_repr(given)}"
    else:
        message = error["msg"].split(",")[0]
        message = re.sub(r"^Input should be ", "expected ", message)
        problem = f"{message}, got {_toml_repr(given)}"

    for origin_path, label in origins:
        if _overlaps(origin_path, loc):
            problem += f" (from {label})"
            break
    return _dotted(loc), problem


_COMPARISONS = {
    "greater_than": ("gt", ">"),
    "greater_than_equal": ("ge", ">="),
    "less_than": ("lt", "<"),
    "less_than_equal": ("le", "<="),
}


def _strip_tags(loc: tuple[str | int, ...]) -> tuple[str | int, ...]:
    """Drop the union tag pydantic puts after ``world.boundary``."""
    out: list[str | int] = []
    for part in loc:
        if out[-2:] == ["world", "boundary"] and part in _BOUNDARY_KINDS:
            continue
        out.append(part)
    return tuple(out)


def _suggest(raw_loc: tuple[str | int, ...]) -> str:
    """``"; expected one of a, b (did you mean 'gain'?)"`` for an unknown key."""
    model = _model_at(raw_loc[:-1])
    if model is None or not isinstance(raw_loc[-1], str):
        return ""
    known = [name for name in model.model_fields]
    close = difflib.get_close_matches(raw_loc[-1], known, n=1)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    return f"{hint}; expected one of: {', '.join(known)}"


def _model_at(loc: tuple[str | int, ...]) -> type[BaseModel] | None:
    """The model class validating the table at ``loc`` (tags included), or None."""
    model: type[BaseModel] = Scenario
    union: dict[str, type[BaseModel]] | None = None
    for part in loc:
        if isinstance(part, int):
            continue
        if union is not None:
            if part not in union:
                return None
            model, union = union[part], None
            continue
        field = model.model_fields.get(part)
        if field is None:
            return None
        found = _models_in(field.annotation)
        if not found:
            return None
        if len(found) == 1:
            model = found[0]
        else:
            union = {m.model_fields["kind"].default: m for m in found}
    return None if union is not None else model


def _models_in(annotation: Any) -> list[type[BaseModel]]:
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return [annotation]
    found: list[type[BaseModel]] = []
    for arg in typing.get_args(annotation):
        for model in _models_in(arg):
            if model not in found:
                found.append(model)
    return found


def _overlaps(a: tuple[str | int, ...], b: tuple[str | int, ...]) -> bool:
    shorter = min(len(a), len(b))
    return a[:shorter] == b[:shorter]


def _dotted(loc: tuple[str | int, ...]) -> str:
    text = ""
    for part in loc:
        text += f"[{part}]" if isinstance(part, int) else (f".{part}" if text else str(part))
    return text


def _toml_repr(value: Any, limit: int = 60) -> str:
    """A value as it would be written in TOML (``"fast"``, ``true``, ``[1, 2]``), shortened."""
    if isinstance(value, bool):
        text = "true" if value else "false"
    elif value is None:
        text = "nothing"
    elif isinstance(value, float) and not math.isfinite(value):
        text = "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf")
    elif isinstance(value, int | float):
        text = repr(value)
    elif isinstance(value, str):
        text = json.dumps(value, ensure_ascii=False)
    elif isinstance(value, dict):
        text = "{" + ", ".join(f"{k} = {_toml_repr(v, limit)}" for k, v in value.items()) + "}"
    elif isinstance(value, list | tuple):
        text = "[" + ", ".join(_toml_repr(v, limit) for v in value) + "]"
    else:
        text = repr(value)
    return text if len(text) <= limit else text[: limit - 1] + "…"
