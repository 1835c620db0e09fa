"""The boundary suite's outputs: its rows from the runs' records, the Markdown tables
(table.md), every figure (results.json) and the plot of lost rate against the bend's
feasibility (lost_rate.png)."""

from __future__ import annotations

import json
import math
import os
import platform
from pathlib import Path

import numpy as np

from deploy.figures.tables import markdown_table
from deploy.suite_figures import HIST_TOP_M, row_figures
from deploy.suite_plan import EDGE, OFF_TAPE_BLIND

FEASIBLE_RATIO = 2.0
"""A bend is feasible when its radius is at least this many arcs v/ω (issue 14)."""
RADIUS_SLACK = 0.01
"""The tightest radius is measured on the polyline (`ClosedCurve.min_radius_of_curvature_m`),
1 % below the radius the shape was drawn with at worst: a bend drawn at 2 v/ω is feasible."""


def rows_of(records: list[dict]) -> list[dict]:
    """Each row's case, its runs' range of tightest radius / (v/ω), and its figures, in the
    order its first run appears."""
    by_row: dict[str, list[dict]] = {}
    for record in records:
        by_row.setdefault(record["row"], []).append(record)
    rows = []
    for key, runs in by_row.items():
        ratios = [r["tightest_radius_m"] / r["arc_radius_m"] for r in runs]
        starts = [r["start"]["distance_m"] for r in runs if r["start"] is not None]
        rows.append(
            {
                "row": key,
                **runs[0]["case"],
                "ratio_min": min(ratios),
                "ratio_median": float(np.median(ratios)),
                "ratio_max": max(ratios),
                "start_distances_m": starts,
                **row_figures(runs),
            }
        )
    return rows


def _cm(value_m: float) -> str:
    return f"> {100.0 * HIST_TOP_M:.0f}" if math.isinf(value_m) else f"{100.0 * value_m:.1f}"


def _s(value_s: float) -> str:
    return "never" if math.isinf(value_s) else f"{value_s:.1f}"


def _ratio(row: dict) -> str:
    lo, hi = row["ratio_min"], row["ratio_max"]
    text = f"{lo:.1f}" if abs(hi - lo) < 0.05 else f"{lo:.1f}–{hi:.1f}"
    return text + ("" if lo >= FEASIBLE_RATIO * (1.0 - RADIUS_SLACK) else " ⚠")


def _case(row: dict) -> list[str]:
    return [
        f"{row['family']} {row['parameter']:g}",
        f"{row['speed_m_s']:.2f}",
        "pre-filter" if row["prefilter"] else "raw",
        _ratio(row),
    ]


EDGE_HEADER = [
    "family (parameter)",
    "v [m/s]",
    "samples",
    "R/(v/ω)",
    "runs",
    "car-h",
    "lost /car-h",
    "runs never lost",
    "off [s/car-h]",
    "p99 [cm]",
    "rms [cm]",
    "max [cm]",
    "efficiency",
]
OFF_TAPE_HEADER = [
    "family (parameter)",
    "v [m/s]",
    "samples",
    "R/(v/ω)",
    "camera",
    "starts in/out",
    "start distance [m]",
    "taken ≤ 15 s",
    "≤ 30 s",
    "p90 [s]",
    "max [s]",
    "never",
    "lost /car-h",
]


def edge_table(rows: list[dict]) -> str:
    """The on-edge rows as a Markdown table."""
    lines = [
        [
            *_case(r),
            str(r["runs"]),
            f"{r['car_hours']:.2f}",
            f"{r['lost_per_car_hour']:.1f}",
            f"{r['runs_without_lost']}/{r['runs']}",
            f"{r['off_s_per_car_hour']:.0f}",
            _cm(r["p99_m"]),
            _cm(r["rms_m"]),
            _cm(r["max_m"]),
            f"{r['progress_efficiency']:.3f}",
        ]
        for r in rows
        if r["start"] == EDGE
    ]
    return markdown_table(EDGE_HEADER, lines)


def off_tape_table(rows: list[dict]) -> str:
    """The off-tape rows as a Markdown table."""
    lines = []
    for r in rows:
        if r["start"] == EDGE:
            continue
        inside = [d for d in r["start_distances_m"] if d > 0]
        outside = [-d for d in r["start_distances_m"] if d < 0]
        spans = []
        if inside:
            spans.append(f"in {min(inside):.2f}–{max(inside):.2f}")
        if outside:
            spans.append(f"out {min(outside):.2f}–{max(outside):.2f}")
        lines.append(
            [
                *_case(r),
                "off" if r["start"] == OFF_TAPE_BLIND else "on",
                f"{len(inside)}/{len(outside)}",
                ", ".join(spans),
                f"{r['taken_within_15_s']:.0%}",
                f"{r['taken_within_30_s']:.0%}",
                _s(r["take_p90_s"]),
                _s(r["take_max_s"]),
                str(r["never_taken"]),
                f"{r['lost_per_car_hour']:.1f}",
            ]
        )
    return markdown_table(OFF_TAPE_HEADER, lines)


def machine() -> dict:
    """What the suite ran on."""
    model = platform.processor() or "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cpu": model, "cores": os.cpu_count(), "python": platform.python_version()}


def document(rows: list[dict], header: dict) -> str:
    """table.md: how it was run, then the two tables."""
    lines = [
        "# Boundary suite",
        "",
        f"`{header['command']}`",
        "",
        f"split `{header['split']}`, {header['runs']} runs in {header['wall_time_s']:.0f} s "
        f"on {header['jobs']} processes ({header['machine']['cpu']}, "
        f"{header['machine']['cores']} cores). Definitions: docs/boundary-suite.md. "
        "⚠: a bend tighter than 2 v/ω (not feasible).",
        "",
        *[f"Left out: {shape['note']}." for shape in header.get("skipped", [])],
        *([""] if header.get("skipped") else []),
        "## Set down on the edge",
        "",
        edge_table(rows),
    ]
    if any(r["start"] != EDGE for r in rows):
        band = header.get("off_tape_band_m")
        where = [f"Starts {band[0]:g}–{band[1]:g} m from the edge.", ""] if band else []
        lines += ["", "## Set down off the tape", "", *where, off_tape_table(rows)]
    return "\n".join(lines) + "\n"


def write_outputs(out_dir: Path, records: list[dict], header: dict) -> list[Path]:
    """table.md, results.json and lost_rate.png in out_dir; returns their paths."""
    out_dir.mkdir(parents=True, exist_ok=True)
    rows = rows_of(records)
    table = out_dir / "table.md"
    table.write_text(document(rows, header), encoding="utf-8")
    results = out_dir / "results.json"
    body = _finite({**header, "rows": rows, "records": records})
    results.write_text(json.dumps(body, indent=1, allow_nan=False) + "\n", encoding="utf-8")
    plot = out_dir / "lost_rate.png"
    plot_lost_rate(rows, plot)
    return [table, results, plot]


def _finite(value):
    """JSON has no infinity: a time to take the edge that never came is null."""
    if isinstance(value, float) and math.isinf(value):
        return None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_finite(v) for v in value]
    return value


def plot_lost_rate(rows: list[dict], path: Path) -> None:
    """Lost events per car-hour of each on-edge row against its median tightest radius over
    v/ω; filled markers with the pre-filter, open on raw samples."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg  # lazy: matplotlib
    from matplotlib.figure import Figure

    figure = Figure(figsize=(7.0, 4.5), dpi=110)
    FigureCanvasAgg(figure)
    ax = figure.add_subplot()
    markers = "osD^vP*X"
    families = sorted({r["family"] for r in rows})
    for n, family in enumerate(families):
        for prefilter in (True, False):
            chosen = [
                r
                for r in rows
                if r["start"] == EDGE and r["family"] == family and r["prefilter"] == prefilter
            ]
            if not chosen:
                continue
            ax.plot(
                [r["ratio_median"] for r in chosen],
                [r["lost_per_car_hour"] for r in chosen],
                linestyle="none",
                marker=markers[n % len(markers)],
                color=f"C{n}",
                markerfacecolor=f"C{n}" if prefilter else "none",
                markersize=8,
                clip_on=False,
                label=f"{family}, {'pre-filter' if prefilter else 'raw'}",
            )
    ax.axvline(FEASIBLE_RATIO, color="0.5", linestyle="--", linewidth=1)
    ax.set_yscale("symlog", linthresh=1.0)
    ax.set_ylim(bottom=0.0)
    ax.set_xlabel("tightest bend radius / (v/ω)")
    ax.set_ylabel("lost events per car-hour")
    ax.set_title("Boundary suite: lost rate against the bend's feasibility (dashed: 2 v/ω)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    figure.tight_layout()
    figure.savefig(path)
