"""docs/results.md and the metrics table: text around the tables, links to the figures."""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path

from deploy.figures.cases import SENSOR_CASE
from deploy.figures.compare import Comparison
from deploy.figures.runs import CaseRun
from deploy.figures.signals import SensorStudy
from deploy.figures.tables import car_table, comparison_table, decision_table, gap_table


def _window_words(study: SensorStudy) -> str:
    t = study.t_s[study.window]
    shows = study.window_shows
    if shows == "none":
        which = "the first such stretch after the start (the raw-data CUSUM makes no false "
        which += "decision in any)"
    else:
        which = f"the first such stretch after the start in which the raw-data CUSUM makes {shows}"
        if shows == "a false decision":
            which += " (none makes a false positive away from a true crossing)"
    return (
        f"Figs. 3–5 plot {t[0]:.2f}–{t[-1]:.2f} s of the {SENSOR_CASE.key} run "
        f"({SENSOR_CASE.label}): two passes over the teal strip, {which} (docs/figures.md). "
        "The counts below cover the whole run."
    )


def metrics_markdown(runs: Mapping[str, CaseRun], study: SensorStudy, convoy_key: str) -> str:
    """The metrics tables alone (written as metrics.md beside the figures)."""
    return (
        "\n\n".join(
            [
                "# Metrics of the figures' runs",
                "## Every car of every run\n\n" + car_table(runs),
                "## Convoy gaps along the boundary (Figs. 10–11)\n\n"
                + gap_table(runs[convoy_key].metrics),
                "## Crossing decisions on the same samples (Figs. 3–5)\n\n"
                + _window_words(study)
                + "\n\n"
                + decision_table(study),
            ]
        )
        + "\n"
    )


def results_markdown(
    runs: Mapping[str, CaseRun],
    study: SensorStudy,
    comparisons: Sequence[Comparison],
    figures: Mapping[str, Path],
    convoy_key: str,
    document_path: Path,
    duration_scale: float,
    version: str,
    out_dir: Path,
) -> str:
    """docs/results.md: the comparison with the paper, the metrics, and the figures (linked
    relative to where the document is written)."""
    base = Path(document_path).resolve().parent
    scale = "" if duration_scale == 1.0 else f" --duration-scale {duration_scale:g}"
    cases = ", ".join(
        f"`{r.case.scenario_file}` (seed {r.scenario.seed}, {r.scenario.duration_s:g} s)"
        for r in runs.values()
    )
    links = "\n".join(
        f"![{caption}]({Path(os.path.relpath(Path(p).resolve(), base)).as_posix()})"
        for caption, p in figures.items()
    )
    parts = [
        "# Results: the paper's figures, reproduced",
        f"Written by `tidemark figures --out {Path(out_dir).as_posix()} --results "
        f"{Path(document_path).as_posix()}{scale}` (tidemark {version}) from seeded "
        f"in-process runs of {cases}. Every number "
        "below comes from those runs (their metrics.json, and the replay of one run's samples "
        "for Figs. 3–5); docs/figures.md says how each figure is made and how each claim of "
        "the paper is tested. The paper reports no numbers for these runs, only its plots and "
        "what its text says of them.",
        "## How each case compares with the paper\n\n" + comparison_table(comparisons),
        "## Metrics of every run\n\nLengths in cm, shares in %; cross-track errors are the "
        "sensor's distance from the black/teal edge (docs/algorithm.md §6).\n\n" + car_table(runs),
        "### Convoy gaps along the boundary (Figs. 10–11)\n\n"
        + gap_table(runs[convoy_key].metrics),
        "### Crossing decisions on the same samples (Figs. 3–5)\n\n"
        + _window_words(study)
        + "\n\n"
        + decision_table(study),
        "## Figures\n\n" + links,
    ]
    return "\n\n".join(parts) + "\n"
