"""Compiled inner loops of sim_world: each formula once, as a scalar function numba compiles.

The public functions of kinematics.py, sensor.py and surface.py broadcast their arguments to
float64 1-D arrays and call the `*_each` loops here; the world's step runs the whole chain of
one car (commands → steering → bicycle → speed noise → nearest segment → footprint level → ADC)
in one loop over the same scalar functions, drawing its noise through compiled/noise.py's. Every
element is computed on its own, so a car's numbers do not depend on how many cars share the
batch, and the world's numbers are those the public functions give.

The counter-based noise has its kernels in compiled/noise.py, on a floor below the world and the
base station, whose camera draws from it without loading the world's. The decorators, the
types and how the cache stays true across the two packages are in compiled/jit.py.
"""

import math
from typing import NamedTuple

import numpy as np
from numba import types

from compiled.jit import (
    BOOL_1D,
    F8,
    F8_1D,
    F8_2D,
    F8_3D,
    I8,
    I8_1D,
    NONE,
    U8,
    U8_2D,
    each,
    jit,
    kernel,
)
from compiled.noise import normal_from, step_key, uniform

# ---------------------------------------------------------------------------------------------
# Elementwise helpers with NumPy's semantics, NaN and signed zeros included.


@jit
def maximum(a, b):
    """np.maximum of two floats (NaN if either is; b when they compare equal)."""
    return a if (a > b or a != a) else b


@jit
def minimum(a, b):
    """np.minimum of two floats (NaN if either is; b when they compare equal)."""
    return a if (a < b or a != a) else b


@jit
def clip(x, lo, hi):
    """np.clip of a float: x unless below lo or above hi (so NaN and −0.0 pass through)."""
    if x < lo:
        return lo
    if x > hi:
        return hi
    return x


# ---------------------------------------------------------------------------------------------
# Noise streams of the world (the counter-based draws themselves are compiled/noise.py's).

SENSOR_NOISE = (0, 1)
SPIKE_OCCURS = 2
SPIKE_SIGN = 3
SPEED_NOISE = (4, 5)
N_STREAMS = 6


# ---------------------------------------------------------------------------------------------
# Kinematics (kinematics.py): steering servo and the kinematic bicycle.


@jit
def steer_for_turn_rate(turn_rate_rad_s, speed_mps, wheelbase_m, max_steer_rad):
    """Front-wheel angle [rad] that turns at ω [rad/s] at speed v [m/s] (|v| of at least 0.1)."""
    speed = maximum(abs(speed_mps), 0.1)
    # δ = clip(atan(L·ω / max(|v|, 0.1)), −δ_max, δ_max)
    return clip(math.atan(wheelbase_m * turn_rate_rad_s / speed), -max_steer_rad, max_steer_rad)


@jit
def slew(current, target, max_change):
    """Move `current` toward `target` by at most `max_change` (the servo's rate limit)."""
    # x' = x + clip(target − x, −Δ, Δ)
    return current + clip(target - current, -max_change, max_change)


@jit
def bicycle_step(x_m, y_m, heading_rad, steer_rad, speed_mps, dt_s, wheelbase_m):
    """Rear-axle pose after dt_s along the arc of constant curvature tan(δ)/L [m, m, rad]."""
    # Δψ = v·tan(δ)/L·dt,  d = v·dt
    turn = speed_mps * math.tan(steer_rad) / wheelbase_m * dt_s
    distance = speed_mps * dt_s
    half = 0.5 * turn
    mid = heading_rad + half
    # chord / arc = sin(Δψ/2) / (Δψ/2), 1 on a straight
    chord_factor = math.sin(half) / half if abs(half) > 1e-9 else 1.0
    # (x, y) += d·chord/arc·(cos, sin)(ψ + Δψ/2)
    x_next = x_m + distance * chord_factor * math.cos(mid)
    y_next = y_m + distance * chord_factor * math.sin(mid)
    return x_next, y_next, heading_rad + turn


@kernel(each(4))
def steer_for_turn_rate_each(turn_rate_rad_s, speed_mps, wheelbase_m, max_steer_rad):
    """`steer_for_turn_rate` of every element of equal-length 1-D arrays."""
    out = np.empty_like(turn_rate_rad_s)
    for i in range(len(out)):
        out[i] = steer_for_turn_rate(
            turn_rate_rad_s[i], speed_mps[i], wheelbase_m[i], max_steer_rad[i]
        )
    return out


@kernel(each(3))
def slew_each(current, target, max_change):
    """`slew` of every element of equal-length 1-D arrays."""
    out = np.empty_like(current)
    for i in range(len(out)):
        out[i] = slew(current[i], target[i], max_change[i])
    return out


@kernel(types.UniTuple(F8_1D, 3)(*([F8_1D] * 7)))
def bicycle_step_each(x_m, y_m, heading_rad, steer_rad, speed_mps, dt_s, wheelbase_m):
    """`bicycle_step` of every element of equal-length 1-D arrays."""
    x_next, y_next, heading_next = np.empty_like(x_m), np.empty_like(x_m), np.empty_like(x_m)
    for i in range(len(x_m)):
        x_next[i], y_next[i], heading_next[i] = bicycle_step(
            x_m[i], y_m[i], heading_rad[i], steer_rad[i], speed_mps[i], dt_s[i], wheelbase_m[i]
        )
    return x_next, y_next, heading_next


# ---------------------------------------------------------------------------------------------
# The IR sensor (sensor.py): footprint geometry and the ADC.

ADC_MAX = 1023
"""Largest reading of the 10-bit ADC [counts]."""


@jit
def disk_fraction_below(u_m, radius_m):
    """Share of a disk of radius r [m] whose coordinate along an axis is below u [m]."""
    x = clip(u_m / radius_m, -1.0, 1.0)
    if x <= -1.0:
        return 0.0
    if x >= 1.0:
        return 1.0
    # F(x) = 1/2 + (x·√(1 − x²) + asin x) / π,  x = u/r
    return 0.5 + (x * math.sqrt(1.0 - x * x) + math.asin(x)) / math.pi


@jit
def footprint_level(signed_m, radius_m, black_width_m, teal_width_m, grey, black, teal):
    """Noise-free mean level [counts] under a disk footprint at signed distance s [m]."""
    # P(c) = F((c − s)/r): the share of the footprint at s' < c
    below_black = disk_fraction_below(-black_width_m - signed_m, radius_m)
    below_edge = disk_fraction_below(-signed_m, radius_m)
    below_teal_end = disk_fraction_below(teal_width_m - signed_m, radius_m)
    # level = grey·P(−w_b) + black·(P(0) − P(−w_b)) + teal·(P(w_t) − P(0)) + grey·(1 − P(w_t))
    return (
        grey * below_black
        + black * (below_edge - below_black)
        + teal * (below_teal_end - below_edge)
        + grey * (1.0 - below_teal_end)
    )


@jit
def adc_reading(
    level, normal, spike_u, sign_u, noise_std, spike_prob, spike_amplitude, adc_gain, adc_offset
):
    """ADC reading [counts] of a noise-free level [counts] given the draws (see sensor.py)."""
    # spike = ±A if u_spike < p (− if u_sign < 1/2), else 0
    spike = 0.0
    if spike_u < spike_prob:
        spike = -spike_amplitude if sign_u < 0.5 else spike_amplitude
    # z = clip(round(gain·level + offset + σ·n + spike), 0, 1023), round half to even
    raw = adc_gain * level + adc_offset + noise_std * normal + spike
    return clip(np.rint(raw), 0.0, float(ADC_MAX))


@kernel(each(2))
def disk_fraction_below_each(u_m, radius_m):
    """`disk_fraction_below` of every element of equal-length 1-D arrays."""
    out = np.empty_like(u_m)
    for i in range(len(out)):
        out[i] = disk_fraction_below(u_m[i], radius_m[i])
    return out


@kernel(each(7))
def footprint_level_each(signed_m, radius_m, black_width_m, teal_width_m, grey, black, teal):
    """`footprint_level` of every element of equal-length 1-D arrays."""
    out = np.empty_like(signed_m)
    for i in range(len(out)):
        out[i] = footprint_level(
            signed_m[i], radius_m[i], black_width_m[i], teal_width_m[i], grey[i], black[i], teal[i]
        )
    return out


@kernel(each(9))
def adc_reading_each(
    level, normal, spike_u, sign_u, noise_std, spike_prob, spike_amplitude, adc_gain, adc_offset
):
    """`adc_reading` of every element of equal-length 1-D arrays."""
    out = np.empty_like(level)
    for i in range(len(out)):
        out[i] = adc_reading(
            level[i],
            normal[i],
            spike_u[i],
            sign_u[i],
            noise_std[i],
            spike_prob[i],
            spike_amplitude[i],
            adc_gain[i],
            adc_offset[i],
        )
    return out


# ---------------------------------------------------------------------------------------------
# Nearest segment of the tape's edge (surface.py).


class SegmentGrid(NamedTuple):
    """The tables of surface.py's nearest-segment grid, as the compiled query reads them."""

    origin_x_m: float
    origin_y_m: float
    inv_cell_m: float
    """1 / cell size [1/m]."""
    nx: int
    max_ix: float
    """Largest cell column index (as float, for clamping)."""
    max_iy: float
    win_start: np.ndarray
    """(cells,) int64 first segment of each cell's window."""
    win_width: np.ndarray
    """(cells,) int64 segments in the window; more than the curve has: compare every segment."""
    rows: np.ndarray
    """(2N, 5) per segment: start x, start y, vector x, vector y, 1/length² (table twice)."""
    normals: np.ndarray
    """(N, 3, 2) inward unit normal at the start vertex, along the segment, at the end vertex."""
    cum_len_m: np.ndarray
    seg_len_m: np.ndarray
    length_m: float


# Loops called from Python take a SegmentGrid (and WorldConstants) as a plain tuple of its
# fields and rebuild the NamedTuple inside: numba dispatches on a plain tuple microseconds
# faster than on a NamedTuple, whose type it works out in Python at every call.
_GRID = types.Tuple((F8, F8, F8, I8, F8, F8, I8_1D, I8_1D, F8_2D, F8_3D, F8_1D, F8_1D, F8))


@jit
def point_segment(px, py, rows, k):
    """Closest point on segment k of `rows` (a + t·v, t in [0, 1]) to point p.

    Returns t, the offset (ex, ey) = p − closest point [m] and the squared distance [m²].
    """
    dx = px - rows[k, 0]
    dy = py - rows[k, 1]
    vx = rows[k, 2]
    vy = rows[k, 3]
    # t = min(max((p − a)·v / |v|², 0), 1)
    t = minimum(maximum((dx * vx + dy * vy) * rows[k, 4], 0.0), 1.0)
    # e = p − a − t·v
    ex = dx - t * vx
    ey = dy - t * vy
    return t, ex, ey, ex * ex + ey * ey


@jit
def nearest_in_window(px, py, rows, first, count):
    """Row of the nearest of segments first .. first + count − 1 to p: the first of equal
    distances, or the first NaN distance if any (NumPy's argmin)."""
    best = first
    best_d2 = point_segment(px, py, rows, first)[3]
    for k in range(first + 1, first + count):
        if best_d2 != best_d2:
            break
        d2 = point_segment(px, py, rows, k)[3]
        if d2 < best_d2 or d2 != d2:
            best = k
            best_d2 = d2
    return best


@jit
def _cell_index(offset_m, inv_cell_m, max_index):
    """Grid column (or row) of a point offset_m [m] from the origin, clamped; NaN gives 0."""
    g = offset_m * inv_cell_m
    if not g > 0.0:
        g = 0.0
    if g > max_index:
        g = max_index
    return int(g)


@jit
def locate(px, py, grid):
    """Signed distance to the edge [m] (positive inside) and arc position of its nearest
    point [m, in [0, length)] for point p [m]: the nearest segment of the point's cell window,
    or of every segment where the cell holds no short window (ring cells catch off-grid points).
    """
    n = grid.seg_len_m.shape[0]
    ix = _cell_index(px - grid.origin_x_m, grid.inv_cell_m, grid.max_ix)
    iy = _cell_index(py - grid.origin_y_m, grid.inv_cell_m, grid.max_iy)
    cell = iy * grid.nx + ix
    first = grid.win_start[cell]
    count = grid.win_width[cell]
    if count > n:
        first = 0
        count = n
    k = nearest_in_window(px, py, grid.rows, first, count)
    t, ex, ey, d2 = point_segment(px, py, grid.rows, k)
    seg = k - n if k >= n else k
    # The normal at the nearest point: the start vertex's (t ≤ 0), the edge's, the end vertex's
    # (t ≥ 1); a vertex's is the normalised sum of both edges' normals (pseudo-normal).
    column = int(t > 0.0) + int(t >= 1.0)
    normal_x = grid.normals[seg, column, 0]
    normal_y = grid.normals[seg, column, 1]
    # s = ±|e|, positive when e points along the inward normal
    signed = math.copysign(math.sqrt(d2), ex * normal_x + ey * normal_y)
    # arc = cum_len[seg] + t·len[seg], wrapped into [0, length)
    arc = grid.cum_len_m[seg] + t * grid.seg_len_m[seg]
    if arc >= grid.length_m:
        arc -= grid.length_m
    return signed, arc


@kernel(types.UniTuple(F8_1D, 2)(F8_2D, _GRID))
def locate_each(points_m, grid_fields):
    """`locate` of every row of points_m (m, 2) [m]: signed distances and arc positions."""
    grid = SegmentGrid(*grid_fields)
    m = points_m.shape[0]
    signed, arc = np.empty(m), np.empty(m)
    for i in range(m):
        signed[i], arc[i] = locate(points_m[i, 0], points_m[i, 1], grid)
    return signed, arc


@jit
def _block_run(qx, qy, block_x, block_y, block_radius, reach, two_half_diag, tol, dist):
    """First block and number of blocks of the run of consecutive blocks (within `reach` of
    the nearest block centre) holding every block that may hold q's nearest segment: those
    whose lower bound |q − c_b| − r_b does not exceed the upper bound min_b |q − c_b| (the
    centres lie on the curve) plus the cell's diameter. (0, blocks + 1) if no such run."""
    n_blocks = len(block_x)
    nearest = 0
    upper = np.inf
    for b in range(n_blocks):
        dx = qx - block_x[b]
        dy = qy - block_y[b]
        dist[b] = np.sqrt(dx * dx + dy * dy)
        if dist[b] < upper:
            nearest = b
            upper = dist[b]
    bound = upper + two_half_diag + tol
    total = 0
    for b in range(n_blocks):
        if dist[b] - block_radius[b] <= bound:
            total += 1
    head, tail, inside = -1, -1, 0
    for j in range(2 * reach + 1):
        b = (nearest - reach + j) % n_blocks
        if dist[b] - block_radius[b] <= bound:
            inside += 1
            if head < 0:
                head = j
            tail = j
    if inside != total:
        return 0, n_blocks + 1
    return (nearest - reach + head) % n_blocks, tail - head + 1


@jit
def _segment_window(qx, qy, rows, first, count, two_half_diag, tol):
    """Offset and width of the window of segments first .. first + count − 1 with
    dist(q, seg) <= d + 2h, d the least distance among them and 2h the cell's diameter."""
    d2_min = np.inf
    for k in range(first, first + count):
        d2_min = min(d2_min, point_segment(qx, qy, rows, k)[3])
    reach = np.sqrt(d2_min) + two_half_diag + tol
    head, tail = -1, -1
    for j in range(count):
        if point_segment(qx, qy, rows, first + j)[3] <= reach * reach:
            if head < 0:
                head = j
            tail = j
    return head, tail - head + 1


@kernel(types.UniTuple(I8_1D, 2)(*([F8_1D] * 5), I8, I8, F8_2D, F8, F8))
def cell_windows(
    centre_x, centre_y, block_x, block_y, block_radius, block, reach, rows, two_half_diag, tol
):
    """Window start and width [segments] of each cell centre q: the consecutive segments j
    with dist(q, seg_j) <= d(q) + 2h; width N + 1 (compare every segment) where the blocks
    that may hold the nearest segment are not a run of at most 2·reach + 1 blocks.

    Blocks (of `block` consecutive segments, centres and radii given) bound the distances
    first, then the segments of the run of blocks decide. With no more than 2·reach + 1
    blocks, every cell's run is the whole curve.
    """
    n = rows.shape[0] // 2
    n_blocks = len(block_x)
    m = len(centre_x)
    win_start = np.zeros(m, np.int64)
    win_width = np.full(m, n + 1, np.int64)
    dist = np.empty(n_blocks)
    for c in range(m):
        if n_blocks > 2 * reach + 1:
            run_start, run_blocks = _block_run(
                centre_x[c],
                centre_y[c],
                block_x,
                block_y,
                block_radius,
                reach,
                two_half_diag,
                tol,
                dist,
            )
        else:
            run_start, run_blocks = 0, n_blocks
        if run_blocks > n_blocks:
            continue
        first = run_start * block
        head, width = _segment_window(
            centre_x[c], centre_y[c], rows, first, min(run_blocks * block, n), two_half_diag, tol
        )
        win_start[c] = (first + head) % n
        win_width[c] = width
    return win_start, win_width


# ---------------------------------------------------------------------------------------------
# The world's step (world.py): every car's chain in one loop.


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


@kernel(NONE(F8_1D, F8_1D, U8_2D, U8, _GRID, _CONSTANTS, F8_1D, F8_1D, _POSE, F8_1D))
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
        _GRID,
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
