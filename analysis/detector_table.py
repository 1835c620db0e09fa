"""The detector's figures over a neighbourhood of its settings: each average run length to a
false crossing and each detection delay, in theory (`analysis.cusum_chain`, and Siegmund's
approximation) beside the Monte Carlo figure (`analysis.monte_carlo`)."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from analysis import cusum_chain, monte_carlo
from analysis.cusum_chain import BLACK_SUM, TEAL_SUM, Detector
from analysis.monte_carlo import Measured, Noise
from analysis.reading_pmf import pmf_mean_std, reading_pmf
from analysis.siegmund import cusum_arl, filtered_std

MC_MAX_ARL = 20_000.0
"""Run lengths longer than this [samples] are not measured: the streams would cost minutes."""
MC_SAMPLES = 4e6
"""Stream-samples a Monte Carlo figure may take (about a second); streams = this / (8·ARL)."""


@dataclass(frozen=True)
class Levels:
    """Noise-free readings of the three surfaces [counts] (the scenario's [sensor.adc])."""

    black: float = 250.0
    teal: float = 800.0
    grey: float = 400.0

    def of(self, surface: str) -> float:
        return float(getattr(self, surface))


@dataclass(frozen=True)
class FalseCrossing:
    label: str
    which: str
    surface: str


@dataclass(frozen=True)
class Crossing:
    label: str
    which: str
    surface_from: str
    surface_to: str


FALSE_CROSSINGS = (
    FalseCrossing("false teal on the grey asphalt", TEAL_SUM, "grey"),
    FalseCrossing("false teal on the black strip", TEAL_SUM, "black"),
    FalseCrossing("false black on the teal strip", BLACK_SUM, "teal"),
)
CROSSINGS = (
    Crossing("black → teal", TEAL_SUM, "black", "teal"),
    Crossing("teal → black", BLACK_SUM, "teal", "black"),
)


@dataclass(frozen=True)
class ArlRow:
    setting: str
    case: str
    theory: float
    siegmund: float
    siegmund_long_run: float
    measured: Measured | None
    """None: longer than `MC_MAX_ARL`, not measured."""


@dataclass(frozen=True)
class DelayRow:
    setting: str
    case: str
    theory: float
    measured: Measured


def neighbourhood(base: Detector, noise: Noise) -> list[tuple[str, Detector, Noise]]:
    """The settings one step from `base` in each of h, c_u, c_l, B and G (and raw samples),
    and the sensor's noise one step from `noise` in σ and in the spike rate, each with the
    noise it is read under."""
    h, cu, cl, b = base.flip_threshold, base.drift_up, base.drift_low, base.threshold_b
    detectors = [("default", base)]
    detectors += [(f"h = {v:g}", replace(base, flip_threshold=v)) for v in (0.5 * h, 1.5 * h)]
    detectors += [(f"c_u = {v:g}", replace(base, drift_up=v)) for v in (cu - 20.0, cu + 40.0)]
    detectors += [(f"c_l = {v:g}", replace(base, drift_low=v)) for v in (cl - 40.0, cl + 40.0)]
    detectors += [(f"B = {v:g}", replace(base, threshold_b=v)) for v in (b - 50.0, b + 50.0)]
    if base.gain is None:
        detectors += [(f"G = {g:g}", replace(base, gain=g)) for g in (0.5, 0.7, 0.9)]
    else:
        g = base.gain
        detectors += [(f"G = {v:g}", replace(base, gain=v)) for v in (g - 0.2, min(g + 0.2, 1.0))]
        detectors += [("raw samples", replace(base, gain=None))]
    settings = [(label, detector, noise) for label, detector in detectors]
    sigma, p = noise.noise_std, noise.spike_prob
    settings += [
        (f"σ = {v:g}", base, replace(noise, noise_std=v)) for v in (2 / 3 * sigma, 4 / 3 * sigma)
    ]
    settings += [
        (f"spike rate {v:g}", base, replace(noise, spike_prob=v)) for v in (0.0, min(2 * p, 1.0))
    ]
    return settings


def _siegmund(detector: Detector, which: str, level_mean: float, std: float) -> tuple[float, float]:
    """Siegmund's ARL with the filtered sample's own std, and with the long-run std (σ)."""
    sign, k_ref = detector.sum_of(which)
    mean = sign * level_mean - k_ref
    h = detector.flip_threshold
    marginal = std if detector.gain is None else filtered_std(std, detector.gain)
    return cusum_arl(mean, marginal, h), cusum_arl(mean, std, h)


def arl_row(
    setting: str,
    detector: Detector,
    case: FalseCrossing,
    levels: Levels,
    noise: Noise,
    seed: int,
    mc_samples: float = MC_SAMPLES,
) -> ArlRow:
    level = levels.of(case.surface)
    pmf = reading_pmf(level, noise.noise_std, noise.spike_prob, noise.spike_amplitude)
    theory = cusum_chain.false_crossing_arl(detector, case.which, level, pmf)
    siegmund, long_run = _siegmund(detector, case.which, *pmf_mean_std(pmf))
    measured = None
    if theory <= MC_MAX_ARL:
        max_samples = int(8 * theory) + 50
        streams = int(min(4000, max(500, mc_samples / max_samples)))
        measured = monte_carlo.false_crossing_arl(
            detector, case.which, level, noise, streams, max_samples, seed
        )
    return ArlRow(setting, case.label, theory, siegmund, long_run, measured)


def delay_row(
    setting: str, detector: Detector, case: Crossing, levels: Levels, noise: Noise, seed: int
) -> DelayRow:
    level_from, level_to = levels.of(case.surface_from), levels.of(case.surface_to)
    pmfs = [
        reading_pmf(v, noise.noise_std, noise.spike_prob, noise.spike_amplitude)
        for v in (level_from, level_to)
    ]
    theory = cusum_chain.detection_delay(detector, case.which, level_from, *pmfs)
    measured = monte_carlo.detection_delay(
        detector, case.which, level_from, level_to, noise, 4000, seed
    )
    return DelayRow(setting, case.label, theory, measured)


def agreement(row: ArlRow) -> float:
    """Measured over theory (NaN when not measured)."""
    return math.nan if row.measured is None else row.measured.mean / row.theory
