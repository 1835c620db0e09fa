"""The fleet's estimate of the boundary (base station → recorder, anyone).

Key (schemas.keys): ``tidemark/<fleet>/boundary/estimate``.
"""

from __future__ import annotations

from typing import Annotated

from pydantic import Field, model_validator

from schemas.base import Count, Message, NonNegative

MAX_ESTIMATE_SAMPLES = 20_000
"""Most samples along one estimate (200 m at the estimator's 1 cm)."""


class BoundaryEstimate(Message):
    """The boundary as the fleet's crossings place it: samples along the curve, in order, with
    the half-width of its uncertainty band at each (docs/estimation.md). Estimate ``index`` is
    made at ``index`` · `estimate.period_s` (`tidemark.estimate_schedule`); one with no samples
    says there is none yet (too few crossings), so that a car knows it holds every one due."""

    index: Count = Field(description="which estimate: made at index × the estimate period [count]")
    closed: bool = Field(description="the curve closes (the fleet came round it) [-]")
    x_m: Annotated[tuple[float, ...], Field(max_length=MAX_ESTIMATE_SAMPLES, strict=False)] = Field(
        description="x of each sample along the curve [m; world frame]"
    )
    y_m: Annotated[tuple[float, ...], Field(max_length=MAX_ESTIMATE_SAMPLES, strict=False)] = Field(
        description="y of each sample along the curve [m; world frame]"
    )
    band_m: Annotated[
        tuple[NonNegative, ...],
        Field(max_length=MAX_ESTIMATE_SAMPLES, strict=False),
    ] = Field(description="half-width of the uncertainty band at each sample [m]")
    covered: Annotated[tuple[bool, ...], Field(max_length=MAX_ESTIMATE_SAMPLES, strict=False)] = (
        Field(description="a crossing lies near each sample (else the curve is bridged) [-]")
    )
    crossings_used: Count = Field(description="crossings the estimate rests on [count]")
    side_offset_m: float = Field(
        description="mean distance of the crossings past the edge, into the side each crossed "
        "into, taken out of the fit [m]"
    )

    @model_validator(mode="after")
    def _one_value_per_sample(self) -> BoundaryEstimate:
        lengths = {len(self.x_m), len(self.y_m), len(self.band_m), len(self.covered)}
        if len(lengths) != 1:
            raise ValueError("x_m, y_m, band_m and covered have one value per sample each")
        if len(self.x_m) == 1:
            raise ValueError("an estimate has no samples (none yet) or two or more")
        return self

    @property
    def has_curve(self) -> bool:
        """False for "none yet"."""
        return len(self.x_m) >= 2
