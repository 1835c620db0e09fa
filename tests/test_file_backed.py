"""A run's trajectory kept in a file's pages (sim_world/file_backed.py, sim_world/trajectory.py):
the same rows and the same trajectory.csv as in memory, and the rows handed back to the kernel
leave the process's resident memory while staying readable."""

from __future__ import annotations

import os

import numpy as np

from benchmarks.part_memory import part_mb
from sim_world.file_backed import FileBackedArrays
from sim_world.trajectory import KEEP_STEPS, RELEASE_EVERY_STEPS, TrajectoryLog


def resident_mb() -> float:
    return part_mb(os.getpid())["resident"]


def test_rows_handed_back_leave_resident_memory_and_read_back_as_written(tmp_path):
    rows, width = 5000, 1000  # 40 MB of float64
    store = FileBackedArrays(tmp_path, {"a": ((rows, width), np.float64), "b": ((rows,), np.int8)})
    a, b = store.arrays["a"], store.arrays["b"]
    before = resident_mb()
    a[:] = np.arange(rows, dtype=np.float64)[:, None]
    b[:] = 7
    written = resident_mb()
    assert written - before > 35, (before, written)
    store.release_rows_before(rows - 100)
    released = resident_mb()
    assert written - released > 35, (written, released)
    assert a[0, 0] == 0 and a[rows // 2, 3] == rows // 2 and a[-1, -1] == rows - 1
    assert np.all(b == 7)
    assert list(tmp_path.iterdir()) == []  # the file has no name: nothing left behind


def test_a_log_in_a_file_is_the_log_in_memory_row_for_row_and_in_its_csv(tmp_path):
    cars, steps = [3, 1, 2], 3 * KEEP_STEPS
    unset = {"side": -1.0, "steer": np.nan}
    logs = [TrajectoryLog(cars, steps, unset), TrajectoryLog(cars, steps, unset, tmp_path)]
    rng = np.random.default_rng(4)
    for k in range(steps - 7):
        x, y = rng.normal(size=3), rng.normal(size=3)
        crossed = rng.random(3) < 0.1
        for log in logs:
            log.add(k * 0.02, crossed, x=x, y=y, z_raw=np.full(3, 400.0))
        if k > 60 and k % 3 == 0:  # the agents' columns, some steps late
            for log in logs:
                log.set_car(k - 60, k % 3, bool(k % 2), side=1.0, u_cusum=k / 7)
    assert logs[1]._file._released_to["x"] > logs[1]._file._offset["x"]  # rows went back
    assert steps - 7 >= 2 * RELEASE_EVERY_STEPS
    for name in logs[0].columns:
        np.testing.assert_array_equal(logs[0].column(name), logs[1].column(name))
    np.testing.assert_array_equal(logs[0].crossed, logs[1].crossed)
    assert np.isnan(logs[1].column("steer")).all() and logs[1].column("side")[-1, 0] == -1.0
    logs[0].write_csv(tmp_path / "memory.csv")
    logs[1].write_csv(tmp_path / "file.csv")
    text = (tmp_path / "file.csv").read_text()
    assert text == (tmp_path / "memory.csv").read_text()
    assert len(text.splitlines()) == 1 + 3 * (steps - 7)
