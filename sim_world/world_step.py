"""The world's compiled step: each formula once, as a scalar function numba compiles.

The public functions of kinematics.py, sensor.py and surface.py broadcast their arguments to
float64 1-D arrays and call the `*_each` loops of their kernels' files (kinematics_kernels.py,
sensor_kernels.py, surface_kernels.py); the world's step here runs the whole chain of
one car (commands → steering → bicycle → speed noise → nearest segment → footprint level → ADC)
in one loop over the same scalar functions, drawing its noise through compiled/noise.py's. Every
element is computed on its own, so a car's numbers do not depend on how many cars share the
batch, and the world's numbers are those the public functions give.

The counter-based noise has its kernels in compiled/noise.py, on a floor below the world and the
base station, whose camera draws from it without loading the world's. The decorators, the
types and how the cache stays true across the two packages are in compiled/jit.py.
"""

from typing import NamedTuple

import numpy as np
from numba import types

from compiled.elementwise import maximum
from compiled.jit import (
    BOOL_1D,
    F8,
    F8_1D,
    F8_2D,
    I8,
    NONE,
    U8,
    U8_2D,
    jit,
    kernel,
)
from compiled.noise import normal_from, step_key, uniform
from sim_world.kinematics_kernels import bicycle_step, slew, steer_for_turn_rate
from sim_world.sensor_kernels import adc_reading, footprint_level
from sim_world.surface_kernels import GRID_FIELDS, SegmentGrid, locate

# Noise streams of the world (the counter-based draws themselves are compiled/noise.py's).

SENSOR_NOISE = (0, 1)
SPIKE_OCCURS = 2
SPIKE_SIGN = 3
SPEED_NOISE = (4, 5)
N_STREAMS = 6


class WorldConstants(NamedTuple):
    """Constants of a world's step, from its sensor, physics and surface [SI units, counts]."""

    dt_s: float
    wheelbase_m: float
    max_steer_rad: float
    max_steer_change_rad: float
    """Servo travel per step [rad]: steer_rate_rad_s·dt_s."""
    cmd_timeout_s: float
    turn_timeout_s: float
    """A command older than this turns no more: the wheel straightens, the speed holds [s]."""
    speed_decay: float
    """Ornstein–Uhlenbeck decay of the speed noise per step: exp(−dt/τ)."""
    speed_kick: float
    """Its innovation per step: σ·√(1 − decay²)."""
    footprint_radius_m: float
    black_width_m: float
    teal_width_m: float
    grey: float
    black: float
    teal: float
    noise_std: float
    spike_prob: float
    spike_amplitude: float


_CONSTANTS = types.UniTuple(F8, len(WorldConstants._fields))
_POSE = types.UniTuple(F8, 7)
"""The tape's pose at the sample (`sim_world.boundary_motion.BoundaryMotion.pose_at`)."""


@jit
def to_boundary_frame(x_m, y_m, pose):
    """World point (x_m, y_m) [m] in the tape's own frame at `pose` (c_x, c_y, d_x, d_y,
    cos θ, sin θ, moving): b = c + R(−θ)·(p − c − d); the point itself when not moving."""
    if pose[6] == 0.0:
        return x_m, y_m
    qx = x_m - pose[0] - pose[2]
    qy = y_m - pose[1] - pose[3]
    return pose[0] + pose[4] * qx + pose[5] * qy, pose[1] - pose[5] * qx + pose[4] * qy


@jit
def sensor_reading(x_m, y_m, lanes, car, key, grid, c, adc_gain, adc_offset, pose):
    """ADC reading [counts] of car `car` at (x_m, y_m) [m] with the draws of step key `key`,
    over the tape at `pose`."""
    bx, by = to_boundary_frame(x_m, y_m, pose)
    signed, _ = locate(bx, by, grid)
    level = footprint_level(
        signed, c.footprint_radius_m, c.black_width_m, c.teal_width_m, c.grey, c.black, c.teal
    )
    normal = normal_from(
        uniform(lanes[SENSOR_NOISE[0], car], key), uniform(lanes[SENSOR_NOISE[1], car], key)
    )
    return adc_reading(
        level,
        normal,
        uniform(lanes[SPIKE_OCCURS, car], key),
        uniform(lanes[SPIKE_SIGN, car], key),
        c.noise_std,
        c.spike_prob,
        c.spike_amplitude,
        adc_gain,
        adc_offset,
    )


@kernel(NONE(F8_1D, F8_1D, U8_2D, U8, GRID_FIELDS, _CONSTANTS, F8_1D, F8_1D, _POSE, F8_1D))
def observe_each(x_m, y_m, lanes, key, grid_fields, constants, adc_gain, adc_offset, pose, z_out):
    """`sensor_reading` of every car into z_out, over the tape at `pose`."""
    grid = SegmentGrid(*grid_fields)
    c = WorldConstants(*constants)
    for i in range(len(z_out)):
        z_out[i] = sensor_reading(
            x_m[i], y_m[i], lanes, i, key, grid, c, adc_gain[i], adc_offset[i], pose
        )


STATE_ROWS = (
    "x_m",
    "y_m",
    "heading_rad",
    "steer_rad",
    "speed_mps",
    "speed_noise",
    "turn_rate_cmd",
    "speed_cmd",
    "last_cmd_t_s",
)
"""Rows of the car-state block `step_each` reads and writes: world.CarState's fields, in order."""
X, Y, HEADING, STEER, SPEED, SPEED_NOISE_ROW, TURN_CMD, SPEED_CMD, CMD_T = range(len(STATE_ROWS))


@kernel(
    NONE(
        F8_2D,
        F8_1D,
        F8_1D,
        BOOL_1D,
        F8,
        U8,
        I8,
        U8_2D,
        GRID_FIELDS,
        _CONSTANTS,
        F8_1D,
        F8_1D,
        F8_1D,
        _POSE,
        F8_2D,
        F8_1D,
    )
)
def step_each(
    state,
    new_turn_rate_cmd,
    new_speed_cmd,
    fresh,
    t_s,
    key_seed,
    step,
    lanes,
    grid_fields,
    constants,
    speed_bias,
    adc_gain,
    adc_offset,
    pose,
    state_out,
    z_out,
):
    """One world step of every car: the state block (rows `STATE_ROWS`) at t_s in, the state
    one period later into `state_out` and the reading there, over the tape at `pose` (its pose
    one period later), into z_out, with the draws of world step `step` (the one being entered).

    A fresh command replaces the held one; a car whose command is older than turn_timeout_s
    drives straight on at its speed, one older than cmd_timeout_s stops. Steering slews toward
    δ(ω, v); v = max(v_cmd·(1 + bias)·(1 + n_v), 0); the pose follows the bicycle's arc; then
    the speed noise takes its Ornstein–Uhlenbeck step.
    """
    grid = SegmentGrid(*grid_fields)
    c = WorldConstants(*constants)
    n = len(z_out)
    if state.shape != (len(STATE_ROWS), n) or state_out.shape != state.shape:
        raise ValueError("the car-state blocks must hold one column per car")
    key = step_key(key_seed, np.uint64(step))
    for i in range(n):
        if fresh[i]:
            turn_cmd, v_cmd, cmd_t_s = new_turn_rate_cmd[i], new_speed_cmd[i], t_s
        else:
            turn_cmd, v_cmd, cmd_t_s = state[TURN_CMD, i], state[SPEED_CMD, i], state[CMD_T, i]
        alive = (t_s - cmd_t_s) <= c.cmd_timeout_s
        turning = (t_s - cmd_t_s) <= c.turn_timeout_s
        speed_target = v_cmd if alive else 0.0
        turn_target = turn_cmd if turning else 0.0
        steer_target = steer_for_turn_rate(
            turn_target, speed_target, c.wheelbase_m, c.max_steer_rad
        )
        steer = slew(state[STEER, i], steer_target, c.max_steer_change_rad)
        speed_noise = state[SPEED_NOISE_ROW, i]
        # v = max(v_target·(1 + bias)·(1 + n_v), 0)
        speed = maximum(speed_target * (1.0 + speed_bias[i]) * (1.0 + speed_noise), 0.0)
        x, y, heading = bicycle_step(
            state[X, i], state[Y, i], state[HEADING, i], steer, speed, c.dt_s, c.wheelbase_m
        )
        kick = normal_from(
            uniform(lanes[SPEED_NOISE[0], i], key), uniform(lanes[SPEED_NOISE[1], i], key)
        )
        state_out[X, i], state_out[Y, i], state_out[HEADING, i] = x, y, heading
        state_out[STEER, i], state_out[SPEED, i] = steer, speed
        # n_v' = n_v·decay + kick_std·N(0, 1)
        state_out[SPEED_NOISE_ROW, i] = speed_noise * c.speed_decay + c.speed_kick * kick
        state_out[TURN_CMD, i], state_out[SPEED_CMD, i], state_out[CMD_T, i] = (
            turn_cmd,
            v_cmd,
            cmd_t_s,
        )
        z_out[i] = sensor_reading(x, y, lanes, i, key, grid, c, adc_gain[i], adc_offset[i], pose)
