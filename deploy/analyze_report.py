"""What `tidemark analyze` computes and writes: the detector's tables over the neighbourhood
of its settings, its curves against h, the geometry beside a run, as analysis.md and PNGs."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from analysis import cusum_chain, monte_carlo
from analysis.cusum_chain import TEAL_SUM, Detector
from analysis.detector_table import (
    CROSSINGS,
    FALSE_CROSSINGS,
    MC_SAMPLES,
    ArlRow,
    DelayRow,
    Levels,
    agreement,
    arl_row,
    delay_row,
    neighbourhood,
)
from analysis.geometry import overshoot_m, zigzag_rms_m
from analysis.monte_carlo import Noise
from analysis.reading_pmf import reading_pmf
from deploy import analyze_text
from deploy.analyze_text import number
from scenario.agent_params import AgentParams

H_FACTORS = (0.4, 0.6, 0.8, 1.0, 1.25, 1.5, 2.0, 2.5, 3.0)
"""The curves' flip thresholds, as multiples of the scenario's h."""
RUN_S = 60.0
"""The scenario's own run beside the geometry [s]."""
PROG_NAME = "tidemark analyze"
ARL_TOLERANCE = 0.20
DELAY_TOLERANCE_SAMPLES = 1.0
"""Issue 20's agreement: ARL within 20 %, delay within one sample."""


@dataclass(frozen=True)
class Inputs:
    detector: Detector
    levels: Levels
    noise: Noise
    params: AgentParams


@dataclass(frozen=True)
class Curve:
    label: str
    h: list[float]
    arl_theory: list[float]
    arl_measured: list[float]
    delay_theory: list[float]
    delay_measured: list[float]
    siegmund: list[float]
    siegmund_long_run: list[float]


def write_analysis(
    scenario,
    inputs: Inputs,
    out: Path,
    doc: Path,
    *,
    seed: int = 0,
    mc_samples: float = MC_SAMPLES,
    around: bool = True,
    h_factors: tuple[float, ...] = H_FACTORS,
    run_s: float = RUN_S,
    progress: Callable[[str], None] = lambda text: None,
) -> None:
    base = inputs.detector
    settings = neighbourhood(base, inputs.noise) if around else [("default", base, inputs.noise)]
    arl_rows: list[ArlRow] = []
    delay_rows: list[DelayRow] = []
    for label, detector, noise in settings:
        for case in FALSE_CROSSINGS:
            arl_rows.append(arl_row(label, detector, case, inputs.levels, noise, seed, mc_samples))
        for case in CROSSINGS:
            delay_rows.append(delay_row(label, detector, case, inputs.levels, noise, seed))
        progress(f"{PROG_NAME}: {label} done")
    gains = [base.gain, None] if base.gain is not None else [None, 0.7]
    curves = [curve_of(replace(base, gain=g), inputs, seed, mc_samples, h_factors) for g in gains]
    progress(f"{PROG_NAME}: curves done")
    tradeoff = {
        _gain_label(g): _tradeoff(replace(base, gain=g), inputs, h_factors)
        for g in (None, 0.5, 0.7, 0.9)
    }
    equal_delay = None if base.gain is None else raw_at_equal_delay(base, inputs)
    run_figures = _run_figures(scenario, run_s)
    progress(f"{PROG_NAME}: the scenario's run done")
    out.mkdir(parents=True, exist_ok=True)
    doc.parent.mkdir(parents=True, exist_ok=True)
    plots = _plots(curves, tradeoff, base, inputs, out)
    text = markdown(
        scenario, inputs, arl_rows, delay_rows, curves, run_figures, plots, doc, equal_delay
    )
    doc.write_text(text)


def _gain_label(gain: float | None) -> str:
    return "raw samples" if gain is None else f"pre-filter G = {gain:g}"


def _pmf(inputs: Inputs, surface: str) -> np.ndarray:
    n = inputs.noise
    return reading_pmf(inputs.levels.of(surface), n.noise_std, n.spike_prob, n.spike_amplitude)


def curve_of(
    detector: Detector, inputs: Inputs, seed: int, mc_samples: float, h_factors=H_FACTORS
) -> Curve:
    """ARL on the grey asphalt (false teal) and delay black → teal against h."""
    black, teal = _pmf(inputs, "black"), _pmf(inputs, "teal")
    fields: dict[str, list[float]] = {k: [] for k in Curve.__dataclass_fields__ if k != "label"}
    grey_case, crossing = FALSE_CROSSINGS[0], CROSSINGS[0]
    for i, factor in enumerate(h_factors):
        d = replace(detector, flip_threshold=factor * detector.flip_threshold)
        point_seed = seed + 1 + i  # each point its own streams: their errors independent
        row = arl_row("", d, grey_case, inputs.levels, inputs.noise, point_seed, mc_samples)
        fields["h"].append(d.flip_threshold)
        fields["arl_theory"].append(row.theory)
        fields["arl_measured"].append(math.nan if row.measured is None else row.measured.mean)
        fields["siegmund"].append(row.siegmund)
        fields["siegmund_long_run"].append(row.siegmund_long_run)
        level_black = inputs.levels.black
        fields["delay_theory"].append(
            cusum_chain.detection_delay(d, TEAL_SUM, level_black, black, teal)
        )
        fields["delay_measured"].append(
            monte_carlo.detection_delay(
                d, crossing.which, level_black, inputs.levels.teal, inputs.noise, 4000, point_seed
            ).mean
        )
    return Curve(_gain_label(detector.gain), **fields)


def _tradeoff(detector: Detector, inputs: Inputs, h_factors) -> tuple[list[float], list[float]]:
    """(delay black → teal, ARL of false teal on grey) in theory, as h runs over h_factors."""
    grey, black, teal = (_pmf(inputs, s) for s in ("grey", "black", "teal"))
    delays, arls = [], []
    for factor in h_factors:
        d = replace(detector, flip_threshold=factor * detector.flip_threshold)
        delays.append(cusum_chain.detection_delay(d, TEAL_SUM, inputs.levels.black, black, teal))
        arls.append(cusum_chain.false_crossing_arl(d, TEAL_SUM, inputs.levels.grey, grey))
    return delays, arls


@dataclass(frozen=True)
class EqualDelay:
    """The raw-sample detector whose delay black → teal is the pre-filtered one's."""

    h: float
    delay: float
    arl: dict[str, float]
    """False-crossing ARL by case label, raw samples at h [samples]."""


def raw_at_equal_delay(base: Detector, inputs: Inputs, steps: int = 14) -> EqualDelay:
    """Bisect the flip threshold of raw samples (the delay grows with h) for the delay black →
    teal of `base` with its pre-filter; the raw detector's false-crossing ARLs there."""
    black, teal = _pmf(inputs, "black"), _pmf(inputs, "teal")
    lb = inputs.levels.black

    def delay_of(d: Detector) -> float:
        return cusum_chain.detection_delay(d, TEAL_SUM, lb, black, teal)

    target = delay_of(base)
    lo, hi = 0.0, 8.0 * base.flip_threshold
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        lo, hi = (
            (mid, hi)
            if delay_of(replace(base, gain=None, flip_threshold=mid)) < target
            else (lo, mid)
        )
    raw = replace(base, gain=None, flip_threshold=round(0.5 * (lo + hi)))
    arl = {
        case.label: cusum_chain.false_crossing_arl(
            raw, case.which, inputs.levels.of(case.surface), _pmf(inputs, case.surface)
        )
        for case in FALSE_CROSSINGS
    }
    return EqualDelay(raw.flip_threshold, delay_of(raw), arl)


def _run_figures(scenario, run_s: float) -> dict:
    """The scenario run in process for run_s: each car's rms and max cross-track [m]."""
    from deploy.inprocess import InProcessRun
    from scenario.model import Scenario

    short = Scenario.model_validate({**scenario.model_dump(), "duration_s": run_s})
    run = InProcessRun(short)
    run.run()
    cars = run.metrics()["cars"].values()
    return {
        "rms_m": [c["rms_cross_track_m"] for c in cars],
        "max_m": [c["max_cross_track_m"] for c in cars],
        "speed_mps": short.agent.speed,
        "run_s": run_s,
    }


def _plots(curves: list[Curve], tradeoff, base: Detector, inputs: Inputs, out: Path) -> dict:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = {"arl": "arl_grey_vs_h.png", "delay": "delay_vs_h.png", "tradeoff": "tradeoff.png"}
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for curve, colour in zip(curves, ("tab:blue", "tab:orange"), strict=False):
        ax.semilogy(curve.h, curve.arl_theory, "-", color=colour, label=f"{curve.label}: chain")
        ax.semilogy(curve.h, curve.arl_measured, "o", color=colour, label="  Monte Carlo")
        ax.semilogy(curve.h, curve.siegmund, "--", color=colour, label="  Siegmund")
        if curve.label != "raw samples":
            ax.semilogy(curve.h, curve.siegmund_long_run, ":", color=colour, label="  long-run σ")
    ax.axvline(base.flip_threshold, color="grey", lw=0.8)
    _finish(plt, fig, ax, "samples to a false teal on grey", out / names["arl"], legend_size=7)

    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for curve, colour in zip(curves, ("tab:blue", "tab:orange"), strict=False):
        ax.plot(curve.h, curve.delay_theory, "-", color=colour, label=f"{curve.label}: chain")
        ax.plot(curve.h, curve.delay_measured, "o", color=colour, label="  Monte Carlo")
    ax.axvline(base.flip_threshold, color="grey", lw=0.8)
    _finish(plt, fig, ax, "delay black → teal [samples]", out / names["delay"])

    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    colours = {}
    for label, (delays, arls) in tradeoff.items():
        (line,) = ax.semilogy(delays, arls, "-o", ms=3, label=f"{label}: chain")
        colours[label] = line.get_color()
    for curve in curves:  # the curves' Monte Carlo points, the same h
        ax.semilogy(
            curve.delay_measured,
            curve.arl_measured,
            "x",
            ms=6,
            color=colours.get(curve.label, "k"),
            label=f"{curve.label}: Monte Carlo",
        )
    _finish(
        plt,
        fig,
        ax,
        "samples to a false teal on grey",
        out / names["tradeoff"],
        xlabel="delay black → teal [samples]",
    )
    return {k: out / v for k, v in names.items()}


def _finish(plt, fig, ax, ylabel: str, path: Path, *, xlabel=None, legend_size=8) -> None:
    """Label, legend and grid a plot, save it and close it."""
    ax.set(xlabel=xlabel or "flip threshold h [counts]", ylabel=ylabel)
    ax.legend(fontsize=legend_size)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _measured_text(row: ArlRow) -> str:
    m = row.measured
    if m is None:
        return "not measured"
    bound = "≥ " if m.censored else ""
    return f"{bound}{number(m.mean)} ± {number(2 * m.std_error)}"


def arl_table(rows: list[ArlRow]) -> str:
    lines = [
        "| setting | case | chain | Monte Carlo (± 2 s.e.) | MC / chain | Siegmund | "
        "Siegmund, long-run σ |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        ratio = agreement(r)
        lines.append(
            f"| {r.setting} | {r.case} | {number(r.theory)} | {_measured_text(r)} | "
            f"{'—' if math.isnan(ratio) else f'{ratio:.2f}'} | {number(r.siegmund)} | "
            f"{number(r.siegmund_long_run)} |"
        )
    return "\n".join(lines)


def delay_table(rows: list[DelayRow]) -> str:
    lines = [
        "| setting | crossing | chain [samples] | Monte Carlo [samples] | difference |",
        "|---|---|---|---|---|",
    ]
    for r in rows:
        m = r.measured
        lines.append(
            f"| {r.setting} | {r.case} | {r.theory:.2f} | {m.mean:.2f} ± {2 * m.std_error:.2f} "
            f"| {m.mean - r.theory:+.2f} |"
        )
    return "\n".join(lines)


def disagreements(arl_rows: list[ArlRow], delay_rows: list[DelayRow]) -> list[str]:
    """The rows where the chain and the Monte Carlo figure disagree beyond issue 20's bounds."""
    found = []
    for r in arl_rows:
        ratio = agreement(r)
        if r.measured is not None and abs(ratio - 1.0) > ARL_TOLERANCE:
            censored = f", {r.measured.censored} streams censored" if r.measured.censored else ""
            found.append(f"{r.setting}, {r.case}: MC / chain {ratio:.2f}{censored}")
    for r in delay_rows:
        if abs(r.measured.mean - r.theory) > DELAY_TOLERANCE_SAMPLES:
            found.append(f"{r.setting}, {r.case}: {r.measured.mean - r.theory:+.2f} samples")
    return found


def geometry_table(inputs: Inputs, delay_rows: list[DelayRow], run_figures: dict) -> str:
    p = inputs.params
    default = [r for r in delay_rows if r.setting == "default"]
    delay = float(np.mean([r.theory for r in default]))
    lines = [
        "| speed [m/s] | θ at the edge | delay [samples] | past the edge [cm] | zigzag rms [cm] |",
        "|---|---|---|---|---|",
    ]
    for speed in sorted({p.speed_mps, 0.30, 0.48}):
        for theta in sorted({p.theta_ref_map_rad, p.theta_ref_rad}):
            past = overshoot_m(speed, delay, p.sample_period_s, theta, p.step_rate_rad_s)
            lines.append(
                f"| {speed:.2f} | {math.degrees(theta):.0f}° | {delay:.2f} | "
                f"{100 * past:.2f} | {100 * zigzag_rms_m(past):.2f} |"
            )
    rms, worst = run_figures["rms_m"], run_figures["max_m"]
    lines.append("")
    lines.append(
        f"The scenario's own run ({run_figures['run_s']:g} s in process, {len(rms)} car(s) at "
        f"{run_figures['speed_mps']:.2f} m/s): rms cross-track "
        f"{100 * min(rms):.2f}–{100 * max(rms):.2f} cm, max {100 * max(worst):.1f} cm."
    )
    return "\n".join(lines)


def markdown(
    scenario, inputs, arl_rows, delay_rows, curves, run_figures, plots, doc, equal_delay
) -> str:
    return analyze_text.document(
        scenario=scenario,
        inputs=inputs,
        arl_table=arl_table(arl_rows),
        delay_table=delay_table(delay_rows),
        disagreements=disagreements(arl_rows, delay_rows),
        geometry=geometry_table(inputs, delay_rows, run_figures),
        arl_rows=arl_rows,
        curves=curves,
        equal_delay=equal_delay,
        plots={k: Path(_relative(v, doc.parent)) for k, v in plots.items()},
    )


def _relative(path: Path, start: Path) -> str:
    import os

    return os.path.relpath(path, start)
