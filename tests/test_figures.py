"""`tidemark figures` on a short-duration variant: every figure, the tables, where their numbers
come from, and bad input.

One module-wide run of the command (every case for 6 simulated seconds) feeds most tests.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import struct
from pathlib import Path

import filter_reference
import numpy as np
import pytest

from deploy.cli import main
from deploy.figures.cases import CASES, CONVOY, FIG6, FIG7, PATH_CASES
from deploy.figures.pipeline import FIGURE_FILES, METRICS_FILE
from deploy.figures.signals import cusum_series, prefilter_series, sums_before_reset
from deploy.figures.tables import CAR_HEADER
from scenario.model import convoy_order, load_scenario
from vehicle_agent.cusum import UNKNOWN

pytestmark = pytest.mark.timeout(120)

SCALE = 0.05
"""Each case runs 5 % of its scenario's duration: 6 s of 120 s."""
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def made(tmp_path_factory):
    """The output folder and results document of one `tidemark figures` run, its exit code
    and what it wrote on stderr (the progress bar)."""
    tmp = tmp_path_factory.mktemp("figures")
    out, results = tmp / "out", tmp / "docs" / "results.md"
    stderr = io.StringIO()
    with contextlib.redirect_stderr(stderr):
        code = main(
            ["figures", "--out", str(out), "--duration-scale", str(SCALE), "--results",
             str(results)]
        )  # fmt: skip
    return {"code": code, "out": out, "results": results, "stderr": stderr.getvalue()}


def _png_size(path: Path) -> tuple[int, int]:
    """Width and height from a PNG's IHDR chunk, after checking the signature."""
    head = path.read_bytes()[:24]
    assert head[:8] == PNG_SIGNATURE, f"{path.name} is not a PNG"
    assert head[12:16] == b"IHDR", f"{path.name} has no IHDR chunk first"
    return struct.unpack(">II", head[16:24])


def _table(text: str, first_header: str) -> list[dict[str, str]]:
    """The rows of the markdown pipe table whose header starts with `first_header`."""
    lines = text.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith(f"| {first_header} |"))
    header = [c.strip() for c in lines[start].strip("|").split(" | ")]
    rows = []
    for line in lines[start + 2 :]:
        if not line.startswith("|"):
            break
        cells = [c.strip() for c in line.strip().strip("|").split(" | ")]
        assert len(cells) == len(header), line
        rows.append(dict(zip(header, cells, strict=True)))
    return rows


def _run_metrics(out: Path, key: str) -> dict:
    return json.loads((out / "runs" / key / "metrics.json").read_text())


def _trajectory(out: Path, key: str) -> dict[str, np.ndarray]:
    with open(out / "runs" / key / "trajectory.csv") as f:
        rows = list(csv.DictReader(f))
    return {name: np.array([float(r[name]) for r in rows]) for name in rows[0]}


def test_the_command_succeeds_with_a_progress_bar(made):
    assert made["code"] == 0
    assert "100%" in made["stderr"]
    for case in CASES:
        assert case.key in made["stderr"]


def test_every_figure_is_a_png_of_sensible_size(made):
    for name in FIGURE_FILES.values():
        path = made["out"] / name
        assert path.is_file(), f"{name} was not written"
        width, height = _png_size(path)
        assert 500 <= width <= 2000 and 300 <= height <= 1500, (name, width, height)
        assert 5_000 < path.stat().st_size < 300_000, (name, path.stat().st_size)
    assert sorted(p.name for p in made["out"].glob("fig*.png")) == sorted(FIGURE_FILES.values())


def test_the_metrics_table_has_a_row_per_car_of_each_run_with_its_metrics(made):
    rows = _table((made["out"] / METRICS_FILE).read_text(), "Fig.")
    expected = [(case, load_scenario(case.scenario_path)) for case in CASES]
    cars = [(case, car_id) for case, s in expected for car_id in convoy_order(s)]
    assert len(rows) == len(cars) == len(PATH_CASES) + 3
    for row, (case, car_id) in zip(rows, cars, strict=True):
        assert row["Fig."] == "–".join(map(str, case.figures))
        assert row["car"].split()[0] == str(car_id)
        run = _run_metrics(made["out"], case.key)
        m = run["cars"][str(car_id)]
        assert float(row["run [s]"]) == pytest.approx(run["fleet"]["sim_time_s"])
        assert run["fleet"]["sim_time_s"] == pytest.approx(120.0 * SCALE, abs=0.05)
        for column, key, factor, digits in (
            ("rms cross-track [cm]", "rms_cross_track_m", 100, 2),
            ("max cross-track [cm]", "max_cross_track_m", 100, 2),
            ("on tape [%]", "on_tape_fraction", 100, 1),
            ("progress efficiency", "progress_efficiency", 1, 3),
        ):
            assert float(row[column]) == pytest.approx(factor * m[key], abs=0.51 * 10**-digits)
        for column, key in (
            ("laps", "laps"),
            ("crossings", "crossings_detected"),
            ("false crossings", "false_crossings"),
            ("lost events", "lost_events"),
            ("recoveries", "recoveries"),
        ):
            assert int(row[column]) == m[key], (case.key, car_id, column)
    assert tuple(_table((made["out"] / METRICS_FILE).read_text(), "Fig.")[0]) == CAR_HEADER


def test_the_gap_table_is_the_convoy_runs_gaps(made):
    rows = _table((made["out"] / METRICS_FILE).read_text(), "pair (ahead → behind)")
    gaps = _run_metrics(made["out"], CONVOY.key)["fleet"]["gaps"]
    assert [r["pair (ahead → behind)"] for r in rows] == [p.replace("_", " → ") for p in gaps]
    for row, g in zip(rows, gaps.values(), strict=True):
        assert float(row["mean [cm]"]) == pytest.approx(100 * g["mean_m"], abs=0.051)
        assert float(row["min [cm]"]) == pytest.approx(100 * g["min_m"], abs=0.051)


def test_the_raw_cusum_row_is_the_cars_own_decisions(made):
    """Figs. 3–5 replay the fig06 run's raw samples; on raw data that replay is what the car
    decided, so its counts equal the run's own metrics (two independent code paths)."""
    rows = {r["decision"]: r for r in _table((made["out"] / METRICS_FILE).read_text(), "decision")}
    assert len(rows) == 3
    car = _run_metrics(made["out"], FIG6.key)["cars"]["1"]
    raw = rows["CUSUM (eqs. 3–4), Fig. 4"]
    assert int(raw["crossings"]) == car["crossings_detected"]
    assert int(raw["false"]) == car["false_crossings"]
    assert float(raw["false per min"]) == pytest.approx(
        60 * car["false_crossings"] / (120 * SCALE), abs=0.006
    )


def test_the_replayed_signals_are_the_cores(made):
    """The replay reproduces what the runs logged: the raw-data CUSUM of the fig06 run (no
    pre-filter) and the pre-filter of the fig07 run."""
    p = load_scenario(FIG6.scenario_path).agent
    raw = _trajectory(made["out"], FIG6.key)
    upper, lower, side, _ = cusum_series(
        raw["z_raw"], p.threshold_b, p.drift_up, p.drift_low, p.flip_threshold
    )
    np.testing.assert_allclose(upper, raw["u_cusum"], atol=6e-4)
    np.testing.assert_allclose(lower, raw["l_cusum"], atol=6e-4)
    np.testing.assert_array_equal(side, raw["side"])
    # …and so does the paper's CUSUM written out once more, independently of both.
    u_ref, l_ref, side_ref = filter_reference.cusum(
        raw["z_raw"], p.threshold_b, p.drift_up, p.drift_low, p.flip_threshold
    )
    np.testing.assert_allclose(u_ref, raw["u_cusum"], atol=6e-4)
    np.testing.assert_allclose(l_ref, raw["l_cusum"], atol=6e-4)
    np.testing.assert_array_equal(side_ref, raw["side"])
    # Figs. 4-5 plot the sums before a flip's reset: the one that declared a crossing is past h,
    # and between crossings they are the state itself.
    u_eq3, l_eq4 = sums_before_reset(
        raw["z_raw"], upper, lower, p.threshold_b, p.drift_up, p.drift_low
    )
    flipped = np.concatenate(([side[0] != UNKNOWN], side[1:] != side[:-1]))
    assert np.all(np.maximum(u_eq3, -l_eq4)[flipped] > p.flip_threshold)
    np.testing.assert_array_equal(u_eq3[~flipped], upper[~flipped])
    np.testing.assert_array_equal(l_eq4[~flipped], lower[~flipped])
    filtered = _trajectory(made["out"], FIG7.key)
    gain = load_scenario(FIG7.scenario_path).agent.gain
    np.testing.assert_allclose(prefilter_series(filtered["z_raw"], gain), filtered["z_filt"],
                               atol=6e-4)  # fmt: skip
    np.testing.assert_allclose(
        filter_reference.prefilter(filtered["z_raw"], gain), filtered["z_filt"], atol=6e-4
    )


def test_the_results_document_compares_every_case_and_links_every_figure(made):
    text = made["results"].read_text()
    rows = _table(text, "Fig.")
    assert [r["Fig."] for r in rows] == ["3", "4", "5", "6", "7", "8", "9", "10–11"]
    for row in rows:
        assert row["verdict"] in {"agrees", "partly agrees", "differs"}
        assert row["here"].lower().startswith(row["verdict"])
    links = [line.split("](")[1].rstrip(")") for line in text.splitlines() if line[:2] == "!["]
    assert len(links) == len(FIGURE_FILES)
    for link in links:
        assert (made["results"].parent / link).resolve().is_file(), link
    assert _table(text, "Fig.")[0]["the paper reports"].startswith("Fig. 3")


@pytest.mark.parametrize("scale", ["0", "-1", "nan", "inf"])
def test_a_bad_duration_scale_is_refused(tmp_path, capsys, scale):
    code = main(["figures", "--out", str(tmp_path / "out"), f"--duration-scale={scale}"])
    assert code == 2
    assert "--duration-scale: expected a finite factor > 0" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_an_output_that_is_a_file_is_refused(tmp_path, capsys):
    taken = tmp_path / "taken"
    taken.write_text("not a folder")
    assert main(["figures", "--out", str(taken), "--short", "--no-progress"]) == 2
    assert "cannot write the figures" in capsys.readouterr().err


def test_a_run_too_short_for_fig3_says_so(tmp_path, capsys):
    code = main(["figures", "--out", str(tmp_path), "--duration-scale", "0.002", "--no-progress"])
    assert code == 2
    err = capsys.readouterr().err
    assert "Figs. 3-5" in err and "two are needed" in err


FULL_SCALE_VERDICTS = {
    "3": "agrees",
    "4": "agrees",
    "5": "agrees",
    "6": "differs",
    "7": "agrees",
    "8": "partly agrees",
    "9": "agrees",
    "10–11": "agrees",
}
"""Each figure's verdict at full scale (the runs are deterministic): a change of any of them is
a change of the project's agreement with the paper and has to be made here, on purpose, with
docs/results.md. Fig. 8 (eq. 1 at 0.48 m/s) does not yet follow as the paper says; Fig. 9
(eq. 2 on raw samples at 0.48 m/s) does since the cars bend with the fleet's estimate; Fig. 6
(raw samples at 0.30 m/s) now follows cleanly where the paper's veered off; Fig. 7 (the
pre-filter at 0.30 m/s) is again the most reliable of the four single-car cases since a car's
first lap is slower until the fleet's estimate closes (docs/results.md)."""


@pytest.mark.slow
def test_every_figure_keeps_its_verdict_at_full_scale(tmp_path):
    from deploy.figures.pipeline import make_figures

    out = make_figures(tmp_path / "out", 1.0, tmp_path / "results.md", progress=False)
    verdicts = {str(c.figure): c.verdict for c in out.comparisons}
    assert verdicts == FULL_SCALE_VERDICTS
