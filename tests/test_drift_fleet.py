"""A drifting boundary with the fleet as separate processes: the world process carries the
tape, the station fits its drift, the cars steer by that estimate, tick for tick as in
process."""

from __future__ import annotations

import numpy as np
from rrd_reading import load, sim_time_s, temporal
from test_fleet import read, run_to_end
from zenoh_procs import REPO_ROOT

from scenario.model import load_scenario
from sim_world.build import build_motion, build_surface

DEFAULT = REPO_ROOT / "deploy" / "scenarios" / "default.toml"
DRIFT = (
    "--set",
    "world.boundary_motion.velocity_mps=[-0.02, 0.01]",
    "--set",
    "world.boundary_motion.angular_rate_deg_s=0.5",
)


def test_a_drifting_boundary_as_processes_is_the_in_process_run_bit_for_bit(processes, tmp_path):
    common = [str(DEFAULT), "--duration", "30", "--seed", "4", *DRIFT]
    run_to_end(processes, "run", *common, "--out", str(tmp_path / "procs"))
    run_to_end(
        processes, "run", *common, "--no-record", "--in-process", "--out", str(tmp_path / "in")
    )
    separate = (tmp_path / "procs" / "trajectory.csv").read_bytes()
    assert separate.count(b"\n") == 1 + 3 * 1500
    assert separate == (tmp_path / "in" / "trajectory.csv").read_bytes()

    metrics = read(tmp_path / "procs" / "metrics.json")
    for car in metrics["cars"].values():  # measured on the edge where it lay at each step
        assert car["lost_events"] == 0
        assert car["max_cross_track_m"] < 0.06
    estimate = metrics["boundary_estimate"]
    assert estimate["closed"] and estimate["mean_m"] < 0.01
    inproc = read(tmp_path / "in" / "metrics.json")
    for car, figures in metrics["cars"].items():
        for key in ("rms_cross_track_m", "max_cross_track_m", "progress_m", "laps"):
            assert figures[key] == inproc["cars"][car][key]

    scenario = load_scenario(DEFAULT, DRIFT[1::2])
    motion = build_motion(scenario, build_surface(scenario).curve)
    tape = temporal(load(tmp_path / "procs" / "run.rrd"))["/world/tape"]
    t_s = sim_time_s(tape)
    assert len(t_s) >= 290  # ten a second of the 30 s
    column = tape.column("Transform3D:translation").combine_chunks().flatten()
    moved = np.asarray(column.flatten().to_numpy()).reshape(-1, 3)
    np.testing.assert_allclose(moved[:, :2], motion.transforms(t_s)[0], atol=1e-6)
