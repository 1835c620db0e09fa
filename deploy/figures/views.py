"""Figs. 6–11 as data: the tape, each car's true path, and the convoy's snapshots.

Pure functions of a finished run; the plotting shell (`plot_paths`) only draws what these
return. Positions are the true ones of the run's trajectory [m; world frame].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from deploy.figures.errors import FiguresError
from deploy.inprocess import InProcessRun
from sim_world.drawing import offset_closed_polyline
from sim_world.surface import TapeSurface


@dataclass(frozen=True)
class TapeRings:
    """The three closed lines that bound the two strips [m], each (N + 1, 2), closed."""

    black_outer_m: np.ndarray
    """The black strip's outer edge (asphalt outside it)."""
    edge_m: np.ndarray
    """The black/teal edge: the boundary the cars track."""
    teal_inner_m: np.ndarray
    """The teal strip's inner edge (asphalt inside it)."""


@dataclass(frozen=True)
class Snapshot:
    """Every car's true position at one time (Fig. 10), cars in the convoy's order."""

    t_s: float
    car_ids: tuple[int, ...]
    x_m: np.ndarray
    y_m: np.ndarray


def tape_rings(surface: TapeSurface) -> TapeRings:
    """The tape of a surface as three closed polylines."""
    pts = surface.curve.points_m

    def closed(ring):
        return np.concatenate([ring, ring[:1]])

    return TapeRings(
        black_outer_m=closed(offset_closed_polyline(pts, -surface.black_width_m)),
        edge_m=closed(np.asarray(pts)),
        teal_inner_m=closed(offset_closed_polyline(pts, surface.teal_width_m)),
    )


def car_path(run: InProcessRun, car_id: int) -> tuple[np.ndarray, np.ndarray]:
    """One car's true positions over the run, x and y [m]."""
    i = _car_index(run, car_id)
    return run.log.column("x")[:, i].copy(), run.log.column("y")[:, i].copy()


def snapshot_steps(t_s, interval_s: float) -> np.ndarray:
    """The steps nearest to t₀, t₀ + interval, t₀ + 2·interval, … within the run."""
    if not (np.isfinite(interval_s) and interval_s > 0.0):
        raise FiguresError(f"snapshot interval: expected a number > 0 [s], got {interval_s!r}")
    t = np.asarray(t_s, dtype=float)
    dt = float(t[1] - t[0]) if len(t) > 1 else interval_s
    wanted = t[0] + interval_s * np.arange(int(np.floor((t[-1] - t[0]) / interval_s + 1e-9)) + 1)
    steps = np.clip(np.searchsorted(t, wanted - 0.5 * dt), 0, len(t) - 1)
    return np.unique(steps)


def snapshots(run: InProcessRun, order: list[int], interval_s: float) -> list[Snapshot]:
    """Fig. 10: the cars' positions every interval_s, in the convoy's order `order`."""
    x, y = run.log.column("x"), run.log.column("y")
    columns = [_car_index(run, car_id) for car_id in order]
    t = run.log.t[: run.log.n_steps]
    return [
        Snapshot(float(t[k]), tuple(order), x[k, columns].copy(), y[k, columns].copy())
        for k in snapshot_steps(t, interval_s)
    ]


def _car_index(run: InProcessRun, car_id: int) -> int:
    ids = [int(c) for c in run.log.car_ids]
    if car_id not in ids:
        raise ValueError(f"car {car_id} is not in the run (cars {ids})")
    return ids.index(car_id)
