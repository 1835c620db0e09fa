"""The look of a recording's entities, logged once as static rows before the first step's: the
tape, the edge, each car's point, heading, trail, camera pose and plots, the convoy's gaps."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import rerun as rr

from sim_world import recording_style as style
from sim_world.drawing import TapeDrawing


def log_static_styles(
    log: Callable[..., None], drawing: TapeDrawing, car_ids: Sequence[int], gap_paths: Sequence[str]
) -> None:
    """What every row of the recording is drawn with, logged once (static): the tape and the
    edge, each car's point, arrow, trail, camera pose and plots, the convoy's gap plots."""
    # The 2D view draws +y downwards; this flip shows the world frame with y up.
    log("world", rr.Transform3D(scale=[1.0, -1.0, 1.0]))
    for path, xy_m, radius_m, color, draw_order in (
        (
            "world/tape/black",
            drawing.black_xy_m,
            0.5 * drawing.black_width_m,
            style.BLACK_TAPE_RGB,
            1.0,
        ),
        (
            "world/tape/teal",
            drawing.teal_xy_m,
            0.5 * drawing.teal_width_m,
            style.TEAL_TAPE_RGB,
            1.0,
        ),
        ("world/boundary", drawing.edge_xy_m, style.EDGE_RADIUS_M, style.EDGE_RGBA, 2.0),
    ):
        strip = rr.LineStrips2D([xy_m], radii=radius_m, colors=[color], draw_order=draw_order)
        log(path, strip)
    for i, car_id in enumerate(car_ids):
        _log_car_styles(log, car_id, style.car_rgb(i))
    for path in gap_paths:
        pair = path.rsplit("/", 1)[1].replace("_", "–")
        log(path, rr.SeriesLines(names=[f"gap {pair}"], widths=[1.5]))


def _log_car_styles(log: Callable[..., None], car_id: int, rgb: tuple[int, int, int]) -> None:
    car = f"world/cars/{car_id}"
    log(
        car,
        rr.Points2D.from_fields(
            radii=style.CAR_RADIUS_M,
            colors=[rgb],
            labels=[str(car_id)],
            show_labels=True,
            draw_order=10.0,
        ),
    )
    log(
        f"{car}/heading",
        rr.Arrows2D.from_fields(radii=style.HEADING_RADIUS_M, colors=[rgb], draw_order=11.0),
    )
    log(
        f"{car}/obstacle",
        rr.Points2D.from_fields(
            radii=style.OBSTACLE_RADIUS_M,
            colors=[style.OBSTACLE_RGBA],
            labels=[style.OBSTACLE_LABEL],
            show_labels=True,
            draw_order=9.0,
        ),
    )
    log(
        f"{car}/trail",
        rr.LineStrips2D.from_fields(
            radii=style.TRAIL_RADIUS_M, colors=[style.with_alpha(rgb, 180)], draw_order=5.0
        ),
    )
    camera = f"world/camera/{car_id}"
    log(
        camera,
        rr.Points2D.from_fields(
            radii=style.CAMERA_RADIUS_M, colors=[(255, 255, 255)], draw_order=12.0
        ),
        rr.Arrows2D.from_fields(radii=0.002, colors=[(255, 255, 255)], draw_order=12.0),
    )
    base = f"cars/{car_id}"
    log(
        f"{base}/sensor/raw",
        rr.SeriesPoints(
            names=["raw"],
            colors=[style.with_alpha(style.paler(rgb), style.RAW_ALPHA)],
            marker_sizes=[style.RAW_MARKER_SIZE],
        ),
    )
    log(
        f"{base}/sensor/filtered",
        rr.SeriesLines(names=["filtered"], colors=[rgb], widths=[1.5]),
    )
    log(f"{base}/cusum/u", rr.SeriesLines(names=["U"], colors=[style.UPPER_RGB], widths=[1.5]))
    log(f"{base}/cusum/l", rr.SeriesLines(names=["L"], colors=[style.LOWER_RGB], widths=[1.5]))
    log(f"{base}/side", rr.SeriesLines(names=["side"], colors=[rgb], widths=[1.0]))
    log(f"{base}/steer", rr.SeriesLines(names=["steer"], colors=[rgb], widths=[1.0]))
    log(f"{base}/speed", rr.SeriesLines(names=["speed"], colors=[rgb], widths=[1.5]))
