"""The layout shipped with every recording: the top view beside time series of each car.

Left: the top view of `world/**` on grey asphalt (y up, as the world frame), the convoy gaps and
the event log. Right: one row per quantity (IR sensor raw and filtered, CUSUM U and L, speed),
one column per car (tabs, one per car, past `GRID_MAX_CARS`). The time panel shows the
`sim_time` timeline. A live viewer follows the newest data by itself; since Rerun 0.46 a
blueprint holds no play state, so a viewer that opens a finished file is moved to its end by
whoever drives it (`deploy.screenshot` asks for "following").
"""

from collections.abc import Sequence

import rerun.blueprint as rrb

from sim_world.recording_style import ASPHALT_RGB

GRID_MAX_CARS = 4
"""More cars than this get one tab each instead of one column each."""
SERIES_WINDOW_S = 10.0
"""The time series show the last this many simulated seconds before the time cursor."""


def recording_blueprint(
    car_ids: Sequence[int],
    x_range_m: tuple[float, float],
    y_range_m: tuple[float, float],
    gap_paths: Sequence[str] = (),
) -> rrb.Blueprint:
    """The blueprint of a run of `car_ids`, the top view framing the given ranges [m]."""
    # The 2D view draws +y downwards; world/ is logged under a y flip (see Recorder), so the
    # view's bounds are in the flipped frame.
    top = rrb.Spatial2DView(
        name="top view",
        origin="/",
        contents="/world/**",
        background=ASPHALT_RGB,
        visual_bounds=rrb.VisualBounds2D(
            x_range=list(x_range_m), y_range=[-y_range_m[1], -y_range_m[0]]
        ),
    )
    left: list[rrb.Container | rrb.View] = [top]
    shares = [5.0]
    if gap_paths:
        left.append(
            rrb.TimeSeriesView(
                name="convoy gaps [m]", origin="/convoy/gap", time_ranges=[_window()]
            )
        )
        shares.append(1.5)
    left.append(rrb.TextLogView(name="events", origin="/events"))
    shares.append(1.5)

    rows = [_car_views(car_id) for car_id in car_ids]
    if len(car_ids) <= GRID_MAX_CARS:
        right = rrb.Vertical(
            *(rrb.Horizontal(*(views[q] for views in rows)) for q in range(len(rows[0])))
        )
    else:
        right = rrb.Tabs(
            *(rrb.Vertical(*views, name=f"car {c}") for c, views in zip(car_ids, rows, strict=True))
        )
    return rrb.Blueprint(
        rrb.Horizontal(rrb.Vertical(*left, row_shares=shares), right, column_shares=[5.0, 6.0]),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(timeline="sim_time", state="collapsed"),
    )


def _car_views(car_id: int) -> list[rrb.View]:
    """Sensor, CUSUM and speed of one car, over the last SERIES_WINDOW_S."""
    base = f"/cars/{car_id}"
    return [
        rrb.TimeSeriesView(
            name=f"car {car_id}: IR [counts]",
            origin=f"{base}/sensor",
            time_ranges=[_window()],
            axis_y=rrb.ScalarAxis(range=(0.0, 1023.0)),
        ),
        rrb.TimeSeriesView(
            name=f"car {car_id}: CUSUM U, L [counts]",
            origin=f"{base}/cusum",
            time_ranges=[_window()],
        ),
        rrb.TimeSeriesView(
            name=f"car {car_id}: speed [m/s]",
            origin=base,
            contents=f"{base}/speed",
            time_ranges=[_window()],
        ),
    ]


def _window() -> rrb.VisibleTimeRange:
    return rrb.VisibleTimeRange(
        "sim_time",
        start=rrb.TimeRangeBoundary.cursor_relative(seconds=-SERIES_WINDOW_S),
        end=rrb.TimeRangeBoundary.cursor_relative(),
    )
