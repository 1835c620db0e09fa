"""The overhead camera: the cars' poses at 30 Hz with noise, latency and missed detections.

Pure model: the caller passes the true poses at each world step and asks which frames are
due for delivery; nothing here reads a clock.
"""

from collections import deque
from dataclasses import dataclass

import numpy as np

from sim_world.noise import NoiseSource, normals_from


@dataclass(frozen=True)
class CameraParams:
    rate_hz: float = 30.0
    noise_std_m: float = 0.003
    heading_noise_std_rad: float = np.deg2rad(1.0)
    latency_s: float = 0.033
    dropout_prob: float = 0.02
    """Probability that a car's tag is not found in a frame."""


@dataclass(frozen=True)
class CameraFrame:
    """Measured poses of all cars at one capture instant [m, rad; world frame]."""

    frame_index: int
    capture_t_s: float
    car_ids: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    heading_rad: np.ndarray
    seen: np.ndarray
    """False where the car was not detected (its pose fields are NaN)."""


class Camera:
    """Turns true poses into camera frames delivered `latency_s` after capture."""

    def __init__(self, params: CameraParams, car_ids, seed: int):
        self.params = params
        self.car_ids = np.asarray(car_ids)
        self._noise = NoiseSource(seed, self.car_ids, 7, salt=2)
        self._next_index = 0
        self._pending: deque[CameraFrame] = deque()

    def capture(self, t_s: float, x_m, y_m, heading_rad) -> CameraFrame | None:
        """Capture a frame if a camera tick falls due at or before t_s (one frame at most)."""
        if self._next_index / self.params.rate_hz > t_s + 1e-9:
            return None
        j = self._next_index
        while (self._next_index + 1) / self.params.rate_hz <= t_s + 1e-9:
            self._next_index += 1
        self._next_index += 1
        p = self.params
        u = self._noise.uniforms(j)
        seen = u[6] >= p.dropout_prob
        nan = np.where(seen, 0.0, np.nan)
        frame = CameraFrame(
            frame_index=j,
            capture_t_s=float(t_s),
            car_ids=self.car_ids.copy(),
            x_m=np.asarray(x_m) + p.noise_std_m * normals_from(u[0], u[1]) + nan,
            y_m=np.asarray(y_m) + p.noise_std_m * normals_from(u[2], u[3]) + nan,
            heading_rad=np.asarray(heading_rad)
            + p.heading_noise_std_rad * normals_from(u[4], u[5])
            + nan,
            seen=seen,
        )
        self._pending.append(frame)
        return frame

    def due(self, t_s: float) -> list[CameraFrame]:
        """Frames whose delivery time (capture + latency) has come by t_s, oldest first."""
        out = []
        while self._pending and self._pending[0].capture_t_s + self.params.latency_s <= t_s + 1e-9:
            out.append(self._pending.popleft())
        return out
