"""The distance D between two cars of a convoy, along the path they drive (eq. 7's D).

No model of the boundary is needed: the cars drive along it. A car's **progress** is the length
of the path it has driven, from its own overhead-camera positions (`Odometer`; `progress_m` of
its PeerState). A car's **trail** is what it reported — positions with the progress at each —
kept as points at least `spacing_m` apart and back `length_m` from its newest report (`Trail`).
The gap from a point behind the car (its follower) to the car is its progress at its newest
report minus its progress where its trail passes nearest that point: how far the follower has
still to drive to be where the car is (`Trail.gap_from`). A point that is not on the trail —
off to the side, or past the car — is not behind it: its gap is inf.

Only differences of one car's progress over the last metre or so enter, so the car's odometry
never drifts into the gap, whatever the shape of the boundary.
"""

import math


class Odometer:
    """A car's progress along its path [m] from its overhead-camera positions.

    The path is the polyline through positions at least `spacing_m` apart, plus the straight
    piece from its last point to the newest position. Spacing the points keeps the camera's
    noise (σ per axis) from adding length: it lengthens each piece by about σ²/spacing (0.4 %
    at σ = 3 mm, 5 cm). A car standing still keeps its progress, within the camera's noise.
    """

    def __init__(self, spacing_m: float):
        if not (math.isfinite(spacing_m) and spacing_m > 0):
            raise ValueError(f"spacing_m: expected a finite number > 0, got {spacing_m!r}")
        self.spacing_m = spacing_m
        self.anchor_x_m = math.nan
        self.anchor_y_m = math.nan
        self.anchor_progress_m = 0.0
        """Progress at the path's last point [m]."""
        self.progress_m = 0.0

    def update(self, x_m: float, y_m: float) -> float:
        """A new camera position [m; world frame]; returns the progress there [m]."""
        if not (math.isfinite(x_m) and math.isfinite(y_m)):
            return self.progress_m
        if not math.isfinite(self.anchor_x_m):
            self.anchor_x_m, self.anchor_y_m = x_m, y_m
        step_m = math.hypot(x_m - self.anchor_x_m, y_m - self.anchor_y_m)
        self.progress_m = self.anchor_progress_m + step_m
        if step_m >= self.spacing_m:
            self.anchor_x_m, self.anchor_y_m = x_m, y_m
            self.anchor_progress_m = self.progress_m
        return self.progress_m


class Trail:
    """One car's reported path: (x, y, progress) points, oldest first, ending at its newest
    report.

    Points before the newest are kept at least `spacing_m` apart; the oldest are dropped once
    the next oldest is more than `length_m` of progress behind the newest report.
    """

    def __init__(self, spacing_m: float, length_m: float):
        for name, value in (("spacing_m", spacing_m), ("length_m", length_m)):
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name}: expected a finite number > 0, got {value!r}")
        self.spacing_m = spacing_m
        self.length_m = length_m
        self.x_m: list[float] = []
        self.y_m: list[float] = []
        self.progress_m: list[float] = []
        self._newest_kept = False
        """Whether the newest report is also a kept point (else the next report replaces it)."""

    def __len__(self) -> int:
        return len(self.x_m)

    def clear(self):
        self.x_m.clear()
        self.y_m.clear()
        self.progress_m.clear()
        self._newest_kept = False

    def add(self, x_m: float, y_m: float, progress_m: float):
        """The car's newest report [m; world frame] and its progress there [m]."""
        xs, ys, ss = self.x_m, self.y_m, self.progress_m
        if xs and not self._newest_kept:
            xs.pop(), ys.pop(), ss.pop()
        self._newest_kept = not xs or math.hypot(x_m - xs[-1], y_m - ys[-1]) >= self.spacing_m
        xs.append(x_m)
        ys.append(y_m)
        ss.append(progress_m)
        while len(ss) > 2 and progress_m - ss[1] > self.length_m:
            del xs[0], ys[0], ss[0]

    def gap_from(self, x_m: float, y_m: float, reach_m: float) -> float:
        """D from the point (x_m, y_m) behind the car to the car's newest report [m].

        - On the trail (its nearest point between the trail's ends, at most `reach_m` off it):
          the car's progress at the newest report minus its progress at that nearest point.
        - Behind the trail's oldest point: the trail's length plus the straight distance to
          that point (the gap is at least that).
        - Not on the trail (further than `reach_m` from it, or ahead of the newest report: the
          point has passed the car): inf.
        - Fewer than two points: NaN (not known).
        """
        xs, ys, ss = self.x_m, self.y_m, self.progress_m
        n = len(xs)
        if n < 2:
            return math.nan
        # The nearest point lies on a piece next to the nearest vertex (pieces are short).
        nearest, nearest_d2 = 0, math.inf
        for i in range(n):
            dx, dy = x_m - xs[i], y_m - ys[i]
            d2 = dx * dx + dy * dy
            if d2 < nearest_d2:
                nearest, nearest_d2 = i, d2
        best_d2, best_k, best_u = math.inf, 0, 0.0
        for k in (nearest - 1, nearest):
            if not 0 <= k < n - 1:
                continue
            ex, ey = xs[k + 1] - xs[k], ys[k + 1] - ys[k]
            qx, qy = x_m - xs[k], y_m - ys[k]
            length2 = ex * ex + ey * ey
            u = (qx * ex + qy * ey) / length2 if length2 > 0 else 0.0
            u = min(max(u, 0.0), 1.0)
            dx, dy = qx - u * ex, qy - u * ey
            d2 = dx * dx + dy * dy
            if d2 < best_d2:
                best_d2, best_k, best_u = d2, k, u
        tip_s = ss[-1]
        if best_k == 0 and best_u <= 0.0:
            return (tip_s - ss[0]) + math.sqrt(best_d2)
        if best_d2 > reach_m * reach_m:
            return math.inf
        if best_k == n - 2 and best_u >= 1.0:
            # Nearest to the newest report: past it, if ahead along the trail's last piece.
            tip_x, tip_y = xs[-1], ys[-1]
            j = self._behind_tip()
            ahead = (x_m - tip_x) * (tip_x - xs[j]) + (y_m - tip_y) * (tip_y - ys[j])
            return math.inf if ahead > 0 else math.sqrt(best_d2)
        return tip_s - (ss[best_k] + best_u * (ss[best_k + 1] - ss[best_k]))

    def _behind_tip(self) -> int:
        """Index of the newest point at least half a spacing behind the newest report (its
        direction from a piece too short to be noise)."""
        xs, ys = self.x_m, self.y_m
        tip_x, tip_y = xs[-1], ys[-1]
        for j in range(len(xs) - 2, -1, -1):
            if math.hypot(tip_x - xs[j], tip_y - ys[j]) >= 0.5 * self.spacing_m:
                return j
        return 0
