"""Per-car tracking metrics computed from the true trajectory (DESIGN.md §5).

Definitions (docs/metrics.md repeats them):
- cross-track error: the signed distance of the sensor from the black/teal edge;
- on_tape_fraction: share of samples with the sensor over either strip;
- progress: arc length advanced along the boundary, counted over the steps that begin and end
  within `PROGRESS_BAND_M` of the edge (farther out the nearest point of the edge jumps across
  the shape, and would count laps the car never drove): the net advance over each stretch of
  such steps, in whichever sense the car went round, summed;
- progress_efficiency: that progress ÷ the whole distance driven;
- laps: whole turns of that progress;
- false_crossings: detected crossings that no true crossing explains (see `match_crossings`);
- convoy gaps: arc length along the edge between consecutive cars of the convoy order
  (`convoy_gaps`), and the smallest straight-line distance between any two cars.
"""

import numpy as np

from sim_world.boundary_motion import STILL, BoundaryMotion
from sim_world.sensor import AdcLevels, footprint_level
from sim_world.surface import TapeSurface

MATCH_WINDOW_S = 0.3
PROGRESS_BAND_M = 0.10
"""Progress along the boundary counts only while the car is this close to the edge [m]."""


def true_side(level, threshold_b) -> np.ndarray:
    """The side the noise-free reading is on: +1 teal (above B), −1 black or asphalt."""
    return np.where(np.asarray(level) > threshold_b, 1, -1)


def match_crossings(detected_side, crossed, truth_side, window_samples: int) -> np.ndarray:
    """Mask of detected crossings that a true crossing explains.

    A detected crossing at sample k to side σ is explained by a true flip to σ at a sample j
    with k − window ≤ j ≤ k that no earlier detection used; a detection while the truth is
    still on σ since such a flip also counts (one flip explains one detection).
    """
    detected = np.flatnonzero(crossed)
    flips = np.flatnonzero(np.diff(truth_side) != 0) + 1
    used = np.zeros(len(flips), bool)
    explained = np.zeros(len(crossed), bool)
    for k in detected:
        lo = np.searchsorted(flips, k - window_samples)
        hi = np.searchsorted(flips, k, side="right")
        for i in range(hi - 1, lo - 1, -1):
            if not used[i] and truth_side[flips[i]] == detected_side[k]:
                used[i] = True
                explained[k] = True
                break
    return explained


def car_metrics(
    x_m,
    y_m,
    side,
    crossed,
    surface: TapeSurface,
    levels: AdcLevels,
    footprint_radius_m: float,
    threshold_b: float,
    dt_s: float,
    with_arc: bool = False,
    t_s=None,
    motion: BoundaryMotion = STILL,
):
    """Metrics of one car from its per-sample true positions and the agent's decisions; with
    `with_arc`, also the arc position of the nearest edge point at each sample [m]. A drifting
    tape (`motion`) is measured where it lay at each sample's time `t_s` [s]."""
    xy = np.stack([np.asarray(x_m), np.asarray(y_m)], axis=-1)
    signed, arc = surface.locate(xy if motion.still else motion.to_boundary(xy, t_s))
    driven = float(np.sum(np.hypot(np.diff(xy[:, 0]), np.diff(xy[:, 1]))))
    length = surface.curve.length_m
    d_arc = (np.diff(arc) + 0.5 * length) % length - 0.5 * length
    progress = _progress_m(d_arc, np.abs(signed) <= PROGRESS_BAND_M)
    level = footprint_level(
        signed, footprint_radius_m, surface.black_width_m, surface.teal_width_m, levels
    )
    truth = true_side(level, threshold_b)
    crossed = np.asarray(crossed, bool)
    explained = match_crossings(
        np.asarray(side), crossed, truth, max(1, round(MATCH_WINDOW_S / dt_s))
    )
    on_tape = surface.on_tape(signed)
    metrics = {
        "rms_cross_track_m": float(np.sqrt(np.mean(signed**2))),
        "max_cross_track_m": float(np.max(np.abs(signed))),
        "on_tape_fraction": float(np.mean(on_tape)),
        "progress_efficiency": progress / driven if driven > 0 else 0.0,
        "progress_m": progress,
        "distance_driven_m": driven,
        "laps": int(max(0.0, progress) // length),
        "crossings_detected": int(crossed.sum()),
        "false_crossings": int((crossed & ~explained).sum()),
        "true_crossings": int(np.count_nonzero(np.diff(truth))),
    }
    return (metrics, arc) if with_arc else metrics


def _progress_m(d_arc_m: np.ndarray, near: np.ndarray) -> float:
    """Arc length advanced over the steps that begin and end near the edge: over each
    stretch of such steps the net advance, in whichever sense the car went round, summed. A
    car may track clockwise, and may change its sense off the edge (vehicle_agent/sense.py)
    [m]."""
    counted = near[1:] & near[:-1]
    stretch = np.cumsum(~counted)
    per_stretch = np.bincount(stretch[counted], weights=d_arc_m[counted])
    return float(np.sum(np.abs(per_stretch)))


def convoy_gaps(arc_m, length_m: float) -> np.ndarray:
    """Gaps along the boundary between consecutive cars of a convoy [m], from the true arc
    positions `arc_m` of shape (steps, cars), cars in the convoy's order (front first).

    The gap of a pair is the arc length from the car behind forward to the car ahead, wrapped
    into [−L/2, L/2): negative when the car behind has got ahead.
    """
    arc = np.asarray(arc_m, dtype=float)
    ahead, behind = arc[:, :-1], arc[:, 1:]
    return (ahead - behind + 0.5 * length_m) % length_m - 0.5 * length_m


def gaps_across_absent(gaps_m, present, order, band_m: tuple[float, float]) -> dict:
    """The gaps the convoy law keeps while cars are away: per pair "<ahead>_<behind>" of cars
    that are not neighbours in `order`, the statistics of the gap from the car behind to the
    car ahead (the sum of the consecutive gaps between them) over the steps at which both
    had an agent and every car between them had none — the law then closes the car behind up
    on the car before the missing ones (docs/convoy.md, §4). `gaps_m` is `convoy_gaps`' output
    (steps, cars − 1), `present` (steps, cars) whether each car had an agent, both in the
    convoy's order; pairs with no such step are left out."""
    out = {}
    n = len(order)
    for i in range(n):
        for j in range(i + 2, n):
            steps = present[:, i] & present[:, j] & ~present[:, i + 1 : j].any(axis=1)
            if steps.any():
                stats = gap_statistics(gaps_m[steps, i:j].sum(axis=1), band_m)
                out[f"{order[i]}_{order[j]}"] = {**stats, "steps": int(steps.sum())}
    return out


def without_agent(t_s, car_ids, presence_events) -> np.ndarray:
    """Steps at which each car had no agent (steps, cars): from a ``car/<id>`` "left" event's
    simulated time up to the next "joined" one; the world's ``presence_events`` (a car that
    left stands where it stopped, an obstacle on the track). "out of reach" and "back in
    reach" (the world's own stall cut it off) count as neither."""
    t = np.asarray(t_s, dtype=float)
    mask = np.zeros((t.size, len(car_ids)), dtype=bool)
    column = {str(int(c)): i for i, c in enumerate(car_ids)}
    events = sorted(presence_events, key=lambda e: (e["sim_time_s"], e["event"] == "joined"))
    left_at: dict[int, float] = {}
    for event in events:
        i = column.get(str(event["part"]).removeprefix("car/"))
        if i is None:
            continue
        if event["event"] == "left":
            left_at.setdefault(i, float(event["sim_time_s"]))
        elif event["event"] == "joined" and i in left_at:
            mask[:, i] |= (t >= left_at.pop(i)) & (t < float(event["sim_time_s"]))
    for i, since in left_at.items():
        mask[:, i] |= t >= since
    return mask


def min_distance(x_m, y_m) -> float:
    """The smallest straight-line distance between any two cars over a run [m], from
    positions of shape (steps, cars)."""
    x, y = np.asarray(x_m, dtype=float), np.asarray(y_m, dtype=float)
    n = x.shape[1]
    if n < 2:
        return float("nan")
    i, j = np.triu_indices(n, k=1)
    best = np.inf
    for start in range(0, x.shape[0], 4096):
        xs, ys = x[start : start + 4096], y[start : start + 4096]
        best = min(best, float(np.min(np.hypot(xs[:, i] - xs[:, j], ys[:, i] - ys[:, j]))))
    return best


def gap_statistics(gaps_m, band_m: tuple[float, float]) -> dict:
    """Mean, std, min, max of one pair's gaps [m], and the fraction of steps inside the band."""
    g = np.asarray(gaps_m, dtype=float)
    lo, hi = band_m
    return {
        "mean_m": float(np.mean(g)),
        "std_m": float(np.std(g)),
        "min_m": float(np.min(g)),
        "max_m": float(np.max(g)),
        "in_band_fraction": float(np.mean((g >= lo) & (g <= hi))),
    }
