"""Families of boundaries a user would draw, each with the parameter that makes it hard to follow.

Every family returns a `ClosedCurve` (counter-clockwise, interior on the left, vertices about
`spacing_m` apart) that fits the testbed: its black/teal edge inside `EDGE_HALF_EXTENT_M` of the
arena's centre, which leaves room for the 5 cm black strip and a car's excursion on the 2.1 ×
1.5 m asphalt. A family is seeded: the same (family, seed, parameter) gives the same curve.

Families (name: parameter; what the seed draws):

- `smooth`: tightest radius of curvature [m]; a star-shaped curve
  r(θ) = 1 + λ·Σ c_k cos(kθ + φ_k), k = 2..5, stretched along x, with concave parts;
- `polygon`: corner radius [m]; a convex polygon of 3–6 vertices on an ellipse;
- `polygon-concave`: corner radius [m]; a star polygon of 4–6 vertices, one or two pulled in;
- `stadium`: the half circles' radius [m]; the straights' length;
- `ellipse`: eccentricity (≤ 0.95); the size (80–100 % of the largest that fits);
- `straight`: the straight's length [m]; nothing (the one family beyond the arena's scale).

The smooth family's λ is found by bisection so that the curve's tightest radius of curvature,
after scaling it to fill the arena, is the one asked for (within `RADIUS_TOLERANCE`); a seed
whose curve has no concave part at that λ is drawn again.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from scenario import boundary as shapes
from scenario.closed_curve import ClosedCurve
from scenario.polar_harmonics import draw_harmonics, lambda_for_radius, polar_curve

EDGE_HALF_EXTENT_M = (0.9, 0.6)
"""Half extents of the box the edge of every arena-scale family lies in [m; x, y]."""
RADIUS_TOLERANCE = 0.01
"""Relative tolerance of the smooth family's tightest radius."""
STRAIGHT_END_RADIUS_M = 1.0
"""Radius of the half circles closing a `straight` (far from where a car runs)."""

MIN_STRAIGHT_M = 0.1
"""A rounded polygon's straights between its corner arcs are at least this long [m]."""
REFLEX_TURN_RAD = math.radians(25.0)
"""A non-convex polygon turns back (clockwise) by at least this much at one vertex."""
CLEARANCE_M = 0.25
"""Two points of an arena family's edge more than `CLEARANCE_ARC_M` apart along it are at
least this far apart [m]: no neck narrower than that, and no crossing."""
CLEARANCE_ARC_M = 0.5

CONCAVE_PER_M = -0.5
"""A smooth curve's most concave bend is at least this curved [1/m] (a radius under 2 m)."""
_MAX_DRAWS = 4000
"""Draws of a seed's random generator before a family gives up on a parameter. A seed's shape
is its first draw that fits, so raising this changes no shape that was drawn before; it lets
more seeds succeed (non-convex polygons with 0.30 m corners: shape seeds 12 and 21 need about
1,300 draws; with 1000 the tune split's 20 seeds could not run)."""


@dataclass(frozen=True)
class Family:
    """A family of boundaries: its name, its parameter (name, unit, default) and its maker."""

    name: str
    parameter: str
    """What the parameter is, e.g. "corner radius"."""
    unit: str
    """"m", or "" for a ratio."""
    default: float
    make: Callable[..., ClosedCurve]
    """make(parameter, seed, spacing_m) -> ClosedCurve (centred, unrotated)."""


def smooth(min_radius_m: float, seed: int, spacing_m: float = 0.004) -> ClosedCurve:
    """A smooth closed curve with concave parts whose tightest radius of curvature is
    min_radius_m [m], filling the arena's box (ValueError when no such curve fits)."""
    _check_positive(min_radius_m=min_radius_m)
    if min_radius_m >= min(EDGE_HALF_EXTENT_M):  # not even a circle is that round
        raise _no_smooth_curve(min_radius_m)
    rng = _rng("smooth", seed)
    for _ in range(_MAX_DRAWS):
        harmonics = draw_harmonics(rng)
        lam = lambda_for_radius(harmonics, min_radius_m, EDGE_HALF_EXTENT_M)
        if lam is None:
            continue
        xy, kappa = polar_curve(harmonics, lam, EDGE_HALF_EXTENT_M)
        if np.min(kappa) <= CONCAVE_PER_M:
            curve = _resampled(xy, spacing_m)
            if has_clearance(curve):
                return curve
    raise _no_smooth_curve(min_radius_m)


def _no_smooth_curve(min_radius_m: float) -> ValueError:
    return ValueError(
        f"no smooth curve with concave parts and a tightest radius of {min_radius_m} m fits "
        f"the arena's {2 * EDGE_HALF_EXTENT_M[0]} x {2 * EDGE_HALF_EXTENT_M[1]} m"
    )


def polygon(corner_radius_m: float, seed: int, spacing_m: float = 0.004) -> ClosedCurve:
    """A convex polygon of 3–6 vertices drawn on an ellipse, filling the arena's box, with
    corners rounded to corner_radius_m [m]."""
    rng = _rng("polygon", seed)

    def draw() -> np.ndarray:
        n = int(rng.integers(3, 7))
        angles = np.sort(rng.uniform(0.0, 2.0 * np.pi, n))
        return np.stack([np.cos(angles), np.sin(angles)], axis=1)

    return _rounded(draw, corner_radius_m, spacing_m, convex=True)


def polygon_concave(corner_radius_m: float, seed: int, spacing_m: float = 0.004) -> ClosedCurve:
    """A star polygon of 4–6 vertices, one or two of them pulled in (reflex), filling the
    arena's box, with corners rounded to corner_radius_m [m]."""
    rng = _rng("polygon-concave", seed)

    def draw() -> np.ndarray:
        n = int(rng.integers(4, 7))
        angles = np.sort(rng.uniform(0.0, 2.0 * np.pi, n))
        radii = rng.uniform(0.85, 1.0, n)
        inner = rng.choice(n, size=int(rng.integers(1, 3)), replace=False)
        radii[inner] = rng.uniform(0.3, 0.6, len(inner))
        return radii[:, None] * np.stack([1.5 * np.cos(angles), np.sin(angles)], axis=1)

    return _rounded(draw, corner_radius_m, spacing_m, convex=False)


def stadium(radius_m: float, seed: int, spacing_m: float = 0.004) -> ClosedCurve:
    """A stadium with half circles of radius_m [m] and straights as long as the seed draws,
    between a fifth of and the longest that fits."""
    hx, hy = EDGE_HALF_EXTENT_M
    if not (math.isfinite(radius_m) and 0.0 < radius_m <= hy):
        raise ValueError(f"radius_m must be in (0, {hy}] to fit the arena, got {radius_m}")
    longest = 2.0 * (hx - radius_m)
    straight = _rng("stadium", seed).uniform(0.2, 1.0) * longest
    return shapes.stadium(straight, radius_m, spacing_m=spacing_m)


def ellipse(eccentricity: float, seed: int, spacing_m: float = 0.004) -> ClosedCurve:
    """An ellipse of the given eccentricity (0 ≤ e ≤ 0.95), long axis along x, 80–100 % of the
    largest that fits the arena's box; its tightest radius is b²/a = a·(1 − e²)."""
    if not (math.isfinite(eccentricity) and 0.0 <= eccentricity <= 0.95):
        raise ValueError(f"eccentricity must be in [0, 0.95], got {eccentricity}")
    hx, hy = EDGE_HALF_EXTENT_M
    ratio = math.sqrt(1.0 - eccentricity**2)  # b / a
    a = min(hx, hy / ratio) * _rng("ellipse", seed).uniform(0.8, 1.0)
    return shapes.ellipse(a, a * ratio, spacing_m=spacing_m)


def straight(length_m: float, seed: int, spacing_m: float = 0.01) -> ClosedCurve:
    """A straight edge of length_m [m] along x (the scenario kind `straight`): the long side of
    a stadium whose half circles have a radius of `STRAIGHT_END_RADIUS_M`. The seed is unused."""
    del seed
    return shapes.stadium(length_m, STRAIGHT_END_RADIUS_M, spacing_m=spacing_m)


FAMILIES: dict[str, Family] = {
    f.name: f
    for f in (
        Family("smooth", "tightest radius", "m", 0.36, smooth),
        Family("polygon", "corner radius", "m", 0.30, polygon),
        Family("polygon-concave", "corner radius", "m", 0.30, polygon_concave),
        Family("stadium", "end radius", "m", 0.30, stadium),
        Family("ellipse", "eccentricity", "", 0.8, ellipse),
        Family("straight", "length", "m", 20.0, straight),
    )
}
"""Every family by name."""


def generate(
    family: str,
    seed: int,
    parameter: float | None = None,
    center_m=(0.0, 0.0),
    rotation_rad: float = 0.0,
) -> ClosedCurve:
    """The curve of `family` for `seed` and its parameter (the family's default when None),
    rotated by rotation_rad about the origin then moved to center_m [m; world frame]."""
    if family not in FAMILIES:
        raise ValueError(f"unknown boundary family {family!r}; expected one of {list(FAMILIES)}")
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ValueError(f"seed must be an integer >= 0, got {seed!r}")
    f = FAMILIES[family]
    curve = _centred(family, int(seed), f.default if parameter is None else float(parameter))
    if rotation_rad == 0.0 and tuple(center_m) == (0.0, 0.0):
        return curve
    c, s = math.cos(rotation_rad), math.sin(rotation_rad)
    rot = np.array([[c, -s], [s, c]])
    return ClosedCurve(curve.points_m @ rot.T + np.asarray(center_m, dtype=np.float64))


@functools.lru_cache(maxsize=32)
def _centred(family: str, seed: int, parameter: float) -> ClosedCurve:
    """The family's curve, centred and unrotated; kept, since a scenario's curve is built more
    than once (its check, then its world) and a suite runs each shape several times (the
    curve's arrays are read-only). A shape that does not fit is remembered too: finding that
    out can take every one of the maker's draws (minutes for a smooth curve)."""
    key = (family, seed, parameter)
    if key in _DOES_NOT_FIT:
        raise ValueError(_DOES_NOT_FIT[key])
    try:
        return FAMILIES[family].make(parameter, seed)
    except ValueError as exc:
        _DOES_NOT_FIT[key] = str(exc)
        raise


_DOES_NOT_FIT: dict[tuple[str, int, float], str] = {}
"""(family, seed, parameter) -> why no such shape fits; see `_centred`."""


def signed_curvature_per_m(curve: ClosedCurve) -> np.ndarray:
    """Curvature at each vertex [1/m], positive where the curve bends left (convex), negative
    where it bends right (concave); the same estimate as `min_radius_of_curvature_m`."""
    a = np.roll(curve.points_m, 1, axis=0)
    b = curve.points_m
    c = np.roll(curve.points_m, -1, axis=0)
    ab, bc, ac = b - a, c - b, c - a
    # κ = 2·(b − a)×(c − b) / (|b − a|·|c − b|·|c − a|), averaged over 5 vertices
    cross = ab[:, 0] * bc[:, 1] - ab[:, 1] * bc[:, 0]
    kappa = 2.0 * cross / (np.hypot(*ab.T) * np.hypot(*bc.T) * np.hypot(*ac.T))
    return sum(np.roll(kappa, k) for k in range(-2, 3)) / 5.0


def has_clearance(
    curve: ClosedCurve, clearance_m: float = CLEARANCE_M, arc_m: float = CLEARANCE_ARC_M
) -> bool:
    """True when no two points of the curve more than arc_m apart along it [m] are closer
    than clearance_m [m] (checked on points about 1 cm apart): the tape does not touch itself
    across a neck, and the curve does not cross itself."""
    step = max(1, round(0.01 / (curve.length_m / len(curve.points_m))))
    pts, arc = curve.points_m[::step], curve.cum_len_m[::step]
    for lo in range(0, len(pts), 256):
        d = np.hypot(*(pts[lo : lo + 256, None, :] - pts[None, :, :]).transpose(2, 0, 1))
        along = np.abs(arc[lo : lo + 256, None] - arc[None, :])
        along = np.minimum(along, curve.length_m - along)
        if np.any((along > arc_m) & (d < clearance_m)):
            return False
    return True


# ------------------------------------------------------------------------------ smooth family


def _resampled(xy: np.ndarray, spacing_m: float) -> ClosedCurve:
    """A closed dense outline resampled to vertices about spacing_m apart along it."""
    closed = np.vstack([xy, xy[:1]])
    arc = np.concatenate(([0.0], np.cumsum(np.hypot(*np.diff(closed, axis=0).T))))
    n = max(8, round(arc[-1] / spacing_m))
    s = np.arange(n) * (arc[-1] / n)
    pts = np.stack([np.interp(s, arc, closed[:, i]) for i in (0, 1)], axis=1)
    return ClosedCurve(pts)


# ----------------------------------------------------------------------------- polygon families


def _rounded(
    draw: Callable[[], np.ndarray], corner_radius_m: float, spacing_m: float, convex: bool
) -> ClosedCurve:
    """The first drawn polygon that is convex (or, for `convex=False`, turns back by at least
    `REFLEX_TURN_RAD` at a vertex), scaled so that its rounded outline fills the arena's box,
    whose corners fit with straights of at least `MIN_STRAIGHT_M` between them, and that has
    clearance."""
    _check_positive(corner_radius_m=corner_radius_m)
    kind = "convex" if convex else "non-convex"
    failure = ValueError(f"no {kind} polygon with corners of {corner_radius_m} m fits the arena")
    if corner_radius_m >= min(EDGE_HALF_EXTENT_M):  # its outline would be a circle or wider
        raise failure
    for _ in range(_MAX_DRAWS):
        verts = draw()
        turns = _turns_rad(verts)
        if np.sum(turns) < np.pi:  # clockwise (the turns add up to -2π)
            continue
        if convex and not np.all(turns > 0.0):
            continue
        if not convex and not np.min(turns) <= -REFLEX_TURN_RAD:
            continue
        verts = verts - 0.5 * (verts.min(axis=0) + verts.max(axis=0))
        scale = _filling_scale(verts, turns, corner_radius_m)
        if scale is None:
            continue
        curve = shapes.rounded_polygon(scale * verts, corner_radius_m, spacing_m=spacing_m)
        lo, hi = curve.points_m.min(axis=0), curve.points_m.max(axis=0)
        curve = ClosedCurve(curve.points_m - 0.5 * (lo + hi))
        if has_clearance(curve):
            return curve
    raise failure


def _filling_scale(verts: np.ndarray, turns: np.ndarray, radius_m: float) -> float | None:
    """The scale of `verts` at which the rounded outline's extent is the arena's box, by
    bisection; None when its corners then leave straights shorter than `MIN_STRAIGHT_M`."""
    half = np.asarray(EDGE_HALF_EXTENT_M)

    def too_big(scale: float) -> bool:
        try:
            curve = shapes.rounded_polygon(scale * verts, radius_m, spacing_m=0.01)
        except ValueError:  # the corners do not fit: larger
            return False
        extent = curve.points_m.max(axis=0) - curve.points_m.min(axis=0)
        return bool(np.any(extent > 2.0 * half))

    lo = float(np.min(2.0 * half / (verts.max(axis=0) - verts.min(axis=0))))
    hi = 3.0 * lo
    if not too_big(hi):
        return None
    while hi - lo > 1e-4 * lo:
        mid = 0.5 * (lo + hi)
        if too_big(mid):
            hi = mid
        else:
            lo = mid
    setback = radius_m * np.tan(0.5 * np.abs(turns))
    edge_len = np.hypot(*(np.roll(verts, -1, axis=0) - verts).T)
    if np.any(lo * edge_len - setback - np.roll(setback, -1) < MIN_STRAIGHT_M):
        return None
    return lo


def _turns_rad(verts: np.ndarray) -> np.ndarray:
    """Signed turn at each vertex of a counter-clockwise polygon [rad] (negative: reflex)."""
    d_out = np.roll(verts, -1, axis=0) - verts
    d_in = np.roll(d_out, 1, axis=0)
    cross = d_in[:, 0] * d_out[:, 1] - d_in[:, 1] * d_out[:, 0]
    return np.arctan2(cross, np.sum(d_in * d_out, axis=1))


# ------------------------------------------------------------------------------------ helpers


def _rng(family: str, seed: int) -> np.random.Generator:
    """The family's own generator for a seed (families do not share draws)."""
    tag = sum(ord(ch) * 31**i for i, ch in enumerate(family)) % 2**32
    return np.random.default_rng([tag, int(seed)])


def _check_positive(**values: float) -> None:
    for name, value in values.items():
        if not (math.isfinite(value) and value > 0.0):
            raise ValueError(f"{name} must be finite and > 0, got {value}")
