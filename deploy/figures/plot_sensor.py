"""Figs. 3–5 drawn from a `SensorStudy` (the shell: nothing here computes a signal)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from deploy.figures.signals import Decisions, SensorStudy, teal_visits
from deploy.figures.style import BLACK_TAPE, FALSE_MARK, TEAL, TRUTH_SHADE, new_figure, save_png


def _shade_teal(ax, t_s, truth) -> None:
    """Shade where the sensor was truly over teal (the paper's caption gives these times)."""
    dt = t_s[1] - t_s[0]
    for k, (a, b) in enumerate(teal_visits(truth)):
        ax.axvspan(
            t_s[a] - 0.5 * dt,
            t_s[b - 1] + 0.5 * dt,
            color=TRUTH_SHADE,
            alpha=0.15,
            lw=0,
            label="sensor over teal (truth)" if k == 0 else None,
        )


def plot_fig3(study: SensorStudy, path: Path) -> Path:
    """Fig. 3: raw (top) and pre-filtered (bottom) samples over two passes across the tape."""
    w = study.window
    t = study.t_s[w]
    figure = new_figure(7.0, 5.0)
    top, bottom = figure.subplots(2, 1, sharex=True)
    for ax, z, name in (
        (top, study.raw.z[w], "raw samples z(k)"),
        (bottom, study.filtered.z[w], f"pre-filtered ẑ(k), eqs. 5–6, G = {study.gain:g}"),
    ):
        _shade_teal(ax, t, study.truth[w])
        ax.plot(t, z, drawstyle="steps-mid", color=BLACK_TAPE, lw=1.0, marker=".", ms=3, label=name)
        ax.plot(t, study.level[w], color=TEAL, lw=1.0, ls=":", label="noise-free reading")
        ax.axhline(study.threshold_b, color="grey", ls="--", lw=0.8, label="B")
        ax.set_ylim(0, 1023)
        ax.set_ylabel("IR sensor [ADC counts]")
        ax.legend(loc="upper right", fontsize=7, ncols=2)
    bottom.set_xlabel("run time [s]")
    figure.suptitle("Fig. 3 — raw (top) and pre-filtered (bottom) IR data, two passes over teal")
    return save_png(figure, path)


def plot_decisions(
    study: SensorStudy, decisions: Decisions, figure_number: int, what: str, path: Path
) -> Path:
    """Figs. 4–5: the CUSUM sums (top) and the steering decisions of eq. 1 (bottom)."""
    w = study.window
    t = study.t_s[w]
    h = study.flip_threshold
    figure = new_figure(7.0, 5.0)
    top, bottom = figure.subplots(2, 1, sharex=True)
    _shade_teal(top, t, study.truth[w])
    # The sums as eqs. 3–4 give them at each sample, before a flip's reset: the sum that
    # declares a crossing is seen passing ±h.
    top.plot(
        t, decisions.upper_eq3[w], drawstyle="steps-mid", color=TEAL, lw=1.2, label="U(k), eq. 3"
    )
    top.plot(
        t,
        decisions.lower_eq4[w],
        drawstyle="steps-mid",
        color=BLACK_TAPE,
        lw=1.2,
        label="L(k), eq. 4",
    )
    for level in (h, -h):
        top.axhline(level, color="grey", ls="--", lw=0.8)
    top.text(t[0], h, " +h", va="bottom", fontsize=7, color="grey")
    top.text(t[0], -h, " −h", va="top", fontsize=7, color="grey")
    # The sum of the side the car is on runs to thousands of counts until the next reset, the
    # decisions happen within ±h: linear there, logarithmic beyond.
    top.set_yscale("symlog", linthresh=h)
    top.set_ylabel("CUSUM [ADC counts]\n(log beyond ±h)")
    top.legend(loc="upper right", fontsize=7)

    _shade_teal(bottom, t, study.truth[w])
    steer_deg = np.rad2deg(decisions.steer_rad(study.theta_ref_rad))[w]
    bottom.plot(
        t, steer_deg, drawstyle="steps-mid", color=BLACK_TAPE, lw=1.2, label="u = ∓θ_ref, eq. 1"
    )
    false_at = np.flatnonzero(decisions.false[w])
    bottom.plot(
        t[false_at], steer_deg[false_at], "x", color=FALSE_MARK, ms=8, mew=2, label="false decision"
    )
    theta = np.rad2deg(study.theta_ref_rad)
    bottom.set_yticks([-theta, 0.0, theta])
    bottom.set_ylim(-1.6 * theta, 1.6 * theta)
    bottom.set_ylabel("steering decision [deg]")
    bottom.set_xlabel("run time [s]")
    bottom.legend(loc="upper right", fontsize=7)
    figure.suptitle(f"Fig. {figure_number} — CUSUM and steering decisions on {what} data")
    return save_png(figure, path)
