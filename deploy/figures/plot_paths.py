"""Figs. 6–11 drawn from the runs' paths and snapshots (the shell: positions come from `views`)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from deploy.figures.style import car_color, draw_tape, new_figure, save_png
from deploy.figures.views import Snapshot, TapeRings

_MARGIN_M = 0.05


def _limits(ax, rings: TapeRings, paths: Sequence[tuple[np.ndarray, np.ndarray]]) -> None:
    """Axes that hold the tape and every path, with a small margin."""
    xs = [rings.black_outer_m[:, 0], *(p[0] for p in paths)]
    ys = [rings.black_outer_m[:, 1], *(p[1] for p in paths)]
    x, y = np.concatenate(xs), np.concatenate(ys)
    ax.set_xlim(x.min() - _MARGIN_M, x.max() + _MARGIN_M)
    ax.set_ylim(y.min() - _MARGIN_M, y.max() + _MARGIN_M)


def _summary(car: Mapping) -> str:
    return (
        f"rms {100 * car['rms_cross_track_m']:.1f} cm, max {100 * car['max_cross_track_m']:.1f} "
        f"cm, on tape {100 * car['on_tape_fraction']:.0f} %, lost {car['lost_events']}"
    )


def plot_path(
    rings: TapeRings, path_m, car: Mapping, title: str, subtitle: str, path: Path
) -> Path:
    """Figs. 6–9: one car's true path over the tape."""
    x, y = path_m
    figure = new_figure(6.4, 5.2)
    ax = figure.subplots()
    draw_tape(ax, rings)
    ax.plot(x, y, color=car_color(0), lw=0.6, label="car path")
    ax.plot(x[:1], y[:1], "o", color=car_color(0), mec="white", ms=7, label="start")
    _limits(ax, rings, [path_m])
    figure.legend(loc="outside lower center", ncols=4, fontsize=7)
    ax.set_title(f"{subtitle}\n{_summary(car)}", fontsize=8)
    figure.suptitle(title)
    return save_png(figure, path)


def plot_snapshots(
    rings: TapeRings, snapshots: Sequence[Snapshot], interval_s: float, title: str, path: Path
) -> Path:
    """Fig. 10: the convoy's positions every interval_s, superimposed on one view."""
    figure = new_figure(6.4, 5.2)
    ax = figure.subplots()
    draw_tape(ax, rings)
    for shot in snapshots:
        ax.plot(shot.x_m, shot.y_m, color="white", lw=0.8, zorder=3)
        for position, car_id in enumerate(shot.car_ids):
            ax.plot(
                shot.x_m[position],
                shot.y_m[position],
                "o",
                color=car_color(position),
                mec="white",
                ms=7,
                zorder=4,
                label=f"car {car_id}" + (" (lead)" if position == 0 else "")
                if shot is snapshots[0]
                else None,
            )
        ax.annotate(
            f"{round(shot.t_s, 2):g} s",
            (shot.x_m[0], shot.y_m[0]),
            xytext=(6, 6),
            textcoords="offset points",
            fontsize=7,
        )
    _limits(ax, rings, [])
    figure.legend(loc="outside lower center", ncols=4, fontsize=7)
    ax.set_title(f"snapshots {interval_s:g} s apart, superimposed", fontsize=8)
    figure.suptitle(title)
    return save_png(figure, path)


def plot_car_paths(
    rings: TapeRings,
    paths: Mapping[int, tuple[np.ndarray, np.ndarray]],
    cars: Mapping[str, Mapping],
    title: str,
    path: Path,
) -> Path:
    """Fig. 11: each car's path of the convoy run, one panel per car (convoy order)."""
    figure = new_figure(4.0 * len(paths), 3.8)
    axes = np.atleast_1d(figure.subplots(1, len(paths), sharex=True, sharey=True))
    for position, (ax, (car_id, path_m)) in enumerate(zip(axes, paths.items(), strict=True)):
        draw_tape(ax, rings)
        ax.plot(*path_m, color=car_color(position), lw=0.6)
        ax.plot(path_m[0][:1], path_m[1][:1], "o", color=car_color(position), mec="white", ms=6)
        _limits(ax, rings, list(paths.values()))
        lead = " (lead)" if position == 0 else ""
        ax.set_title(f"car {car_id}{lead}\n{_summary(cars[str(car_id)])}", fontsize=7)
    figure.suptitle(title)
    return save_png(figure, path)
