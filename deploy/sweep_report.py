"""The table and plots of `tidemark sweep`: for each setting of the grid and each figure, the
median over the seeds and the spread between the quartiles (docs/sweeps.md)."""

from __future__ import annotations

import csv
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from deploy.sweep_runs import CAR_METRICS

UNITS = {
    "rms_cross_track_m": ("rms cross-track", 100.0, "cm"),
    "max_cross_track_m": ("max cross-track", 100.0, "cm"),
    "on_tape_fraction": ("on the tape", 1.0, "share"),
    "progress_efficiency": ("progress efficiency", 1.0, ""),
    "laps": ("laps", 1.0, ""),
    "lost_events": ("lost events", 1.0, "per run"),
    "false_crossings": ("false crossings", 1.0, "per run"),
}
"""Each figure's label, the factor to its unit in the table, and the unit."""


def rows_of(settings: Sequence[tuple[tuple[str, str], ...]], records: Sequence[dict]) -> list[dict]:
    """One row per setting (in the grid's order): its values, its runs, and per figure the
    median and the quartiles over its seeds."""
    rows = []
    for setting in settings:
        mine = [r for r in records if r["setting"] == dict(setting)]
        row = {"setting": setting, "runs": len(mine)}
        for name in CAR_METRICS:
            values = np.array([r[name] for r in mine], dtype=float)
            if len(values):
                row[name] = tuple(float(q) for q in np.quantile(values, [0.5, 0.25, 0.75]))
            else:
                row[name] = (np.nan, np.nan, np.nan)
        rows.append(row)
    return rows


def markdown(rows: Sequence[dict]) -> str:
    """The table: a column per grid key, runs, then each figure's median [quartiles]."""
    keys = [key for key, _ in rows[0]["setting"]]
    heads = [f"{UNITS[n][0]} [{UNITS[n][2]}]" if UNITS[n][2] else UNITS[n][0] for n in CAR_METRICS]
    lines = [
        "| " + " | ".join([*keys, "runs", *heads]) + " |",
        "| " + " | ".join(["---"] * (len(keys) + 1 + len(heads))) + " |",
    ]
    for row in rows:
        cells = [value for _, value in row["setting"]] + [str(row["runs"])]
        for name in CAR_METRICS:
            scale = UNITS[name][1]
            median, low, high = (v * scale for v in row[name])
            cells.append(f"{median:.3g} [{low:.3g}–{high:.3g}]")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def write_csv(path: Path, rows: Sequence[dict]) -> None:
    keys = [key for key, _ in rows[0]["setting"]]
    with path.open("w", newline="", encoding="utf-8") as out:
        writer = csv.writer(out)
        header = [*keys, "runs"]
        for name in CAR_METRICS:
            header += [f"{name}_median", f"{name}_p25", f"{name}_p75"]
        writer.writerow(header)
        for row in rows:
            cells = [value for _, value in row["setting"]] + [row["runs"]]
            for name in CAR_METRICS:
                cells += [f"{v:.6g}" for v in row[name]]
            writer.writerow(cells)


def write_plots(out_dir: Path, rows: Sequence[dict]) -> list[Path]:
    """One PNG per figure: its median over the first grid key's values, with the quartiles as
    error bars, a line for each combination of the other keys."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    first = rows[0]["setting"][0][0]
    xs = list(dict.fromkeys(row["setting"][0][1] for row in rows))
    lines: dict[tuple, list[dict]] = {}
    for row in rows:
        lines.setdefault(row["setting"][1:], []).append(row)
    paths = []
    for name in CAR_METRICS:
        label, scale, unit = UNITS[name]
        fig, ax = plt.subplots(figsize=(6.4, 4.0))
        for rest, mine in lines.items():
            at = [xs.index(r["setting"][0][1]) for r in mine]
            median = np.array([r[name][0] for r in mine]) * scale
            low = np.array([r[name][1] for r in mine]) * scale
            high = np.array([r[name][2] for r in mine]) * scale
            legend = ", ".join(f"{k}={v}" for k, v in rest) or None
            ax.errorbar(
                at, median, yerr=[median - low, high - median], marker="o", capsize=3, label=legend
            )
        ax.set_xticks(range(len(xs)), xs)
        ax.set_xlabel(first)
        ax.set_ylabel(f"{label} [{unit}]" if unit else label)
        ax.set_title(f"{label}: median over seeds, quartiles")
        if len(lines) > 1:
            ax.legend(fontsize=8)
        fig.tight_layout()
        path = out_dir / f"{name}.png"
        fig.savefig(path, dpi=90)
        plt.close(fig)
        paths.append(path)
    return paths
