"""The paper's low-SNR finding (Figs. 4–5): on one noisy signal, the pre-filter and the CUSUM each
remove false crossing decisions, and a bare threshold makes far more of them."""

from __future__ import annotations

import numpy as np
import pytest

from deploy.inprocess import InProcessRun
from scenario.model import load_scenario
from sim_world.metrics import MATCH_WINDOW_S, match_crossings
from sim_world.sensor import footprint_level
from vehicle_agent.cusum import UNKNOWN, Cusum, threshold_side
from vehicle_agent.prefilter import prefilter_step

"""A detection up to this long after a true crossing to the same side is explained by it."""


@pytest.fixture(scope="module")
def recorded(empty_scenario):
    """Car 1's raw samples in the default run, its true side, and the run's parameters."""
    run = InProcessRun(load_scenario(empty_scenario))
    run.run()
    xy = np.stack([run.log.column("x")[:, 0], run.log.column("y")[:, 0]], axis=-1)
    signed, _ = run.surface.locate(xy)
    level = footprint_level(
        signed,
        0.5 * run.sensor.footprint_diameter_m,
        run.surface.black_width_m,
        run.surface.teal_width_m,
        run.sensor.levels,
    )
    p = run.agent_params
    truth = np.where(level > p.threshold_b, 1, -1)
    window = max(1, round(MATCH_WINDOW_S * run.sensor.rate_hz))
    return run.log.column("z_raw")[:, 0].copy(), truth, p, window


def cusum_decisions(z: np.ndarray, p) -> tuple[np.ndarray, np.ndarray]:
    """Declared side after each sample and the mask of crossings (flips of a known side)."""
    cusum = Cusum(p.threshold_b, p.drift_up, p.drift_low, p.flip_threshold, 1)
    side = np.zeros(len(z), dtype=np.int64)
    crossed = np.zeros(len(z), dtype=bool)
    for k, value in enumerate(z):
        before = int(cusum.side[0])
        changed = bool(cusum.step(np.array([value]))[0])
        side[k] = cusum.side[0]
        crossed[k] = changed and before != UNKNOWN
    return side, crossed


def prefiltered(z: np.ndarray, gain: float) -> np.ndarray:
    """ẑ after each sample, starting at the first sample (as the agent's pre-filter does)."""
    out = np.empty(len(z))
    z_hat = float(z[0])
    for k, value in enumerate(z):
        if k > 0:
            z_hat = float(prefilter_step(z_hat, float(value), gain))
        out[k] = z_hat
    return out


def threshold_decisions(z: np.ndarray, p) -> tuple[np.ndarray, np.ndarray]:
    side = np.asarray(threshold_side(z, p.threshold_b), dtype=np.int64)
    crossed = np.concatenate(([False], side[1:] != side[:-1]))
    return side, crossed


def test_prefilter_and_cusum_each_remove_false_decisions(recorded):
    z, truth, p, window = recorded
    true_crossings = int(np.count_nonzero(np.diff(truth)))
    assert true_crossings >= 100, "the recorded run must cross the edge often"

    pipelines = {
        "CUSUM on pre-filtered data": cusum_decisions(prefiltered(z, p.gain), p),
        "CUSUM on raw data": cusum_decisions(z, p),
        "raw data against B": threshold_decisions(z, p),
    }
    false, found = {}, {}
    for name, (side, crossed) in pipelines.items():
        explained = match_crossings(side, crossed, truth, window)
        false[name] = int(np.count_nonzero(crossed & ~explained))
        found[name] = int(np.count_nonzero(explained))
    report = ", ".join(
        f"{name}: {false[name]} false, {found[name]} of {true_crossings} true found"
        for name in pipelines
    )

    filtered, raw, threshold = (false[name] for name in pipelines)
    assert filtered < raw < threshold, report
    assert threshold >= 5 * max(filtered, 1), report  # far more, even if none at all
    # Fewer false decisions must not come from deciding less: the filtered CUSUM still finds
    # the true crossings.
    assert found["CUSUM on pre-filtered data"] >= 0.9 * true_crossings, report
