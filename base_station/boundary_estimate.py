"""The fleet's estimate of the boundary, fused from every car's crossings (the paper's
"estimation"; docs/estimation.md).

Each detected crossing is a point on the edge (`Crossing`): where the car was when it crossed,
world frame, with its direction and an uncertainty. The estimate is a curve through them, a
principal curve in the sense of Hastie and Stuetzle: each point's parameter is its projection
on the last estimate, and the next estimate is the penalised spline through the points at those
parameters (`base_station.curve_fit`). Nothing about the shape is assumed: not convexity, not a
centre it is star-shaped about, not that the fleet has gone round.

- **Seed.** With no estimate yet, the car with the most crossings gives one: its first crossings
  in the order it made them, at their cumulative distance, as long as they follow on from each
  other (no jump over `straight_reach_m`), for about `SEED_REACHES` × `reach_m`.
- **Growth.** An open estimate grows at either end by the points that lie beyond it within
  `reach_m`, or within `straight_reach_m` close to the end's tangent line; it closes
  when its ends come within `reach_m` of each other heading the same way round.
- **Robustness.** A point farther from the curve than `outlier_k` robust deviations (a scaled
  median absolute deviation of the normal distances) and than `outlier_min_m` gets no weight:
  a false crossing does not pull the curve.
- **Chatter.** Two crossings of one car within `chatter_s` are a flip and a flip back at a
  strip's far border, where the car poked onto the asphalt: neither counts.
- **Overshoot.** A crossing is detected after the car has passed the edge; the agent dates it
  back by the expected delay, and what is left shows as an offset of every point towards the
  side it crossed into. The fit takes it out (one number for the fleet, `side_offset_m`).
- **Forgetting.** A point's weight decays as exp(−age / `forget_s`), so a moving boundary is
  followed (`forget_s` = ∞ keeps every point equally).
- **Agreement.** A closed estimate is handed out as closed once, and while, the newest
  crossings (`agree_s`) lie on it and where older ones of their stretch do, within
  `agree_m`: a drifting edge's first lap closes on crossings made where the edge was a lap
  ago, and a stale map is no map.
- **Drift.** With `track_drift`, the edge's rigid drift is fitted from how crossings of one
  stretch made at different times disagree, and every crossing is carried to the present with
  it before the fit (`base_station.boundary_drift`); a closed estimate is handed out as closed
  only once the crossings show the drift as it is.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from base_station import curve_fit
from base_station.boundary_drift import Drift, drift_step
from base_station.curve_fit import Domain, SplineCurve
from base_station.estimate_agreement import newest_agree
from base_station.estimate_line import Polyline
from scenario.estimator_settings import EstimatorSettings

GROWTH_ROUNDS = 60
"""Most refits in an update from scratch, or one asked to settle (each may grow the curve by
`reach_m` at each end)."""
LIVE_ROUNDS = 3
"""Most refits in an update that starts from the last estimate: growth goes on at the next
(once a second, faster than any car drives), and an estimate that cannot settle — a lost car
strewing crossings — costs 3 fits an update, not 60."""
ROBUST_SCALE = 1.4826
"""Median absolute deviation → standard deviation, for normal residuals."""
SEED_REACHES = 3.0
"""A seed is at most this many `reach_m` long: shorter than any estimate that closes."""
BAND_SIGMAS = 2.0
"""The band is this many standard deviations of the curve wide on each side."""


@dataclass(frozen=True)
class Crossing:
    """A crossing as a point of the boundary [s, m; world frame]."""

    t_s: float
    x_m: float
    y_m: float
    car_id: int
    side: int
    """Side the car crossed into: +1 teal, −1 black."""
    sigma_m: float
    """Standard deviation of the point's position [m]."""


@dataclass(frozen=True)
class CurveEstimate:
    """The estimate at one time: samples of the curve along it, world frame."""

    t_s: float
    x_m: np.ndarray
    y_m: np.ndarray
    band_m: np.ndarray
    """Half-width of the uncertainty band across the curve at each sample [m]."""
    covered: np.ndarray
    """Samples with a used crossing within `cover_m` along the curve."""
    closed: bool
    points_used: int
    side_offset_m: float
    """Mean distance of the crossings past the edge, into the side each crossed into [m]."""

    @property
    def length_m(self) -> float:
        xy = np.column_stack([self.x_m, self.y_m])
        if self.closed:
            xy = np.vstack([xy, xy[:1]])
        return float(np.sum(np.linalg.norm(np.diff(xy, axis=0), axis=1)))

    def nearest(self, x_m, y_m) -> tuple[np.ndarray, np.ndarray]:
        """Distance from each point to the estimate [m], and the nearest sample's index."""
        xy = np.column_stack([np.ravel(x_m), np.ravel(y_m)])
        line = Polyline(np.column_stack([self.x_m, self.y_m]), self.closed)
        at = line.project(xy)
        return at.distance_m, at.vertex


@dataclass
class _Points:
    t_s: list = field(default_factory=list)
    xy_m: list = field(default_factory=list)
    car_id: list = field(default_factory=list)
    side: list = field(default_factory=list)
    sigma_m: list = field(default_factory=list)

    def add(self, c: Crossing, keep: int) -> None:
        self.t_s.append(c.t_s)
        self.xy_m.append((c.x_m, c.y_m))
        self.car_id.append(c.car_id)
        self.side.append(c.side)
        self.sigma_m.append(c.sigma_m)
        if len(self.t_s) > keep:
            for column in (self.t_s, self.xy_m, self.car_id, self.side, self.sigma_m):
                del column[: len(column) - keep]

    def __len__(self) -> int:
        return len(self.t_s)


class BoundaryEstimator:
    """Crossings in, estimates out (`add`, then `update` whenever an estimate is wanted)."""

    def __init__(self, settings: EstimatorSettings | None = None):
        self.settings = settings or EstimatorSettings()
        self._points = _Points()
        self._line: Polyline | None = None
        """The last estimate's samples, which the next one's parameters are measured along."""
        self.last: CurveEstimate | None = None
        self.drift: Drift | None = None
        """The edge's fitted drift (`track_drift`), from the first closed estimate on."""
        self._awaiting_agreement = False
        """The estimate has closed, and is handed out as open until newer crossings of a
        stretch agree with older ones there: a drifting edge's first lap closes beside
        crossings made where the edge was a lap ago."""
        self._drift_steady = False
        """(`track_drift`) The crossings have shown the drift as it is (an update found no
        step to take), and it has not moved since: until then a closed estimate is handed out
        as open. A lone car's first lap closes on crossings made where a drifting edge was 20–30 s
        before; only a stretch crossed again shows whether it moved."""

    @property
    def has_closed(self) -> bool:
        """Whether the fitted curve has closed (the estimate handed out may still be open
        until the crossings agree with it)."""
        return self._line is not None and self._line.closed

    @property
    def n_points(self) -> int:
        return len(self._points)

    def add(self, crossing: Crossing) -> None:
        if not (math.isfinite(crossing.x_m) and math.isfinite(crossing.y_m)):
            raise ValueError("a crossing's position must be finite")
        self._points.add(crossing, self.settings.max_points)

    def update(self, now_s: float, settle: bool = False) -> CurveEstimate | None:
        """Refit to every crossing so far; None until a seed has `min_points` crossings.
        From the last estimate at most `LIVE_ROUNDS` refits, unless `settle`."""
        st = self.settings
        pts = self._points
        if len(pts) < st.min_points:
            return None
        t_s = np.asarray(pts.t_s)
        xy = np.asarray(pts.xy_m, dtype=float)
        line = self._line
        if self.drift is not None and self.drift.moving:
            xy = self.drift.carry(xy, t_s, now_s)
            line = Polyline(self.drift.carry(line.xy, self.last.t_s, now_s), line.closed)
        side = np.asarray(pts.side, dtype=float)
        sigma = np.maximum(np.asarray(pts.sigma_m, dtype=float), st.sigma_floor_m)
        base_w = 1.0 / sigma**2
        forgetting = math.isfinite(st.forget_s)
        if forgetting:
            base_w = base_w * np.exp(-np.maximum(now_s - t_s, 0.0) / st.forget_s)
        if line is None:
            line = _seed(st, t_s, xy, np.asarray(pts.car_id))
            if line is None:
                return None
        car_id = np.asarray(pts.car_id)
        neighbours = _same_car_neighbours(st, t_s, xy, car_id)
        base_w = base_w * ~_chattering(st, t_s, car_id)
        offset_m = 0.0
        taken = np.zeros(len(xy), dtype=bool)
        rounds = GROWTH_ROUNDS if settle or self._line is None else LIVE_ROUNDS
        fitted = None
        for round_ in range(rounds):
            at = line.project(xy)
            moved = xy - offset_m * side[:, None] * at.normal
            across_m = at.normal_m - offset_m * side
            inside = at.inside(st.reach_m, st.straight_reach_m)
            # A car's next crossing after one the estimate holds lies on along the edge,
            # however the edge turned in between.
            for link in neighbours:
                inside |= (at.beyond_m > 0) & (link >= 0) & taken[np.maximum(link, 0)]
            # Beyond an end a point's distance from the end's tangent is no residual. A
            # forgetting fit takes every point in its first round: the last estimate lags a
            # moving edge, and judged against it the newest crossings would all be outliers.
            if forgetting and round_ == 0:
                judged = np.ones_like(across_m)
            else:
                judged = _robust(across_m, inside & (at.beyond_m == 0), st)
            w = base_w * inside * np.where(at.beyond_m > 0, 1.0, judged)
            if np.count_nonzero(w) < st.min_points:
                return self.last
            taken = w > 0
            domain = _domain(line, at.s_m, taken)
            curve = curve_fit.fit(domain, st.knot_m, st.smoothing_m, at.s_m, moved, w)
            offset_m += _side_offset(curve, at.s_m, moved, side, w)
            grown = Polyline.of(curve, st.sample_m)
            if not grown.closed:
                grown = _closed_if_round(grown, st)
                self._awaiting_agreement |= grown.closed
            if grown.length_m > st.max_length_m or (
                grown.closed and grown.length_m < st.min_closed_m
            ):
                break  # the last estimate stands (a closed fit can collapse to a point)
            fitted, fitted_w = curve, w
            settled = (
                round_ > 0
                and grown.closed == line.closed
                and abs(grown.length_m - line.length_m) < st.sample_m
            )
            line = grown
            if settled:
                break
        if fitted is None:
            return self.last
        self._line = line
        used = fitted_w > 0
        at = line.project(xy)
        held = line.closed and self._holds(line, at, now_s, t_s, xy, side, offset_m, base_w)
        self.last = _estimate(now_s, fitted, line, at.s_m[used], used, offset_m, st, held)
        return self.last

    def _holds(self, line: Polyline, at, now_s, t_s, xy, side, offset_m, base_w) -> bool:
        """Whether the closed `line` is handed out as closed (`estimate_agreement`), after
        the drift's step (`track_drift`); `at`: every crossing's projection on it."""
        st = self.settings
        across_m = at.normal_m - offset_m * side
        age_s = now_s - t_s
        counted = base_w > 0
        if st.track_drift:
            if self.drift is None:
                centre = line.xy.mean(axis=0)
                self.drift = Drift(pivot_m=(float(centre[0]), float(centre[1])), t_ref_s=now_s)
            near = counted & (np.abs(across_m) <= st.reach_m) & (age_s <= st.drift_horizon_s)
            self.drift, moved = drift_step(
                self.drift,
                xy[near],
                t_s[near],
                now_s,
                at.s_m[near],
                at.normal[near],
                across_m[near],
                st.cover_m,
            )
            if moved is not None:
                self._drift_steady = not moved
        agree = newest_agree(st, at.s_m, across_m, age_s, counted)
        if agree:
            self._awaiting_agreement = False
        if agree is False or self._awaiting_agreement:
            return False
        return self._drift_steady or not st.track_drift


def _same_car_neighbours(st: EstimatorSettings, t_s, xy, car_id) -> tuple[np.ndarray, ...]:
    """Each point's crossing before and after it by the same car, when that follows within
    `straight_reach_m` (index, else −1)."""
    before = np.full(len(t_s), -1)
    after = np.full(len(t_s), -1)
    for car in np.unique(car_id):
        mine = np.flatnonzero(car_id == car)
        mine = mine[np.argsort(t_s[mine], kind="stable")]
        close = np.linalg.norm(np.diff(xy[mine], axis=0), axis=1) <= st.straight_reach_m
        before[mine[1:][close]] = mine[:-1][close]
        after[mine[:-1][close]] = mine[1:][close]
    return before, after


def _chattering(st: EstimatorSettings, t_s, car_id) -> np.ndarray:
    """Crossings within `chatter_s` of the same car's previous or next one."""
    out = np.zeros(len(t_s), dtype=bool)
    for car in np.unique(car_id):
        mine = np.flatnonzero(car_id == car)
        mine = mine[np.argsort(t_s[mine], kind="stable")]
        quick = np.diff(t_s[mine]) < st.chatter_s
        out[mine[1:][quick]] = True
        out[mine[:-1][quick]] = True
    return out


def _robust(across_m: np.ndarray, inside: np.ndarray, st: EstimatorSettings) -> np.ndarray:
    """Weight 1 for points within `outlier_k` robust deviations of the curve, else 0."""
    r = across_m[inside]
    if r.size == 0:
        return np.zeros_like(across_m)
    scale = max(ROBUST_SCALE * float(np.median(np.abs(r - np.median(r)))), st.sigma_floor_m)
    return (np.abs(across_m) <= max(st.outlier_k * scale, st.outlier_min_m)).astype(float)


def _side_offset(curve: SplineCurve, s_m, xy, side, w) -> float:
    """The weighted mean of each point's distance from the curve towards the side it crossed
    into, as signed along the normal: one number the fleet's crossings share [m]."""
    normal = _left(curve.tangent(s_m))
    r = np.einsum("nd,nd->n", xy - curve.evaluate(s_m), normal)
    # Into teal is one way across the curve at every point; which way is what the data says.
    total = float(np.sum(w))
    if total <= 0:
        return 0.0
    return float(np.sum(w * r * side) / total)


def _left(t: np.ndarray) -> np.ndarray:
    return np.column_stack([-t[:, 1], t[:, 0]])


def _domain(line: Polyline, s_m: np.ndarray, taken: np.ndarray) -> Domain:
    if line.closed:
        return Domain(0.0, line.length_m, True)
    s = s_m[taken]
    return Domain(min(0.0, float(s.min())), max(line.length_m, float(s.max())), False)


def _closed_if_round(line: Polyline, st: EstimatorSettings) -> Polyline:
    """An open estimate that has come round: its end within `reach_m` of its first stretch,
    heading the same way. The part before the sample nearest the end is cut (in one round
    each end grows by up to `reach_m`, so they may have passed each other by twice that)
    and the rest closes."""
    if line.length_m < max(st.min_closed_m, 4.0 * st.reach_m):
        return line
    first = np.flatnonzero(line.s_m <= 2.0 * st.reach_m)
    d = np.linalg.norm(line.xy[first] - line.xy[-1], axis=1)
    j = int(first[np.argmin(d)])
    if d.min() > st.reach_m or j + 1 >= len(line.xy) - 2:
        return line
    t_end = line.xy[-1] - line.xy[-2]
    t_there = line.xy[j + 1] - line.xy[j]
    if float(np.dot(t_end, t_there)) <= 0:
        return line
    return Polyline(line.xy[j:], closed=True)


def _estimate(now_s, curve, line, s_used, used, offset_m, st, closed) -> CurveEstimate:
    return CurveEstimate(
        t_s=float(now_s),
        x_m=line.xy[:, 0].copy(),
        y_m=line.xy[:, 1].copy(),
        band_m=BAND_SIGMAS * curve.std_m(line.param_m),
        covered=_covered(line, s_used, st.cover_m),
        closed=closed,
        points_used=int(np.count_nonzero(used)),
        side_offset_m=float(offset_m),
    )


def _covered(line: Polyline, s_used: np.ndarray, cover_m: float) -> np.ndarray:
    """Samples of the line within cover_m (along it) of a used point's foot."""
    if s_used.size == 0:
        return np.zeros(len(line.s_m), dtype=bool)
    feet = np.sort(s_used)
    if line.closed:
        feet = np.concatenate([feet - line.length_m, feet, feet + line.length_m])
    pos = np.clip(np.searchsorted(feet, line.s_m), 1, len(feet) - 1)
    d = np.minimum(np.abs(line.s_m - feet[pos - 1]), np.abs(feet[pos] - line.s_m))
    if len(feet) == 1:
        d = np.abs(line.s_m - feet[0])
    return d <= cover_m


def _seed(st: EstimatorSettings, t_s, xy, car_id) -> Polyline | None:
    """The first crossings of the car with the most, in order, while they follow on."""
    cars, counts = np.unique(car_id, return_counts=True)
    for car in cars[np.argsort(-counts, kind="stable")]:
        mine = np.flatnonzero(car_id == car)
        mine = mine[np.argsort(t_s[mine], kind="stable")]
        path = xy[mine]
        steps = np.linalg.norm(np.diff(path, axis=0), axis=1)
        travelled = np.concatenate([[0.0], np.cumsum(steps)])
        # Up to the first jump; as long as SEED_REACHES × reach_m or min_points crossings,
        # whichever is more, and shorter than any estimate that closes.
        jump = np.flatnonzero(steps > st.straight_reach_m)
        end = int(jump[0]) + 1 if jump.size else len(path)
        long_enough = np.flatnonzero(travelled > SEED_REACHES * st.reach_m)
        if long_enough.size:
            end = min(end, max(int(long_enough[0]), st.min_points))
        end = min(end, int(np.count_nonzero(travelled < st.min_closed_m)))
        if end >= st.min_points:
            return Polyline(path[:end], closed=False)
    return None
