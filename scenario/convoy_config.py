"""A scenario's `[convoy]`: the convoy speed law (eq. 7)."""

from __future__ import annotations

from pydantic import (
    BaseModel,
    Field,
    model_validator,
)

from scenario.section import SECTION
from tidemark.scenario_error import KeyedValueError


class ConvoyConfig(BaseModel):
    """The convoy speed law (eq. 7) from peers' positions along the path (docs/convoy.md)."""

    model_config = SECTION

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
