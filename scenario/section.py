"""What every table of a scenario shares: strict values, no unknown keys, frozen."""

from typing import Annotated

from pydantic import ConfigDict, Strict

SECTION = ConfigDict(extra="forbid", frozen=True, strict=True, allow_inf_nan=False)
"""Every table's models: unknown keys, wrong types and NaN or infinity are errors."""

# TOML has no tuples: a pair is written as an array, so pairs are validated leniently on the
# container (list -> tuple) while their items stay strict floats.
XY = Annotated[tuple[float, float], Strict(False)]
