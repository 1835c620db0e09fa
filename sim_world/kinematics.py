"""Kinematic bicycle model of a 1/64-scale car, vectorized over cars."""

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class CarPhysics:
    """Physical parameters shared by every car of a run."""

    wheelbase_m: float = 0.04
    max_steer_rad: float = np.deg2rad(35.0)
    steer_rate_rad_s: float = np.deg2rad(600.0)
    speed_noise_std: float = 0.03
    """Standard deviation of the multiplicative speed noise [fraction of the commanded speed]."""
    speed_noise_tau_s: float = 1.0
    """Correlation time of the speed noise (Ornstein–Uhlenbeck) [s]."""
    cmd_timeout_s: float = 0.5
    """A car whose last command is older than this stops (firmware watchdog) [s]."""


def steer_for_turn_rate(turn_rate_rad_s, speed_mps, physics: CarPhysics) -> np.ndarray:
    """Front-wheel angle that turns at `turn_rate_rad_s` at `speed_mps`: δ = atan(L·ω/v), clipped.

    At standstill the firmware keeps the angle that the same turn rate would need at 0.1 m/s.
    """
    speed = np.maximum(np.abs(speed_mps), 0.1)
    steer = np.arctan(physics.wheelbase_m * np.asarray(turn_rate_rad_s) / speed)
    return np.clip(steer, -physics.max_steer_rad, physics.max_steer_rad)


def slew(current, target, max_change):
    """Move `current` toward `target` by at most `max_change` (the steering servo's rate limit)."""
    return current + np.clip(target - current, -max_change, max_change)


def bicycle_step(x_m, y_m, heading_rad, steer_rad, speed_mps, dt_s, wheelbase_m):
    """Advance the rear-axle pose by dt_s: ψ̇ = v·tan(δ)/L, ẋ = v·cos ψ, ẏ = v·sin ψ.

    Integrated exactly along the arc of constant curvature tan(δ)/L, so the step size
    does not bend the path. Returns (x_m, y_m, heading_rad).
    """
    turn = speed_mps * np.tan(steer_rad) / wheelbase_m * dt_s
    distance = speed_mps * dt_s
    mid = heading_rad + 0.5 * turn
    half = 0.5 * turn
    chord_factor = np.where(np.abs(half) > 1e-9, np.sin(half) / np.where(half == 0, 1, half), 1.0)
    x_next = x_m + distance * chord_factor * np.cos(mid)
    y_next = y_m + distance * chord_factor * np.sin(mid)
    return x_next, y_next, heading_rad + turn
