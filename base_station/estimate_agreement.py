"""Whether a closed estimate holds: whether the newest crossings agree with it and with the
older crossings of their stretch of it (docs/estimation.md, "A drifting boundary").

A drifting edge's first lap closes on crossings made where the edge was a lap ago, and a
stale map steers cars off the tape; a closed estimate is handed out as closed only once, and
while, this holds.
"""

from __future__ import annotations

import numpy as np

from base_station.boundary_drift import MIN_SPREAD_S
from scenario.estimator_settings import EstimatorSettings


def newest_agree(
    st: EstimatorSettings, s_m: np.ndarray, across_m: np.ndarray, age_s: np.ndarray, counted
) -> bool | None:
    """Whether the newest crossings (made within `agree_s`) lie on the curve, by their median
    within `agree_m`, and where older ones of their stretch of it lie (made `MIN_SPREAD_S`
    before them or earlier): the mean over the stretches that hold both of the difference of
    their medians across the curve within `agree_m`. None when they lie on it and no stretch
    holds both.

    Per crossing (those `counted`): its foot `s_m` along the curve and its residual
    `across_m` across it [m], its age [s].
    """
    newest = counted & (age_s <= st.agree_s)
    if newest.any() and float(np.median(np.abs(across_m[newest]))) > st.agree_m:
        return False
    near = counted & (np.abs(across_m) <= st.reach_m)
    new = near & (age_s <= st.agree_s)
    old = near & (age_s >= st.agree_s + MIN_SPREAD_S)
    stretch = np.floor(s_m / st.cover_m).astype(np.int64)
    differences = []
    for k in np.unique(stretch[new]):
        here = stretch == k
        if np.any(here & old):
            differences.append(np.median(across_m[here & new]) - np.median(across_m[here & old]))
    if not differences:
        return None
    return float(np.mean(np.abs(differences))) <= st.agree_m
