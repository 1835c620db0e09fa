"""The fleet's boundary estimate in a whole run in process: in metrics.json, in the recording,
and in boundary_estimate.csv, which loads back as the scenario's boundary."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from rrd_reading import load, sim_time_s, temporal

from deploy.inprocess import ESTIMATE_NAME, RECORDING_NAME, InProcessRun, run_in_process
from scenario.curve import build_curve
from scenario.model import load_scenario

DEFAULT = Path(__file__).resolve().parents[1] / "deploy" / "scenarios" / "default.toml"
DURATION_S = 40.0


@pytest.fixture(scope="module")
def estimated(tmp_path_factory):
    out = tmp_path_factory.mktemp("estimate")
    scenario = load_scenario(DEFAULT, seed=4, duration_s=DURATION_S)
    return scenario, out, run_in_process(scenario, out)


def test_three_cars_estimate_the_boundary_within_the_floors(estimated):
    _, _, metrics = estimated
    e = metrics["boundary_estimate"]
    assert e["estimated"] and e["closed"]
    assert e["mean_m"] < 0.015 and e["max_m"] < 0.05, e
    assert e["covered_fraction"] > 0.95
    assert abs(e["length_m"] - e["true_length_m"]) < 0.02 * e["true_length_m"]
    assert e["crossings_used"] > 100


def test_the_recording_draws_the_estimate_about_once_a_second(estimated):
    scenario, out, _ = estimated
    tables = temporal(load(out / RECORDING_NAME))
    curve, band = tables["/world/estimate"], tables["/world/estimate/band"]
    t_s = sim_time_s(curve)
    assert len(t_s) == len(sim_time_s(band))
    assert len(t_s) >= DURATION_S / scenario.estimate.period_s - 5
    assert np.allclose(np.diff(t_s), scenario.estimate.period_s, atol=0.05)
    strips = curve.column("LineStrips2D:strips").combine_chunks()
    last = np.asarray(strips[-1].values.flatten().flatten().to_numpy()).reshape(-1, 2)
    run = InProcessRun(scenario)
    assert np.abs(run.surface.locate(last)[0]).max() < 0.05


def test_the_written_estimate_loads_back_as_the_boundary(estimated, tmp_path):
    scenario, out, _ = estimated
    csv = out / ESTIMATE_NAME
    assert csv.read_text().startswith("# tidemark boundary estimate: closed")
    again = load_scenario(DEFAULT, [f'world.boundary={{kind = "polyline", path = "{csv}"}}'])
    curve = build_curve(again.world.boundary)
    truth = InProcessRun(scenario).surface
    assert np.abs(truth.locate(curve.points_m)[0]).max() < 0.05
    assert curve.length_m == pytest.approx(truth.curve.length_m, rel=0.02)
    # An estimate that never came round is refused, naming the file.
    text = csv.read_text().replace("estimate: closed", "estimate: open")
    (tmp_path / "open.csv").write_text(text)
    with pytest.raises(Exception, match=r"open.csv.*open boundary estimate"):
        build_curve(
            load_scenario(
                DEFAULT, [f'world.boundary={{kind = "polyline", path = "{tmp_path / "open.csv"}"}}']
            ).world.boundary
        )


def test_a_run_with_the_estimate_off_has_none(tmp_path):
    scenario = load_scenario(DEFAULT, ["estimate.enabled=false"], seed=4, duration_s=5.0)
    metrics = run_in_process(scenario, tmp_path, record=False)
    assert "boundary_estimate" not in metrics
    assert not (tmp_path / ESTIMATE_NAME).exists()
