"""The link budget: bytes per second each way for a fleet, and how many cars fit the link.

A serial line at ``baud`` with ``bits_per_byte`` bits per byte on the wire (8N1: start, 8 data,
stop = 10) carries ``baud / bits_per_byte`` bytes per second in each direction. The radio's air
link may be full duplex (each direction has that capacity) or half duplex (uplink and downlink
share it); both are computed. Only ``max_load`` of the capacity is planned for, leaving room
for the radio's own framing, retries and timing jitter.

Per car, per second: SENSOR frames (one per frame slot holding new samples: at 50 Hz samples
and 30 Hz slots, two frames of 2 new samples for each of 1; each frame also carries again the
new samples of the ``repeat_frames`` frames before it, 2 by default, so it holds the last
0.1 s, 5 samples), STATUS frames, COMMAND frames
(the latest command repeated every slot) and POSE frames. For the fleet: broadcast ESTOP frames,
repeated while engaged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

from radio_bridge.firmware import REPEAT_FRAMES
from radio_bridge.frames import MAX_SAMPLES_PER_FRAME, FrameType
from radio_bridge.protocol import raw_frame_size, wire_frame_size


@dataclass(frozen=True, slots=True)
class LinkBudget:
    """The link budget of ``n_cars`` at ``baud`` (see `link_budget` for the inputs).

    Rates in bytes per second on the wire [B/s]; loads as fractions of one direction's
    capacity [-]; ``max_cars_*`` the most cars whose load stays within ``max_load``.
    """

    baud: int
    bits_per_byte: int
    n_cars: int
    max_load: float
    pose_rate_hz: float
    capacity_bytes_per_s: float
    """Bytes per second in one direction: baud / bits_per_byte [B/s]."""
    repeat_frames: int
    """Earlier frames whose samples each SENSOR frame carries again [count]."""
    samples_per_frame: float
    """Mean IR samples per SENSOR frame, repeats included [-]."""
    uplink_per_car_bytes_per_s: float
    downlink_per_car_bytes_per_s: float
    downlink_fleet_bytes_per_s: float
    """Downlink bytes that do not grow with the fleet: broadcast e-stops [B/s]."""
    uplink_bytes_per_s: float
    downlink_bytes_per_s: float
    full_duplex_load: float
    """The busier direction's load with ``n_cars`` on a full-duplex link [-]."""
    half_duplex_load: float
    """Both directions' load with ``n_cars`` on a half-duplex link [-]."""
    max_cars_full_duplex: int
    max_cars_half_duplex: int


def _positive(name: str, value: float) -> Fraction:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ValueError(f"{name}: expected a finite number, got {value!r}")
    if value <= 0:
        raise ValueError(f"{name}: expected a number > 0, got {value!r}")
    return Fraction(value)


def _non_negative(name: str, value: float) -> Fraction:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ValueError(f"{name}: expected a finite number, got {value!r}")
    if value < 0:
        raise ValueError(f"{name}: expected a number ≥ 0, got {value!r}")
    return Fraction(value)


def _sensor_bytes_per_s(
    frame_rate: Fraction, sample_rate: Fraction, repeat_frames: int
) -> tuple[Fraction, Fraction]:
    """Mean SENSOR bytes per second and mean samples per frame, samples batched into slots and
    each frame carrying the new samples of the ``repeat_frames`` frames before it too."""
    window = repeat_frames + 1  # the slots whose new samples one frame carries
    if sample_rate <= frame_rate:  # at most one new sample per slot: a frame per sample
        n = min(window, MAX_SAMPLES_PER_FRAME)
        return sample_rate * wire_frame_size(FrameType.SENSOR, n), Fraction(n)
    per_frame = sample_rate / frame_rate
    if math.ceil(per_frame) > MAX_SAMPLES_PER_FRAME:
        raise ValueError(
            f"sample_rate_hz: {float(sample_rate):g} Hz needs {float(per_frame):.3g} samples per "
            f"frame at {float(frame_rate):g} Hz, more than {MAX_SAMPLES_PER_FRAME}"
        )
    # New samples spread evenly over the slots: `window` slots hold ⌊w·r⌋ or ⌈w·r⌉ of them.
    carried = min(window * per_frame, Fraction(MAX_SAMPLES_PER_FRAME))
    fewer = math.floor(carried)
    share_more = carried - fewer  # the share of frames that carry one sample more
    mean_frame = (1 - share_more) * wire_frame_size(FrameType.SENSOR, fewer)
    if share_more:
        mean_frame += share_more * wire_frame_size(FrameType.SENSOR, fewer + 1)
    return frame_rate * mean_frame, carried


def _cars_that_fit(capacity: Fraction, fixed: Fraction, per_car: Fraction) -> int:
    return max(0, math.floor((capacity - fixed) / per_car))


def link_budget(
    baud: int = 115200,
    n_cars: int = 3,
    *,
    frame_rate_hz: float = 30.0,
    sample_rate_hz: float = 50.0,
    status_rate_hz: float = 1.0,
    command_rate_hz: float = 30.0,
    pose_rate_hz: float = 30.0,
    estop_rate_hz: float = 5.0,
    bits_per_byte: int = 10,
    max_load: float = 0.8,
    repeat_frames: int = REPEAT_FRAMES,
) -> LinkBudget:
    """The link budget of ``n_cars`` cars on a serial radio link at ``baud`` [bit/s].

    ``frame_rate_hz``: SENSOR slots per car [Hz]; ``sample_rate_hz``: IR samples per car [Hz];
    ``status_rate_hz``, ``command_rate_hz``, ``pose_rate_hz``: frames per car [Hz];
    ``estop_rate_hz``: broadcast e-stop frames for the fleet [Hz]; ``bits_per_byte``: bits on
    the wire per byte (10 for 8N1); ``max_load``: the share of capacity planned for (0..1];
    ``repeat_frames``: earlier frames whose samples each SENSOR frame carries again.
    """
    for name, value in (
        ("baud", baud),
        ("n_cars", n_cars),
        ("bits_per_byte", bits_per_byte),
        ("repeat_frames", repeat_frames),
    ):
        if isinstance(value, bool) or not isinstance(value, int):
            raise ValueError(f"{name}: expected an integer, got {value!r}")
    if baud <= 0 or bits_per_byte <= 0 or n_cars < 0 or repeat_frames < 0:
        raise ValueError(
            f"baud and bits_per_byte must be > 0, n_cars and repeat_frames ≥ 0, got {baud}, "
            f"{bits_per_byte}, {n_cars}, {repeat_frames}"
        )
    load = _positive("max_load", max_load)
    if load > 1:
        raise ValueError(f"max_load: expected a share of capacity in (0, 1], got {max_load!r}")
    frame_rate = _positive("frame_rate_hz", frame_rate_hz)
    sample_rate = _positive("sample_rate_hz", sample_rate_hz)
    command_rate = _positive("command_rate_hz", command_rate_hz)
    status_rate = _non_negative("status_rate_hz", status_rate_hz)
    pose_rate = _non_negative("pose_rate_hz", pose_rate_hz)
    estop_rate = _non_negative("estop_rate_hz", estop_rate_hz)

    capacity = Fraction(baud, bits_per_byte)
    sensor, samples_per_frame = _sensor_bytes_per_s(frame_rate, sample_rate, repeat_frames)
    uplink_car = sensor + status_rate * wire_frame_size(FrameType.STATUS)
    downlink_car = command_rate * wire_frame_size(FrameType.COMMAND)
    downlink_car += pose_rate * wire_frame_size(FrameType.POSE)
    downlink_fleet = estop_rate * wire_frame_size(FrameType.ESTOP)
    uplink = n_cars * uplink_car
    downlink = n_cars * downlink_car + downlink_fleet
    planned = load * capacity
    return LinkBudget(
        baud=baud,
        bits_per_byte=bits_per_byte,
        n_cars=n_cars,
        max_load=float(load),
        pose_rate_hz=float(pose_rate),
        repeat_frames=repeat_frames,
        capacity_bytes_per_s=float(capacity),
        samples_per_frame=float(samples_per_frame),
        uplink_per_car_bytes_per_s=float(uplink_car),
        downlink_per_car_bytes_per_s=float(downlink_car),
        downlink_fleet_bytes_per_s=float(downlink_fleet),
        uplink_bytes_per_s=float(uplink),
        downlink_bytes_per_s=float(downlink),
        full_duplex_load=float(max(uplink, downlink) / capacity),
        half_duplex_load=float((uplink + downlink) / capacity),
        max_cars_full_duplex=min(
            _cars_that_fit(planned, Fraction(0), uplink_car),
            _cars_that_fit(planned, downlink_fleet, downlink_car),
        ),
        max_cars_half_duplex=_cars_that_fit(planned, downlink_fleet, uplink_car + downlink_car),
    )


DOC_BUDGETS = tuple(
    link_budget(baud, 3, pose_rate_hz=pose) for baud in (57600, 115200) for pose in (30.0, 0.0)
)
"""The budgets docs/radio.md tabulates (3 cars, the other inputs at their defaults)."""


def frame_size_table() -> str:
    """Markdown table of every frame's size before COBS and on the wire."""
    rows = [
        ("SENSOR, 1 sample", FrameType.SENSOR, 1),
        ("SENSOR, 2 samples", FrameType.SENSOR, 2),
        ("SENSOR, 3 samples", FrameType.SENSOR, 3),
        ("SENSOR, 5 samples", FrameType.SENSOR, 5),
        (f"SENSOR, {MAX_SAMPLES_PER_FRAME} samples", FrameType.SENSOR, MAX_SAMPLES_PER_FRAME),
        ("STATUS", FrameType.STATUS, 1),
        ("COMMAND", FrameType.COMMAND, 1),
        ("POSE", FrameType.POSE, 1),
        ("ESTOP", FrameType.ESTOP, 1),
    ]
    lines = [
        "| frame | direction | before COBS [bytes] | on the wire [bytes] |",
        "|---|---|---|---|",
    ]
    for name, frame_type, n_samples in rows:
        lines.append(
            f"| {name} | {frame_type.direction.value} | {raw_frame_size(frame_type, n_samples)} "
            f"| {wire_frame_size(frame_type, n_samples)} |"
        )
    return "\n".join(lines)


def budget_table(budgets: tuple[LinkBudget, ...] = DOC_BUDGETS) -> str:
    """Markdown table of ``budgets``: per-car rates, the load of their fleets, cars that fit."""
    lines = [
        "| baud | POSE | capacity [B/s] | uplink per car [B/s] | downlink per car [B/s] "
        "| load of 3 cars, full / half duplex | cars that fit, full / half duplex |",
        "|---|---|---|---|---|---|---|",
    ]
    for b in budgets:
        pose = f"{b.pose_rate_hz:g} Hz" if b.pose_rate_hz else "off"
        lines.append(
            f"| {b.baud} | {pose} | {b.capacity_bytes_per_s:g} "
            f"| {b.uplink_per_car_bytes_per_s:.0f} | {b.downlink_per_car_bytes_per_s:.0f} "
            f"| {b.full_duplex_load:.1%} / {b.half_duplex_load:.1%} "
            f"| {b.max_cars_full_duplex} / {b.max_cars_half_duplex} |"
        )
    return "\n".join(lines)
