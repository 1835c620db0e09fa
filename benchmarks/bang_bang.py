"""`python -m benchmarks bang_bang`: why the bang-bang law (eq. 1, the paper's Fig. 8) loses the
tape under a detection delay — the measured growth of the crossing angle beside the geometry's.

On eq. 1's arc a car that crosses a straight edge at α into a side turns the old side's way for
the detection delay τ before it turns back: it meets the edge again at α + ωτ, and leaves the
next side at α + 2ωτ. With no delay every crossing angle repeats (a neutral orbit); with one,
each crossing adds 2ωτ until an excursion, R·(1 − cos α) deep (R = v/ω), runs over a strip.
Run: Fig. 8's scenario (0.48 m/s, raw samples, eq. 1) in process, seeds 1–10, 120 s. At every
true crossing of the edge (the sensor's signed distance changes sign) the angle between the
car's heading and the edge's tangent; within each stretch of crossings at most 1 s apart (the
car on the tape), the least-squares growth per crossing. The geometry's 2ωτ takes τ from the
Markov chain of `tidemark analyze` (the mean delay, both directions, docs/analysis.md).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from benchmarks.common import machine_text

SCENARIO = Path(__file__).resolve().parents[1] / "deploy" / "scenarios"
FIG8 = SCENARIO / "fig8_bangbang_raw_048.toml"
SEEDS = range(1, 11)
STRETCH_GAP_S = 1.0
MIN_STRETCH = 6
"""Crossings a stretch needs to have its growth fitted."""
TURN_RATE_RAD_S = 2.0
SPEED_MPS = 0.48
STRIP_M = 0.05
"""Fig. 8's ω and v, and the strips' width."""


def crossing_angles(seed: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per stretch: the crossing times [s] and angles to the edge [rad] of car 1."""
    from deploy.inprocess import InProcessRun
    from scenario.model import load_scenario

    run = InProcessRun(load_scenario(FIG8, [], seed=seed, duration_s=120.0))
    run.run()
    n = run.log.n_steps
    t = run.log.t[:n]
    xy = np.stack([run.log.column("x")[:n, 0], run.log.column("y")[:n, 0]], axis=-1)
    heading = run.log.column("heading")[:n, 0]
    signed, arc = run.surface.locate(xy)
    k = np.flatnonzero(np.sign(signed[1:]) != np.sign(signed[:-1]))
    _, tangent = run.surface.curve.point_at(arc[k])
    angle = np.abs(np.arcsin(np.sin(heading[k] - tangent)))
    stretches, start = [], 0
    for i in range(1, len(k) + 1):
        if i == len(k) or t[k[i]] - t[k[i - 1]] > STRETCH_GAP_S:
            if i - start >= MIN_STRETCH:
                stretches.append((t[k[start:i]], angle[start:i]))
            start = i
    return stretches


def predicted_growth_rad() -> tuple[float, float]:
    """(τ [samples], 2ωτ [rad]) for Fig. 8's detector and the default sensor."""
    from analysis.cusum_chain import BLACK_SUM, TEAL_SUM, Detector, detection_delay
    from analysis.reading_pmf import reading_pmf
    from scenario.agent_build import build_agent
    from scenario.model import load_scenario

    params = build_agent(load_scenario(FIG8, []))
    d = Detector(params.threshold_b, params.drift_up, params.drift_low, params.flip_threshold, None)
    black, teal = reading_pmf(250, 150, 0.03, 300), reading_pmf(800, 150, 0.03, 300)
    delay = 0.5 * (
        detection_delay(d, TEAL_SUM, 250, black, teal)
        + detection_delay(d, BLACK_SUM, 800, teal, black)
    )
    return delay, 2.0 * params.turn_rate_rad_s * delay * params.sample_period_s


def main(argv: list[str] | None = None) -> int:
    del argv
    print(machine_text())
    delay, growth = predicted_growth_rad()
    slopes, firsts, lasts, lengths = [], [], [], []
    for seed in SEEDS:
        for times, angles in crossing_angles(seed):
            index = np.arange(len(angles))
            slopes.append(np.polyfit(index, angles, 1)[0])
            firsts.append(angles[:3].mean())
            lasts.append(angles[-3:].mean())
            lengths.append(times[-1] - times[0])
    slopes = np.array(slopes)
    print(
        f"\nFig. 8 (eq. 1, raw samples, 0.48 m/s), car 1, seeds {SEEDS.start}-{SEEDS[-1]}, 120 s: "
        f"{len(slopes)} stretches of {MIN_STRETCH}+ crossings on the tape"
    )
    print(f"  geometry: delay {delay:.2f} samples -> 2*omega*tau = {math.degrees(growth):.2f} deg")
    print(
        f"  measured growth per crossing: median {math.degrees(np.median(slopes)):.2f} deg "
        f"[quartiles {math.degrees(np.quantile(slopes, 0.25)):.2f}-"
        f"{math.degrees(np.quantile(slopes, 0.75)):.2f}]"
    )
    print(
        f"  angle at a stretch's start {math.degrees(np.median(firsts)):.1f} deg, at its end "
        f"{math.degrees(np.median(lasts)):.1f} deg; stretch length median "
        f"{np.median(lengths):.1f} s"
    )
    tau_s = float(np.median(slopes)) / (2.0 * TURN_RATE_RAD_S)
    print(f"  measured growth as a lag: tau = {1000 * tau_s:.1f} ms")
    print("  crossings from the stretches' start angle until an excursion runs over a 5 cm strip:")
    start = float(np.median(firsts))
    for omega in (1.0, 2.0, 3.0, 4.0):
        depth_room = 1.0 - STRIP_M * omega / SPEED_MPS
        if depth_room <= 0:
            print(f"    omega {omega:g} rad/s: never held (R = v/omega is under the strip)")
            continue
        alpha_max = math.acos(depth_room)
        n = (alpha_max - start) / (2.0 * omega * tau_s)
        print(
            f"    omega {omega:g} rad/s: runs over at {math.degrees(alpha_max):.1f} deg, "
            f"after {n:.1f} crossings"
        )
    return 0
