"""The recorder's rows on their way to the file: blocks of rows per kind, the time columns they
share, each car's recent trail, and the slots of simulated time that thin a column out
(`sim_world.recorder.Recorder` writes them with `send_columns`)."""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np
import rerun as rr

SIM_TIME = "sim_time"
TICK = "tick"


class TimeIndex:
    """The `tick` and `sim_time` columns of some rows, built once for every entity that
    shares those rows (the same arrays as last time)."""

    def __init__(self):
        self._last: tuple[np.ndarray, np.ndarray, list[rr.TimeColumn]] | None = None

    def __call__(self, ticks: np.ndarray, times: np.ndarray) -> list[rr.TimeColumn]:
        if self._last is None or self._last[0] is not ticks or self._last[1] is not times:
            columns = [rr.TimeColumn(TICK, sequence=ticks), rr.TimeColumn(SIM_TIME, duration=times)]
            self._last = (ticks, times, columns)
        return self._last[2]


class Rows:
    """Rows waiting to be written, in blocks: per block its ticks, simulated times, the cars it
    is about (indices, or None for every car) and `n_fields` values per row and car. Single
    rows gather in a list until the next block or the next `take`."""

    def __init__(self, n_fields: int, n_cars: int):
        self.n_fields = n_fields
        self.n_cars = n_cars
        self._blocks: list[tuple[np.ndarray, np.ndarray, np.ndarray | None, np.ndarray]] = []
        self._single: list[tuple[int, float, np.ndarray | None, np.ndarray]] = []

    def add(self, tick: int, t_s: float, index: np.ndarray | None, columns) -> None:
        """One row: `columns` holds n_fields arrays of one value per car (of `index`)."""
        cars = self.n_cars if index is None else len(index)
        values = as_values(columns)  # a copy, (n_fields, cars)
        if values.ndim == 1:
            values = values[:, None]
        if values.shape != (self.n_fields, cars):
            raise ValueError(
                f"expected {self.n_fields} arrays of one value per car ({cars} cars), "
                f"got shape {values.shape}"
            )
        if self._single and (self._single[-1][2] is None) != (index is None):
            self._seal()
        self._single.append((int(tick), float(t_s), index, values))

    def add_block(self, ticks, t_s, index: np.ndarray | None, columns) -> None:
        """Rows at `ticks`/`t_s` (m,): `columns` holds n_fields arrays of shape (m, cars)."""
        ticks = np.array(ticks, dtype=np.int64).reshape(-1)
        times = np.array(t_s, dtype=np.float64).reshape(-1)
        values = as_values(columns)  # a copy, (n_fields, m, cars)
        if values.ndim == 2:
            values = values[:, :, None]
        m = len(ticks)
        cars = self.n_cars if index is None else len(index)
        if len(times) != m or values.shape != (self.n_fields, m, cars):
            raise ValueError(
                f"expected {m} ticks and times and {self.n_fields} arrays of shape "
                f"({m}, {cars}), got {len(times)} times and shape {values.shape}"
            )
        self._seal()
        self._blocks.append((ticks, times, index, values.transpose(1, 0, 2)))

    def _seal(self) -> None:
        """Turn the single rows into one block."""
        rows, self._single = self._single, []
        if not rows:
            return
        ticks = np.array([r[0] for r in rows], np.int64)
        times = np.array([r[1] for r in rows])
        if rows[0][2] is None:
            values = np.concatenate([r[3] for r in rows])  # (m·n_fields, cars)
            self._blocks.append((ticks, times, None, values.reshape(len(rows), self.n_fields, -1)))
            return
        for k, (_, _, index, values) in enumerate(rows):
            self._blocks.append((ticks[k : k + 1], times[k : k + 1], index, values[None]))

    def take_every_car(self) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """Empty a buffer whose rows are all about every car: ticks, times (m,) and values
        (m, n_fields, n_cars); None when empty."""
        self._seal()
        blocks, self._blocks = self._blocks, []
        if not blocks:
            return None
        values = np.concatenate([b[3] for b in blocks])
        return (
            np.concatenate([b[0] for b in blocks]),
            np.concatenate([b[1] for b in blocks]),
            values,
        )

    def take(self) -> Iterator[tuple[int, np.ndarray, np.ndarray, np.ndarray]]:
        """Empty the buffer: per car index (ascending) its ticks, times and (m, n_fields)
        values, in order of arrival."""
        if all(b[2] is None for b in self._blocks) and all(r[2] is None for r in self._single):
            taken = self.take_every_car()
            if taken is not None:
                ticks, times, values = taken
                for i in range(self.n_cars):
                    yield i, ticks, times, values[:, :, i]
            return
        self._seal()
        blocks, self._blocks = self._blocks, []
        every = np.arange(self.n_cars)
        index, ticks, times, values = [], [], [], []
        for b_ticks, b_times, b_index, b_values in blocks:
            cars = every if b_index is None else b_index
            index.append(np.tile(cars, len(b_ticks)))
            ticks.append(np.repeat(b_ticks, len(cars)))
            times.append(np.repeat(b_times, len(cars)))
            values.append(b_values.transpose(0, 2, 1).reshape(-1, self.n_fields))
        index, ticks, times = np.concatenate(index), np.concatenate(ticks), np.concatenate(times)
        values = np.concatenate(values)
        order = np.argsort(index, kind="stable")
        index = index[order]
        starts = np.flatnonzero(np.diff(index, prepend=-1))
        for lo, hi in zip(starts, [*starts[1:], len(index)], strict=True):
            rows = order[lo:hi]
            yield int(index[lo]), ticks[rows], times[rows], values[rows]


def as_values(columns) -> np.ndarray:
    try:
        return np.array(columns, dtype=np.float64)
    except ValueError:  # arrays of different lengths
        shapes = [np.shape(c) for c in columns]
        raise ValueError(
            f"expected {len(columns)} arrays of one shape, got shapes {shapes}"
        ) from None


def by_car(rows: list[tuple]) -> Iterator[tuple[int, list[tuple]]]:
    """Rows whose third field is a car index, grouped by it, in order of arrival."""
    groups: dict[int, list[tuple]] = {}
    for row in rows:
        groups.setdefault(row[2], []).append(row)
    yield from sorted(groups.items())


class Trails:
    """Each car's recent path as line strips, from the world steps in order.

    A trail point is the first step in each `spacing_s` slot of simulated time; a strip is
    handed out at the first step in each `period_s` slot: the points of the last `window_s`,
    then the current position. Slots are fixed on the time axis, so the strips do not depend on
    how the steps were split into calls. Every strip has the same number of points (a short one
    repeats its oldest point), which lets them travel as one array.
    """

    def __init__(self, n_cars: int, window_s: float, spacing_s: float, period_s: float):
        self._window_s = window_s
        self._spacing_s = spacing_s
        self._period_s = period_s
        self._points = max(1, math.ceil(window_s / spacing_s))
        self._point_t_s = np.zeros(0)
        self._point_xy = np.zeros((0, n_cars, 2))
        self._last_point_slot = -math.inf
        self._last_strip_slot = -math.inf

    def add(self, t_s: np.ndarray, xy_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Steps at times t_s (m,) with positions xy_m (m, cars, 2); returns the rows (indices
        into the m steps) that carry a strip, and the strips (rows, cars, points, 2)."""
        new_points = first_in_slot(t_s, self._spacing_s, self._last_point_slot)
        strip_rows = np.flatnonzero(first_in_slot(t_s, self._period_s, self._last_strip_slot))
        self._last_point_slot = slot(t_s[-1], self._spacing_s)
        self._last_strip_slot = slot(t_s[-1], self._period_s)
        point_t = np.concatenate([self._point_t_s, t_s[new_points]])
        point_xy = np.concatenate([self._point_xy, xy_m[new_points]])
        # Strip k: the last `points` trail points before its step (but none older than the
        # window; missing ones repeat the oldest), then the position at the step itself.
        now_xy = xy_m[strip_rows]  # (strips, cars, 2)
        now_t = t_s[strip_rows]
        lo = np.searchsorted(point_t, now_t - self._window_s, side="right")
        hi = np.searchsorted(point_t, now_t, side="left")
        lo = np.maximum(lo, hi - self._points)
        take = np.maximum(hi[:, None] - self._points + np.arange(self._points), lo[:, None])
        if len(point_t):
            past = point_xy[np.minimum(take, len(point_t) - 1)]  # (strips, points, cars, 2)
            past = np.where((hi > lo)[:, None, None, None], past, now_xy[:, None])
        else:
            past = np.broadcast_to(
                now_xy[:, None], (len(strip_rows), self._points, *now_xy.shape[1:])
            )
        strips = np.concatenate([past, now_xy[:, None]], axis=1).swapaxes(1, 2)
        keep = point_t > t_s[-1] - self._window_s
        self._point_t_s, self._point_xy = point_t[keep], point_xy[keep]
        return strip_rows, strips


def slot(t_s, width_s: float):
    # A sliver of slack so that times sampled on a grid land in their own slot.
    return np.floor(np.asarray(t_s) / width_s + 1e-6)


def first_in_slot(t_s: np.ndarray, width_s: float, previous_slot: float) -> np.ndarray:
    slots = slot(t_s, width_s)
    return slots != np.concatenate([[previous_slot], slots[:-1]])
