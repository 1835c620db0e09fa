"""`Uplink`: what the bridge makes of the frames the cars send — sample batches, link state.

Pure: frames and the time they arrived come in, `SensorBatch` values and events go out; the
bridge process publishes the batches as ``car/<id>/sensor`` `SensorSamples` and logs the events.

**Sample times.** A car's samples are timed by their index × the sample period (docs/radio.md),
the index being the car's 32-bit ``sample_counter`` unwrapped into an unbounded count. When the
counter jumps back (the car restarted) the times would go back too; instead the clock is rebased
so that the new frame's last sample lies ``max(n, round(silence / period))`` samples after the
last one published: the gap shows the time the car was silent, and times never go back.

**Silent cars.** A car heard before that sends nothing for ``silent_after_s`` is *lost*: its
samples stop (there is nothing to publish), it is counted (``lost_events``) and a `LinkEvent`
says so; the next frame from it makes it *back*. The agent of a lost car stops sending commands,
so the bridge stops repeating them (`radio_bridge.downlink`) and the car's watchdog stops it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from radio_bridge.frames import (
    SAMPLE_COUNTER_MODULUS,
    Direction,
    Frame,
    SensorFrame,
    StatusFrame,
    WatchdogState,
)
from radio_bridge.link import LinkMonitor

SILENT_AFTER_S = 1.0
"""A car that sends nothing for this long is reported lost [s]: 30 missed SENSOR slots."""


@dataclass(frozen=True, slots=True)
class SensorBatch:
    """The samples of one SENSOR frame, timed on the car's sample clock.

    Sample ``i`` of ``n`` was taken at ``last_sample_t_s − (n − 1 − i) · sample_period_s``.
    """

    car_id: int
    last_sample_t_s: float
    """Time of the last sample [s; the car's sample clock, index × period]."""
    sample_period_s: float
    samples_adc: tuple[int, ...]
    """Readings, oldest first [ADC counts, 0..1023]."""
    samples_skipped: int
    """Samples lost just before these (a jump in the sample counter) [count]."""


@dataclass(frozen=True, slots=True)
class LinkEvent:
    """A change in a car's link: ``lost`` (silent for too long) or ``back``."""

    kind: Literal["lost", "back"]
    car_id: int
    at_s: float
    """When the bridge noticed [s; the bridge's clock]."""
    silent_s: float
    """How long the car had been silent [s]."""


class SampleClock:
    """One car's sample indices, unwrapped and kept increasing across the car's restarts."""

    def __init__(self, sample_period_s: float):
        self.sample_period_s = sample_period_s
        self.next_index: int | None = None
        """Unwrapped index of the sample expected next; None before the first frame."""
        self._offset = 0  # unwrapped index − raw counter, for the current run of the car
        self.restarts = 0

    def place(self, sample_counter: int, n_samples: int, silent_s: float) -> tuple[int, int, int]:
        """(unwrapped index of the frame's first new sample, samples skipped before it, samples
        at the frame's start already received).

        A frame that starts up to ``n_samples − 1`` samples before the one expected repeats
        samples already received (a car repeats its last frames' samples, docs/radio.md): they
        are counted as repeated and only the rest are new. A counter further back means the car
        started counting again (a restart): ``silent_s``, the time since the car's previous
        frame [s], then leaves a gap as long as the silence.
        """
        if self.next_index is None:
            first, skipped, repeated = sample_counter, 0, 0
            self._offset = 0
        else:
            expected = (self.next_index - self._offset) % SAMPLE_COUNTER_MODULUS
            step = (sample_counter - expected) % SAMPLE_COUNTER_MODULUS
            back = (expected - sample_counter) % SAMPLE_COUNTER_MODULUS
            if step < SAMPLE_COUNTER_MODULUS // 2:
                first, skipped, repeated = self.next_index + step, step, 0
            elif back < n_samples:  # the frame repeats ``back`` samples received before
                first, skipped, repeated = self.next_index, 0, back
            else:  # the counter went back: the car started counting again
                self.restarts += 1
                gap = max(n_samples, round(silent_s / self.sample_period_s))
                last = self.next_index - 1 + gap
                first, skipped, repeated = last - n_samples + 1, 0, 0
        new = n_samples - repeated
        self._offset = first - (sample_counter + repeated)
        self.next_index = first + new
        return first, skipped, repeated


class CarUplink:
    """What the bridge knows of one car's uplink."""

    def __init__(self, car_id: int, sample_period_s: float):
        self.car_id = car_id
        self.clock = SampleClock(sample_period_s)
        self.last_heard_s: float | None = None
        self.lost = False
        self.lost_events = 0
        self.sensor_frames = 0
        self.status: StatusFrame | None = None
        self.status_frames = 0
        self.samples_repeated = 0
        """Samples that came again in a later frame (the car's redundancy), dropped [count]."""
        self.frames_missed_samples_kept = 0
        """Frames lost just before a SENSOR frame with no gap in its samples: the repeats
        carried theirs (or a lost STATUS frame had none) [count]."""

    def health(self, now_s: float, monitor: LinkMonitor) -> dict:
        """This car's figures for the bridge's health report."""
        stats = monitor[self.car_id] if self.car_id in monitor else None
        out: dict = {
            "heard": self.last_heard_s is not None,
            "lost": self.lost,
            "lost_events": self.lost_events,
            "last_seen_s_ago": None if self.last_heard_s is None else now_s - self.last_heard_s,
            "sensor_frames": self.sensor_frames,
            "status_frames": self.status_frames,
            "sample_clock_restarts": self.clock.restarts,
            "samples_repeated": self.samples_repeated,
            "frames_missed_samples_kept": self.frames_missed_samples_kept,
        }
        if stats is not None:
            out.update(
                frames_received=stats.received,
                frames_missed=stats.missed,
                frame_loss_fraction=stats.loss_fraction,
                duplicates=stats.duplicates,
                restarts=stats.restarts,
                samples_received=stats.samples_received,
                samples_missed=stats.samples_missed,
            )
        if self.status is not None:
            s = self.status
            out["car_status"] = {
                "battery_mv": s.battery_mv,
                "watchdog_state": WatchdogState(s.watchdog_state).name.lower(),
                "frames_received": s.frames_received,
                "frames_bad": s.frames_bad,
                "last_command_seq": s.last_command_seq,
            }
        return out


class Uplink:
    """The frames from every car of the fleet: `SensorBatch` values, link stats, lost cars.

    Frames of cars not in ``car_ids`` and downlink frames (an echo) are counted and dropped
    (``frames_unknown_car``, ``frames_wrong_direction``), as are duplicated frames.
    """

    def __init__(
        self, car_ids, sample_period_s: float, silent_after_s: float = SILENT_AFTER_S
    ) -> None:
        if not (math.isfinite(sample_period_s) and sample_period_s > 0):
            raise ValueError(f"sample_period_s: expected a number > 0, got {sample_period_s!r}")
        if not (math.isfinite(silent_after_s) and silent_after_s > 0):
            raise ValueError(f"silent_after_s: expected a number > 0, got {silent_after_s!r}")
        self.sample_period_s = float(sample_period_s)
        self.silent_after_s = float(silent_after_s)
        self.cars = {int(c): CarUplink(int(c), self.sample_period_s) for c in car_ids}
        self.monitor = LinkMonitor(Direction.UPLINK)
        self.frames_unknown_car = 0
        self.frames_duplicate = 0
        self.events: list[LinkEvent] = []
        """Events not yet taken by the caller (`take_events`)."""

    @property
    def frames_wrong_direction(self) -> int:
        return self.monitor.wrong_direction

    def on_frame(self, frame: Frame, now_s: float) -> SensorBatch | None:
        """A decoded frame that arrived at ``now_s`` [s]; the batch to publish, if any."""
        if frame.frame_type.direction is not Direction.UPLINK:
            self.monitor.observe(frame)  # counted as wrong direction
            return None
        car = self.cars.get(frame.car_id)
        if car is None:
            self.frames_unknown_car += 1
            return None
        silent_s = 0.0 if car.last_heard_s is None else now_s - car.last_heard_s
        if car.lost:
            car.lost = False
            self.events.append(LinkEvent("back", car.car_id, now_s, silent_s))
        car.last_heard_s = now_s
        stats = self.monitor[car.car_id] if car.car_id in self.monitor else None
        duplicate = stats is not None and stats.last_seq == frame.seq
        missed_before = 0 if stats is None else stats.missed
        stats = self.monitor.observe(frame)
        missed_frames = stats.missed - missed_before
        if duplicate:
            self.frames_duplicate += 1
            return None
        if isinstance(frame, StatusFrame):
            car.status = frame
            car.status_frames += 1
            return None
        assert isinstance(frame, SensorFrame)
        car.sensor_frames += 1
        first, skipped, repeated = car.clock.place(
            frame.sample_counter, len(frame.samples_adc), silent_s
        )
        samples = frame.samples_adc[repeated:]
        car.samples_repeated += repeated
        if missed_frames and not skipped:
            car.frames_missed_samples_kept += missed_frames
        return SensorBatch(
            car_id=car.car_id,
            last_sample_t_s=(first + len(samples) - 1) * self.sample_period_s,
            sample_period_s=self.sample_period_s,
            samples_adc=samples,
            samples_skipped=skipped,
        )

    def check_silent(self, now_s: float) -> None:
        """Mark cars silent for longer than ``silent_after_s`` lost (a `LinkEvent` each)."""
        for car in self.cars.values():
            if car.lost or car.last_heard_s is None:
                continue
            silent_s = now_s - car.last_heard_s
            if silent_s > self.silent_after_s:
                car.lost = True
                car.lost_events += 1
                self.events.append(LinkEvent("lost", car.car_id, now_s, silent_s))

    def take_events(self) -> list[LinkEvent]:
        """The events since the last call, oldest first."""
        events, self.events = self.events, []
        return events

    def health(self, now_s: float) -> dict:
        """Per-car link figures and the uplink's own counters, for reports."""
        return {
            "cars": {str(c): car.health(now_s, self.monitor) for c, car in self.cars.items()},
            "frames_unknown_car": self.frames_unknown_car,
            "frames_wrong_direction": self.frames_wrong_direction,
            "frames_duplicate": self.frames_duplicate,
        }
