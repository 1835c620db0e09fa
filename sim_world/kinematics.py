"""Kinematic bicycle model of a 1/64-scale car, vectorized over cars.

The formulas are compiled in `kinematics_kernels` (the world's step uses the very same
ones).
"""

from dataclasses import dataclass

import numpy as np

from compiled.arrays import flat_float64, scalar_if_0d
from sim_world import kinematics_kernels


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
    turn_timeout_s: float = 0.1
    """A car whose last command is older than this straightens its wheel (turn rate 0) and
    keeps its speed until ``cmd_timeout_s`` (firmware) [s]."""
    command_delay_steps: int = 0
    """World steps between the step a command arrives for and the step it acts in: a radio
    link's latency (the simulator's own, one step, is not counted) [steps]."""


def steer_for_turn_rate(turn_rate_rad_s, speed_mps, physics: CarPhysics) -> np.ndarray:
    """Front-wheel angle that turns at `turn_rate_rad_s` at `speed_mps`: δ = atan(L·ω/v), clipped.

    At standstill the firmware keeps the angle that the same turn rate would need at 0.1 m/s.
    """
    shape, args = flat_float64(
        turn_rate_rad_s, speed_mps, physics.wheelbase_m, physics.max_steer_rad
    )
    return scalar_if_0d(kinematics_kernels.steer_for_turn_rate_each(*args).reshape(shape))


def slew(current, target, max_change):
    """Move `current` toward `target` by at most `max_change` (the steering servo's rate limit)."""
    shape, args = flat_float64(current, target, max_change)
    return scalar_if_0d(kinematics_kernels.slew_each(*args).reshape(shape))


def bicycle_step(x_m, y_m, heading_rad, steer_rad, speed_mps, dt_s, wheelbase_m):
    """Advance the rear-axle pose by dt_s: ψ̇ = v·tan(δ)/L, ẋ = v·cos ψ, ẏ = v·sin ψ.

    Integrated exactly along the arc of constant curvature tan(δ)/L, so the step size
    does not bend the path. Arguments broadcast; returns (x_m, y_m, heading_rad), each of the
    broadcast shape.
    """
    shape, args = flat_float64(x_m, y_m, heading_rad, steer_rad, speed_mps, dt_s, wheelbase_m)
    return tuple(
        scalar_if_0d(a.reshape(shape)) for a in kinematics_kernels.bicycle_step_each(*args)
    )
