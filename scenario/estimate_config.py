"""A scenario's `[estimate]`: the fleet's estimate of the boundary from its crossings."""

from __future__ import annotations

import dataclasses
import math

from pydantic import (
    BaseModel,
    Field,
    ValidationInfo,
    field_validator,
)

from scenario.boundary import polyline_file
from scenario.estimator_settings import EstimatorSettings
from scenario.section import SECTION
from scenario.world_config import resolved_file

_ESTIMATE = EstimatorSettings()
REACH_S = 1.2
"""A car's longest run between two crossings on a bend: `[estimate] reach_m` by default is
the distance it drives in that time [s] (0.36 m at 0.3 m/s)."""


class EstimateConfig(BaseModel):
    """The fleet's estimate of the boundary from its crossings (docs/estimation.md)."""

    model_config = SECTION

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
        resolved = resolved_file(path, info)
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
