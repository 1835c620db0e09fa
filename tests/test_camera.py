"""The overhead camera model (base_station/camera.py): schedule, latency, noise and dropouts.

Statistical checks use enough frames that a correct model fails them with probability below
1e-6 (bounds of 5 standard errors).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from base_station.camera import Camera, CameraParams, CameraSchedule

DT_S = 0.02  # the world's step


def _steps(duration_s: float) -> np.ndarray:
    return np.arange(round(duration_s / DT_S)) * DT_S


def test_one_frame_per_camera_tick_at_the_first_step_after_it():
    schedule = CameraSchedule(30.0, 0.033)
    captured = [(t, j) for t in _steps(2.0) if (j := schedule.capture_at(t)) is not None]
    assert [j for _, j in captured] == list(range(60))
    for t, j in captured:
        assert j / 30.0 <= t + 1e-9 < j / 30.0 + DT_S  # the first step at or after tick j


def test_ticks_within_one_step_are_skipped():
    schedule = CameraSchedule(100.0, 0.0)  # 100 Hz camera, 50 Hz world: every other tick lost
    captured = [(t, j) for t in _steps(1.0) if (j := schedule.capture_at(t)) is not None]
    assert len(captured) == 50  # one frame per step, never two
    indices = [j for _, j in captured]
    assert indices == sorted(set(indices)) and indices[-1] >= 97
    for t, j in captured:
        assert j / 100.0 <= t + 1e-9 < j / 100.0 + DT_S


def test_a_frame_is_delivered_latency_after_its_capture():
    schedule = CameraSchedule(30.0, 0.05)
    assert schedule.capture_at(0.0) == 0
    assert schedule.deliver_until(0.04) == 0 and schedule.delivered_through == -1
    assert schedule.deliver_until(0.05) == 1 and schedule.delivered_through == 0
    assert schedule.deliver_until(1.0) == 0


def test_frames_come_due_oldest_first_with_their_delivery_time():
    camera = Camera(CameraParams(latency_s=0.1), [1, 2], seed=3)
    for t in _steps(0.3):
        camera.capture(t, np.zeros(2), np.zeros(2), np.zeros(2))
    due = camera.due(0.2)
    assert [f.frame_index for f in due] == [0, 1, 2, 3]
    assert all(camera.delivery_time(f) <= 0.2 + 1e-9 for f in due)
    assert camera.delivery_time(camera.due(0.3)[0]) > 0.2


def _frames(params: CameraParams, seed: int, n_frames: int, n_cars: int = 5):
    camera = Camera(params, list(range(1, n_cars + 1)), seed=seed)
    x = np.linspace(0.0, 1.0, n_cars)
    frames = []
    for k in range(n_frames * 2):
        frame = camera.capture(k * DT_S, x, -x, np.full(n_cars, 0.5))
        if frame is not None:
            frames.append(frame)
        if len(frames) == n_frames:
            return frames, x
    raise AssertionError("too few frames")


def test_pose_noise_has_its_standard_deviation():
    params = CameraParams(dropout_prob=0.0)
    frames, x = _frames(params, seed=1, n_frames=2000)
    dx = np.concatenate([f.x_m - x for f in frames])
    dy = np.concatenate([f.y_m + x for f in frames])
    dpsi = np.concatenate([f.heading_rad - 0.5 for f in frames])
    n = dx.size
    for err, std in ((dx, params.noise_std_m), (dy, params.noise_std_m)):
        assert abs(err.mean()) < 5 * std / math.sqrt(n)
        assert err.std() == pytest.approx(std, rel=5 / math.sqrt(2 * n))
    assert dpsi.std() == pytest.approx(params.heading_noise_std_rad, rel=5 / math.sqrt(2 * n))
    assert abs(np.corrcoef(dx, dy)[0, 1]) < 5 / math.sqrt(n)


def test_dropouts_are_nan_poses_at_their_rate():
    params = CameraParams(dropout_prob=0.1)
    frames, _ = _frames(params, seed=2, n_frames=2000)
    seen = np.concatenate([f.seen for f in frames])
    x = np.concatenate([f.x_m for f in frames])
    heading = np.concatenate([f.heading_rad for f in frames])
    p, n = params.dropout_prob, seen.size
    assert abs((~seen).mean() - p) < 5 * math.sqrt(p * (1 - p) / n)
    assert np.all(np.isnan(x[~seen])) and np.all(np.isnan(heading[~seen]))
    assert np.all(np.isfinite(x[seen]))


def test_the_same_seed_gives_the_same_frames():
    a, _ = _frames(CameraParams(), seed=7, n_frames=50)
    b, _ = _frames(CameraParams(), seed=7, n_frames=50)
    c, _ = _frames(CameraParams(), seed=8, n_frames=50)
    assert all(np.array_equal(f.x_m, g.x_m, equal_nan=True) for f, g in zip(a, b, strict=True))
    assert not all(np.array_equal(f.x_m, g.x_m, equal_nan=True) for f, g in zip(a, c, strict=True))
