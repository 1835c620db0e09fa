"""The base station's boundary estimator settings: a plain record, importable without the
estimator's compiled code (the scenario loader builds it for every part)."""

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class EstimatorSettings:
    knot_m: float = 0.04
    """Knot spacing of the spline [m]."""
    smoothing_m: float = 0.06
    """Length along the edge over which the fit averages [m]."""
    reach_m: float = 0.36
    """How far beyond an open estimate's end a point may lie, in any direction, and still
    grow it [m]: a car's run between two crossings on a bend, up to about 1.2 s at 0.3 m/s."""
    straight_reach_m: float = 0.71
    """... and how far a point straight ahead of the end may lie (within `AHEAD_SLOPE` of
    the distance ahead, plus `AHEAD_SLACK_M`, of the end's tangent line); the longest step
    between a seed's crossings [m]: a car's run between crossings along a straight, up to
    the agent's lost time (2.4 s at 0.3 m/s)."""
    chatter_s: float = 0.1
    """Two crossings of one car this close in time are a flip and a flip back where the car
    poked past a strip's far border onto the asphalt, not the edge: neither gets weight [s].
    (In-process runs: 1.0 % of the crossings within 2 cm of the edge are in such pairs, 53 %
    of those farther off.)"""
    min_points: int = 6
    """Crossings in a seed before there is an estimate."""
    min_closed_m: float = 1.4
    """An estimate shorter than this does not close [m] (a circle of radius 0.22 m)."""
    forget_s: float = math.inf
    """Time constant of the points' weight [s]."""
    track_drift: bool = True
    """Fit the edge's rigid drift and carry every crossing to the present with it
    (`base_station.boundary_drift`)."""
    agree_s: float = 2.0
    """The newest crossings, made this recently, say whether a closed estimate holds [s] ..."""
    agree_m: float = 0.06
    """... it does while they lie this close to where older ones of their stretch lie; else it
    is handed out as open (`CurveEstimate.closed`): where the edge has moved since the
    crossings that closed it were made, it is no map of the edge as it is [m]."""
    drift_horizon_s: float = 60.0
    """Crossings up to this old show the drift [s]: a lone car's first lap at its slower
    speed takes 20–30 s; older ones still count where they lie within `reach_m` of the
    curve."""
    max_length_m: float = 25.0
    """An estimate does not grow longer than this [m] (the suite's longest, a 6 m straight, is
    18 m round): a wandering car's crossings could
    chain on without end, and a fit's cost grows as the cube of its length."""
    max_points: int = 4000
    """Most crossings kept (the oldest go first)."""
    sigma_floor_m: float = 0.002
    """No point is trusted beyond this [m]; the least robust scale."""
    outlier_k: float = 4.0
    """Points farther from the curve than this many robust deviations get no weight..."""
    outlier_min_m: float = 0.03
    """... and no point closer than this does: where the curve bends tighter than the
    crossings resolve, it cuts the bend by a centimetre or two, and the points there are
    what straightens it [m]."""
    sample_m: float = 0.01
    """Spacing of the estimate's samples [m]."""
    cover_m: float = 0.15
    """A sample of the estimate is covered when a used crossing is this close along it [m]."""
