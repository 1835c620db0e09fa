"""The overhead camera: the cars' poses at 30 Hz with noise, latency and missed detections.

Pure model: the caller passes the true poses at each world step and asks which frames are
due for delivery; nothing here reads a clock.
"""

from collections import deque
from dataclasses import dataclass

import numpy as np

from compiled.noise import NoiseSource, normals_from


@dataclass(frozen=True)
class CameraParams:
    rate_hz: float = 30.0
    noise_std_m: float = 0.003
    heading_noise_std_rad: float = np.deg2rad(1.0)
    latency_s: float = 0.033
    dropout_prob: float = 0.02
    """Probability that a car's tag is not found in a frame."""


@dataclass(frozen=True)
class CameraCapture:
    """Measured poses of all cars at one capture instant [m, rad; world frame]."""

    frame_index: int
    capture_t_s: float
    car_ids: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    heading_rad: np.ndarray
    seen: np.ndarray
    """False where the car was not detected (its pose fields are NaN)."""


class CameraSchedule:
    """When the camera captures and when each frame is delivered: time alone decides.

    A frame is captured at the first world step at or after each camera tick (one frame per
    step at most: camera ticks that fall within one step are skipped) and delivered
    `latency_s` later. The world keeps a schedule of its own to tell the agents, in lockstep,
    which frames are due by each tick (sim_world.process).
    """

    def __init__(self, rate_hz: float, latency_s: float):
        self.rate_hz = rate_hz
        self.latency_s = latency_s
        self._next_index = 0
        self._in_flight: deque[tuple[int, float]] = deque()  # (index, capture time)
        self.delivered_through = -1
        """Index of the latest frame delivered (−1: none yet)."""

    def capture_at(self, t_s: float) -> int | None:
        """The index of the frame captured at t_s, or None when no camera tick is due."""
        if self._next_index / self.rate_hz > t_s + 1e-9:
            return None
        j = self._next_index
        while (self._next_index + 1) / self.rate_hz <= t_s + 1e-9:
            self._next_index += 1
        self._next_index += 1
        self._in_flight.append((j, t_s))
        return j

    def deliver_until(self, t_s: float) -> int:
        """How many captured frames are delivered by t_s (capture + latency ≤ t_s), oldest
        first; `delivered_through` advances to the latest of them."""
        n = 0
        while self._in_flight and self._in_flight[0][1] + self.latency_s <= t_s + 1e-9:
            self.delivered_through = self._in_flight.popleft()[0]
            n += 1
        return n


class Camera:
    """Turns true poses into camera frames delivered `latency_s` after capture."""

    def __init__(self, params: CameraParams, car_ids, seed: int):
        self.params = params
        self.car_ids = np.asarray(car_ids)
        self._noise = NoiseSource(seed, self.car_ids, 7, salt=2)
        self.schedule = CameraSchedule(params.rate_hz, params.latency_s)
        self._pending: deque[CameraCapture] = deque()

    def capture(self, t_s: float, x_m, y_m, heading_rad) -> CameraCapture | None:
        """Capture a frame if a camera tick falls due at or before t_s (one frame at most)."""
        j = self.schedule.capture_at(t_s)
        if j is None:
            return None
        p = self.params
        u = self._noise.uniforms(j)
        seen = u[6] >= p.dropout_prob
        nan = np.where(seen, 0.0, np.nan)
        # One draw for the three: x from streams (0, 1), y from (2, 3), heading from (4, 5).
        n_x, n_y, n_heading = normals_from(u[0:6:2], u[1:6:2])
        frame = CameraCapture(
            frame_index=j,
            capture_t_s=float(t_s),
            car_ids=self.car_ids.copy(),
            x_m=np.asarray(x_m) + p.noise_std_m * n_x + nan,
            y_m=np.asarray(y_m) + p.noise_std_m * n_y + nan,
            heading_rad=np.asarray(heading_rad) + p.heading_noise_std_rad * n_heading + nan,
            seen=seen,
        )
        self._pending.append(frame)
        return frame

    def due(self, t_s: float) -> list[CameraCapture]:
        """Frames whose delivery time (capture + latency) has come by t_s, oldest first."""
        return [self._pending.popleft() for _ in range(self.schedule.deliver_until(t_s))]

    def delivery_time(self, frame: CameraCapture) -> float:
        """When `frame` is delivered [s; sim clock]."""
        return frame.capture_t_s + self.params.latency_s
