"""Settings of the CUSUM pair for a fleet's measured sensors (`tidemark calibrate`): B halfway
between the fleet's black and teal, c_u and c_l in the same proportion to the contrast as the
scenario's, and the smallest flip threshold h at which no car's false crossing on a strip
comes sooner, on average, than a chosen number of samples (`analysis.cusum_chain`)."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from analysis import cusum_chain
from analysis.cusum_chain import BLACK_SUM, TEAL_SUM, Detector
from analysis.detector_table import FALSE_CROSSINGS, Levels
from analysis.level_fit import LevelFit
from analysis.reading_pmf import reading_pmf

BISECTIONS = 12
"""Halvings of the bracket for h: 8·h / 2¹² is a fraction of a count."""


@dataclass(frozen=True)
class Proposal:
    detector: Detector
    target_samples: float
    arl: dict[int, dict[str, float]]
    """Each car's expected run length to each false crossing it has the levels for [samples]."""
    delay: dict[int, dict[str, float]]
    """Each car's expected delay at each true crossing [samples]."""
    worst: tuple[int, str]
    """The car and false crossing that set h."""


def _pmf(fit: LevelFit, surface: str) -> np.ndarray:
    return reading_pmf(fit.levels[surface], fit.noise_std, fit.spike_prob, fit.spike_amplitude)


def _strip_arls(detector: Detector, fits: dict[int, LevelFit]) -> dict[tuple[int, str], float]:
    arls = {}
    for car, fit in fits.items():
        for case in FALSE_CROSSINGS:
            if case.surface != "grey" and fit.seen(case.surface):
                level = fit.levels[case.surface]
                arls[(car, case.label)] = cusum_chain.false_crossing_arl(
                    detector, case.which, level, _pmf(fit, case.surface)
                )
    return arls


def propose(
    fits: dict[int, LevelFit], base: Detector, nominal: Levels, target_samples: float
) -> Proposal:
    """The proposal for cars with these fitted sensors, from the scenario's detector `base`
    and nominal levels; ValueError unless some car saw both strips."""
    both = [f for f in fits.values() if f.seen("black") and f.seen("teal")]
    if not both:
        raise ValueError("no car has samples on both strips: nothing to set B between")
    black = float(np.mean([f.levels["black"] for f in both]))
    teal = float(np.mean([f.levels["teal"] for f in both]))
    scale = (teal - black) / (nominal.teal - nominal.black)
    shaped = replace(
        base,
        threshold_b=round(0.5 * (black + teal), 1),
        drift_up=round(base.drift_up * scale, 1),
        drift_low=round(base.drift_low * scale, 1),
    )
    lo, hi = 0.0, 8.0 * base.flip_threshold
    reached = min(_strip_arls(replace(shaped, flip_threshold=hi), fits).values())
    if reached < target_samples:
        raise ValueError(
            f"no flip threshold up to {hi:g} counts makes a false crossing on a strip as rare "
            f"as one in {target_samples:.0f} samples (at {hi:g}: one in {reached:.0f}); the "
            "cars' strips read too close to B for these noise levels"
        )
    for _ in range(BISECTIONS):
        mid = 0.5 * (lo + hi)
        worst = min(_strip_arls(replace(shaped, flip_threshold=mid), fits).values())
        lo, hi = (mid, hi) if worst < target_samples else (lo, mid)
    detector = replace(shaped, flip_threshold=float(math.ceil(hi)))
    strips = _strip_arls(detector, fits)
    arl: dict[int, dict[str, float]] = {car: {} for car in fits}
    for (car, label), value in strips.items():
        arl[car][label] = value
    delay: dict[int, dict[str, float]] = {car: {} for car in fits}
    for car, fit in fits.items():
        if fit.seen("grey"):
            arl[car][FALSE_CROSSINGS[0].label] = cusum_chain.false_crossing_arl(
                detector, TEAL_SUM, fit.levels["grey"], _pmf(fit, "grey")
            )
        if fit.seen("black") and fit.seen("teal"):
            b, t = _pmf(fit, "black"), _pmf(fit, "teal")
            delay[car]["black → teal"] = cusum_chain.detection_delay(
                detector, TEAL_SUM, fit.levels["black"], b, t
            )
            delay[car]["teal → black"] = cusum_chain.detection_delay(
                detector, BLACK_SUM, fit.levels["teal"], t, b
            )
    worst_key = min(strips, key=strips.get)
    return Proposal(detector, target_samples, arl, delay, worst_key)


def car_calibration(fit: LevelFit, nominal: Levels) -> tuple[float, float]:
    """(adc_gain, adc_offset) mapping the nominal levels onto the car's fitted ones, by least
    squares over the surfaces it saw (the scenario's per-car keys)."""
    pairs = [(nominal.of(s), fit.levels[s]) for s in ("black", "grey", "teal") if fit.seen(s)]
    if len(pairs) < 2:
        raise ValueError("a car's gain and offset need two surfaces or more")
    x, y = np.array(pairs).T
    gain, offset = np.polyfit(x, y, 1)
    return float(gain), float(offset)
