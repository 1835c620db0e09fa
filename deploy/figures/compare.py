"""How each case compares with what the paper reports: a verdict and one sentence, from numbers.

The paper gives no numbers for its runs, only what its plots show; each claim is read here as a
test on the run's metrics, with the bands below (docs/figures.md explains them). A verdict is
"agrees", "partly agrees" (some of the claim holds) or "differs".
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from deploy.figures.cases import Case
from deploy.figures.signals import Decisions, SensorStudy, clear_false, noise_rms
from sim_world.metrics import MATCH_WINDOW_S

CLEAN_ON_TAPE_FRACTION = 0.95
"""Tracking is clean with no lost event and the sensor over the tape at least this often."""
OCCASIONAL_ON_TAPE_FRACTION = 0.80
"""Below this share of time over the tape a car veers off more than occasionally."""
GAP_IN_BAND_FRACTION = 0.90
"""A convoy holds together when each gap stays in its band at least this share of the time."""
VERY_CLEAN_FALSE_RATIO = 0.25
"""Pre-filtered decisions are "very clean" with at most this share of the raw data's false ones."""

AGREES, PARTLY, DIFFERS = "agrees", "partly agrees", "differs"


@dataclass(frozen=True)
class Comparison:
    figure: str
    """The paper's figure(s), e.g. "6" or "10–11"."""
    paper: str
    """What the paper reports."""
    verdict: str
    sentence: str
    """One sentence: the verdict and the numbers behind it."""


@dataclass(frozen=True)
class DecisionCount:
    """A decision rule's crossings over a whole run."""

    declared: int
    false: int
    """Declared crossings no true crossing explains."""
    false_positives: int
    """False ones away from every true crossing (`signals.clear_false`), not merely early."""
    false_per_min: float


def decision_count(decisions: Decisions, study: SensorStudy) -> DecisionCount:
    """Counts of one rule of the study over its whole run."""
    false = int(np.count_nonzero(decisions.false))
    dt = float(study.t_s[1] - study.t_s[0])
    clear = clear_false(decisions.false, study.truth, round(MATCH_WINDOW_S / dt))
    return DecisionCount(
        int(np.count_nonzero(decisions.crossed)),
        false,
        int(np.count_nonzero(clear)),
        60.0 * false / study.duration_s,
    )


def tracking(car: Mapping) -> str:
    """ "clean", "occasional departures" or "frequent departures", from a car's metrics."""
    if car["on_tape_fraction"] < OCCASIONAL_ON_TAPE_FRACTION:
        return "frequent departures"
    if car["lost_events"] == 0 and car["on_tape_fraction"] >= CLEAN_ON_TAPE_FRACTION:
        return "clean"
    return "occasional departures"


def _tracking_words(car: Mapping) -> str:
    return (
        f"on the tape {100 * car['on_tape_fraction']:.0f} % of the time, lost events "
        f"{car['lost_events']}, max {100 * car['max_cross_track_m']:.1f} cm and rms "
        f"{100 * car['rms_cross_track_m']:.1f} cm off the edge, false crossings "
        f"{car['false_crossings']} of {car['crossings_detected']} detected"
    )


def _figure(case: Case) -> str:
    return "–".join(str(f) for f in case.figures)


def compare_fig6(case: Case, car: Mapping) -> Comparison:
    """Fig. 6: follows the boundary but veers off occasionally (false positives)."""
    band = tracking(car)
    if band == "occasional departures":
        verdict, how = AGREES, "it follows the edge and veers off now and then"
    elif band == "frequent departures":
        verdict, how = PARTLY, "it veers off as the paper says, but more than occasionally"
    else:
        verdict, how = DIFFERS, "it does not veer off"
    return Comparison(
        _figure(case),
        case.paper_reports,
        verdict,
        f"{verdict.capitalize()}: {how} ({_tracking_words(car)}).",
    )


def compare_reference(case: Case, car: Mapping, others: Mapping[str, Mapping]) -> Comparison:
    """Fig. 7: follows the boundary cleanly, the most reliable of the single-car cases."""
    clean = tracking(car) == "clean"
    best = all(
        (car["lost_events"], car["rms_cross_track_m"]) <= (o["lost_events"], o["rms_cross_track_m"])
        for o in others.values()
    )
    verdict = AGREES if clean and best else PARTLY if clean or best else DIFFERS
    rank = "the most reliable" if best else "not the most reliable"
    return Comparison(
        _figure(case),
        case.paper_reports,
        verdict,
        f"{verdict.capitalize()}: tracking is {'clean' if clean else tracking(car)} and "
        f"{rank} of the four single-car cases (fewest lost events, then lowest rms); "
        f"{_tracking_words(car)}.",
    )


def compare_fast(case: Case, car: Mapping, reference: Mapping) -> Comparison:
    """Figs. 8–9: successful following, with larger departures than at 0.30 m/s (Fig. 7)."""
    clean = tracking(car) == "clean"
    larger = car["max_cross_track_m"] > reference["max_cross_track_m"]
    verdict = AGREES if clean and larger else PARTLY if clean or larger else DIFFERS
    follows = "follows the edge" if clean else f"does not follow cleanly ({tracking(car)})"
    wider = "wider" if larger else "no wider"
    return Comparison(
        _figure(case),
        case.paper_reports,
        verdict,
        f"{verdict.capitalize()}: the car {follows}, with departures {wider} than at 0.30 m/s "
        f"(max {100 * car['max_cross_track_m']:.1f} cm against "
        f"{100 * reference['max_cross_track_m']:.1f} cm for Fig. 7); {_tracking_words(car)}.",
    )


def compare_convoy(case: Case, metrics: Mapping) -> Comparison:
    """Figs. 10–11: three cars keep a convoy while each tracks the boundary."""
    cars = metrics["cars"]
    gaps = metrics["fleet"].get("gaps", {})
    clean = [car_id for car_id, car in cars.items() if tracking(car) == "clean"]
    held = [
        pair
        for pair, g in gaps.items()
        if g["in_band_fraction"] >= GAP_IN_BAND_FRACTION and g["min_m"] > 0.0
    ]
    all_clean, all_held = len(clean) == len(cars), bool(gaps) and len(held) == len(gaps)
    verdict = AGREES if all_clean and all_held else PARTLY if all_clean or all_held else DIFFERS
    in_band = ", ".join(
        f"{pair.replace('_', '→')} {100 * g['in_band_fraction']:.0f} %" for pair, g in gaps.items()
    )
    lost = sum(car["lost_events"] for car in cars.values())
    return Comparison(
        _figure(case),
        case.paper_reports,
        verdict,
        f"{verdict.capitalize()}: {len(clean)} of {len(cars)} cars track cleanly ({lost} lost "
        f"events in all), the gaps stay in their band [{metrics['fleet']['gap_band_m'][0]:g}, "
        f"{metrics['fleet']['gap_band_m'][1]:g}] m for {in_band} of the time, and the closest "
        f"two cars come within {100 * metrics['fleet']['min_gap_m']:.1f} cm.",
    )


def compare_sensor(study: SensorStudy) -> list[Comparison]:
    """Figs. 3–5: the pre-filter's damping, and the false decisions on raw and filtered data."""
    raw_rms = noise_rms(study.raw.z, study.level)
    filtered_rms = noise_rms(study.filtered.z, study.level)
    theory = np.sqrt(study.gain / (2.0 - study.gain))
    fig3 = AGREES if filtered_rms < raw_rms else DIFFERS
    threshold = decision_count(study.threshold, study)
    raw = decision_count(study.raw, study)
    filtered = decision_count(study.filtered, study)
    if 0 < raw.false < threshold.false:
        fig4 = AGREES
    elif raw.false < threshold.false:
        fig4 = PARTLY
    else:
        fig4 = DIFFERS
    if filtered.false <= VERY_CLEAN_FALSE_RATIO * raw.false:
        fig5 = AGREES
    elif filtered.false < raw.false:
        fig5 = PARTLY
    else:
        fig5 = DIFFERS
    return [
        Comparison(
            "3",
            'Fig. 3: the raw ADC data is noisy (false highs on black "circa 2 sec"); the '
            "pre-filter (eqs. 5–6) weakly damps it",
            fig3,
            f"{fig3.capitalize()}: the pre-filter (G = {study.gain:g}) cuts the noise about the "
            f"noise-free reading from {raw_rms:.0f} to {filtered_rms:.0f} counts rms (a ratio of "
            f"{filtered_rms / raw_rms:.2f}; {theory:.2f} for white noise).",
        ),
        Comparison(
            "4",
            'Fig. 4: the CUSUM on raw data is "a significant improvement over the raw data, yet '
            'still leading to occasional decision changes where they ought not to be"',
            fig4,
            f"{fig4.capitalize()}: on the same samples, the raw samples against B alone make "
            f"{threshold.false} false decisions ({threshold.false_per_min:.0f}/min), the CUSUM "
            f"on them {raw.false} of its {raw.declared} ({raw.false_per_min:.1f}/min), "
            f"{raw.false_positives} of them false positives away from any true crossing.",
        ),
        Comparison(
            "5",
            'Fig. 5: "after the signal was damped using the pre-filter the result is very clean"',
            fig5,
            f"{fig5.capitalize()}: the CUSUM on the pre-filtered samples makes false decisions "
            f"at {filtered.false} of its {filtered.declared} crossings "
            f"({filtered.false_per_min:.1f}/min; {filtered.false_positives} false positives), "
            f"against {raw.false} ({raw.false_per_min:.1f}/min; {raw.false_positives}) on the "
            "raw samples.",
        ),
    ]
