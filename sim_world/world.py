"""The simulated testbed: cars on the tape, their IR sensors, and time.

A Gymnasium-style world: `reset()` places the cars and returns the first sensor samples,
`step(commands)` advances one sensor period and returns the next. Vectorized over cars; every
random draw comes from `NoiseSource`, so a car's numbers do not depend on how many cars share
the batch. Observations are copies.
"""

from dataclasses import dataclass, field

import numpy as np

from sim_world.kinematics import CarPhysics, bicycle_step, slew, steer_for_turn_rate
from sim_world.noise import NoiseSource, normals_from
from sim_world.sensor import AdcLevels, adc_reading, footprint_level
from sim_world.surface import TapeSurface

# Noise streams of the world (the base station's camera uses its own source).
_SENSOR_NOISE = (0, 1)
_SPIKE_OCCURS = 2
_SPIKE_SIGN = 3
_SPEED_NOISE = (4, 5)
_N_STREAMS = 6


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


class World:
    """Cars with IR sensors driving on a TapeSurface."""

    def __init__(
        self,
        surface: TapeSurface,
        cars: CarSetup,
        sensor: SensorParams,
        physics: CarPhysics,
        seed: int,
    ):
        self.surface = surface
        self.cars = cars
        self.sensor = sensor
        self.physics = physics
        self.seed = seed
        self.dt_s = 1.0 / sensor.rate_hz
        self.n_cars = len(cars.car_ids)
        self._noise = NoiseSource(seed, cars.car_ids, _N_STREAMS, salt=1)
        self._speed_decay = np.exp(-self.dt_s / physics.speed_noise_tau_s)
        self._speed_kick = physics.speed_noise_std * np.sqrt(1.0 - self._speed_decay**2)
        self.state: CarState | None = None
        self.step_index = -1

    @property
    def t_s(self) -> float:
        return self.step_index * self.dt_s

    def reset(self) -> Observation:
        n = self.n_cars
        c = self.cars
        self.step_index = 0
        draws = self._noise.uniforms(0)
        self.state = CarState(
            x_m=np.array(c.start_x_m, dtype=float),
            y_m=np.array(c.start_y_m, dtype=float),
            heading_rad=np.array(c.start_heading_rad, dtype=float),
            steer_rad=np.zeros(n),
            speed_mps=np.zeros(n),
            speed_noise=self.physics.speed_noise_std * normals_from(*draws[list(_SPEED_NOISE)]),
            turn_rate_cmd=np.zeros(n),
            speed_cmd=np.zeros(n),
            last_cmd_t_s=np.full(n, -np.inf),
        )
        return self._observe(draws)

    def step(self, turn_rate_cmd, speed_cmd, fresh=None) -> Observation:
        """Apply commands (held until the next fresh one), advance one sensor period, sense.

        `fresh` marks the cars whose command arrived this step (default: all); a car whose
        last command is older than `cmd_timeout_s` stops.
        """
        if self.state is None:
            raise RuntimeError("World.step() before reset()")
        s = self.state
        p = self.physics
        fresh_mask = np.ones(self.n_cars, bool) if fresh is None else np.asarray(fresh, bool)
        s.turn_rate_cmd = np.where(fresh_mask, turn_rate_cmd, s.turn_rate_cmd)
        s.speed_cmd = np.where(fresh_mask, speed_cmd, s.speed_cmd)
        s.last_cmd_t_s = np.where(fresh_mask, self.t_s, s.last_cmd_t_s)
        alive = (self.t_s - s.last_cmd_t_s) <= p.cmd_timeout_s
        speed_target = np.where(alive, s.speed_cmd, 0.0)

        steer_target = steer_for_turn_rate(s.turn_rate_cmd, speed_target, p)
        s.steer_rad = slew(s.steer_rad, steer_target, p.steer_rate_rad_s * self.dt_s)
        s.speed_mps = np.maximum(
            speed_target * (1.0 + self.cars.speed_bias) * (1.0 + s.speed_noise), 0.0
        )
        s.x_m, s.y_m, s.heading_rad = bicycle_step(
            s.x_m, s.y_m, s.heading_rad, s.steer_rad, s.speed_mps, self.dt_s, p.wheelbase_m
        )
        self.step_index += 1
        draws = self._noise.uniforms(self.step_index)
        s.speed_noise = s.speed_noise * self._speed_decay + self._speed_kick * normals_from(
            *draws[list(_SPEED_NOISE)]
        )
        return self._observe(draws)

    def true_level(self) -> np.ndarray:
        """Noise-free footprint level under each car's sensor [counts]."""
        s = self.state
        signed, _ = self.surface.locate(np.stack([s.x_m, s.y_m], axis=-1))
        return self._level_at(signed)

    def _level_at(self, signed_distance_m: np.ndarray) -> np.ndarray:
        return footprint_level(
            signed_distance_m,
            0.5 * self.sensor.footprint_diameter_m,
            self.surface.black_width_m,
            self.surface.teal_width_m,
            self.sensor.levels,
        )

    def _observe(self, draws: np.ndarray) -> Observation:
        s = self.state
        signed, _ = self.surface.locate(np.stack([s.x_m, s.y_m], axis=-1))
        level = self._level_at(signed)
        z = adc_reading(
            level,
            normal=normals_from(*draws[list(_SENSOR_NOISE)]),
            spike_u=draws[_SPIKE_OCCURS],
            sign_u=draws[_SPIKE_SIGN],
            noise_std=self.sensor.noise_std,
            spike_prob=self.sensor.spike_prob,
            spike_amplitude=self.sensor.spike_amplitude,
            adc_gain=self.cars.adc_gain,
            adc_offset=self.cars.adc_offset,
        )
        return Observation(step=self.step_index, t_s=self.t_s, z_raw=z)
