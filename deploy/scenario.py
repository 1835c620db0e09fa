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

import dataclasses
import math
import re
import tomllib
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
from deploy.scenario_overrides import parse_override, resize_cars, set_path
from deploy.scenario_report import describe
from tidemark.scenario_error import KeyedValueError, ScenarioError, toml_repr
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
                raise KeyedValueError(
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
            raise KeyedValueError(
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
            raise KeyedValueError(
                ("speed_high",),
                f"expected speed_high > speed_low ({self.speed_low:g}), got {self.speed_high:g}",
            )
        if not self.min_gap_m < self.d_critical_m:
            raise KeyedValueError(
                ("min_gap_m",),
                f"expected min_gap_m < d_critical_m ({self.d_critical_m:g}), "
                f"got {self.min_gap_m:g}",
            )
        if not self.min_gap_m < self.stop_gap_m:
            raise KeyedValueError(
                ("stop_gap_m",),
                f"expected stop_gap_m > min_gap_m ({self.min_gap_m:g}), got {self.stop_gap_m:g}",
            )
        if not self.stop_gap_m < self.slow_gap_m:
            raise KeyedValueError(
                ("slow_gap_m",),
                f"expected slow_gap_m > stop_gap_m ({self.stop_gap_m:g}), got {self.slow_gap_m:g}",
            )
        closed = self.d_critical_m - self.hysteresis_m
        if not self.slow_gap_m < closed:
            raise KeyedValueError(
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
            raise KeyedValueError(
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
                f"no '/', '\\' or control characters), got {toml_repr(name)}"
            )
        return name

    @field_validator("cars")
    @classmethod
    def _unique_ids(cls, cars: list[CarSpec]) -> list[CarSpec]:
        first_index: dict[int, int] = {}
        for index, car in enumerate(cars):
            if car.id in first_index:
                raise KeyedValueError(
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
            raise KeyedValueError(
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
            raise KeyedValueError(
                ("convoy", "speed_low"),
                f"expected speed_low < agent.speed ({nominal:g}), got {convoy.speed_low:g}",
            )
        if not nominal < convoy.speed_high:
            raise KeyedValueError(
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
        key_path, value = parse_override(file, text)
        set_path(file, raw, key_path, value, f"--set {text}", _defaults())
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
        resize_cars(file, raw, cars, _defaults()["cars"])
        origins.append((("cars",), f"--cars {cars}"))
        origins.append((("convoy", "order"), f"--cars {cars}"))

    try:
        scenario = Scenario.model_validate(raw, context={"base_dir": Path(path).parent})
    except ValidationError as exc:
        errors = [describe(error, origins, Scenario) for error in exc.errors(include_url=False)]
        raise ScenarioError(file, *errors[0], errors=errors) from None
    _check_boundary_builds(file, scenario)
    scenario._source = file
    return scenario


def _defaults() -> dict[str, Any]:
    """Every key's default, in the TOML's structure."""
    return Scenario().model_dump(mode="json")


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
