"""`CarFirmware`: what a car's firmware does with the radio, as a pure model (no clock).

The car drives the last command it was sent; once the command is ``turn_timeout_s`` old
(100 ms: three 1/30 s slots without one) it straightens its wheel (turn rate 0) and drives
straight on at the command's speed, and once it is ``command_timeout_s`` old (500 ms) it stops
(the watchdog). The bridge therefore repeats the latest command at the frame rate. A turn is
what takes a car off the tape when the link fails — eq. 2's step turns run at up to 5 rad/s,
2.5 rad in 500 ms — so it is the first thing dropped; straight on, the car keeps the heading it
had along the boundary. An e-stop (for this car or broadcast) stops the car and latches:
commands are ignored until an e-stop release, after which the car waits, stopped, for a new
command. Time is passed in by the caller, in seconds on any clock that never goes back.

The car emulator runs this model in place of real firmware; the real firmware implements the
same rules (docs/radio.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from radio_bridge.frames import (
    BROADCAST_CAR_ID,
    MAX_RADIO_CAR_ID,
    MAX_SAMPLES_PER_FRAME,
    MIN_RADIO_CAR_ID,
    SAMPLE_COUNTER_MODULUS,
    SEQ_MODULUS,
    CommandFrame,
    Direction,
    EStopFrame,
    Frame,
    PoseFrame,
    SensorFrame,
    StatusFrame,
    WatchdogState,
)
from radio_bridge.link import LinkMonitor
from radio_bridge.stream import FrameReader

COMMAND_TIMEOUT_S = 0.5
"""A command older than this stops the car [s]."""
TURN_TIMEOUT_S = 0.1
"""A command older than this turns no more: turn rate 0, its speed kept [s]."""
REPEAT_FRAMES = 2
"""Each SENSOR frame carries the new samples of this many frames before it again [count]: a
lost frame's samples come with the next (docs/radio.md, "Redundancy")."""


@dataclass(frozen=True, slots=True)
class DriveOutput:
    """What the car's motors are told: ``turn_rate_rad_s`` [rad/s, counter-clockwise positive;
    body frame], ``speed_mps`` [m/s, forward; body frame], and why (``state``). Both are 0
    unless ``state`` is `WatchdogState.RUNNING`."""

    turn_rate_rad_s: float
    speed_mps: float
    state: WatchdogState


class CarFirmware:
    """One car's radio side: holds the last command and pose, runs the watchdog and the e-stop
    latch, counts what it receives, and builds its uplink frames.

    State: ``command`` (the `CommandFrame` in force, None when there is none), ``pose`` (the
    last `PoseFrame`) and ``pose_time_s``, ``estopped``, ``last_command_seq``,
    ``frames_received`` (downlink frames for this car or broadcast), ``commands_ignored``
    (commands received while e-stopped), ``reader`` (the `FrameReader` of `receive`, whose
    rejections are ``frames_bad``), ``downlink`` (a `LinkMonitor` of the frames received).
    """

    def __init__(
        self,
        car_id: int,
        command_timeout_s: float = COMMAND_TIMEOUT_S,
        repeat_frames: int = REPEAT_FRAMES,
        turn_timeout_s: float = TURN_TIMEOUT_S,
    ):
        if isinstance(car_id, bool) or not isinstance(car_id, int):
            raise ValueError(f"car_id: expected an integer, got {car_id!r}")
        if not MIN_RADIO_CAR_ID <= car_id <= MAX_RADIO_CAR_ID:
            raise ValueError(
                f"car_id: {car_id} is out of range {MIN_RADIO_CAR_ID}..{MAX_RADIO_CAR_ID}"
            )
        for name, value in (
            ("command_timeout_s", command_timeout_s),
            ("turn_timeout_s", turn_timeout_s),
        ):
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ValueError(f"{name}: expected a number, got {value!r}")
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name}: expected a finite number > 0, got {value!r}")
        if isinstance(repeat_frames, bool) or not isinstance(repeat_frames, int):
            raise ValueError(f"repeat_frames: expected an integer, got {repeat_frames!r}")
        if repeat_frames < 0:
            raise ValueError(f"repeat_frames: expected an integer ≥ 0, got {repeat_frames!r}")
        self.car_id = car_id
        self.repeat_frames = repeat_frames
        self.command_timeout_s = float(command_timeout_s)
        self.turn_timeout_s = float(turn_timeout_s)
        self.command: CommandFrame | None = None
        self.pose: PoseFrame | None = None
        self.pose_time_s: float | None = None
        self.estopped = False
        self.last_command_seq = 0
        self.frames_received = 0
        self.commands_ignored = 0
        self.reader = FrameReader()
        self.downlink = LinkMonitor(Direction.DOWNLINK)
        self._command_deadline_s = -math.inf
        self._turn_deadline_s = -math.inf
        self._now_s = -math.inf
        self._uplink_seq = 0
        self._sample_counter = 0
        self._recent: list[tuple[int, ...]] = []  # new samples of the last frames, oldest first

    @property
    def frames_bad(self) -> int:
        """Chunks of received bytes that were not valid frames (all `FrameReader` kinds)."""
        return self.reader.rejected

    def _advance(self, now_s: float) -> float:
        if isinstance(now_s, bool) or not isinstance(now_s, int | float) or math.isnan(now_s):
            raise ValueError(f"now_s: expected a number, got {now_s!r}")
        if now_s < self._now_s:
            raise ValueError(f"now_s: {now_s!r} s is before the time last given, {self._now_s!r} s")
        self._now_s = float(now_s)
        return self._now_s

    def receive(self, data: bytes | bytearray | memoryview, now_s: float) -> list[Frame]:
        """Bytes from the radio at ``now_s`` [s]; returns the frames that were for this car."""
        self._advance(now_s)
        return [frame for frame in self.reader.feed(data) if self.on_frame(frame, now_s)]

    def on_frame(self, frame: Frame, now_s: float) -> bool:
        """A decoded frame received at ``now_s`` [s]; False (and ignored) unless it is a downlink
        frame for this car or a broadcast e-stop."""
        now_s = self._advance(now_s)
        if frame.frame_type.direction is not Direction.DOWNLINK:
            return False
        if frame.car_id not in (self.car_id, BROADCAST_CAR_ID):
            return False
        self.frames_received += 1
        self.downlink.observe(frame)
        if isinstance(frame, CommandFrame):
            if self.estopped:
                self.commands_ignored += 1
            else:
                self.command = frame
                self.last_command_seq = frame.command_seq
                self._turn_deadline_s = now_s + self.turn_timeout_s
                self._command_deadline_s = now_s + self.command_timeout_s
        elif isinstance(frame, PoseFrame):
            self.pose = frame
            self.pose_time_s = now_s
        elif isinstance(frame, EStopFrame):
            if frame.engaged:
                self.estopped = True
                self.command = None
            elif self.estopped:  # a release while not stopped changes nothing
                self.estopped = False
        return True

    def state(self, now_s: float) -> WatchdogState:
        """What the car is doing at ``now_s`` [s]: stopped from command time + timeout on."""
        now_s = self._advance(now_s)
        if self.estopped:
            return WatchdogState.ESTOPPED
        if self.command is None:
            return WatchdogState.IDLE
        if now_s >= self._command_deadline_s:
            return WatchdogState.WATCHDOG
        return WatchdogState.RUNNING

    def drive(self, now_s: float) -> DriveOutput:
        """The turn rate and speed to drive at ``now_s`` [s]: the command's; its speed with turn
        rate 0 once it is ``turn_timeout_s`` old; 0 and 0 unless running."""
        state = self.state(now_s)
        if state is WatchdogState.RUNNING and self.command is not None:
            turn = self.command.turn_rate_rad_s if now_s < self._turn_deadline_s else 0.0
            return DriveOutput(turn, self.command.speed_mps, state)
        return DriveOutput(0.0, 0.0, state)

    def _next_seq(self) -> int:
        seq = self._uplink_seq
        self._uplink_seq = (seq + 1) % SEQ_MODULUS
        return seq

    def sensor_frame(self, samples_adc) -> SensorFrame | None:
        """The SENSOR frame for the samples taken since the last one, oldest first [ADC counts];
        None when there are none.

        The frame carries the new samples of the last ``repeat_frames`` frames first, then the
        new ones; ``sample_counter`` is the index of its first sample. Beyond 16 samples the
        oldest repeats go first, then the oldest new samples (the sample counter still counts
        them, so the bridge sees the gap)."""
        new = tuple(samples_adc)
        if not new:
            return None
        repeated = tuple(z for frame in self._recent for z in frame)
        samples = (repeated + new)[-MAX_SAMPLES_PER_FRAME:]
        counter = (self._sample_counter + len(new)) % SAMPLE_COUNTER_MODULUS
        first = (counter - len(samples)) % SAMPLE_COUNTER_MODULUS
        frame = SensorFrame(self.car_id, self._uplink_seq, first, samples)
        self._sample_counter = counter
        self._next_seq()
        if self.repeat_frames:
            self._recent = [*self._recent, new[-MAX_SAMPLES_PER_FRAME:]][-self.repeat_frames :]
        return frame

    def status_frame(self, now_s: float, battery_mv: int) -> StatusFrame:
        """The STATUS frame at ``now_s`` [s] with the battery at ``battery_mv`` [mV, 0..65535]."""
        state = self.state(now_s)
        frame = StatusFrame(
            self.car_id,
            self._uplink_seq,
            battery_mv,
            state,
            self.frames_received % SEQ_MODULUS,
            self.frames_bad % SEQ_MODULUS,
            self.last_command_seq,
        )
        self._next_seq()
        return frame
