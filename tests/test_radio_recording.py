"""The recording of a run over the radio: ``tidemark run --world radio`` writes run.rrd with
``tidemark record``, from the fleet's messages alone.

A short realtime run of the default scenario's three cars: agents ↔ Zenoh ↔ bridge ↔ pty relay
↔ ``tidemark emulate-cars`` (tests/pty_relay.py). The emulator writes its own trajectory.csv
(ground truth, and the agents' telemetry as it heard it); the launcher's run.rrd must hold the
same run: every car's entity paths, a pose row for each of the emulator's steps at its true
position, and the agents' signals as the emulator logged them. Every process is ended by its
PID, every wait is bounded.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from pty_relay import PtyRelay
from radio_cars import emulate_cars, radio_run, started_relay, trajectory_rows
from rrd_reading import load, points, scalars, static_paths, temporal, ticks
from zenoh_procs import free_loopback_port, start_process

from sim_world.rrd_files import verify_recording

REPO = Path(__file__).resolve().parents[1]
DEFAULT = REPO / "deploy" / "scenarios" / "default.toml"
CARS = (1, 2, 3)
DURATION_S = 5.0
PER_CAR = (
    "world/cars/{car}",
    "world/cars/{car}/heading",
    "world/cars/{car}/trail",
    "world/camera/{car}",
    "events/{car}",
    *(
        f"cars/{{car}}/{name}"
        for name in ("sensor/raw", "sensor/filtered", "cusum/u", "cusum/l", "side", "steer")
    ),
    "cars/{car}/speed",
)

pytestmark = [pytest.mark.timeout(150), pytest.mark.realtime]


@pytest.fixture
def relay(tmp_path) -> Iterator[PtyRelay]:
    with started_relay(tmp_path, seed=5) as cable:
        yield cable


def emulator_rows(folder: Path) -> dict[int, dict[str, np.ndarray]]:
    """Per car, the columns of the emulator's trajectory.csv (one row per step)."""
    rows = trajectory_rows(folder / "trajectory.csv", CARS)
    return {car: {k: np.array([r[k] for r in rs]) for k in rs[0]} for car, rs in rows.items()}


def test_a_radio_run_is_recorded_from_the_fleets_messages(tmp_path, processes, relay):
    zenoh_port, viewer_port = free_loopback_port(), free_loopback_port()
    run_dir, emulator_dir = tmp_path / "run", tmp_path / "emulator"
    common = [str(DEFAULT), "--duration", str(DURATION_S), "--fleet", "radio-rec"]
    launcher = processes.add(
        start_process(
            radio_run(
                common, relay.path("bridge"), zenoh_port, run_dir, "--viewer-port", str(viewer_port)
            )
        )
    )
    emulator = processes.add(
        start_process(emulate_cars(common, relay.path("cars"), zenoh_port, emulator_dir))
    )
    assert emulator.wait(timeout=DURATION_S + 90) == 0, emulator.output
    assert launcher.wait(timeout=45) == 0, launcher.output
    assert f"--connect rerun+http://127.0.0.1:{viewer_port}/relay" in launcher.output

    manifest = json.loads((run_dir / "manifest.json").read_text())
    assert manifest["recording"] == "complete"
    recorder = [p for p in manifest["processes"] if p["role"] == "recorder"]
    assert len(recorder) == 1 and recorder[0]["exit_code"] == 0, manifest["processes"]
    check = verify_recording(run_dir / "run.rrd")
    assert check.ok, check.output

    store = load(run_dir / "run.rrd")
    assert {"/world/boundary", "/world/tape/black", "/world/tape/teal"} <= static_paths(store)
    tables = temporal(store)
    for car in CARS:
        for path in PER_CAR:
            assert "/" + path.format(car=car) in tables, path.format(car=car)
    assert {"/convoy/gap/1_2", "/convoy/gap/2_3"} <= set(tables)

    truth = emulator_rows(emulator_dir)
    steps = round(DURATION_S * 50)
    for car in CARS:
        mine = truth[car]
        assert len(mine["t"]) == steps
        # a pose row at each of the emulator's steps, at the car's true position
        poses = tables[f"/world/cars/{car}"]
        np.testing.assert_array_equal(ticks(poses), np.arange(steps))
        xy = np.column_stack([mine["x"], mine["y"]])
        np.testing.assert_allclose(points(poses), xy, atol=2e-6)
        # the agent's signals at the samples it got, as the emulator logged its telemetry
        raw = tables[f"/cars/{car}/sensor/raw"]
        got = ticks(raw)
        assert len(got) >= steps - 5 and np.all(np.diff(got) > 0)
        np.testing.assert_array_equal(scalars(raw), mine["z_raw"][got])
        upper = tables[f"/cars/{car}/cusum/u"]
        np.testing.assert_array_equal(ticks(upper), got)
        heard = np.isfinite(mine["u_cusum"][got])  # the emulator may stop listening first
        assert heard.sum() >= steps - 10
        np.testing.assert_allclose(scalars(upper)[heard], mine["u_cusum"][got][heard], atol=1e-3)
        crossings = tables[f"/events/{car}"].column("TextLog:text").to_pylist()
        assert any(text[0].startswith("crossing") for text in crossings)
