"""Coming back to the fleet's boundary estimate (the paper's future work: bring an errant car
"to the last known position of the boundary or to the average position of the rest of the
team"; docs/estimation.md).

A car that loses the boundary heads for the nearest boundary point it knows
(`vehicle_agent.recovery`). Its own are the camera's poses of it at its last crossings
(`vehicle_agent.seen_boundary`), which lie where it last crossed, not where it is now. The
fleet's estimate covers the whole boundary: once the car is lost, the estimate's sample
nearest the car's camera pose becomes the point it homes on, with the estimate's direction
there. And a crossing that would end the recovery where the camera puts the car far from the
estimate (grey asphalt reads close to B, and noise flips it) is taken for none: the search
goes on. A closed estimate is taken counter-clockwise, teal (its inside) on the left: the
sense eqs. 1–6 track in. A car tracking clockwise runs in the mirror image of the world
(`vehicle_agent.sense`) and takes the estimate mirrored (`mirrored`), counter-clockwise there
too.
"""

from __future__ import annotations

import math

import numpy as np

from scenario.closed_curve import signed_area_m2
from vehicle_agent import acquisition, recovery
from vehicle_agent.estimate_kernels import inside_closed, nearest_samples

INNER_M = 0.12
"""A tracking car that believes black this far inside the estimate is on the inner asphalt:
the teal strip is 5 cm wide, the sensor a few cm from the camera's point [m]."""
LEAD_M = 0.15
"""Turned back from the inner asphalt, a car heads for the estimate this far ahead of its
nearest point (as the recovery's homing does, `recovery_lead_m`) [m]."""
MAP_LEAD_M = 0.05
"""A tracking car bending with the estimate takes its curvature about this far ahead of the
sample nearest its camera pose: the frame's latency (33 ms, 1 cm at 0.3 m/s) and the sensor's
place ahead of the camera's point [m]."""
MAP_HALF_M = 0.05
"""... averaged over this far either side of that point [m]."""
SUSPECT_M = 0.15
"""A recovery's crossing where the camera puts the car farther than this from the estimate
is none: the sensor sits within the tape's 5 cm strips of the edge at a true one, the camera
within a centimetre, the estimate within a few [m]."""


MIN_STEP_M = 1e-4
"""A sample closer than this to the one before it adds nothing [m] (the base station's are 1 cm
apart)."""


class FleetBoundary:
    """The fleet's estimate as an agent holds it: samples along the curve, world frame."""

    def __init__(self, x_m, y_m, closed: bool):
        xy = np.column_stack([np.asarray(x_m, float), np.asarray(y_m, float)])
        if len(xy) < 2 or not np.all(np.isfinite(xy)):
            raise ValueError("a boundary estimate needs two finite samples or more")
        if closed and signed_area_m2(xy) < 0.0:
            xy = xy[::-1]  # counter-clockwise: teal, the inside, on the left
        # Samples heaped at one place say nothing of the curve's direction, and a median step
        # of (nearly) zero would make every window (nearly) infinitely long.
        step = np.hypot(*np.diff(xy, axis=0).T)
        self.xy = xy[np.concatenate([[True], step >= MIN_STEP_M])]
        if len(self.xy) < (3 if closed else 2):
            raise ValueError("a boundary estimate needs two distinct samples or more")
        self.closed = bool(closed)
        self.curvature_1_m = _curvature_1_m(self.xy, self.closed)
        """Signed curvature at each sample, positive to the left of the samples' direction
        (toward the teal side) [1/m]."""
        self._step_m = float(np.median(np.hypot(*np.diff(self.xy, axis=0).T)))
        self._n = len(self.xy)
        # Prefix sums of the curvature, three periods of a closed curve, for window means.
        tiled = np.tile(self.curvature_1_m, 3) if self.closed else self.curvature_1_m
        self._curvature_sums = np.concatenate([[0.0], np.cumsum(tiled)])
        self._mirror: FleetBoundary | None = None

    def nearest_of(self, x_m: np.ndarray, y_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """For each point: the nearest sample's index and its distance [m]. Point by point,
        so a point's answer does not depend on the others asked with it."""
        x = np.ascontiguousarray(x_m, dtype=np.float64)
        y = np.ascontiguousarray(y_m, dtype=np.float64)
        return nearest_samples(x, y, self.xy)

    def curvature_at(self, j: np.ndarray, lead_m: float, half_m: float) -> np.ndarray:
        """Mean curvature over ±half_m about the point lead_m ahead of each sample j (an open
        estimate's window cut at its ends) [1/m]."""
        lo = j + int(round((lead_m - half_m) / self._step_m))
        hi = j + int(round((lead_m + half_m) / self._step_m))
        if self.closed:
            lo, hi = lo % self._n + self._n, hi % self._n + self._n
            hi = np.where(hi < lo, hi + self._n, hi)
        else:
            lo, hi = np.clip(lo, 0, self._n - 1), np.clip(hi, 0, self._n - 1)
        return (self._curvature_sums[hi + 1] - self._curvature_sums[lo]) / (hi - lo + 1)

    def mirrored(self) -> FleetBoundary:
        """The estimate reflected in the x axis, as a car tracking clockwise sees the world
        (`vehicle_agent.sense`), its samples' order reversed so that it keeps teal on the
        left (made once)."""
        if self._mirror is None:
            self._mirror = FleetBoundary(self.xy[::-1, 0], -self.xy[::-1, 1], self.closed)
        return self._mirror

    def inside_of(self, x_m: np.ndarray, y_m: np.ndarray) -> np.ndarray:
        """How far each point lies inside the closed estimate (negative outside; NaN for an
        open one) [m]. Teal is the inside of the tape, so a point well inside is on the teal
        side of the edge whatever the sensor reads there."""
        if not self.closed:
            return np.full(len(x_m), math.nan)
        x = np.ascontiguousarray(x_m, dtype=np.float64)
        y = np.ascontiguousarray(y_m, dtype=np.float64)
        _, distance = nearest_samples(x, y, self.xy)
        return np.where(inside_closed(x, y, self.xy), distance, -distance)

    def nearest(self, x_m: float, y_m: float) -> tuple[float, float, float, float]:
        """The sample nearest (x_m, y_m): its position [m], the estimate's direction there
        [rad] and its distance [m]."""
        index, distances = self.nearest_of(np.array([x_m]), np.array([y_m]))
        j, distance = int(index[0]), float(distances[0])
        n = self._n
        if self.closed:
            ahead, behind = self.xy[(j + 1) % n], self.xy[(j - 1) % n]
        else:
            ahead, behind = self.xy[min(j + 1, n - 1)], self.xy[max(j - 1, 0)]
        direction = math.atan2(ahead[1] - behind[1], ahead[0] - behind[0])
        return float(self.xy[j, 0]), float(self.xy[j, 1]), direction, distance


def _curvature_1_m(xy: np.ndarray, closed: bool) -> np.ndarray:
    """Signed curvature at each sample of a polyline: the turn of its direction over the
    arc length between the neighbouring samples [1/m]."""
    if closed:
        ahead, behind = np.roll(xy, -1, axis=0), np.roll(xy, 1, axis=0)
    else:
        ahead = np.vstack([xy[1:], xy[-1:]])
        behind = np.vstack([xy[:1], xy[:-1]])
    d_in, d_out = xy - behind, ahead - xy
    turn = np.arctan2(
        d_in[:, 0] * d_out[:, 1] - d_in[:, 1] * d_out[:, 0],
        d_in[:, 0] * d_out[:, 0] + d_in[:, 1] * d_out[:, 1],
    )
    length = 0.5 * (np.hypot(*d_in.T) + np.hypot(*d_out.T))
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(length > 0, turn / length, 0.0)


def home_on(state, boundary: FleetBoundary) -> bool:
    """Point a car that has just lost the boundary (state record) at the estimate's sample
    nearest its camera pose; False without a camera pose. The car's own point may be the
    camera's pose at a false crossing on the asphalt: the estimate is every car's crossings."""
    x, y = float(state["camera_x_m"]), float(state["camera_y_m"])
    if not (math.isfinite(x) and math.isfinite(y)):
        return False
    bx, by, direction, _ = boundary.nearest(x, y)
    state["boundary_x_m"] = bx
    state["boundary_y_m"] = by
    state["home_direction_rad"] = direction
    state["homing"] = True
    return True


def take_edge_from(state, boundary: FleetBoundary, speed_mps: float) -> bool:
    """A car set down off the tape (state record) whose camera pose lies farther than
    `SUSPECT_M` from the estimate: it takes the edge as a lost car comes back to it, heading
    for the estimate's nearest point along the estimate's direction there (`home_on`), not by
    searching for the tape round where it stands (`vehicle_agent.acquisition`); its first
    crossing ends the recovery, unless the camera puts it far from the estimate. Not a lost
    event. False, with nothing changed, near the estimate or without a camera pose."""
    if not far_from(state, boundary, SUSPECT_M):
        return False
    state["speed_mps"] = min(float(state["speed_mps"]), speed_mps)  # the search's is faster
    state["mode"] = recovery.RECOVERING
    state["acq_phase"] = acquisition.OVER
    state["acq_give_up_m"] = math.inf
    state["search_turned_rad"] = 0.0
    state["search_circles"] = 0.0
    recovery.drop_steering(state)
    return home_on(state, boundary)


def far_from(state, boundary: FleetBoundary, suspect_m: float) -> bool:
    """Whether the car's camera pose lies farther than suspect_m from the estimate (False
    without a pose)."""
    x, y = float(state["camera_x_m"]), float(state["camera_y_m"])
    if not (math.isfinite(x) and math.isfinite(y)):
        return False
    return boundary.nearest(x, y)[3] > suspect_m


def turn_back_heading_rad(state, boundary: FleetBoundary, pose_heading_rad: float) -> float:
    """The heading, in the car's path frame (whose heading now is pose_heading_rad), toward
    the estimate `LEAD_M` ahead of the point nearest the car's camera pose [rad]."""
    x, y = float(state["camera_x_m"]), float(state["camera_y_m"])
    bx, by, direction, _ = boundary.nearest(x, y)
    tx, ty = bx + LEAD_M * math.cos(direction), by + LEAD_M * math.sin(direction)
    bearing = math.atan2(ty - y, tx - x)
    turn = math.remainder(bearing - float(state["camera_heading_rad"]), 2.0 * math.pi)
    return pose_heading_rad + turn


def reject_recovery_crossing(state) -> None:
    """As `vehicle_agent.recovery.reject`: the crossing that put the car on probation was
    none; the recovery goes on where it was."""
    state["mode"] = 1  # recovery.RECOVERING
    state["probation_until_s"] = math.nan
    state["pending_fix_t_s"] = math.nan
    state["step_left_rad"] = 0.0
    state["hold_until_m"] = -math.inf
