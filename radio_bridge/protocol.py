"""Frames to bytes and back: the header, each type's payload, the CRC, the COBS framing.

A frame before COBS (all multi-byte fields little-endian, except the CRC)::

    offset 0  version     uint8   PROTOCOL_VERSION (1)
           1  type        uint8   FrameType
           2  car_id      uint8   1..254, 255 = every car (ESTOP only)
           3  seq         uint16  sender's frame counter, wraps 65535 → 0
           5  payload     (by type; see docs/radio.md)
       5 + n  crc         uint16  CRC-16/CCITT-FALSE of bytes 0 .. 4 + n, most significant first

On the wire it is COBS-encoded and followed by one 0x00 (`encode_frame`). `decode_frame` takes
one such frame (the 0x00 optional) and returns the frame or raises `FrameError`.
"""

from __future__ import annotations

import struct

from radio_bridge.cobs import DELIMITER, cobs_decode, cobs_encode
from radio_bridge.crc import crc16_ccitt_false
from radio_bridge.errors import FrameError
from radio_bridge.frames import (
    ADC_BITS,
    FRAME_CLASSES,
    HEADING,
    MAX_SAMPLES_PER_FRAME,
    POSITION,
    PROTOCOL_VERSION,
    SPEED,
    TURN_RATE,
    CommandFrame,
    EStopFrame,
    Frame,
    FrameType,
    PoseFrame,
    SensorFrame,
    StatusFrame,
)

_HEADER = struct.Struct("<BBBH")
_CRC = struct.Struct(">H")
_SENSOR_FIXED = struct.Struct("<IB")  # sample_counter, sample count; the packed samples follow
_STATUS = struct.Struct("<HBHHH")
_COMMAND = struct.Struct("<HhH")
_POSE = struct.Struct("<hhh")
_ESTOP = struct.Struct("<B")

HEADER_BYTES = _HEADER.size
"""Bytes of the header: version, type, car id, seq."""
CRC_BYTES = _CRC.size
"""Bytes of the CRC at the end of every frame."""
_FIXED_PAYLOAD_BYTES = {
    FrameType.STATUS: _STATUS.size,
    FrameType.COMMAND: _COMMAND.size,
    FrameType.POSE: _POSE.size,
    FrameType.ESTOP: _ESTOP.size,
}
_ADC_MASK = (1 << ADC_BITS) - 1


def packed_samples_bytes(n_samples: int) -> int:
    """Bytes that ``n_samples`` 10-bit samples take packed: ⌈10·n / 8⌉."""
    return (ADC_BITS * n_samples + 7) // 8


def raw_frame_size(frame_type: FrameType, n_samples: int = 1) -> int:
    """Bytes of a frame before COBS: header, payload, CRC (``n_samples`` counts for SENSOR)."""
    if frame_type == FrameType.SENSOR:
        if not 1 <= n_samples <= MAX_SAMPLES_PER_FRAME:
            raise ValueError(f"n_samples: {n_samples}, expected 1..{MAX_SAMPLES_PER_FRAME}")
        payload = _SENSOR_FIXED.size + packed_samples_bytes(n_samples)
    else:
        payload = _FIXED_PAYLOAD_BYTES[FrameType(frame_type)]
    return HEADER_BYTES + payload + CRC_BYTES


def cobs_size(n_bytes: int) -> int:
    """Bytes of ``n_bytes`` of data after COBS (one more below 254 bytes), delimiter excluded."""
    return n_bytes + 1 + n_bytes // 254


def wire_frame_size(frame_type: FrameType, n_samples: int = 1) -> int:
    """Bytes a frame takes on the serial line: COBS-encoded, with its 0x00 delimiter."""
    return cobs_size(raw_frame_size(frame_type, n_samples)) + 1


MAX_RAW_FRAME_BYTES = max(
    raw_frame_size(FrameType.SENSOR, MAX_SAMPLES_PER_FRAME),
    *(raw_frame_size(t) for t in _FIXED_PAYLOAD_BYTES),
)
"""Longest frame before COBS [bytes]: a SENSOR frame of 16 samples."""
MAX_ENCODED_FRAME_BYTES = cobs_size(MAX_RAW_FRAME_BYTES)
"""Longest frame after COBS, delimiter excluded [bytes]; anything longer is `oversize`."""


def _pack_samples(samples: tuple[int, ...]) -> bytes:
    # sample i occupies bits 10·i .. 10·i + 9 of a little-endian bit string
    bits = 0
    for index, sample in enumerate(samples):
        bits |= sample << (ADC_BITS * index)
    return bits.to_bytes(packed_samples_bytes(len(samples)), "little")


def _unpack_samples(packed: bytes, n_samples: int) -> tuple[int, ...]:
    bits = int.from_bytes(packed, "little")
    if bits >> (ADC_BITS * n_samples):
        raise FrameError("malformed", "SENSOR frame: padding bits after the last sample are not 0")
    return tuple((bits >> (ADC_BITS * i)) & _ADC_MASK for i in range(n_samples))


def _payload(frame: Frame) -> bytes:
    if isinstance(frame, SensorFrame):
        fixed = _SENSOR_FIXED.pack(frame.sample_counter, len(frame.samples_adc))
        return fixed + _pack_samples(frame.samples_adc)
    if isinstance(frame, StatusFrame):
        return _STATUS.pack(
            frame.battery_mv,
            frame.watchdog_state,
            frame.frames_received,
            frame.frames_bad,
            frame.last_command_seq,
        )
    if isinstance(frame, CommandFrame):
        turn = TURN_RATE.to_raw("CommandFrame.turn_rate_rad_s", frame.turn_rate_rad_s)
        speed = SPEED.to_raw("CommandFrame.speed_mps", frame.speed_mps)
        return _COMMAND.pack(frame.command_seq, turn, speed)
    if isinstance(frame, PoseFrame):
        return _POSE.pack(
            POSITION.to_raw("PoseFrame.x_m", frame.x_m),
            POSITION.to_raw("PoseFrame.y_m", frame.y_m),
            HEADING.to_raw("PoseFrame.heading_rad", frame.heading_rad),
        )
    if isinstance(frame, EStopFrame):
        return _ESTOP.pack(int(frame.engaged))
    raise TypeError(f"not a radio frame: {frame!r}")


def pack_frame(frame: Frame) -> bytes:
    """``frame`` as bytes before COBS: header, payload and CRC."""
    if not isinstance(frame, tuple(FRAME_CLASSES.values())):
        raise TypeError(f"not a radio frame: {frame!r}")
    body = _HEADER.pack(PROTOCOL_VERSION, frame.frame_type, frame.car_id, frame.seq)
    body += _payload(frame)
    return body + _CRC.pack(crc16_ccitt_false(body))


def encode_frame(frame: Frame) -> bytes:
    """``frame`` as it goes on the serial line: COBS-encoded, followed by 0x00."""
    return cobs_encode(pack_frame(frame)) + bytes([DELIMITER])


def _expect_payload(name: str, payload: bytes, expected: int) -> None:
    if len(payload) != expected:
        raise FrameError(
            "malformed", f"{name} frame: payload of {len(payload)} bytes, expected {expected}"
        )


def _unpack_payload(frame_type: FrameType, car_id: int, seq: int, payload: bytes) -> Frame:
    name = frame_type.name
    if frame_type == FrameType.SENSOR:
        if len(payload) < _SENSOR_FIXED.size:
            _expect_payload(name, payload, _SENSOR_FIXED.size + packed_samples_bytes(1))
        counter, n_samples = _SENSOR_FIXED.unpack_from(payload)
        if not 1 <= n_samples <= MAX_SAMPLES_PER_FRAME:
            raise FrameError(
                "malformed",
                f"SENSOR frame: sample count {n_samples}, expected 1..{MAX_SAMPLES_PER_FRAME}",
            )
        _expect_payload(name, payload, _SENSOR_FIXED.size + packed_samples_bytes(n_samples))
        samples = _unpack_samples(payload[_SENSOR_FIXED.size :], n_samples)
        return SensorFrame(car_id, seq, counter, samples)
    _expect_payload(name, payload, _FIXED_PAYLOAD_BYTES[frame_type])
    if frame_type == FrameType.STATUS:
        return StatusFrame(car_id, seq, *_STATUS.unpack(payload))
    if frame_type == FrameType.COMMAND:
        command_seq, turn, speed = _COMMAND.unpack(payload)
        return CommandFrame(
            car_id, seq, command_seq, TURN_RATE.to_value(turn), SPEED.to_value(speed)
        )
    if frame_type == FrameType.POSE:
        x, y, heading = _POSE.unpack(payload)
        return PoseFrame(
            car_id, seq, POSITION.to_value(x), POSITION.to_value(y), HEADING.to_value(heading)
        )
    (engaged,) = _ESTOP.unpack(payload)
    if engaged not in (0, 1):
        raise FrameError("malformed", f"ESTOP frame: engaged byte {engaged}, expected 0 or 1")
    return EStopFrame(car_id, seq, bool(engaged))


def unpack_frame(raw: bytes | bytearray | memoryview) -> Frame:
    """The frame ``raw`` (bytes after COBS decoding) holds; `FrameError` if it holds none.

    Checked in this order: length (``malformed``), CRC (``crc``), version (``version``), then
    type, payload length and field values (``malformed``).
    """
    raw = bytes(raw)
    if len(raw) < HEADER_BYTES + CRC_BYTES:
        raise FrameError(
            "malformed",
            f"{len(raw)} bytes, shorter than a header and CRC ({HEADER_BYTES + CRC_BYTES})",
        )
    body = raw[:-CRC_BYTES]
    (carried,) = _CRC.unpack(raw[-CRC_BYTES:])
    computed = crc16_ccitt_false(body)
    if computed != carried:
        raise FrameError("crc", f"computed 0x{computed:04x}, frame carries 0x{carried:04x}")
    version, type_code, car_id, seq = _HEADER.unpack_from(body)
    if version != PROTOCOL_VERSION:
        raise FrameError("version", f"protocol version {version}, expected {PROTOCOL_VERSION}")
    try:
        frame_type = FrameType(type_code)
    except ValueError:
        raise FrameError("malformed", f"unknown frame type 0x{type_code:02x}") from None
    try:
        return _unpack_payload(frame_type, car_id, seq, body[HEADER_BYTES:])
    except FrameError:
        raise
    except ValueError as error:  # a field value the frame's constructor refuses
        raise FrameError("malformed", f"{frame_type.name} frame: {error}") from None


def decode_frame(encoded: bytes | bytearray | memoryview) -> Frame:
    """The frame in ``encoded`` (one COBS-encoded frame, its trailing 0x00 optional).

    Raises `FrameError` only, its ``kind`` saying which check failed.
    """
    encoded = bytes(encoded)
    if encoded.endswith(bytes([DELIMITER])):
        encoded = encoded[:-1]
    if len(encoded) > MAX_ENCODED_FRAME_BYTES:
        raise FrameError(
            "oversize", f"{len(encoded)} bytes, longer than any frame ({MAX_ENCODED_FRAME_BYTES})"
        )
    return unpack_frame(cobs_decode(encoded))
