"""`tidemark figures` as one function: run the cases, compute, draw, write the tables."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from deploy.figures import views
from deploy.figures.cases import (
    CASES,
    CONVOY,
    FIG6,
    FIG7,
    FIG8,
    FIG9,
    PATH_CASES,
    REFERENCE_CASE,
    SENSOR_CASE,
    SNAPSHOT_INTERVAL_S,
)
from deploy.figures.compare import (
    Comparison,
    compare_convoy,
    compare_fast,
    compare_fig6,
    compare_reference,
    compare_sensor,
)
from deploy.figures.document import metrics_markdown, results_markdown
from deploy.figures.plot_paths import plot_car_paths, plot_path, plot_snapshots
from deploy.figures.plot_sensor import plot_decisions, plot_fig3
from deploy.figures.runs import CaseRun, check_duration_scale, run_cases
from deploy.figures.signals import sensor_study
from deploy.outputs import tidemark_version
from scenario.model import convoy_order

FIGURE_FILES = {
    "fig03": "fig03_sensor_raw_vs_prefiltered.png",
    "fig04": "fig04_cusum_raw.png",
    "fig05": "fig05_cusum_prefiltered.png",
    "fig06": "fig06_path_improved_raw_030.png",
    "fig07": "fig07_path_improved_prefilter_030.png",
    "fig08": "fig08_path_bangbang_raw_048.png",
    "fig09": "fig09_path_improved_raw_048.png",
    "fig10": "fig10_convoy_snapshots.png",
    "fig11": "fig11_convoy_paths.png",
}
METRICS_FILE = "metrics.md"


@dataclass(frozen=True)
class FiguresOutput:
    figures: dict[str, Path]
    """The PNG of each figure, by key (fig03 … fig11)."""
    metrics_table: Path
    results: Path | None
    comparisons: list[Comparison]
    runs: dict[str, CaseRun]


def make_figures(
    out_dir: Path,
    duration_scale: float = 1.0,
    results_path: Path | None = None,
    *,
    progress: bool = True,
) -> FiguresOutput:
    """Run every case (durations times `duration_scale`), write the PNGs of Figs. 3–11 and
    metrics.md into out_dir (and each run's outputs under out_dir/runs/), and, given
    results_path, the results document there."""
    scale = check_duration_scale(duration_scale)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    runs = run_cases(CASES, out_dir, scale, progress=progress)
    files = {key: out_dir / name for key, name in FIGURE_FILES.items()}

    study = sensor_study(runs[SENSOR_CASE.key].run)
    plot_fig3(study, files["fig03"])
    plot_decisions(study, study.raw, 4, "raw", files["fig04"])
    plot_decisions(study, study.filtered, 5, "pre-filtered", files["fig05"])

    for case in PATH_CASES:
        r = runs[case.key]
        car_id = r.scenario.cars[0].id
        plot_path(
            views.tape_rings(r.run.surface),
            views.car_path(r.run, car_id),
            r.metrics["cars"][str(car_id)],
            f"Fig. {case.figures[0]} — car path: {case.label}",
            f"seed {r.scenario.seed}, {r.metrics['fleet']['sim_time_s']:g} s",
            files[case.key],
        )

    convoy = runs[CONVOY.key]
    order = convoy_order(convoy.scenario)
    rings = views.tape_rings(convoy.run.surface)
    interval_s = SNAPSHOT_INTERVAL_S * scale
    plot_snapshots(
        rings,
        views.snapshots(convoy.run, order, interval_s),
        interval_s,
        f"Fig. 10 — convoy of {len(order)} cars, eq. 7 (seed {convoy.scenario.seed})",
        files["fig10"],
    )
    plot_car_paths(
        rings,
        {car_id: views.car_path(convoy.run, car_id) for car_id in order},
        convoy.metrics["cars"],
        f"Fig. 11 — paths of the individual cars of Fig. 10 (seed {convoy.scenario.seed})",
        files["fig11"],
    )

    comparisons = compare_sensor(study) + _compare_cases(runs)
    metrics_path = out_dir / METRICS_FILE
    metrics_path.write_text(metrics_markdown(runs, study, CONVOY.key), encoding="utf-8")
    if results_path is not None:
        results_path = Path(results_path)
        results_path.parent.mkdir(parents=True, exist_ok=True)
        captions = {_caption(key): path for key, path in files.items()}
        text = results_markdown(
            runs,
            study,
            comparisons,
            captions,
            CONVOY.key,
            results_path,
            scale,
            tidemark_version(),
            out_dir,
        )
        results_path.write_text(text, encoding="utf-8")
    return FiguresOutput(files, metrics_path, results_path, comparisons, runs)


def _car(run: CaseRun) -> dict:
    return run.metrics["cars"][str(run.scenario.cars[0].id)]


def _compare_cases(runs: dict[str, CaseRun]) -> list[Comparison]:
    reference = _car(runs[REFERENCE_CASE.key])
    others = {c.key: _car(runs[c.key]) for c in PATH_CASES if c is not REFERENCE_CASE}
    return [
        compare_fig6(FIG6, _car(runs[FIG6.key])),
        compare_reference(FIG7, reference, others),
        compare_fast(FIG8, _car(runs[FIG8.key]), reference),
        compare_fast(FIG9, _car(runs[FIG9.key]), reference),
        compare_convoy(CONVOY, runs[CONVOY.key].metrics),
    ]


_CAPTIONS = {
    "fig03": "Fig. 3: raw (top) and pre-filtered (bottom) IR samples over two passes over teal",
    "fig04": "Fig. 4: CUSUM (top) and steering decisions (bottom) on the raw samples",
    "fig05": "Fig. 5: CUSUM (top) and steering decisions (bottom) on the pre-filtered samples",
    "fig10": "Fig. 10: the convoy's positions, snapshots superimposed",
    "fig11": "Fig. 11: the path of each car of the convoy",
}


def _caption(key: str) -> str:
    if key in _CAPTIONS:
        return _CAPTIONS[key]
    case = next(c for c in PATH_CASES if c.key == key)
    return f"Fig. {case.figures[0]}: car path, {case.label}"
