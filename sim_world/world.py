"""The simulated testbed: cars on the tape, their IR sensors, and time.

A Gymnasium-style world: `reset()` places the cars and returns the first sensor samples,
`step(commands)` advances one sensor period and returns the next. Vectorized over cars; every
random draw comes from `NoiseSource` (streams named in `world_step`), so a car's numbers do not
depend on how many cars share the batch. Observations are copies.
"""

import collections
import operator
from dataclasses import dataclass, field, fields

import numpy as np

from compiled.arrays import per_car
from compiled.noise import NoiseSource, normals_from
from sim_world import world_step
from sim_world.boundary_motion import STILL, BoundaryMotion
from sim_world.kinematics import CarPhysics
from sim_world.sensor import AdcLevels, check_noise, check_radius
from sim_world.surface import TapeSurface


@dataclass(frozen=True)
class SensorParams:
    """The IR sensor (QRB1134 on a 10-bit ADC) and its sample rate."""

    rate_hz: float = 50.0
    levels: AdcLevels = field(default_factory=AdcLevels)
    noise_std: float = 150.0
    """Gaussian noise [ADC counts]."""
    spike_prob: float = 0.03
    spike_amplitude: float = 300.0
    """Impulse spike size [ADC counts], sign random."""
    footprint_diameter_m: float = 0.005


@dataclass(frozen=True)
class CarSetup:
    """Per-car constants, one entry per car (arrays of equal length)."""

    car_ids: np.ndarray
    start_x_m: np.ndarray
    start_y_m: np.ndarray
    start_heading_rad: np.ndarray
    speed_bias: np.ndarray
    """Multiplicative speed error of each car [fraction]."""
    adc_gain: np.ndarray
    adc_offset: np.ndarray


@dataclass(frozen=True)
class Observation:
    """What the world hands out after reset or a step (copies)."""

    step: int
    t_s: float
    z_raw: np.ndarray
    """One ADC sample per car [counts, 0..1023]."""


@dataclass
class CarState:
    """The true state of every car [m, rad; world frame]."""

    x_m: np.ndarray
    y_m: np.ndarray
    heading_rad: np.ndarray
    steer_rad: np.ndarray
    speed_mps: np.ndarray
    speed_noise: np.ndarray
    turn_rate_cmd: np.ndarray
    speed_cmd: np.ndarray
    last_cmd_t_s: np.ndarray


if tuple(f.name for f in fields(CarState)) != world_step.STATE_ROWS:
    raise RuntimeError("CarState's fields must be world_step.STATE_ROWS, in order")


class World:
    """Cars with IR sensors driving on a TapeSurface.

    One step of every car (commands, steering, bicycle, speed noise, IR reading) runs in one
    compiled loop, `world_step.step_each`, over the same formulas as the public functions of
    kinematics.py, noise.py, sensor.py and surface.py.
    """

    def __init__(
        self,
        surface: TapeSurface,
        cars: CarSetup,
        sensor: SensorParams,
        physics: CarPhysics,
        seed: int,
        motion: BoundaryMotion = STILL,
    ):
        self.surface = surface
        self.motion = motion
        self.cars = cars
        self.sensor = sensor
        self.physics = physics
        self.dt_s = 1.0 / sensor.rate_hz
        self.n_cars = len(cars.car_ids)
        self._draw_from(seed)
        self._all_fresh = np.ones(self.n_cars, bool)
        self._constants_of = None
        self._constants = self._step_constants()
        self._car_arrays_of, self._car_arrays_cache = None, ()
        self._block, self._rows = None, ()  # the state block of the last step, and its rows
        self.state: CarState | None = None
        self.step_index = -1
        self._in_flight: collections.deque = collections.deque()
        """Commands on their way to the cars (`CarPhysics.command_delay_steps`)."""

    def _draw_from(self, seed: int) -> None:
        self.seed = seed
        self._noise = NoiseSource(seed, self.cars.car_ids, world_step.N_STREAMS, salt=1)

    @property
    def t_s(self) -> float:
        return self.step_index * self.dt_s

    def reset(self, seed: int | None = None) -> Observation:
        """Every car back at its start, step 0; with `seed`, the run's noise drawn from that
        seed from now on (a world reused for another seed of the same scenario draws exactly
        what a world built with it would)."""
        if seed is not None:
            self._draw_from(seed)
        n = self.n_cars
        c = self.cars
        self.step_index = 0
        self._in_flight.clear()
        draws = self._noise.uniforms(0)
        self.state = CarState(
            x_m=per_car(np.array(c.start_x_m, dtype=float), n),
            y_m=per_car(np.array(c.start_y_m, dtype=float), n),
            heading_rad=per_car(np.array(c.start_heading_rad, dtype=float), n),
            steer_rad=np.zeros(n),
            speed_mps=np.zeros(n),
            speed_noise=self.physics.speed_noise_std
            * normals_from(*draws[list(world_step.SPEED_NOISE)]),
            turn_rate_cmd=np.zeros(n),
            speed_cmd=np.zeros(n),
            last_cmd_t_s=np.full(n, -np.inf),
        )
        s = self.state
        z = np.empty(n)
        world_step.observe_each(
            s.x_m,
            s.y_m,
            self._noise.lanes,
            self._noise.step_key(0),
            self.surface.segment_grid_fields,
            self._step_constants(),
            *self._car_arrays()[1:],
            self.motion.pose_at(0.0),
            z,
        )
        return Observation(step=self.step_index, t_s=self.t_s, z_raw=z)

    def step(self, turn_rate_cmd, speed_cmd, fresh=None) -> Observation:
        """Apply commands (held until the next fresh one), advance one sensor period, sense.

        `fresh` marks the cars whose command arrived this step (default: all); a car whose
        last command is older than `turn_timeout_s` drives straight on, one older than
        `cmd_timeout_s` stops. The state's arrays are replaced by
        new ones (arrays handed out earlier keep their values).
        """
        if self.state is None:
            raise RuntimeError("World.step() before reset()")
        n = self.n_cars
        fresh_mask = self._all_fresh if fresh is None else per_car(fresh, n, bool)
        turn_rate_cmd, speed_cmd = per_car(turn_rate_cmd, n), per_car(speed_cmd, n)
        if self.physics.command_delay_steps > 0:
            self._in_flight.append((turn_rate_cmd.copy(), speed_cmd.copy(), fresh_mask.copy()))
            if len(self._in_flight) > self.physics.command_delay_steps:
                turn_rate_cmd, speed_cmd, fresh_mask = self._in_flight.popleft()
            else:
                fresh_mask = np.zeros(n, bool)  # nothing has reached the cars yet
        block = np.empty((len(world_step.STATE_ROWS), n))
        z = np.empty(n)
        world_step.step_each(
            self._state_block(),
            turn_rate_cmd,
            speed_cmd,
            fresh_mask,
            self.t_s,
            self._noise.seed_key,
            self.step_index + 1,
            self._noise.lanes,
            self.surface.segment_grid_fields,
            self._step_constants(),
            *self._car_arrays(),
            self.motion.pose_at((self.step_index + 1) * self.dt_s),
            block,
            z,
        )
        self.step_index += 1
        self._adopt(block)
        return Observation(step=self.step_index, t_s=self.t_s, z_raw=z)

    def _adopt(self, block: np.ndarray) -> None:
        """Make the rows of `block` the state's arrays (`world_step.STATE_ROWS` order)."""
        rows = tuple(block)
        vars(self.state).update(zip(world_step.STATE_ROWS, rows, strict=True))
        self._block, self._rows = block, rows

    def _state_block(self) -> np.ndarray:
        """The state as one (rows, cars) block: the last step's block while every field is
        still its row, else the fields (as set by anyone) stacked anew."""
        fields = vars(self.state)
        current = (fields[name] for name in world_step.STATE_ROWS)
        if self._block is not None and all(map(operator.is_, current, self._rows)):
            return self._block
        return np.stack([per_car(fields[name], self.n_cars) for name in world_step.STATE_ROWS])

    def _car_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Speed bias, ADC gain and ADC offset per car, as the step's loop takes them."""
        if self._car_arrays_of is not self.cars:
            c, n = self.cars, self.n_cars
            self._car_arrays_cache = tuple(
                per_car(a, n) for a in (c.speed_bias, c.adc_gain, c.adc_offset)
            )
            self._car_arrays_of = c
        return self._car_arrays_cache

    def _step_constants(self) -> tuple:
        """The step's `world_step.WorldConstants` as a plain tuple, rebuilt (and checked) when
        sensor, physics or surface change."""
        tape = (self.surface.black_width_m, self.surface.teal_width_m)
        of = (self.sensor, self.physics, self.surface, tape, self.dt_s)
        if of == self._constants_of:
            return self._constants
        sensor, p = self.sensor, self.physics
        radius_m = 0.5 * sensor.footprint_diameter_m
        check_radius(radius_m)
        check_noise(sensor.noise_std, sensor.spike_prob, sensor.spike_amplitude)
        # Ornstein–Uhlenbeck speed noise: n' = n·e^(−dt/τ) + σ·√(1 − e^(−2dt/τ))·N(0, 1)
        speed_decay = np.exp(-self.dt_s / p.speed_noise_tau_s)
        speed_kick = p.speed_noise_std * np.sqrt(1.0 - speed_decay**2)
        constants = world_step.WorldConstants(
            dt_s=float(self.dt_s),
            wheelbase_m=float(p.wheelbase_m),
            max_steer_rad=float(p.max_steer_rad),
            max_steer_change_rad=float(p.steer_rate_rad_s * self.dt_s),
            cmd_timeout_s=float(p.cmd_timeout_s),
            turn_timeout_s=float(p.turn_timeout_s),
            speed_decay=float(speed_decay),
            speed_kick=float(speed_kick),
            footprint_radius_m=float(radius_m),
            black_width_m=float(self.surface.black_width_m),
            teal_width_m=float(self.surface.teal_width_m),
            grey=float(sensor.levels.grey),
            black=float(sensor.levels.black),
            teal=float(sensor.levels.teal),
            noise_std=float(sensor.noise_std),
            spike_prob=float(sensor.spike_prob),
            spike_amplitude=float(sensor.spike_amplitude),
        )
        self._constants, self._constants_of = tuple(constants), of
        return self._constants
