"""One car's on-board boundary follower, for one car or a batch (a single car is a batch of one).

Per sensor sample: pre-filter (eqs. 5–6) → CUSUM pair (eqs. 3–4) → side decision → steering
(eq. 1 or eq. 2) with recovery after a missed boundary (vehicle_agent/step.py). The core never
reads a clock or ground truth: time comes with the sample, position only from the overhead
camera, and the camera serves recovery alone.
"""

from dataclasses import dataclass

import numpy as np

from vehicle_agent import dead_reckoning
from vehicle_agent.params import AgentParams
from vehicle_agent.state import HISTORY, SAMPLE_OUTPUT, initial_state, params_record
from vehicle_agent.step import agent_coast, agent_step, camera_update


@dataclass(frozen=True)
class AgentOutput:
    """The commands and inner signals after one sample (arrays, one entry per car)."""

    turn_rate_cmd: np.ndarray
    """Commanded turn rate [rad/s, counter-clockwise positive]."""
    speed_cmd: np.ndarray
    """Commanded speed [m/s]."""
    z_filt: np.ndarray
    """Pre-filtered sample [counts] (the raw sample when the pre-filter is off)."""
    upper: np.ndarray
    """U after the sample [counts]."""
    lower: np.ndarray
    """L after the sample [counts]."""
    side: np.ndarray
    """Declared side: +1 teal, −1 black, 0 not yet known."""
    crossed: np.ndarray
    """Cars whose declared side flipped at this sample (a detected crossing)."""
    valid: np.ndarray
    """Cars whose sample was accepted."""


class AgentCounters:
    """Health and event counts per car (views of the state)."""

    def __init__(self, states: np.ndarray):
        self._states = states

    @property
    def samples_rejected(self) -> np.ndarray:
        return self._states["samples_rejected"]

    @property
    def crossings(self) -> np.ndarray:
        return self._states["crossings"]

    @property
    def lost_events(self) -> np.ndarray:
        return self._states["lost_events"]

    @property
    def recoveries(self) -> np.ndarray:
        return self._states["recoveries"]


class AgentCore:
    """Boundary following for `n_cars` cars that share one set of parameters."""

    def __init__(self, params: AgentParams, n_cars: int = 1):
        self.params = params
        self.n_cars = n_cars
        self._params = params_record(params)[0]
        self.states = initial_state(params, n_cars)
        self._rows = dead_reckoning.new_rows(n_cars, HISTORY)
        self._out = np.zeros(n_cars, dtype=SAMPLE_OUTPUT)
        self.counters = AgentCounters(self.states)

    def on_camera(self, capture_t_s: float, x_m, y_m, heading_rad):
        """A camera frame's poses of these cars (NaN where not seen), captured at capture_t_s."""
        poses = [np.ascontiguousarray(v, dtype=np.float64) for v in (x_m, y_m, heading_rad)]
        if any(v.shape != (self.n_cars,) for v in poses):
            shapes = [v.shape for v in poses]
            raise ValueError(f"camera poses must have shape ({self.n_cars},), got {shapes}")
        camera_update(self.states, float(capture_t_s), *poses)

    def on_missed(self, t_s: float, n_driven, stood_s=0.0) -> None:
        """Samples that never arrived, the last of them due at t_s: each car drove on with its
        last command for ``n_driven`` sample periods [count ≥ 0] (dead reckoning advances), then
        stood still for ``stood_s`` [s ≥ 0] (its command had timed out; the lost check's clock
        pauses meanwhile)."""
        n = np.ascontiguousarray(n_driven, dtype=np.int64).reshape(-1)
        if n.size != self.n_cars:
            raise ValueError(f"expected {self.n_cars} counts of missed samples, got {n.size}")
        stood = np.broadcast_to(np.asarray(stood_s, dtype=np.float64), (self.n_cars,))
        if not np.all(np.isfinite(stood)):
            raise ValueError(f"stood_s must be finite, got {stood_s!r}")
        agent_coast(
            self._params,
            self.states,
            self._rows,
            float(t_s),
            np.maximum(n, 0),
            np.ascontiguousarray(np.maximum(stood, 0.0)),
        )

    def on_sample(self, t_s: float, z_raw) -> AgentOutput:
        """One IR sample per car at time t_s; returns the commands to send."""
        z = np.ascontiguousarray(z_raw, dtype=np.float64)
        if z.size != self.n_cars:
            raise ValueError(f"expected {self.n_cars} samples, got {z.size}")
        z = z.reshape(self.n_cars)
        agent_step(self._params, self.states, self._rows, float(t_s), z, self._out)
        o = self._out
        return AgentOutput(
            turn_rate_cmd=o["turn_rate_cmd"].copy(),
            speed_cmd=o["speed_cmd"].copy(),
            z_filt=o["z_filt"].copy(),
            upper=o["upper"].copy(),
            lower=o["lower"].copy(),
            side=o["side"].copy(),
            crossed=o["crossed"].copy(),
            valid=o["valid"].copy(),
        )
