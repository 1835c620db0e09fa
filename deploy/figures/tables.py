"""The metrics of the figures' runs as markdown tables (every number read from the runs).

Lengths are shown in cm, shares in %; the values are the runs' metrics.json
(`sim_world.metrics`, docs/algorithm.md §6) and the decision counts of the sensor study.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from deploy.figures.compare import Comparison, DecisionCount, decision_count
from deploy.figures.runs import CaseRun
from deploy.figures.signals import SensorStudy, noise_rms
from scenario.model import convoy_order

CAR_HEADER = (
    "Fig.",
    "case",
    "car",
    "seed",
    "run [s]",
    "rms cross-track [cm]",
    "max cross-track [cm]",
    "on tape [%]",
    "progress efficiency",
    "laps",
    "crossings",
    "false crossings",
    "lost events",
    "recoveries",
)


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    """A pipe table; a `|` inside a cell is escaped."""

    def line(cells):
        return "| " + " | ".join(str(c).replace("|", "\\|") for c in cells) + " |"

    return "\n".join([line(header), line(["---"] * len(header)), *(line(r) for r in rows)])


def car_row(figure: str, label: str, car_id: str, seed: int, run_s: float, car: Mapping):
    """One row of the per-car metrics table."""
    return (
        figure,
        label,
        car_id,
        str(seed),
        f"{run_s:g}",
        f"{100 * car['rms_cross_track_m']:.2f}",
        f"{100 * car['max_cross_track_m']:.2f}",
        f"{100 * car['on_tape_fraction']:.1f}",
        f"{car['progress_efficiency']:.3f}",
        str(car["laps"]),
        str(car["crossings_detected"]),
        str(car["false_crossings"]),
        str(car["lost_events"]),
        str(car["recoveries"]),
    )


def car_table(runs: Mapping[str, CaseRun]) -> str:
    """Every car of every run, the single-car cases first, the convoy's cars in its order."""
    rows = []
    for case_run in runs.values():
        case, scenario, metrics = case_run.case, case_run.scenario, case_run.metrics
        figure = "–".join(str(f) for f in case.figures)
        order = convoy_order(scenario) if len(scenario.cars) > 1 else [scenario.cars[0].id]
        for position, car_id in enumerate(order):
            name = str(car_id)
            if len(order) > 1:
                name += " (lead)" if position == 0 else ""
            car = metrics["cars"][str(car_id)]
            rows.append(
                car_row(
                    figure, case.label, name, scenario.seed, metrics["fleet"]["sim_time_s"], car
                )
            )
    return markdown_table(CAR_HEADER, rows)


def gap_table(metrics: Mapping) -> str:
    """The convoy's gaps along the boundary per consecutive pair (metrics.json `fleet.gaps`)."""
    fleet = metrics["fleet"]
    lo, hi = fleet["gap_band_m"]
    rows = [
        (
            pair.replace("_", " → "),
            f"{100 * g['mean_m']:.1f}",
            f"{100 * g['std_m']:.1f}",
            f"{100 * g['min_m']:.1f}",
            f"{100 * g['max_m']:.1f}",
            f"{100 * g['in_band_fraction']:.1f}",
        )
        for pair, g in fleet["gaps"].items()
    ]
    header = (
        "pair (ahead → behind)",
        "mean [cm]",
        "std [cm]",
        "min [cm]",
        "max [cm]",
        f"in band [{100 * lo:g}, {100 * hi:g}] cm [%]",
    )
    return markdown_table(header, rows)


def decision_table(study: SensorStudy) -> str:
    """Figs. 3–5 over the whole run: noise, and crossings declared by each rule."""
    rules: list[tuple[str, str, DecisionCount, float]] = [
        (
            "z > B alone (eq. 1's test)",
            "raw",
            decision_count(study.threshold, study),
            noise_rms(study.raw.z, study.level),
        ),
        (
            "CUSUM (eqs. 3–4), Fig. 4",
            "raw",
            decision_count(study.raw, study),
            noise_rms(study.raw.z, study.level),
        ),
        (
            "CUSUM (eqs. 3–4), Fig. 5",
            f"pre-filtered, G = {study.gain:g}",
            decision_count(study.filtered, study),
            noise_rms(study.filtered.z, study.level),
        ),
    ]
    rows = [
        (
            rule,
            data,
            f"{noise:.1f}",
            str(c.declared),
            str(c.false),
            str(c.false_positives),
            f"{c.false_per_min:.2f}",
        )
        for rule, data, c, noise in rules
    ]
    header = (
        "decision",
        "samples",
        "noise rms [counts]",
        "crossings",
        "false",
        "false positives",
        "false per min",
    )
    return markdown_table(header, rows)


def comparison_table(comparisons: Sequence[Comparison]) -> str:
    """Each figure: what the paper reports beside how the run compares."""
    rows = [(c.figure, c.paper, c.verdict, c.sentence) for c in comparisons]
    return markdown_table(("Fig.", "the paper reports", "verdict", "here"), rows)
