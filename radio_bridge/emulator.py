"""`CarEmulator`: the cars' side of the radio, as a pure model — physics, sensors, firmware.

The simulated testbed (`sim_world.world.World`, unchanged) drives each car with what its
`CarFirmware` says (the last command, 500 ms watchdog, e-stop latch) and reads its IR sensor
once per sample period; the firmware batches the samples into SENSOR frames, one per car per
1/30 s slot (2, 2, 1 samples at 50 Hz), and sends a STATUS frame once a second. Every car hears
every downlink byte, as on the radio, and keeps what is addressed to it.

Time is passed in by the caller (`advance(now_s)`, `receive(data, now_s)`), in seconds on a
clock that never goes back; the emulator's process passes the wall clock.

**The start line.** `reset` takes sample 0 with every car standing at its start pose, and
`advance` sends it up at once, and again (the same frame: the bridge drops it as a duplicate)
every slot to a car not yet commanded, in case it was lost. The run's clock starts
(``origin_s``) when every car's firmware drives a command, or ``start_timeout_s`` after the
first `advance` for a fleet with a car nobody commands. From then on sample ``k`` is taken at
``origin_s + k / rate_hz`` and has index ``k`` on every car, so the bridge's sample times
(index × period) are the run's own times, and step 1 is every car's first driven step, as in a
simulated run (sample 0 of a standing car reads the same whenever it is taken). Car ``i`` of
``n`` has its slots ``i / n`` of a slot after the fleet's, as cars share the radio's air time.

A world step at time ``t`` (the step's scheduled time, or later when the caller is late)
applies each firmware's drive output at the moment the step is run, as `sim_world.process`
does on the realtime clock.

**A late caller.** With ``max_behind_s`` set, an emulator called more than that after its
next event was due does not catch up: its clock waits (``origin_s`` moves on by the excess,
counted in ``clock_slips`` and ``clock_slipped_s``). Real cars are never late; an emulator
that a busy machine did not run for 100 ms would otherwise run five steps at once on the
command of 100 ms before, as no car does — its own lateness would be mistaken for the link's.
The bridge, agents and station are not helped: their lateness is the system's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from radio_bridge.firmware import CarFirmware
from radio_bridge.frames import (
    MAX_RADIO_CAR_ID,
    MAX_SAMPLES_PER_FRAME,
    MIN_RADIO_CAR_ID,
    CommandFrame,
    WatchdogState,
)
from radio_bridge.protocol import encode_frame
from sim_world.world import CarState, Observation, World

FRAME_RATE_HZ = 30.0
"""SENSOR slots per car per second."""
STATUS_RATE_HZ = 1.0
"""STATUS frames per car per second."""
BATTERY_MV = 7400
"""The battery voltage the emulated cars report [mV] (two Li-ion cells)."""
START_TIMEOUT_S = 5.0
"""Longest wait at the start line for every car to be commanded [s]."""
START_POLL_S = 0.005
"""How often the start line is looked at while waiting [s]."""


@dataclass(frozen=True, slots=True)
class EmulatedStep:
    """One world step: the observation and the cars' true state after it (arrays not shared
    with later steps), and what each firmware was doing during it."""

    observation: Observation
    state: CarState
    drive_state: tuple[WatchdogState, ...]


@dataclass(frozen=True, slots=True)
class StateChange:
    """A car's firmware changed state (e.g. running → watchdog) during the step at ``t_s``."""

    car_id: int
    t_s: float
    before: WatchdogState
    after: WatchdogState
    command_age_s: float | None
    """Age of the last command when the change was seen [s]; None before any command."""
    seen_s: float
    """When the change was seen [s; the caller's clock]: ``t_s`` is when the step was due, later
    when the caller runs late."""


def check_radio_car_ids(car_ids) -> list[int]:
    """The car ids as ints; a `ValueError` if one cannot be carried on the radio (1..254)."""
    ids = [int(c) for c in car_ids]
    bad = [c for c in ids if not MIN_RADIO_CAR_ID <= c <= MAX_RADIO_CAR_ID]
    if bad:
        raise ValueError(
            f"cars: ids {bad} cannot run over the radio "
            f"(radio car ids are {MIN_RADIO_CAR_ID}..{MAX_RADIO_CAR_ID})"
        )
    return ids


class CarEmulator:
    """The cars of a `World` behind their radio firmware."""

    def __init__(
        self,
        world: World,
        *,
        frame_rate_hz: float = FRAME_RATE_HZ,
        status_rate_hz: float = STATUS_RATE_HZ,
        battery_mv: int = BATTERY_MV,
        start_timeout_s: float = START_TIMEOUT_S,
        max_behind_s: float | None = None,
    ) -> None:
        for name, value in (("frame_rate_hz", frame_rate_hz), ("status_rate_hz", status_rate_hz)):
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name}: expected a number > 0, got {value!r}")
        self.world = world
        self.car_ids = check_radio_car_ids(world.cars.car_ids)
        physics = world.physics
        self.firmware = [
            CarFirmware(
                c,
                command_timeout_s=physics.cmd_timeout_s,
                turn_timeout_s=physics.turn_timeout_s,
            )
            for c in self.car_ids
        ]
        self.frame_period_s = 1.0 / frame_rate_hz
        self.status_period_s = 1.0 / status_rate_hz
        self.battery_mv = battery_mv
        n = len(self.car_ids)
        self._slot_phase_s = [i * self.frame_period_s / n for i in range(n)]
        self._status_phase_s = [i * self.status_period_s / n for i in range(n)]
        self._pending: list[list[int]] = [[] for _ in range(n)]
        self._next_step = 1  # index of the next world step
        self._next_slot = [0] * n
        self._next_status = [0] * n
        self._states = [WatchdogState.IDLE] * n
        self._command_time_s: list[float | None] = [None] * n
        self._now_s = -math.inf
        self.start_timeout_s = start_timeout_s
        if max_behind_s is not None and not (math.isfinite(max_behind_s) and max_behind_s >= 0):
            raise ValueError(f"max_behind_s: expected a number ≥ 0, got {max_behind_s!r}")
        self.max_behind_s = max_behind_s
        self.clock_slips = 0
        self.clock_slipped_s = 0.0
        self._waiting_since_s: float | None = None
        self._first_frames: list[bytes] = []
        self._next_repeat_s = math.inf
        self.origin_s: float | None = None
        """When the run's clock started [s; the caller's clock]; None at the start line."""
        self.started_by_timeout = False
        self.changes: list[StateChange] = []
        """State changes not yet taken by the caller (`take_changes`)."""
        self.frames_sent = 0
        self.samples_sent = [0] * n  # per car, each sample counted once (not its repeats)
        self.samples_dropped = 0  # samples beyond 16 per frame, dropped by the firmware
        self.first: EmulatedStep | None = None

    @property
    def dt_s(self) -> float:
        return self.world.dt_s

    def reset(self) -> EmulatedStep:
        """Place the cars and take sample 0 (at time 0)."""
        obs = self.world.reset()
        self._take_samples(obs)
        self.first = EmulatedStep(obs, _copy_state(self.world.state), tuple(self._states))
        return self.first

    def _clock(self, now_s: float) -> None:
        if not math.isfinite(now_s):
            raise ValueError(f"now_s: expected a finite time, got {now_s!r}")
        self._now_s = max(self._now_s, now_s)

    def receive(self, data: bytes, now_s: float) -> None:
        """Downlink bytes heard at ``now_s`` [s]: every car's firmware gets all of them."""
        self._clock(now_s)
        for i, fw in enumerate(self.firmware):
            for frame in fw.receive(data, self._now_s):
                if isinstance(frame, CommandFrame) and fw.command is frame:
                    self._command_time_s[i] = self._now_s

    def next_event_s(self) -> float:
        """When the next step, slot or status falls due [s; the caller's clock]."""
        if self.origin_s is None:
            if self._waiting_since_s is None:
                return max(0.0, self._now_s)  # at once (a caller's clock starts at 0 or later)
            return self._now_s + START_POLL_S
        return self.origin_s + self._next_event_rel_s()

    def _next_event_rel_s(self) -> float:
        step = self._next_step * self.dt_s
        slots = (
            j * self.frame_period_s + phase
            for j, phase in zip(self._next_slot, self._slot_phase_s, strict=True)
        )
        statuses = (
            j * self.status_period_s + phase
            for j, phase in zip(self._next_status, self._status_phase_s, strict=True)
        )
        return min(step, *slots, *statuses)

    def advance(self, now_s: float) -> tuple[bytes, list[EmulatedStep]]:
        """Run everything due by ``now_s`` [s] in time order: the uplink bytes to send and the
        world steps taken."""
        self._clock(now_s)
        out = bytearray()
        steps: list[EmulatedStep] = []
        if self.origin_s is None and not self._at_start_line(out):
            return bytes(out), steps
        behind_s = self._now_s - self.origin_s - self._next_event_rel_s()
        if self.max_behind_s is not None and behind_s > self.max_behind_s:
            slip_s = behind_s - self.max_behind_s  # the clock waited for the caller
            self.origin_s += slip_s
            self.clock_slips += 1
            self.clock_slipped_s += slip_s
        while True:
            event = self._next_due(self._now_s - self.origin_s)
            if event is None:
                break
            kind, i = event
            if kind == "step":
                steps.append(self._step())
            elif kind == "slot":
                self._next_slot[i] += 1
                frame = self.firmware[i].sensor_frame(self._pending[i])
                n_new = len(self._pending[i])
                self.samples_dropped += max(0, n_new - MAX_SAMPLES_PER_FRAME)
                self._pending[i] = []
                if frame is not None:
                    out += encode_frame(frame)
                    self.frames_sent += 1
                    self.samples_sent[i] += min(n_new, MAX_SAMPLES_PER_FRAME)
            else:
                self._next_status[i] += 1
                out += encode_frame(self.firmware[i].status_frame(self._now_s, self.battery_mv))
                self.frames_sent += 1
        return bytes(out), steps

    def _at_start_line(self, out: bytearray) -> bool:
        """Send sample 0 once; True (the clock started) once every car drives a command."""
        now_s = self._now_s
        if self._waiting_since_s is None:
            self._waiting_since_s = now_s
            self._next_repeat_s = now_s
            for i, fw in enumerate(self.firmware):
                self._first_frames.append(encode_frame(fw.sensor_frame(self._pending[i])))
                self.samples_sent[i] += len(self._pending[i])
                self._pending[i] = []
        waiting = [fw.state(now_s) is not WatchdogState.RUNNING for fw in self.firmware]
        first_time = now_s == self._waiting_since_s
        if first_time or (any(waiting) and now_s >= self._next_repeat_s):
            self._next_repeat_s = now_s + self.frame_period_s
            for frame, wait in zip(self._first_frames, waiting, strict=True):
                if wait or first_time:
                    out += frame
                    self.frames_sent += 1
        timed_out = now_s - self._waiting_since_s >= self.start_timeout_s
        if not any(waiting) or timed_out:
            self.origin_s = now_s
            self.started_by_timeout = any(waiting)
        return self.origin_s is not None

    def _next_due(self, now_s: float) -> tuple[str, int] | None:
        """The earliest event due by ``now_s`` [s since the origin]; at equal times a step
        comes before slots."""
        best: tuple[float, int, str, int] | None = None
        step_t = self._next_step * self.dt_s
        if step_t <= now_s + 1e-9:
            best = (step_t, 0, "step", -1)
        for i in range(len(self.car_ids)):
            slot_t = self._next_slot[i] * self.frame_period_s + self._slot_phase_s[i]
            status_t = self._next_status[i] * self.status_period_s + self._status_phase_s[i]
            for t, rank, kind in ((slot_t, 1, "slot"), (status_t, 2, "status")):
                if t <= now_s + 1e-9 and (best is None or (t, rank) < best[:2]):
                    best = (t, rank, kind, i)
        return None if best is None else (best[2], best[3])

    def _step(self) -> EmulatedStep:
        step_t = self._next_step * self.dt_s  # [s since the origin]
        self._next_step += 1
        drives = [fw.drive(self._now_s) for fw in self.firmware]
        for i, drive in enumerate(drives):
            if drive.state is not self._states[i]:
                issued = self._command_time_s[i]
                age = None if issued is None else self._now_s - issued
                self.changes.append(
                    StateChange(
                        self.car_ids[i], step_t, self._states[i], drive.state, age, self._now_s
                    )
                )
                self._states[i] = drive.state
        turn = np.array([d.turn_rate_rad_s for d in drives])
        speed = np.array([d.speed_mps for d in drives])
        # The firmware is the watchdog: the world holds whatever the firmware drives.
        obs = self.world.step(turn, speed)
        self._take_samples(obs)
        return EmulatedStep(obs, _copy_state(self.world.state), tuple(self._states))

    def _take_samples(self, obs: Observation) -> None:
        for i, z in enumerate(obs.z_raw):
            self._pending[i].append(int(z))

    def take_changes(self) -> list[StateChange]:
        """The firmware state changes since the last call, oldest first."""
        changes, self.changes = self.changes, []
        return changes

    def figures(self) -> dict:
        """What the cars counted, for the emulator's report."""
        return {
            "started_by_timeout": self.started_by_timeout,
            "clock_slips": self.clock_slips,
            "clock_slipped_s": self.clock_slipped_s,
            "uplink_frames_sent": self.frames_sent,
            "samples_dropped_by_firmware": self.samples_dropped,
            "cars": {
                str(c): {
                    "frames_received": fw.frames_received,
                    "frames_bad": fw.frames_bad,
                    "commands_ignored": fw.commands_ignored,
                    "last_command_seq": fw.last_command_seq,
                    "reader": fw.reader.counts(),
                }
                for c, fw in zip(self.car_ids, self.firmware, strict=True)
            },
        }


def _copy_state(state: CarState) -> CarState:
    """The state as it is now: `World.step` replaces the arrays rather than writing into
    them, so a new record holding the same arrays keeps this step's values."""
    return CarState(**vars(state))
