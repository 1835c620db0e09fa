"""The Rerun recording (DESIGN §5): what run.rrd holds, that it is the run's own data, and that it
survives SIGTERM (footer written) and SIGKILL (repaired, every flushed row kept).

Recordings are read back with `rerun.chunk.RrdReader`; files are checked with `rerun rrd verify`.
Processes are started with `subprocess` in their own process group and ended by their PID.
"""

from __future__ import annotations

import json
import math
import re
import signal
import sys
import time
from pathlib import Path

import filter_reference
import numpy as np
import pytest
import rerun as rr
from rerun.chunk import RrdReader
from rrd_reading import load, points, scalars, sim_time_s, static_paths, temporal, ticks
from zenoh_procs import OutputProcess, stop_process

from deploy.cli import main as tidemark
from deploy.inprocess import RECORDING_NAME, InProcessRun
from scenario.boundary import ellipse
from scenario.model import convoy_order, load_scenario
from sim_world.drawing import tape_drawing
from sim_world.recorder import Recorder
from sim_world.recorder_thread import RecorderThread
from sim_world.rrd_files import (
    RecordingError,
    merge_recordings,
    repair_recording,
    verify_recording,
)
from sim_world.surface import TapeSurface

REPO = Path(__file__).resolve().parents[1]
DEFAULT = REPO / "deploy" / "scenarios" / "default.toml"
DURATION_S = 6.0
CARS = (1, 2, 3)
STATIC_PATHS = ("/world/boundary", "/world/tape/black", "/world/tape/teal")
PER_STEP = ("sensor/raw", "sensor/filtered", "cusum/u", "cusum/l", "side", "steer", "speed")
FLUSHED = re.compile(r"flushed through sim_time (?P<t>[-\d.inf]+) s \(tick (?P<tick>-?\d+)\)")


@pytest.fixture
def strict_rerun():
    rr.set_strict_mode(True)
    yield
    rr.set_strict_mode(False)


# --------------------------------------------------------------------------- in-process run


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """A short 3-car in-process run recorded in strict mode: (run, path, store, tables)."""
    scenario = load_scenario(DEFAULT, duration_s=DURATION_S)
    path = tmp_path_factory.mktemp("inprocess") / RECORDING_NAME
    rr.set_strict_mode(True)
    try:
        run = InProcessRun(scenario)
        run.record_to(path)
        run.run()
        run.close_recording()
    finally:
        rr.set_strict_mode(False)
    store = load(path)
    return run, path, store, temporal(store)


def test_every_entity_path_for_every_car(recorded):
    run, _, store, tables = recorded
    assert [int(c) for c in run.cars.car_ids] == list(CARS)
    assert set(STATIC_PATHS) <= static_paths(store)
    for car in CARS:
        for path in (
            f"/world/cars/{car}",
            f"/world/cars/{car}/heading",
            f"/world/cars/{car}/trail",
            f"/world/camera/{car}",
            f"/events/{car}",
            *(f"/cars/{car}/{name}" for name in PER_STEP),
        ):
            assert path in tables, path
    order = convoy_order(run.scenario)
    for a, b in zip(order[:-1], order[1:], strict=True):
        assert f"/convoy/gap/{a}_{b}" in tables


def test_a_ten_car_recording_holds_every_car_and_every_step(tmp_path):
    """Ten cars (a convoy of ten gaps' worth of rows) recorded and read back whole."""
    scenario = load_scenario(DEFAULT, duration_s=2.0, cars=10)
    path = tmp_path / RECORDING_NAME
    run = InProcessRun(scenario)
    run.record_to(path)
    run.run()
    run.close_recording()
    tables = temporal(load(path))
    cars = [int(c) for c in run.cars.car_ids]
    assert len(cars) == 10
    for i, car in enumerate(cars):
        np.testing.assert_array_equal(ticks(tables[f"/world/cars/{car}"]), np.arange(run.n_steps))
        xy = points(tables[f"/world/cars/{car}"])
        expected = np.column_stack([run.log.column("x")[:, i], run.log.column("y")[:, i]])
        np.testing.assert_array_equal(xy, expected.astype(np.float32))
        for name in PER_STEP:
            assert len(tables[f"/cars/{car}/{name}"]) == run.n_steps, (car, name)
    order = convoy_order(run.scenario)
    pairs = zip(order[:-1], order[1:], strict=True)
    assert sum(f"/convoy/gap/{a}_{b}" in tables for a, b in pairs) == 9


def test_one_row_per_world_step_on_both_timelines(recorded):
    run, _, _, tables = recorded
    steps = run.n_steps
    assert steps == round(DURATION_S * run.sensor.rate_hz)
    for car in CARS:
        for path in (f"/world/cars/{car}", f"/world/cars/{car}/heading"):
            np.testing.assert_array_equal(ticks(tables[path]), np.arange(steps), err_msg=path)
        for name in PER_STEP:
            table = tables[f"/cars/{car}/{name}"]
            np.testing.assert_array_equal(ticks(table), np.arange(steps))
            np.testing.assert_allclose(sim_time_s(table), run.log.t[:steps], atol=1e-9)


def test_the_recording_is_the_runs_own_data(recorded):
    run, _, _, tables = recorded
    log = run.log
    for i, car in enumerate(CARS):
        xy = points(tables[f"/world/cars/{car}"])
        expected = np.column_stack([log.column("x")[:, i], log.column("y")[:, i]])
        np.testing.assert_array_equal(xy, expected.astype(np.float32))
        for name, column in (
            ("sensor/raw", "z_raw"),
            ("sensor/filtered", "z_filt"),
            ("cusum/u", "u_cusum"),
            ("cusum/l", "l_cusum"),
            ("side", "side"),
            ("steer", "steer"),
            ("speed", "speed"),
        ):
            values = scalars(tables[f"/cars/{car}/{name}"])
            np.testing.assert_array_equal(values, log.column(column)[:, i], err_msg=name)
        heading = points(tables[f"/world/cars/{car}/heading"], "Arrows2D:vectors")
        angle = np.arctan2(heading[:, 1], heading[:, 0])
        np.testing.assert_allclose(
            np.angle(np.exp(1j * (angle - log.column("heading")[:, i]))), 0.0, atol=1e-5
        )


def test_u_and_l_follow_from_the_recorded_raw_samples(recorded):
    """The pre-filter (eqs. 5–6) and the CUSUM pair (eqs. 3–4), written out once more in the
    test (tests/filter_reference.py) and fed the recorded raw samples, give the recorded
    filtered samples, U, L and side."""
    run, _, _, tables = recorded
    p = run.agent_params
    for car in CARS:
        raw = scalars(tables[f"/cars/{car}/sensor/raw"])
        filtered = filter_reference.prefilter(raw, p.gain)
        upper, lower, side = filter_reference.cusum(
            filtered, p.threshold_b, p.drift_up, p.drift_low, p.flip_threshold
        )
        assert np.ptp(raw) > 300 and np.count_nonzero(np.diff(side)) >= 4  # real crossings
        np.testing.assert_allclose(scalars(tables[f"/cars/{car}/sensor/filtered"]), filtered)
        np.testing.assert_allclose(scalars(tables[f"/cars/{car}/cusum/u"]), upper, atol=1e-9)
        np.testing.assert_allclose(scalars(tables[f"/cars/{car}/cusum/l"]), lower, atol=1e-9)
        np.testing.assert_array_equal(scalars(tables[f"/cars/{car}/side"]), side)


def test_camera_trail_gap_and_events_rows(recorded):
    run, _, _, tables = recorded
    period_s = 1.0 / run.camera.params.rate_hz
    for i, car in enumerate(CARS):
        camera = tables[f"/world/camera/{car}"]
        capture_s = sim_time_s(camera)
        # delivered frames only, stamped with their capture times on the camera's grid
        assert 0.8 * DURATION_S / period_s < len(camera) <= DURATION_S / period_s + 1
        np.testing.assert_allclose(capture_s / period_s, np.round(capture_s / period_s), atol=0.6)
        error = points(camera) - np.column_stack(
            [np.interp(capture_s, run.log.t, run.log.column(c)[:, i]) for c in ("x", "y")]
        )
        assert np.sqrt(np.mean(error**2)) < 0.02  # camera noise, not another car

        trail = tables[f"/world/cars/{car}/trail"]
        assert abs(len(trail) - DURATION_S / 0.25) <= 1
        strip = trail.column("LineStrips2D:strips")[len(trail) - 1].as_py()[0]
        last = ticks(trail)[-1]
        assert len(strip) > 10  # the recent path, ending at the car
        assert strip[-1] == pytest.approx(
            [run.log.column("x")[last, i], run.log.column("y")[last, i]], abs=1e-6
        )

        events = tables[f"/events/{car}"]
        texts = events.column("TextLog:text").combine_chunks().flatten().to_pylist()
        crossings = [t for t in texts if t.startswith("crossing")]
        assert len(crossings) == int(run.agent.counters.crossings[i])
    x, y = run.log.column("x"), run.log.column("y")
    gap = scalars(tables["/convoy/gap/1_2"])
    np.testing.assert_allclose(gap, np.hypot(x[:, 1] - x[:, 0], y[:, 1] - y[:, 0]))


def test_lost_and_recovered_events_follow_the_agents_counters(tmp_path):
    """The bang-bang law (Fig. 8's case, with the pre-filter's delay) runs off the tape within
    half a minute and recovers (the off-strip check, whose lost events end in a search rather
    than a recovery, is off: it would take the car first)."""
    overrides = [
        "agent.prefilter=true",
        "estimate.unmapped_speed_factor=1.0",  # the paper's 0.48 m/s
        "agent.grey_dwell_arcs=0",
    ]
    scenario = load_scenario(
        REPO / "deploy/scenarios/fig8_bangbang_raw_048.toml", overrides, duration_s=30
    )
    run = InProcessRun(scenario)
    run.record_to(tmp_path / RECORDING_NAME)
    run.run()
    run.close_recording()
    events = temporal(load(tmp_path / RECORDING_NAME))["/events/1"]
    texts = events.column("TextLog:text").combine_chunks().flatten().to_pylist()
    levels = events.column("TextLog:level").combine_chunks().flatten().to_pylist()
    kinds = [text.split(":")[0] for text in texts]
    c = run.agent.counters
    assert c.lost_events[0] >= 1
    assert kinds.count("lost") == c.lost_events[0] and kinds.count("recovered") == c.recoveries[0]
    assert kinds.count("crossing") == c.crossings[0]
    assert {level for kind, level in zip(kinds, levels, strict=True) if kind == "lost"} == {"WARN"}
    lost_at = ticks(events)[kinds.index("lost")]
    assert lost_at < ticks(events)[kinds.index("recovered")]


def test_the_file_verifies_and_ships_its_blueprint(recorded):
    _, path, _, _ = recorded
    check = verify_recording(path)
    assert check.ok, check.output
    reader = RrdReader(path)
    assert [r.application_id for r in reader.recordings()] == ["tidemark"]
    assert len(reader.blueprints()) == 1


def test_a_torn_last_write_is_repaired_too(recorded, tmp_path):
    """A kill in the middle of a write leaves half a message at the end: the repair keeps
    what came before it."""
    _, path, _, _ = recorded
    torn = tmp_path / "torn.rrd"
    data = path.read_bytes()
    torn.write_bytes(data[: int(0.6 * len(data))])
    repaired = repair_recording(torn, tmp_path / "repaired.rrd")
    assert verify_recording(repaired).ok
    tables = temporal(load(repaired))
    assert set(STATIC_PATHS) <= static_paths(load(repaired))
    per_step = [f"/world/cars/{car}" for car in CARS]
    per_step += [f"/cars/{car}/{name}" for car in CARS for name in PER_STEP]
    kept = [tables[name] for name in per_step if name in tables]
    assert kept
    for table in kept:  # a prefix of the run: from the first step, without holes
        np.testing.assert_array_equal(ticks(table), np.arange(len(table)))


# ---------------------------------------------------------------------- the Recorder alone


def small_drawing():
    return tape_drawing(TapeSurface(ellipse(0.5, 0.3), 0.05, 0.05))


class FakeClock:
    def __init__(self):
        self.now_s = 100.0

    def __call__(self) -> float:
        return self.now_s


def test_telemetry_keyed_by_car_lands_on_that_car(tmp_path, strict_rerun):
    path = tmp_path / "keyed.rrd"
    with Recorder(path, [7, 3], small_drawing(), recording_id="keyed", strict=True) as rec:
        for k in range(5):
            t = 0.02 * k
            # true poses of every car in any order, as a TruthPoses message holds them
            rec.add_world_step(
                k, t, [-0.1, 0.1 * k], [0.2, 0.0], [1.0, 0.0], [0.31, 0.3], car_ids=[3, 7]
            )
            # one agent message per car, in either order, as they would arrive over the wire
            for car, z in ((3, 800.0 + k), (7, 250.0 - k)):
                rec.add_agent_step(
                    k,
                    t,
                    car_ids=[car],
                    z_raw=[z],
                    z_filt=[z],
                    upper=[0.0],
                    lower=[-1.0],
                    side=[1],
                    steer_rad_s=[0.5],
                )
            rec.add_camera(k, t, [np.nan, 0.5], [np.nan, 0.2], [np.nan, 1.0])
        rec.add_event(4, 0.08, 3, "lost", "no crossing for 4 s")
    tables = temporal(load(path))
    np.testing.assert_array_equal(scalars(tables["/cars/3/sensor/raw"]), 800.0 + np.arange(5))
    np.testing.assert_array_equal(scalars(tables["/cars/7/sensor/raw"]), 250.0 - np.arange(5))
    np.testing.assert_array_equal(
        points(tables["/world/cars/7"])[:, 0], np.float32(0.1 * np.arange(5))
    )
    np.testing.assert_array_equal(scalars(tables["/cars/3/speed"]), np.full(5, 0.31))
    assert "/world/camera/7" not in tables  # never seen
    assert len(tables["/world/camera/3"]) == 5
    events = tables["/events/3"]
    assert events.column("TextLog:text").combine_chunks().flatten().to_pylist() == [
        "lost: no crossing for 4 s"
    ]
    assert events.column("TextLog:level").combine_chunks().flatten().to_pylist() == ["WARN"]
    assert verify_recording(path).ok


def test_a_car_without_its_agent_is_drawn_as_an_obstacle_until_the_agent_is_back(
    tmp_path, strict_rerun
):
    """From the agent's leaving to its return the car's position is drawn inside a ring
    labelled "no agent" as well (`Recorder.mark_obstacle`); after it, an empty batch ends the
    ring."""
    path = tmp_path / "obstacle.rrd"
    with Recorder(path, [1, 2], small_drawing(), recording_id="obstacle", strict=True) as rec:
        for k in range(10):
            t = 0.02 * k
            if k == 3:
                rec.mark_obstacle(k, t, 2)
            if k == 7:
                rec.clear_obstacle(k, t, 2)
            if k in (5, 9):
                rec.flush()  # the ring is drawn from the rows written, however they are flushed
            rec.add_world_step(k, t, [0.0, 0.1 * k], [0.0, 0.3], [0.0, 1.0], [0.3, 0.0])
    store = load(path)
    assert "/world/cars/2/obstacle" in static_paths(store)
    assert "/world/cars/1/obstacle" not in temporal(store)
    ring = temporal(store)["/world/cars/2/obstacle"]
    np.testing.assert_array_equal(ticks(ring), [3, 4, 5, 6, 7])
    drawn = ring.column("Points2D:positions").combine_chunks()
    np.testing.assert_array_equal(drawn.value_lengths().to_numpy(), [1, 1, 1, 1, 0])
    xy = np.asarray(drawn.flatten().flatten().to_numpy()).reshape(-1, 2)
    np.testing.assert_allclose(xy[:, 0], 0.1 * np.arange(3, 7), rtol=1e-6)
    assert verify_recording(path).ok


def test_writers_of_one_recording_merge_into_one(tmp_path):
    """A world process logs the drawing and the poses; an agent process, without the drawing,
    logs only its car's rows into a file of its own; merged, they are one recording."""
    world, agent = tmp_path / "world.rrd", tmp_path / "agent.rrd"
    with Recorder(world, [1, 2], small_drawing(), recording_id="shared") as rec:
        for k in range(3):
            rec.add_world_step(k, 0.02 * k, [0.0, 0.1], [0.0, 0.0], [0.0, 0.0], [0.3, 0.3])
    with Recorder(agent, [1, 2], None, recording_id="shared") as rec:
        for k in range(3):
            rec.add_agent_step(
                k,
                0.02 * k,
                car_ids=[2],
                z_raw=[k],
                z_filt=[k],
                upper=[0],
                lower=[0],
                side=[0],
                steer_rad_s=[0],
            )
    agent_only = load(agent)
    assert not set(STATIC_PATHS) & static_paths(agent_only) and not RrdReader(agent).blueprints()
    merged = merge_recordings([world, agent], tmp_path / "run.rrd")
    assert verify_recording(merged).ok
    assert [r.recording_id for r in RrdReader(merged).recordings()] == ["shared"]
    tables = temporal(load(merged))
    assert set(STATIC_PATHS) <= static_paths(load(merged))
    np.testing.assert_array_equal(ticks(tables["/world/cars/2"]), [0, 1, 2])
    np.testing.assert_array_equal(scalars(tables["/cars/2/sensor/raw"]), [0, 1, 2])


def two_cars_on_circles(n: int):
    """n world steps of two cars on circles of 1 and 0.5 m: t [s], x, y [m], heading [rad],
    speed [m/s], each (n, 2) but t."""
    t = np.arange(n) * 0.02
    x = np.column_stack([np.cos(t), 0.5 * np.cos(t)])
    y = np.column_stack([np.sin(t), 0.5 * np.sin(t)])
    return t, x, y, np.zeros((n, 2)), np.full((n, 2), 0.3)


def test_trails_do_not_depend_on_how_steps_arrive(tmp_path):
    n = 400
    t, x, y, h, v = two_cars_on_circles(n)
    one, many = tmp_path / "block.rrd", tmp_path / "steps.rrd"
    with Recorder(one, [1, 2], small_drawing(), recording_id="a") as rec:
        rec.add_world_steps(np.arange(n), t, x, y, h, v)
    clock = FakeClock()
    with Recorder(many, [1, 2], small_drawing(), recording_id="b", clock=clock) as rec:
        for k in range(n):
            rec.add_world_step(k, t[k], x[k], y[k], h[k], v[k])
            clock.now_s += 0.013  # flushes now and then, at other steps than the trail's
    a, b = temporal(load(one)), temporal(load(many))
    for car in (1, 2):
        path = f"/world/cars/{car}/trail"
        np.testing.assert_array_equal(ticks(a[path]), ticks(b[path]))
        assert a[path].column("LineStrips2D:strips").equals(b[path].column("LineStrips2D:strips"))
        np.testing.assert_array_equal(ticks(a[path])[:3], [0, 13, 25])  # every 0.25 s


def test_a_recorder_on_its_own_thread_writes_what_the_caller_handed_over(tmp_path):
    n = 300
    t, x, y, h, v = two_cars_on_circles(n)
    signals = {
        name: np.full((n, 2), value)
        for name, value in (("z_raw", 500.0), ("z_filt", 510.0), ("upper", 3.0), ("lower", 0.0))
    }
    direct, threaded = tmp_path / "direct.rrd", tmp_path / "thread.rrd"
    with Recorder(direct, [1, 2], small_drawing(), recording_id="a") as rec:
        for lo in range(0, n, 50):
            rows = slice(lo, lo + 50)
            rec.add_world_steps(np.arange(n)[rows], t[rows], x[rows], y[rows], h[rows], v[rows])
        rec.add_event(10, t[10], 2, "crossing", "now on the teal side")
    worker = RecorderThread(Recorder(threaded, [1, 2], small_drawing(), recording_id="b"))
    for lo in range(0, n, 50):
        rows = slice(lo, lo + 50)
        block = (x[rows], y[rows], h[rows], v[rows])
        worker.add_world_steps(np.arange(n)[rows], t[rows], *block)
        for a in block:
            a[:] = np.nan  # the caller's arrays change after the hand-over: copies were taken
    worker.add_event(10, t[10], 2, "crossing", "now on the teal side")
    worker.add_agent_steps(
        np.arange(3),
        t[:3],
        side=np.ones((3, 2)),
        steer_rad_s=np.zeros((3, 2)),
        **{k: a[:3] for k, a in signals.items()},
    )
    worker.close()
    worker.close()  # closing twice is harmless
    a, b = temporal(load(direct)), temporal(load(threaded))
    for car in (1, 2):
        path = f"/world/cars/{car}"
        np.testing.assert_array_equal(ticks(a[path]), ticks(b[path]))
        np.testing.assert_array_equal(points(a[path]), points(b[path]))
    assert len(b["/events/2"]) == 1
    np.testing.assert_array_equal(scalars(b["/cars/1/sensor/raw"]), [500.0] * 3)
    with pytest.raises(RuntimeError, match="closed"):
        worker.add_event(11, t[11], 1, "crossing")


def test_a_recorder_thread_raises_on_close_what_failed_on_the_thread(tmp_path):
    worker = RecorderThread(Recorder(tmp_path / "f.rrd", [1, 2], small_drawing(), recording_id="f"))
    worker.add_event(0, 0.0, 9, "crossing")  # car 9 is not recorded
    worker.add_event(1, 0.02, 1, "crossing")  # later calls are still written
    with pytest.raises(ValueError, match="car 9 is not recorded"):
        worker.close()
    assert len(temporal(load(tmp_path / "f.rrd"))["/events/1"]) == 1


def test_rows_reach_the_file_within_the_flush_period(tmp_path):
    clock = FakeClock()
    path = tmp_path / "flush.rrd"
    rec = Recorder(path, [1], small_drawing(), recording_id="f", flush_period_s=1.0, clock=clock)
    try:
        for k in range(10):
            rec.add_world_step(k, 0.02 * k, [0.0], [0.0], [0.0], [0.3])
        assert rec.flushed_through_t_s == -math.inf
        clock.now_s += 1.0
        rec.add_world_step(10, 0.2, [0.0], [0.0], [0.0], [0.3])
        assert rec.flushed_through_t_s == pytest.approx(0.2)
        on_disk = temporal(load(path))  # read while the recorder is still open
        np.testing.assert_array_equal(ticks(on_disk["/world/cars/1"]), np.arange(11))
        assert not verify_recording(path).ok  # no footer yet
        rec.add_world_step(11, 0.22, [0.0], [0.0], [0.0], [0.3])
        clock.now_s += 1.0
        rec.flush_if_due()  # an idle feeder's loop: the last row reaches the file too
        assert rec.flushed_through_t_s == pytest.approx(0.22)
    finally:
        rec.close()
    rec.close()  # twice is harmless
    assert verify_recording(path).ok
    with pytest.raises(RuntimeError, match="closed"):
        rec.flush()
    with pytest.raises(RuntimeError, match="closed"):
        rec.add_event(12, 0.24, 1, "crossing")


def test_bad_input_names_what_is_wrong(tmp_path):
    with Recorder(tmp_path / "bad.rrd", [1, 2], small_drawing(), recording_id="bad") as rec:
        with pytest.raises(ValueError, match=r"one value per car \(2 cars\)"):
            rec.add_world_step(0, 0.0, [0.0], [0.0], [0.0], [0.3])
        with pytest.raises(ValueError, match="car 9 is not recorded"):
            rec.add_event(0, 0.0, 9, "crossing")
        with pytest.raises(ValueError, match="holds every car"):
            rec.add_world_step(0, 0.0, [0.0], [0.0], [0.0], [0.3], car_ids=[2])
        with pytest.raises(ValueError, match=r"expected 6 arrays of one shape"):
            rec.add_agent_step(
                0,
                0.0,
                car_ids=[1],
                z_raw=[1, 2],
                z_filt=[1],
                upper=[0],
                lower=[0],
                side=[1],
                steer_rad_s=[0],
            )
    with pytest.raises(ValueError, match="convoy_order names cars not recorded"):
        Recorder(tmp_path / "x.rrd", [1], small_drawing(), recording_id="x", convoy_order=[1, 2])
    with pytest.raises(RecordingError, match="no such recording"):
        repair_recording(tmp_path / "missing.rrd")


def test_no_record_writes_no_recording(tmp_path, capsys):
    out = tmp_path / "out"
    code = tidemark(
        ["run", str(DEFAULT), "--in-process", "--out", str(out), "--duration", "1", "--no-record"]
    )
    assert code == 0
    assert (out / "metrics.json").is_file() and not (out / RECORDING_NAME).exists()
    assert "recording:" not in capsys.readouterr().out


# ------------------------------------------------------------------- signals, as a process

LONG_RUN_S = "3600"  # never reached: the tests stop the run
SIGNAL_CARS = 2
"""Cars of the runs stopped by signals (few: a lockstep run writes about 2 MB per car and
second of wall time, and checking a file takes time in proportion)."""


def start_run(out: Path) -> OutputProcess:
    return OutputProcess(
        [sys.executable, "-m", "deploy.cli", "--log-level", "info", "run", str(DEFAULT)]
        + ["--in-process", "--out", str(out), "--duration", LONG_RUN_S]
        + ["--cars", str(SIGNAL_CARS)],
    )


class Flushes:
    """The flushes a run reports on its log: (sim time [s], tick, monotonic time first seen)
    for each, the time seen being at or after the flush happened."""

    def __init__(self, proc: OutputProcess):
        self.proc = proc
        self._seen: dict[int, tuple[float, float]] = {}

    def poll(self) -> list[tuple[float, int, float]]:
        now = time.monotonic()
        for line in self.proc.lines:
            match = FLUSHED.search(line)
            if match:
                self._seen.setdefault(int(match["tick"]), (float(match["t"]), now))
        return sorted((t_s, tick, seen) for tick, (t_s, seen) in self._seen.items() if tick > 0)

    def wait_for(self, count: int, timeout_s: float) -> list[tuple[float, int, float]]:
        """Poll until `count` flushes past the first step were reported."""
        deadline = time.monotonic() + timeout_s
        while True:
            found = self.poll()
            if len(found) >= count:
                return found
            if self.proc.poll() is not None or time.monotonic() > deadline:
                raise AssertionError(f"{len(found)} of {count} flushes:\n{self.proc.output}")
            time.sleep(0.02)


@pytest.mark.process
def test_sigterm_closes_the_recording_with_its_footer(tmp_path):
    out = tmp_path / "term"
    proc = start_run(out)
    try:
        Flushes(proc).wait_for(1, timeout_s=120)
        proc.send_signal(signal.SIGTERM)
        code = proc.wait(timeout=60)
    finally:
        stop_process(proc)
    assert code == 128 + signal.SIGTERM, proc.output
    assert "stopped by SIGTERM" in proc.output
    check = verify_recording(out / RECORDING_NAME)
    assert check.ok, check.output
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["stopped_by"] == "SIGTERM" and manifest["processes"][0]["exit_code"] == 143
    # every step run is in the outputs: the trajectory and the recording end at the same step
    rows = (out / "trajectory.csv").read_text().splitlines()[1:]
    steps = len(rows) // SIGNAL_CARS
    tables = temporal(load(out / RECORDING_NAME))
    for car in CARS[:SIGNAL_CARS]:
        np.testing.assert_array_equal(ticks(tables[f"/world/cars/{car}"]), np.arange(steps))
        np.testing.assert_array_equal(ticks(tables[f"/cars/{car}/cusum/u"]), np.arange(steps))
    assert 0 < steps < float(LONG_RUN_S) * 50


@pytest.mark.process
def test_after_sigkill_the_repaired_file_holds_every_flushed_row(tmp_path):
    out = tmp_path / "kill"
    proc = start_run(out)
    flushes = Flushes(proc)
    try:
        first = flushes.wait_for(1, timeout_s=120)
        while time.monotonic() < first[0][2] + 1.05:  # keep noting flushes for over a second
            flushes.poll()
            time.sleep(0.02)
        killed_at = time.monotonic()
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        stop_process(proc)
    assert proc.returncode == -signal.SIGKILL
    # the newest flush reported at least a second before the kill
    safe_t_s = max(t for t, _, seen in flushes.poll() if seen <= killed_at - 1.0)

    broken = out / RECORDING_NAME
    assert not verify_recording(broken).ok  # no footer
    repaired = repair_recording(broken, tmp_path / "repaired.rrd")
    check = verify_recording(repaired)
    assert check.ok, check.output
    store = load(repaired)
    assert set(STATIC_PATHS) <= static_paths(store)
    tables = temporal(store)
    for car in CARS[:SIGNAL_CARS]:
        for path in (f"/world/cars/{car}", f"/cars/{car}/cusum/u", f"/cars/{car}/cusum/l"):
            table = tables[path]
            assert sim_time_s(table)[-1] >= safe_t_s - 1e-9, path
            np.testing.assert_array_equal(ticks(table), np.arange(len(table)), err_msg=path)
    # repairing in place replaces the file
    assert repair_recording(broken) == broken and verify_recording(broken).ok
