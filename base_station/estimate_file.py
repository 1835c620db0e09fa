"""`boundary_estimate.csv`: an estimate written at the end of a run, readable as a scenario's
``polyline`` boundary (`scenario.boundary.polyline_file` takes its x_m and y_m columns).

The first line says what it is (``# tidemark boundary estimate: closed`` or ``open``; an open
estimate never came round and is refused as a boundary), then a header line and one row per
sample along the curve: ``x_m,y_m,band_m,covered``.
"""

from __future__ import annotations

from pathlib import Path

from base_station.boundary_estimate import CurveEstimate

ESTIMATE_NAME = "boundary_estimate.csv"
"""The file's name in a run's output folder."""
MARK = "# tidemark boundary estimate: "
"""Then "closed" or "open" (`scenario.boundary.OPEN_ESTIMATE_MARK`)."""
COLUMNS = ("x_m", "y_m", "band_m", "covered")


def write_estimate_csv(path: Path, estimate: CurveEstimate) -> None:
    shape = "closed" if estimate.closed else "open"
    lines = [
        f"{MARK}{shape}",
        f"# at t = {estimate.t_s:.3f} s from {estimate.points_used} crossings; band_m is the "
        "half-width of the uncertainty band",
        ",".join(COLUMNS),
    ]
    for x, y, band, covered in zip(
        estimate.x_m, estimate.y_m, estimate.band_m, estimate.covered, strict=True
    ):
        lines.append(f"{x:.6f},{y:.6f},{band:.6f},{int(covered)}")
    Path(path).write_text("\n".join(lines) + "\n", encoding="utf-8")
