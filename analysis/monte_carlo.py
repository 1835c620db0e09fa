"""The same run lengths as `analysis.cusum_chain`, measured: many independent streams of the
sensor model's readings (`sim_world.sensor.sample_adc`) through the agent's own pre-filter and
CUSUM pair (`vehicle_agent.prefilter.PreFilter`, `vehicle_agent.cusum.Cusum`), one stream per
"car" of a batch."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from analysis.cusum_chain import BLACK_SUM, TEAL_SUM, WARM_SAMPLES, Detector
from sim_world.sensor import sample_adc
from vehicle_agent.cusum import BLACK, TEAL, Cusum
from vehicle_agent.prefilter import PreFilter


@dataclass(frozen=True)
class Noise:
    """The sensor model's noise [counts] (the scenario's [sensor] keys)."""

    noise_std: float = 150.0
    spike_prob: float = 0.03
    spike_amplitude: float = 300.0


@dataclass(frozen=True)
class Measured:
    """A Monte Carlo mean with its standard error; `censored` streams had not ended when the
    measurement stopped (the mean is then a lower bound)."""

    mean: float
    std_error: float
    streams: int
    censored: int


class _Streams:
    def __init__(self, detector: Detector, noise: Noise, n: int, seed: int):
        self.detector, self.noise, self.n = detector, noise, n
        self.rng = np.random.default_rng(seed)
        self.filter = None if detector.gain is None else PreFilter(detector.gain, n)
        self.cusum = Cusum(
            detector.threshold_b, detector.drift_up, detector.drift_low, detector.flip_threshold, n
        )

    def read(self, level: float) -> np.ndarray:
        z = sample_adc(
            np.full(self.n, float(level)),
            self.rng,
            self.noise.noise_std,
            self.noise.spike_prob,
            self.noise.spike_amplitude,
            1.0,
            0.0,
        )
        return z if self.filter is None else self.filter.step(z)

    def settle(self, side: int, level: float, samples: int) -> None:
        """Read `level` for `samples` through the pre-filter only (the sums not fed), then
        declare `side` with both sums at 0: a fresh start on a settled filter."""
        self.cusum.side[:] = side
        for _ in range(samples):
            self.read(level)
        self.cusum.upper[:] = 0.0
        self.cusum.lower[:] = 0.0

    def run_until_flip(self, level: float, max_samples: int) -> np.ndarray:
        """Samples read at `level` until each stream's declared side changes (max_samples + 1
        where it did not) [samples]."""
        ended = np.full(self.n, max_samples + 1, dtype=np.int64)
        open_ = np.ones(self.n, dtype=bool)
        for k in range(1, max_samples + 1):
            changed = self.cusum.step(self.read(level))
            new = changed & open_
            ended[new] = k
            open_ &= ~new
            if not open_.any():
                break
        return ended


def _measured(ended: np.ndarray, max_samples: int, offset: float = 0.0) -> Measured:
    done = ended <= max_samples
    values = ended.astype(float)
    std_error = float(values.std(ddof=1) / math.sqrt(len(values))) if len(values) > 1 else 0.0
    return Measured(float(values.mean()) - offset, std_error, len(values), int((~done).sum()))


def _side_watched(which: str) -> int:
    return BLACK if which == TEAL_SUM else TEAL


def false_crossing_arl(
    detector: Detector,
    which: str,
    level: float,
    noise: Noise = Noise(),
    streams: int = 4000,
    max_samples: int = 5000,
    seed: int = 0,
) -> Measured:
    """Samples from a fresh start (sums 0, the filter settled on the surface) until the sum
    that declares `which` side passes h, on a surface of noise-free `level`."""
    if which not in (TEAL_SUM, BLACK_SUM):
        raise ValueError(f"expected {TEAL_SUM!r} or {BLACK_SUM!r}, got {which!r}")
    s = _Streams(detector, noise, streams, seed)
    s.settle(_side_watched(which), level, WARM_SAMPLES)
    return _measured(s.run_until_flip(level, max_samples), max_samples)


def detection_delay(
    detector: Detector,
    which: str,
    level_from: float,
    level_to: float,
    noise: Noise = Noise(),
    streams: int = 4000,
    seed: int = 0,
) -> Measured:
    """Samples from a true crossing to its detection (less half a sample, as
    `analysis.cusum_chain.detection_delay`): `WARM_SAMPLES` on the surface left, with the sums
    running from 0 (streams that flipped there are left out), then the surface entered."""
    s = _Streams(detector, noise, streams, seed)
    side = _side_watched(which)
    s.settle(side, level_from, WARM_SAMPLES)
    kept = np.ones(streams, dtype=bool)
    for _ in range(WARM_SAMPLES):
        kept &= ~s.cusum.step(s.read(level_from))
    s.cusum.side[:] = side  # a stream that flipped is left out, and watched as the others
    ended = s.run_until_flip(level_to, 200)
    return _measured(ended[kept], 200, offset=0.5)
