"""The warning `tidemark run` gives when a scenario's boundary bends tighter than the cars' arc."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from deploy.turn_check import arc_radius_m, turn_warnings
from scenario.model import load_scenario

REPO = Path(__file__).resolve().parents[1]
SQUARE = "[[-0.6, -0.6], [0.6, -0.6], [0.6, 0.6], [-0.6, 0.6]]"


def _scenario(tmp_path: Path, boundary: str, agent: str = "") -> Path:
    path = tmp_path / "shape.toml"
    path.write_text(
        f'name = "shape"\nduration_s = 1.0\n[world]\nboundary = {boundary}\n'
        f"[agent]\n{agent}\n[[cars]]\nid = 1\n",
        encoding="utf-8",
    )
    return path


def test_the_shipped_scenarios_draw_no_warning():
    for path in sorted((REPO / "deploy" / "scenarios").glob("*.toml")):
        assert turn_warnings(load_scenario(path)) == [], path.name


def test_a_corner_tighter_than_the_arc_is_named_with_both_radii(tmp_path):
    path = _scenario(tmp_path, f'{{ kind = "polygon", vertices_m = {SQUARE} }}')
    scenario = load_scenario(path)
    assert arc_radius_m(scenario) == pytest.approx(0.15)  # 0.30 m/s on a 2 rad/s arc
    [warning] = turn_warnings(scenario)
    assert warning.startswith("world.boundary:")
    assert "0.100 m" in warning  # the polygon's default corner radius
    assert "0.150 m" in warning


@pytest.mark.parametrize(
    ("boundary", "agent"),
    [
        (f'{{ kind = "polygon", vertices_m = {SQUARE}, corner_radius_m = 0.2 }}', ""),
        (f'{{ kind = "polygon", vertices_m = {SQUARE} }}', "speed = 0.15"),
        (f'{{ kind = "polygon", vertices_m = {SQUARE} }}', "turn_rate_rad_s = 4.0"),
        ('{ kind = "stadium", radius_m = 0.3 }', ""),
    ],
)
def test_gentler_bends_or_a_tighter_arc_draw_no_warning(tmp_path, boundary, agent):
    assert turn_warnings(load_scenario(_scenario(tmp_path, boundary, agent))) == []


def test_a_tight_ellipse_end_draws_the_warning(tmp_path):
    # b²/a = 0.1 m at the ends of the long axis
    path = _scenario(tmp_path, '{ kind = "ellipse", a_m = 0.4, b_m = 0.2 }')
    [warning] = turn_warnings(load_scenario(path))
    assert "0.100 m" in warning


@pytest.mark.process
def test_tidemark_run_prints_the_warning_and_still_runs(tmp_path):
    path = _scenario(tmp_path, f'{{ kind = "polygon", vertices_m = {SQUARE} }}')
    tidemark = Path(sys.executable).parent / "tidemark"
    done = subprocess.run(
        [str(tidemark), "run", str(path), "--in-process", "--no-record", "--out", "out"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    assert "tidemark: warning: world.boundary: its tightest bend" in done.stderr
    assert (tmp_path / "out" / "trajectory.csv").is_file()
