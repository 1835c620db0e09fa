"""The five radio frames as frozen dataclasses, with the protocol's ids, counters and scales.

A frame holds exactly what goes on the wire: constructing one validates every field (a
`ValueError` naming the field) and quantizes its physical values to their fixed-point
resolution (the heading is also wrapped into [−π, π)), so encoding and decoding a frame gives
it back unchanged. The byte layouts are in `radio_bridge.protocol` and docs/radio.md.

Uplink (car → bridge): `SensorFrame`, `StatusFrame`. Downlink (bridge → car): `CommandFrame`,
`PoseFrame`, `EStopFrame`.
"""

from __future__ import annotations

import math
import operator
from dataclasses import dataclass
from enum import Enum, IntEnum
from typing import Any, ClassVar

PROTOCOL_VERSION = 1
"""The first byte of every frame; a frame of another version is rejected."""

MIN_RADIO_CAR_ID = 1
MAX_RADIO_CAR_ID = 254
"""Radio car ids are 1..254, one byte; tidemark car ids 1..254 are carried as themselves, and
a car with a larger tidemark id cannot be reached over the radio. 0 is never a car."""
BROADCAST_CAR_ID = 255
"""The car id of an e-stop meant for every car (no other frame may use it)."""

SEQ_MODULUS = 2**16
"""Sequence numbers, command sequence numbers and STATUS counters are 16-bit and wrap to 0."""
SAMPLE_COUNTER_MODULUS = 2**32
"""The car's sample counter is 32-bit and wraps to 0 (after 994 days at 50 Hz)."""
ADC_MAX = 1023
"""Largest IR reading of the car's 10-bit ADC [ADC counts]."""
ADC_BITS = 10
"""Bits per packed IR sample."""
MAX_SAMPLES_PER_FRAME = 16
"""Most IR samples in one SENSOR frame (1–2 at 50 Hz sampling and 30 Hz frames)."""
BATTERY_MAX_MV = 2**16 - 1
"""Largest battery voltage a STATUS frame can carry [mV]."""


class Direction(Enum):
    """Which way a frame travels."""

    UPLINK = "uplink"
    """Car → radio base station → bridge."""
    DOWNLINK = "downlink"
    """Bridge → radio base station → car."""


class FrameType(IntEnum):
    """The second byte of every frame. Downlink types have the top bit set."""

    SENSOR = 0x01
    STATUS = 0x02
    COMMAND = 0x81
    POSE = 0x82
    ESTOP = 0x83

    @property
    def direction(self) -> Direction:
        """`Direction.DOWNLINK` for types 0x80..0xFF, `Direction.UPLINK` below."""
        return Direction.DOWNLINK if self & 0x80 else Direction.UPLINK


class WatchdogState(IntEnum):
    """What a car's firmware is doing, as its STATUS frames report it."""

    IDLE = 0
    """Stopped: no command since power-up or since the last e-stop release."""
    RUNNING = 1
    """Driving the last command, received less than the command timeout ago."""
    WATCHDOG = 2
    """Stopped by the watchdog: the last command is older than the command timeout."""
    ESTOPPED = 3
    """Stopped by an e-stop, latched until an e-stop release."""


@dataclass(frozen=True, slots=True)
class FixedPoint:
    """A physical value carried as an integer: ``value = raw / counts_per_unit``.

    ``raw`` is a signed or unsigned 16-bit integer in ``raw_min..raw_max``; ``wrap`` makes an
    out-of-range value wrap around (angles) instead of being refused.
    """

    counts_per_unit: float
    raw_min: int
    raw_max: int
    unit: str
    wrap: bool = False

    @property
    def resolution(self) -> float:
        """Value of one count [unit]."""
        return 1.0 / self.counts_per_unit

    @property
    def value_min(self) -> float:
        """Smallest value carried [unit]."""
        return self.raw_min / self.counts_per_unit

    @property
    def value_max(self) -> float:
        """Largest value carried [unit]."""
        return self.raw_max / self.counts_per_unit

    def to_raw(self, field: str, value: float) -> int:
        """The nearest count to ``value`` (wrapped, for an angle); a `ValueError` naming
        ``field`` if out of range."""
        span = self.raw_max - self.raw_min + 1
        if self.wrap:
            turns = math.remainder(value, span / self.counts_per_unit)  # huge angles stay finite
            raw = round(turns * self.counts_per_unit)
            return (raw - self.raw_min) % span + self.raw_min
        scaled = value * self.counts_per_unit
        if not (math.isfinite(scaled) and self.raw_min <= round(scaled) <= self.raw_max):
            raise ValueError(
                f"{field}: {value!r} {self.unit} is out of range "
                f"[{self.value_min:g}, {self.value_max:g}] {self.unit}"
            )
        return round(scaled)

    def to_value(self, raw: int) -> float:
        """The value ``raw`` counts stand for [unit]."""
        return raw / self.counts_per_unit


TURN_RATE = FixedPoint(1000.0, -(2**15), 2**15 - 1, "rad/s")
"""COMMAND turn rate: int16, 0.001 rad/s per count, −32.768..32.767 rad/s."""
SPEED = FixedPoint(1000.0, 0, 2**16 - 1, "m/s")
"""COMMAND speed: uint16, 0.001 m/s per count, 0..65.535 m/s (forward only)."""
POSITION = FixedPoint(10000.0, -(2**15), 2**15 - 1, "m")
"""POSE x and y: int16, 0.1 mm per count, −3.2768..3.2767 m."""
HEADING = FixedPoint(2**15 / math.pi, -(2**15), 2**15 - 1, "rad", wrap=True)
"""POSE heading: int16, 2π/65536 rad (≈ 0.0055°) per count, wrapped into [−π, π)."""


def _integer(field: str, value: Any, low: int, high: int) -> int:
    """``value`` as a Python int in ``low..high``, or a `ValueError` naming ``field``."""
    if isinstance(value, bool):
        raise ValueError(f"{field}: expected an integer, got {value!r}")
    try:
        number = operator.index(value)
    except TypeError:
        raise ValueError(f"{field}: expected an integer, got {value!r}") from None
    if not low <= number <= high:
        raise ValueError(f"{field}: {number} is out of range {low}..{high}")
    return number


def _real(field: str, value: Any) -> float:
    """``value`` as a finite float, or a `ValueError` naming ``field``."""
    if isinstance(value, bool | str | bytes):
        raise ValueError(f"{field}: expected a number, got {value!r}")
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{field}: expected a number, got {value!r}") from None
    if not math.isfinite(number):
        raise ValueError(f"{field}: expected a finite number, got {number!r}")
    return number


def _quantized(field: str, value: object, scale: FixedPoint) -> float:
    """``value`` rounded to the nearest count of ``scale`` (and wrapped, for an angle)."""
    return scale.to_value(scale.to_raw(field, _real(field, value)))


def _set(frame: object, name: str, value: object) -> None:
    object.__setattr__(frame, name, value)  # frozen dataclasses normalize in __post_init__


def _check_header(frame: Frame, broadcast_allowed: bool = False) -> None:
    owner = type(frame).__name__
    car_high = BROADCAST_CAR_ID if broadcast_allowed else MAX_RADIO_CAR_ID
    car_id = _integer(f"{owner}.car_id", frame.car_id, MIN_RADIO_CAR_ID, car_high)
    _set(frame, "car_id", car_id)
    _set(frame, "seq", _integer(f"{owner}.seq", frame.seq, 0, SEQ_MODULUS - 1))


@dataclass(frozen=True, slots=True)
class SensorFrame:
    """IR samples of one car, oldest first (uplink, 30 Hz).

    ``car_id`` [radio id 1..254] is the sender; ``seq`` [0..65535] its uplink frame counter.
    ``sample_counter`` [count, mod 2³²] is the index of ``samples_adc[0]`` among all samples the
    car has taken since power-up: sample ``i`` has index ``sample_counter + i``, so the bridge
    times samples by index × sample period and sees lost samples as a jump in the index.
    ``samples_adc`` [ADC counts, 0..1023] holds 1..16 readings.
    """

    frame_type: ClassVar[FrameType] = FrameType.SENSOR
    car_id: int
    seq: int
    sample_counter: int
    samples_adc: tuple[int, ...]

    def __post_init__(self) -> None:
        _check_header(self)
        _set(
            self,
            "sample_counter",
            _integer(
                "SensorFrame.sample_counter", self.sample_counter, 0, SAMPLE_COUNTER_MODULUS - 1
            ),
        )
        samples = self.samples_adc
        if isinstance(samples, str | bytes | bytearray) or not hasattr(samples, "__len__"):
            raise ValueError(f"SensorFrame.samples_adc: expected a sequence, got {samples!r}")
        if not 1 <= len(samples) <= MAX_SAMPLES_PER_FRAME:
            raise ValueError(
                f"SensorFrame.samples_adc: {len(samples)} samples, "
                f"expected 1..{MAX_SAMPLES_PER_FRAME}"
            )
        checked = tuple(
            _integer(f"SensorFrame.samples_adc[{i}]", sample, 0, ADC_MAX)
            for i, sample in enumerate(samples)
        )
        _set(self, "samples_adc", checked)


@dataclass(frozen=True, slots=True)
class StatusFrame:
    """How a car is (uplink, about 1 Hz).

    ``battery_mv`` [mV, 0..65535]; ``watchdog_state`` (`WatchdogState`); ``frames_received``
    and ``frames_bad`` [count, mod 2¹⁶]: downlink frames for this car (or broadcast) decoded,
    and frames rejected (COBS, CRC, version, malformed, oversize), since power-up;
    ``last_command_seq`` [mod 2¹⁶]: the ``command_seq`` of the command last accepted (0 before
    the first one; `WatchdogState.IDLE` tells that case apart).
    """

    frame_type: ClassVar[FrameType] = FrameType.STATUS
    car_id: int
    seq: int
    battery_mv: int
    watchdog_state: WatchdogState
    frames_received: int
    frames_bad: int
    last_command_seq: int

    def __post_init__(self) -> None:
        _check_header(self)
        _set(
            self,
            "battery_mv",
            _integer("StatusFrame.battery_mv", self.battery_mv, 0, BATTERY_MAX_MV),
        )
        state = _integer("StatusFrame.watchdog_state", self.watchdog_state, 0, 255)
        if state not in WatchdogState._value2member_map_:
            names = ", ".join(f"{s.value} ({s.name})" for s in WatchdogState)
            raise ValueError(f"StatusFrame.watchdog_state: {state} is not one of {names}")
        _set(self, "watchdog_state", WatchdogState(state))
        for name in ("frames_received", "frames_bad", "last_command_seq"):
            value = _integer(f"StatusFrame.{name}", getattr(self, name), 0, SEQ_MODULUS - 1)
            _set(self, name, value)


@dataclass(frozen=True, slots=True)
class CommandFrame:
    """What a car is told to drive (downlink, 30 Hz, the latest command repeated).

    ``command_seq`` [mod 2¹⁶] numbers commands, not frames: a repeated command keeps it.
    ``turn_rate_rad_s`` [rad/s, counter-clockwise positive; body frame], resolution 0.001,
    −32.768..32.767; ``speed_mps`` [m/s, forward; body frame], resolution 0.001, 0..65.535.
    """

    frame_type: ClassVar[FrameType] = FrameType.COMMAND
    car_id: int
    seq: int
    command_seq: int
    turn_rate_rad_s: float
    speed_mps: float

    def __post_init__(self) -> None:
        _check_header(self)
        _set(
            self,
            "command_seq",
            _integer("CommandFrame.command_seq", self.command_seq, 0, SEQ_MODULUS - 1),
        )
        turn = _quantized("CommandFrame.turn_rate_rad_s", self.turn_rate_rad_s, TURN_RATE)
        _set(self, "turn_rate_rad_s", turn)
        _set(self, "speed_mps", _quantized("CommandFrame.speed_mps", self.speed_mps, SPEED))


@dataclass(frozen=True, slots=True)
class PoseFrame:
    """The overhead camera's pose of a car, relayed to it (downlink, 30 Hz).

    ``x_m``, ``y_m`` [m; world frame], resolution 0.1 mm, −3.2768..3.2767; ``heading_rad``
    [rad, counter-clockwise from +x; world frame], resolution 2π/65536, any finite value
    accepted and wrapped into [−π, π).
    """

    frame_type: ClassVar[FrameType] = FrameType.POSE
    car_id: int
    seq: int
    x_m: float
    y_m: float
    heading_rad: float

    def __post_init__(self) -> None:
        _check_header(self)
        _set(self, "x_m", _quantized("PoseFrame.x_m", self.x_m, POSITION))
        _set(self, "y_m", _quantized("PoseFrame.y_m", self.y_m, POSITION))
        _set(self, "heading_rad", _quantized("PoseFrame.heading_rad", self.heading_rad, HEADING))


@dataclass(frozen=True, slots=True)
class EStopFrame:
    """Emergency stop engaged or released (downlink), for one car or, with ``car_id`` 255
    (`BROADCAST_CAR_ID`), for every car. ``engaged``: True stops and latches, False releases."""

    frame_type: ClassVar[FrameType] = FrameType.ESTOP
    car_id: int
    seq: int
    engaged: bool

    def __post_init__(self) -> None:
        _check_header(self, broadcast_allowed=True)
        if not isinstance(self.engaged, bool):
            raise ValueError(f"EStopFrame.engaged: expected True or False, got {self.engaged!r}")

    @property
    def broadcast(self) -> bool:
        """True when the e-stop is for every car."""
        return self.car_id == BROADCAST_CAR_ID


Frame = SensorFrame | StatusFrame | CommandFrame | PoseFrame | EStopFrame
"""Any radio frame."""

FRAME_CLASSES: dict[FrameType, type[Frame]] = {
    cls.frame_type: cls for cls in (SensorFrame, StatusFrame, CommandFrame, PoseFrame, EStopFrame)
}
"""The frame class of each frame type."""
