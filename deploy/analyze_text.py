"""The prose of docs/analysis.md around `tidemark analyze`'s tables: every number in it is
computed from the tables' rows."""

from __future__ import annotations

import math

from analysis.detector_table import MC_MAX_ARL, agreement

DWELL_SAMPLES = 15
"""Samples a tracking car spends on a strip between crossings, about (0.3 s)."""


def _ratio_range(rows, field: str, setting_filter) -> str:
    ratios = [getattr(r, field) / r.theory for r in rows if setting_filter(r)]
    ratios = [x for x in ratios if math.isfinite(x)]
    if not ratios:
        return "—"
    return f"{min(ratios):.2f}–{max(ratios):.2f}"


def document(
    *,
    scenario,
    inputs,
    arl_table,
    delay_table,
    disagreements,
    geometry,
    arl_rows,
    curves,
    plots,
    equal_delay=None,
):
    d, lv, nz, p = inputs.detector, inputs.levels, inputs.noise, inputs.params
    raw = [r for r in arl_rows if r.setting == "raw samples"] or [
        r for r in arl_rows if r.setting == "default" and d.gain is None
    ]
    filtered_default = [r for r in arl_rows if r.setting == "default" and d.gain is not None]
    measured = [r for r in arl_rows if r.measured is not None]
    ratios = [agreement(r) for r in measured]
    rate_hz = 1.0 / p.sample_period_s
    grey_default = next(r for r in arl_rows if r.setting == "default")
    lines = [
        "# The detector's performance: theory beside Monte Carlo",
        "",
        f"Written by `tidemark analyze` from the scenario `{scenario.name}` (its detector: "
        f"B = {d.threshold_b:g}, c_u = {d.drift_up:g}, c_l = {d.drift_low:g}, h = "
        f"{d.flip_threshold:g} counts, "
        + ("raw samples" if d.gain is None else f"pre-filter G = {d.gain:g}")
        + f"; its sensor: black {lv.black:g}, teal {lv.teal:g}, grey {lv.grey:g} counts, "
        f"σ = {nz.noise_std:g}, spikes of ±{nz.spike_amplitude:g} with probability "
        f"{nz.spike_prob:g}; {rate_hz:g} samples a second). `tidemark analyze --out "
        "docs/analysis --doc docs/analysis.md` writes this page and its plots again; "
        "`tidemark analyze SCENARIO` does the same for another scenario's detector and sensor.",
        "",
        "The paper's conclusion asks for \"a performance analysis of this method ... using a "
        'combination of geometric estimates and performance analyses of the various filters". '
        "This is that analysis for the crossing decision (eqs. 3–6) as tidemark runs it "
        "(docs/algorithm.md §1–2), and for the geometry it feeds.",
        "",
        "## What is computed",
        "",
        "- **A false crossing** is the sum of the other side passing h while the car stays on "
        "one surface: U (eq. 3) on black or grey declares teal, L (eq. 4) on teal declares "
        "black. Its **average run length** (ARL) is the mean number of samples from a fresh "
        "start (the sums at 0, as after every change of side; the pre-filter settled on the "
        "surface) to that false crossing.",
        "- **The detection delay** is the mean number of samples from a true crossing to its "
        "declaration: after 60 samples on the surface left (no false crossing among them), "
        "the readings switch to the other surface's; the crossing falls on average half a "
        "sample before its first reading there, which is counted as in "
        "`AgentParams.delay_samples` (the noise-free figure the agent dates its crossing "
        f"points back by: {p.delay_samples:.2f} samples with these settings).",
        "- **Theory: the Markov chain of Brook & Evans** (`analysis/cusum_chain.py`). Each "
        "sum is a one-sided CUSUM S(k) = max(0, S(k−1) + x(k) − k_ref). On raw samples the "
        "x(k) are independent with the reading's exact distribution — the sensor model's "
        "rounded, clipped normal plus spikes (`analysis/reading_pmf.py`) — and S alone is a "
        "Markov chain on whole counts: exact for these integer settings. **The pre-filter's "
        "output is AR(1)**, ẑ(k+1) = (1 − G)·ẑ(k) + G·z(k), so S alone is not Markov; the pair "
        "(ẑ, S) is, and the chain carries both (ẑ on a 4-count grid, S on 1 count, mass split "
        "linearly between neighbours). The chain is run forward: the mass not yet absorbed "
        "after k samples is P(T > k), E[T] = Σ P(T > k), and the tail beyond 200 samples is "
        "geometric at the chain's settled absorption rate.",
        "- **Theory: Siegmund's approximation**, ARL ≈ (e^(−2Δb) + 2Δb − 1)/(2Δ²) with "
        "Δ = (mean increment)/σ_x and b = h/σ_x + 1.166 (`analysis/siegmund.py`): Gaussian "
        "increments, any spread taken from the first two moments. On the pre-filter's output "
        "it is given two ways: with the filtered sample's own spread, √(G/(2 − G))·σ "
        '(the column "Siegmund"), which treats the filtered samples as independent, and with '
        'the long-run spread of long sums of them ("long-run σ"), which is σ itself: the '
        "filter's gain at zero frequency is 1, and its correlation of 1 − G from one sample to "
        "the next gives back to a long sum what it took from each sample.",
        "- **The inputs**: the levels and noise here are the scenario's; `tidemark calibrate` "
        "measures them from a recorded run, per car, and proposes settings with this page's "
        "chain (docs/calibration.md).",
        "- **Monte Carlo** (`analysis/monte_carlo.py`): independent streams of the sensor "
        "model's readings (`sim_world.sensor.sample_adc`) through the agent's own pre-filter "
        "and CUSUM pair (`vehicle_agent.prefilter.PreFilter`, `vehicle_agent.cusum.Cusum`), "
        "500–4,000 streams a figure, each run to at most eight times the chain's ARL (a "
        "stream still running then is censored, and the figure marked ≥). Run lengths "
        f"longer than {MC_MAX_ARL:,.0f} samples are not measured (minutes of streams each): "
        "the chain alone gives them.",
        "",
        "## Average run length to a false crossing [samples]",
        "",
        f"At {rate_hz:g} samples a second, {rate_hz * 60:,.0f} samples are a minute.",
        "",
        arl_table,
        "",
        f"![ARL on grey against h]({plots['arl'].as_posix()})",
        "",
        "## Detection delay",
        "",
        delay_table,
        "",
        f"![delay against h]({plots['delay'].as_posix()})",
        "",
        "## Where theory and simulation disagree, and why",
        "",
    ]
    if ratios:
        lines.append(
            f"- **The chain and the Monte Carlo figure** agree over the {len(measured)} "
            f"measured run lengths to within {100 * max(abs(x - 1) for x in ratios):.0f} % "
            f"(MC / chain {min(ratios):.2f}–{max(ratios):.2f}), and over every delay to "
            "within the figures' noise: "
            + (
                "beyond issue 20's bounds (20 %, one sample): " + "; ".join(disagreements) + "."
                if disagreements
                else "none is beyond issue 20's bounds (ARL within 20 %, delay within one sample)."
            )
            + " A censored figure (≥) is a lower bound: its streams were cut at eight times "
            "the chain's ARL, which leaves out e^−8 of an exponential tail."
        )
    if raw:
        lines.append(
            "- **Siegmund on raw samples** reads "
            f"{_ratio_range(raw, 'siegmund', lambda r: True)} of the chain. It is built for "
            "a barrier many σ away and Gaussian steps; here h is "
            f"{d.flip_threshold / nz.noise_std:.2f}σ and the steps carry ±"
            f"{nz.spike_amplitude:g}-count spikes, so the decision is taken in one to three "
            "samples, where its overshoot correction (1.166σ, a long walk's) is only roughly "
            "right, and the clipped top of the teal readings (1,023 counts) is not in it."
        )
    if filtered_default:
        lines.append(
            "- **Siegmund on the pre-filter's output**: with the filtered sample's own spread "
            f"it reads {_ratio_range(filtered_default, 'siegmund', lambda r: True)} of the "
            "chain at the default settings — it takes correlated samples for independent "
            "ones, and a run of high ones is likelier than it thinks on the strips, where "
            "the ARL is long; with the long-run spread it reads "
            f"{_ratio_range(filtered_default, 'siegmund_long_run', lambda r: True)}: that "
            "form is right for sums over many samples, and these sums decide within a few. "
            "The correlation enters exactly in the chain, which carries ẑ in its state."
        )
    lines += [
        "",
        "## The trade-off: false crossings against delay",
        "",
        "Each curve runs h from "
        f"{min(curves[0].h):g} to {max(curves[0].h):g} counts (theory); its points are the "
        "delay at a true black → teal crossing and the ARL of a false teal on the grey asphalt. "
        "The crosses are the Monte Carlo figures at the same h for "
        f"{' and '.join(c.label for c in curves)} (those of the plots above).",
        "",
        f"![trade-off]({plots['tradeoff'].as_posix()})",
        "",
        "What it says of the defaults:",
        "",
        f"- On the grey asphalt a false teal comes every {grey_default.theory:.0f} "
        f"samples ({grey_default.theory / rate_hz:.1f} s) on average, which is why a car "
        "off the tape confirms its first teal only after 4 samples above halfway between grey "
        "and teal (docs/acquisition.md), and why the recovery waits for a crossing to hold "
        f"0.12 s. The asphalt reads {d.threshold_b + d.drift_up - lv.grey:g} counts below "
        f"B + c_u against the black strip's {d.threshold_b + d.drift_up - lv.black:g}: "
        "nothing in eqs. 3–4 sets the two apart but that margin.",
        "- On the strips themselves: "
        + "; ".join(
            f"{r.case}, one every {_number_s(r.theory / rate_hz)} (a chance of "
            f"{100 * (1 - math.exp(-DWELL_SAMPLES / r.theory)):.2g} % in a dwell of "
            f"{DWELL_SAMPLES} samples)"
            for r in arl_rows
            if r.setting == "default" and "strip" in r.case
        )
        + f". A tracking car stays {DWELL_SAMPLES} samples or so on a strip between "
        "crossings (docs/algorithm.md §4: a crossing every 0.1–0.5 s).",
        *_equal_delay_lines(equal_delay, arl_rows, d),
        "- "
        + (
            "At the same h, raw samples decide sooner and trip far more often: "
            + "; ".join(
                f"{r.case}, ARL {r.theory:.0f} samples"
                for r in arl_rows
                if r.setting == "raw samples" and r.case.endswith("asphalt")
            )
            + f" against {grey_default.theory:.0f} with the pre-filter."
            if d.gain is not None and raw
            else "The pre-filter's curves lie above the raw samples': longer run lengths for "
            "the same delay."
        ),
        "",
        "Two sweeps of the settings in closed loop are in docs/sweeps.md: the tracking error "
        "against θ_ref and the speed, and the false crossings against the pre-filter's gain "
        "and the sensor's noise, beside this page's chain.",
        "",
        "## Geometry: from the delay to the cross-track error",
        "",
        "A car that crosses the edge at an angle θ runs v·τ·sin θ past it before the crossing "
        "is declared (τ the mean delay above, both directions averaged), then eq. 2's step "
        "turns it at ω_s "
        f"({p.step_rate_rad_s:g} rad/s, radius v/ω_s) until it runs along the edge, "
        "(v/ω_s)·(1 − cos θ) further (`analysis/geometry.py`). On a straight edge with the "
        "improved law at its steady exit angle θ_ref the path is a zigzag of that "
        "amplitude either side, whose rms is the amplitude/√3: the floor against which the "
        "tracker's cross-track figures are measured.",
        "",
        geometry,
        "",
        "The measured rms lies above the zigzag's floor: the entries are not at θ_ref (eq. 2 "
        "turns on the angle its chords estimate, and they lag at a bend), the sensor's 5 mm "
        "footprint ramps the reading over the edge, the steering servo slews at a finite "
        "rate, and the noise spreads the delay around its mean (the delay's spread is the "
        "zigzag's jitter).",
        "",
    ]
    return "\n".join(lines)


def _equal_delay_lines(equal_delay, arl_rows, d) -> list[str]:
    """The pre-filter against raw samples whose h gives the same delay black → teal."""
    if equal_delay is None:
        return []
    default = {r.case: r.theory for r in arl_rows if r.setting == "default"}
    pairs = "; ".join(
        f"{case}: {number(default[case])} with the pre-filter, {number(raw)} raw"
        for case, raw in equal_delay.arl.items()
    )
    ahead = [c for c, raw in equal_delay.arl.items() if default[c] > raw]
    behind = [c for c, raw in equal_delay.arl.items() if default[c] <= raw]
    verdict = "; ".join(
        part
        for part in (
            f"the pre-filter is ahead on {', '.join(ahead)}" if ahead else "",
            f"behind on {', '.join(behind)}" if behind else "",
        )
        if part
    )
    return [
        f"- **The pre-filter against raw samples at equal delay.** Raw samples with h = "
        f"{equal_delay.h:g} counts (instead of {d.flip_threshold:g}) are as quick at a black "
        f"→ teal crossing ({equal_delay.delay:.2f} samples) as the pre-filter with G = "
        f"{d.gain:g}; the false-crossing run lengths are {pairs}. At equal delay {verdict}: "
        "the filter's lag costs delay that a higher h on raw samples buys as well. (The "
        "paper compares the two at the same h, Figs. 4–5.)"
    ]


def number(value: float) -> str:
    """A count of samples as the page writes it: ∞, 2.52e+05, 7,087 or 26.3."""
    if not math.isfinite(value):
        return "∞"
    if value >= 1e5:
        return f"{value:.2e}"
    return f"{value:,.0f}" if value >= 100 else f"{value:.1f}"


def _number_s(value: float) -> str:
    if not math.isfinite(value):
        return "never"
    if value >= 3600:
        return f"{value / 3600:.1f} h"
    if value >= 60:
        return f"{value / 60:.1f} min"
    return f"{value:.1f} s" if value < 100 else f"{value:.0f}"
