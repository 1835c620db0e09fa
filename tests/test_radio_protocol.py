"""The radio protocol (radio_bridge/, docs/radio.md): CRC, COBS, every frame type's encoding
over its full value ranges, field validation, and every way a received frame can be refused."""

from __future__ import annotations

import math
import random
import struct

import pytest
from hypothesis import given
from hypothesis import strategies as st

from radio_bridge import (
    BROADCAST_CAR_ID,
    MAX_ENCODED_FRAME_BYTES,
    MAX_SAMPLES_PER_FRAME,
    PROTOCOL_VERSION,
    CommandFrame,
    Direction,
    EStopFrame,
    FrameError,
    FrameType,
    PoseFrame,
    SensorFrame,
    StatusFrame,
    WatchdogState,
    cobs_decode,
    cobs_encode,
    crc16_ccitt_false,
    decode_frame,
    encode_frame,
    pack_frame,
    raw_frame_size,
    unpack_frame,
    wire_frame_size,
)
from radio_bridge.frames import HEADING, POSITION, SPEED, TURN_RATE

# ------------------------------------------------------------------------------ strategies

car_ids = st.integers(1, 254)
seqs = st.integers(0, 2**16 - 1)
u16 = st.integers(0, 2**16 - 1)
adc = st.integers(0, 1023)


def raw_of(scale) -> st.SearchStrategy[int]:
    return st.integers(scale.raw_min, scale.raw_max)


sensor_frames = st.builds(
    SensorFrame,
    car_id=car_ids,
    seq=seqs,
    sample_counter=st.integers(0, 2**32 - 1),
    samples_adc=st.lists(adc, min_size=1, max_size=MAX_SAMPLES_PER_FRAME),
)
status_frames = st.builds(
    StatusFrame,
    car_id=car_ids,
    seq=seqs,
    battery_mv=u16,
    watchdog_state=st.sampled_from(WatchdogState),
    frames_received=u16,
    frames_bad=u16,
    last_command_seq=u16,
)
command_frames = st.builds(
    CommandFrame,
    car_id=car_ids,
    seq=seqs,
    command_seq=u16,
    turn_rate_rad_s=raw_of(TURN_RATE).map(TURN_RATE.to_value),
    speed_mps=raw_of(SPEED).map(SPEED.to_value),
)
pose_frames = st.builds(
    PoseFrame,
    car_id=car_ids,
    seq=seqs,
    x_m=raw_of(POSITION).map(POSITION.to_value),
    y_m=raw_of(POSITION).map(POSITION.to_value),
    heading_rad=raw_of(HEADING).map(HEADING.to_value),
)
estop_frames = st.builds(
    EStopFrame,
    car_id=st.one_of(car_ids, st.just(BROADCAST_CAR_ID)),
    seq=seqs,
    engaged=st.booleans(),
)
frames = st.one_of(sensor_frames, status_frames, command_frames, pose_frames, estop_frames)


def sample_frames(n: int, seed: int = 1) -> list:
    """``n`` frames of every type, drawn with a seeded generator (for exhaustive checks)."""
    rng = random.Random(seed)
    made = []
    for i in range(n):
        car, seq = rng.randint(1, 254), rng.randrange(2**16)
        kind = i % 5
        if kind == 0:
            samples = [rng.randint(0, 1023) for _ in range(rng.randint(1, MAX_SAMPLES_PER_FRAME))]
            made.append(SensorFrame(car, seq, rng.randrange(2**32), samples))
        elif kind == 1:
            counters = [rng.randrange(2**16) for _ in range(4)]
            state = rng.choice(list(WatchdogState))
            made.append(StatusFrame(car, seq, counters[0], state, *counters[1:]))
        elif kind == 2:
            made.append(
                CommandFrame(car, seq, rng.randrange(2**16), rng.uniform(-5, 5), rng.uniform(0, 1))
            )
        elif kind == 3:
            made.append(
                PoseFrame(car, seq, rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-4, 4))
            )
        else:
            made.append(EStopFrame(rng.choice([car, BROADCAST_CAR_ID]), seq, rng.random() < 0.5))
    return made


def repack(frame, **changes) -> bytes:
    """``frame`` before COBS with header bytes or payload replaced, and a CRC that matches."""
    raw = bytearray(pack_frame(frame)[:-2])
    for offset, value in changes.get("bytes", {}).items():
        raw[offset] = value
    if "payload" in changes:
        raw = raw[:5] + changes["payload"]
    return bytes(raw) + struct.pack(">H", crc16_ccitt_false(bytes(raw)))


def wire(raw: bytes) -> bytes:
    return cobs_encode(raw) + b"\x00"


# ------------------------------------------------------------------------------------ CRC


def test_crc_is_ccitt_false():
    # The catalogue check value of CRC-16/CCITT-FALSE, and the empty message (the init value).
    assert crc16_ccitt_false(b"123456789") == 0x29B1
    assert crc16_ccitt_false(b"") == 0xFFFF


@given(frames)
def test_crc_of_a_whole_frame_is_zero(frame):
    # The CRC goes most significant byte first, so a receiver may check crc(frame) == 0.
    raw = pack_frame(frame)
    assert crc16_ccitt_false(raw) == 0
    assert int.from_bytes(raw[-2:], "big") == crc16_ccitt_false(raw[:-2])


# ----------------------------------------------------------------------------------- COBS

COBS_VECTORS = [
    # Cheshire & Baker's scheme on the usual examples, including the 254-byte block edges.
    (b"", b"\x01"),
    (b"\x00", b"\x01\x01"),
    (b"\x00\x00", b"\x01\x01\x01"),
    (b"\x00\x11\x00", b"\x01\x02\x11\x01"),
    (b"\x11\x22\x00\x33", b"\x03\x11\x22\x02\x33"),
    (b"\x11\x22\x33\x44", b"\x05\x11\x22\x33\x44"),
    (b"\x11\x00\x00\x00", b"\x02\x11\x01\x01\x01"),
    (bytes(range(1, 255)), b"\xff" + bytes(range(1, 255))),
    (bytes(range(0, 255)), b"\x01\xff" + bytes(range(1, 255))),
    (bytes(range(1, 256)), b"\xff" + bytes(range(1, 255)) + b"\x02\xff"),
    (bytes(range(2, 256)) + b"\x00", b"\xff" + bytes(range(2, 256)) + b"\x01\x01"),
    (bytes(range(3, 256)) + b"\x00\x01", b"\xfe" + bytes(range(3, 256)) + b"\x02\x01"),
]


@pytest.mark.parametrize(("data", "encoded"), COBS_VECTORS)
def test_cobs_known_vectors(data, encoded):
    assert cobs_encode(data) == encoded
    assert cobs_decode(encoded) == data


@given(st.binary(max_size=2000))
def test_cobs_round_trip_on_any_bytes(data):
    encoded = cobs_encode(data)
    assert 0 not in encoded
    assert len(data) < len(encoded) <= len(data) + 1 + len(data) // 254
    assert cobs_decode(encoded) == data


@given(st.binary(max_size=300))
def test_cobs_decode_of_any_bytes_returns_or_raises_frame_error(data):
    try:
        decoded = cobs_decode(data)
    except FrameError as error:
        assert error.kind == "cobs"
    else:
        assert cobs_decode(cobs_encode(decoded)) == decoded


@pytest.mark.parametrize(
    ("encoded", "match"),
    [
        (b"", "empty frame"),
        (b"\x03\x11\x00\x22", "0x00 at offset 2"),
        (b"\x02\x11\x00", "0x00 at offset 2"),
        (b"\x05\x11\x22", "code byte 5 at offset 0 runs past"),
        (b"\x02\x11\x04\x22", "code byte 4 at offset 2 runs past"),
    ],
)
def test_cobs_decode_errors(encoded, match):
    with pytest.raises(FrameError, match=match) as caught:
        cobs_decode(encoded)
    assert caught.value.kind == "cobs"


# --------------------------------------------------------------------- frame round trips


@given(frames)
def test_every_frame_round_trips(frame):
    encoded = encode_frame(frame)
    assert encoded.endswith(b"\x00") and encoded.count(0) == 1
    assert len(encoded) == wire_frame_size(
        frame.frame_type, len(getattr(frame, "samples_adc", "x"))
    )
    decoded = decode_frame(encoded)
    assert decoded == frame
    assert type(decoded) is type(frame)
    assert decode_frame(encoded[:-1]) == frame  # the delimiter is optional
    assert encode_frame(decoded) == encoded


@given(frames)
def test_frame_types_and_directions(frame):
    raw = pack_frame(frame)
    assert raw[0] == PROTOCOL_VERSION
    assert raw[1] == frame.frame_type
    assert raw[2] == frame.car_id
    assert int.from_bytes(raw[3:5], "little") == frame.seq
    uplink = isinstance(frame, SensorFrame | StatusFrame)
    assert frame.frame_type.direction is (Direction.UPLINK if uplink else Direction.DOWNLINK)


@given(
    turn=st.floats(TURN_RATE.value_min, TURN_RATE.value_max),
    speed=st.floats(SPEED.value_min, SPEED.value_max),
)
def test_command_values_are_quantized_to_their_resolution(turn, speed):
    frame = CommandFrame(1, 0, 0, turn, speed)
    assert abs(frame.turn_rate_rad_s - turn) <= TURN_RATE.resolution / 2 + 1e-12
    assert abs(frame.speed_mps - speed) <= SPEED.resolution / 2 + 1e-12
    assert decode_frame(encode_frame(frame)) == frame


@given(
    x=st.floats(POSITION.value_min, POSITION.value_max),
    y=st.floats(POSITION.value_min, POSITION.value_max),
    heading=st.one_of(st.floats(-1e4, 1e4), st.floats(allow_nan=False, allow_infinity=False)),
)
def test_pose_values_are_quantized_and_the_heading_wrapped(x, y, heading):
    frame = PoseFrame(1, 0, x, y, heading)
    assert abs(frame.x_m - x) <= POSITION.resolution / 2 + 1e-12
    assert abs(frame.y_m - y) <= POSITION.resolution / 2 + 1e-12
    assert -math.pi <= frame.heading_rad < math.pi
    turned = math.remainder(frame.heading_rad - math.remainder(heading, 2 * math.pi), 2 * math.pi)
    assert abs(turned) <= HEADING.resolution / 2 + 1e-9
    assert decode_frame(encode_frame(frame)) == frame


def test_stated_resolutions_and_ranges():
    assert TURN_RATE.resolution == 0.001 and TURN_RATE.value_max == 32.767
    assert SPEED.resolution == 0.001 and (SPEED.value_min, SPEED.value_max) == (0.0, 65.535)
    assert POSITION.resolution == 0.0001 and POSITION.value_min == -3.2768
    assert HEADING.resolution == pytest.approx(2 * math.pi / 65536)
    assert PoseFrame(1, 0, 0, 0, math.pi).heading_rad == -math.pi


def test_ten_bit_samples_are_packed_little_endian():
    frame = SensorFrame(1, 0, 0, (0x3FF, 0x001, 0x2AA))
    payload = pack_frame(frame)[5:-2]
    assert payload[:5] == b"\x00\x00\x00\x00\x03"
    bits = 0x3FF | 0x001 << 10 | 0x2AA << 20
    assert payload[5:] == bits.to_bytes(4, "little")


def test_fields_are_normalized():
    frame = SensorFrame(1, 0, 0, [5, 6])
    assert frame.samples_adc == (5, 6)
    status = StatusFrame(1, 0, 7400, 2, 0, 0, 0)
    assert status.watchdog_state is WatchdogState.WATCHDOG
    assert CommandFrame(1, 0, 0, 1, 0).turn_rate_rad_s == 1.0


def test_frame_sizes():
    assert [raw_frame_size(FrameType.SENSOR, n) for n in (1, 2, 3, 4, 16)] == [14, 15, 16, 17, 32]
    assert raw_frame_size(FrameType.STATUS) == 16
    assert raw_frame_size(FrameType.COMMAND) == raw_frame_size(FrameType.POSE) == 13
    assert raw_frame_size(FrameType.ESTOP) == 8
    assert wire_frame_size(FrameType.COMMAND) == 15
    with pytest.raises(ValueError, match="n_samples: 17, expected 1..16"):
        raw_frame_size(FrameType.SENSOR, 17)
    longest = SensorFrame(1, 0, 2**32 - 1, [1023] * MAX_SAMPLES_PER_FRAME)
    assert len(encode_frame(longest)) - 1 == MAX_ENCODED_FRAME_BYTES == 33


# ----------------------------------------------------------------------- values refused

OUT_OF_RANGE = [
    (SensorFrame, dict(car_id=0, seq=0, sample_counter=0, samples_adc=[1]), "SensorFrame.car_id"),
    (SensorFrame, dict(car_id=255, seq=0, sample_counter=0, samples_adc=[1]), "car_id: 255"),
    (SensorFrame, dict(car_id=1, seq=65536, sample_counter=0, samples_adc=[1]), "SensorFrame.seq"),
    (SensorFrame, dict(car_id=1, seq=-1, sample_counter=0, samples_adc=[1]), "SensorFrame.seq"),
    (SensorFrame, dict(car_id=1, seq=0, sample_counter=2**32, samples_adc=[1]), "sample_counter"),
    (SensorFrame, dict(car_id=1, seq=0, sample_counter=0, samples_adc=[]), "0 samples"),
    (SensorFrame, dict(car_id=1, seq=0, sample_counter=0, samples_adc=[1] * 17), "17 samples"),
    (SensorFrame, dict(car_id=1, seq=0, sample_counter=0, samples_adc=[1, 1024]), r"adc\[1\]"),
    (SensorFrame, dict(car_id=1, seq=0, sample_counter=0, samples_adc=[-1]), r"adc\[0\]"),
    (SensorFrame, dict(car_id=1, seq=0, sample_counter=0, samples_adc=[1.5]), "an integer"),
    (SensorFrame, dict(car_id=1, seq=0, sample_counter=0, samples_adc=b"\x01"), "a sequence"),
    (SensorFrame, dict(car_id=True, seq=0, sample_counter=0, samples_adc=[1]), "an integer"),
    (
        StatusFrame,
        dict(
            car_id=1,
            seq=0,
            battery_mv=70000,
            watchdog_state=0,
            frames_received=0,
            frames_bad=0,
            last_command_seq=0,
        ),
        "StatusFrame.battery_mv",
    ),
    (
        StatusFrame,
        dict(
            car_id=1,
            seq=0,
            battery_mv=1,
            watchdog_state=4,
            frames_received=0,
            frames_bad=0,
            last_command_seq=0,
        ),
        "watchdog_state: 4 is not one of",
    ),
    (
        StatusFrame,
        dict(
            car_id=1,
            seq=0,
            battery_mv=1,
            watchdog_state=0,
            frames_received=2**16,
            frames_bad=0,
            last_command_seq=0,
        ),
        "StatusFrame.frames_received",
    ),
    (
        StatusFrame,
        dict(
            car_id=1,
            seq=0,
            battery_mv=1,
            watchdog_state=0,
            frames_received=0,
            frames_bad=-1,
            last_command_seq=0,
        ),
        "StatusFrame.frames_bad",
    ),
    (
        StatusFrame,
        dict(
            car_id=1,
            seq=0,
            battery_mv=1,
            watchdog_state=0,
            frames_received=0,
            frames_bad=0,
            last_command_seq=2**16,
        ),
        "StatusFrame.last_command_seq",
    ),
    (
        CommandFrame,
        dict(car_id=1, seq=0, command_seq=0, turn_rate_rad_s=32.768, speed_mps=0),
        "CommandFrame.turn_rate_rad_s: 32.768 rad/s is out of range",
    ),
    (
        CommandFrame,
        dict(car_id=1, seq=0, command_seq=0, turn_rate_rad_s=0, speed_mps=-0.001),
        r"CommandFrame.speed_mps: -0.001 m/s is out of range \[0, 65.535\]",
    ),
    (
        CommandFrame,
        dict(car_id=1, seq=0, command_seq=0, turn_rate_rad_s=math.nan, speed_mps=0),
        "turn_rate_rad_s: expected a finite number",
    ),
    (
        CommandFrame,
        dict(car_id=1, seq=0, command_seq=0, turn_rate_rad_s=0, speed_mps=math.inf),
        "speed_mps: expected a finite number",
    ),
    (
        CommandFrame,
        dict(car_id=1, seq=0, command_seq=0, turn_rate_rad_s="1", speed_mps=0),
        "turn_rate_rad_s: expected a number",
    ),
    (
        CommandFrame,
        dict(car_id=1, seq=0, command_seq=0, turn_rate_rad_s=0, speed_mps=False),
        "speed_mps: expected a number",
    ),
    (
        CommandFrame,
        dict(car_id=1, seq=0, command_seq=0, turn_rate_rad_s=-1e307, speed_mps=0),
        r"CommandFrame.turn_rate_rad_s: -1e\+307 rad/s is out of range",
    ),
    (
        CommandFrame,
        dict(car_id=1, seq=0, command_seq=0, turn_rate_rad_s=0, speed_mps=1.7e308),
        r"CommandFrame.speed_mps: 1.7e\+308 m/s is out of range",
    ),
    (
        CommandFrame,
        dict(car_id=1, seq=0, command_seq=-1, turn_rate_rad_s=0, speed_mps=0),
        "CommandFrame.command_seq",
    ),
    (
        CommandFrame,
        dict(car_id=255, seq=0, command_seq=0, turn_rate_rad_s=0, speed_mps=0),
        "CommandFrame.car_id: 255 is out of range 1..254",
    ),
    (PoseFrame, dict(car_id=1, seq=0, x_m=3.3, y_m=0, heading_rad=0), "PoseFrame.x_m: 3.3 m"),
    (PoseFrame, dict(car_id=1, seq=0, x_m=0, y_m=-3.3, heading_rad=0), "PoseFrame.y_m"),
    (PoseFrame, dict(car_id=1, seq=0, x_m=0, y_m=0, heading_rad=math.inf), "PoseFrame.heading_rad"),
    (
        EStopFrame,
        dict(car_id=0, seq=0, engaged=True),
        "EStopFrame.car_id: 0 is out of range 1..255",
    ),
    (EStopFrame, dict(car_id=1, seq=0, engaged=1), "EStopFrame.engaged: expected True or False"),
]


@pytest.mark.parametrize(("cls", "fields", "match"), OUT_OF_RANGE)
def test_values_out_of_range_are_refused_naming_the_field(cls, fields, match):
    with pytest.raises(ValueError, match=match):
        encode_frame(cls(**fields))


def test_encode_refuses_what_is_not_a_frame():
    with pytest.raises(TypeError, match="not a radio frame"):
        encode_frame(("COMMAND", 1, 2))


# ------------------------------------------------------------------------- frames refused

COMMAND = CommandFrame(4, 9, 2, 0.5, 0.3)
SENSOR = SensorFrame(4, 9, 100, (1, 2, 3))


def refused(encoded: bytes, kind: str, match: str) -> None:
    with pytest.raises(FrameError, match=match) as caught:
        decode_frame(encoded)
    assert caught.value.kind == kind
    assert isinstance(caught.value, ValueError)


def test_bad_crc_is_refused():
    raw = bytearray(pack_frame(COMMAND))
    raw[-1] ^= 0x01
    refused(wire(bytes(raw)), "crc", r"crc: computed 0x[0-9a-f]{4}, frame carries 0x[0-9a-f]{4}")


def test_other_versions_are_refused():
    refused(wire(repack(COMMAND, bytes={0: 2})), "version", "protocol version 2, expected 1")
    refused(wire(repack(COMMAND, bytes={0: 0})), "version", "protocol version 0")


@pytest.mark.parametrize(
    ("raw", "match"),
    [
        (b"\x01\x81\x04\x00", "4 bytes, shorter than a header and CRC"),
        (repack(COMMAND, bytes={1: 0x05}), "unknown frame type 0x05"),
        (repack(COMMAND, bytes={1: 0x80}), "unknown frame type 0x80"),
        (repack(COMMAND, bytes={2: 0}), "COMMAND frame: CommandFrame.car_id: 0 is out of range"),
        (repack(COMMAND, bytes={2: 255}), "CommandFrame.car_id: 255 is out of range 1..254"),
        (repack(SENSOR, bytes={2: 255}), "SensorFrame.car_id: 255"),
        (
            repack(COMMAND, payload=b"\x02\x00\xf4\x01"),
            "COMMAND frame: payload of 4 bytes, expected 6",
        ),
        (repack(COMMAND, payload=pack_frame(COMMAND)[5:-2] + b"\x00"), "payload of 7 bytes"),
        (repack(SENSOR, payload=b"\x64\x00\x00\x00\x00"), "sample count 0, expected 1..16"),
        (repack(SENSOR, payload=b"\x64\x00\x00\x00\x11" + bytes(2)), "sample count 17"),
        (repack(SENSOR, payload=b"\x64\x00\x00\x00\x02\x01\x00"), "payload of 7 bytes, expected 8"),
        (repack(SENSOR, payload=b"\x64\x00"), "SENSOR frame: payload of 2 bytes, expected 7"),
        (repack(SENSOR, payload=b"\x64\x00\x00\x00\x01\xff\x04"), "padding bits"),
        (repack(EStopFrame(1, 0, True), payload=b"\x02"), "engaged byte 2, expected 0 or 1"),
        (repack(StatusFrame(1, 0, 1, 0, 0, 0, 0), bytes={7: 7}), "watchdog_state: 7 is not one"),
    ],
)
def test_malformed_frames_are_refused(raw, match):
    refused(wire(raw), "malformed", match)


def test_oversize_is_refused():
    refused(b"\x01" * (MAX_ENCODED_FRAME_BYTES + 1), "oversize", "34 bytes, longer than any")


def test_bad_cobs_is_refused():
    refused(encode_frame(COMMAND)[:-3] + b"\x00", "cobs", "runs past the frame's end")
    refused(b"\x00", "cobs", "empty frame")


@given(st.binary(max_size=80))
def test_any_bytes_decode_to_a_frame_or_a_frame_error(data):
    try:
        frame = decode_frame(data)
    except FrameError as error:
        assert str(error).startswith(f"{error.kind}: ")
    else:
        assert decode_frame(encode_frame(frame)) == frame


# --------------------------------------------------------------------- corrupted frames


def test_no_single_bit_flip_of_an_encoded_frame_is_accepted():
    # Every bit of every byte of 500 frames on the wire, the delimiter excepted: a flip in a
    # data byte is a one-bit error after COBS (CRC-16 catches all of them); a flip in a code
    # byte moves the frame's zeros around, which COBS, the CRC or the length check refuses.
    tried = 0
    for frame in sample_frames(500):
        body = encode_frame(frame)[:-1]
        for index in range(len(body)):
            for bit in range(8):
                flipped = bytearray(body)
                flipped[index] ^= 1 << bit
                with pytest.raises(FrameError):
                    decode_frame(bytes(flipped))
                tried += 1
    assert tried > 500 * 15 * 8


@given(frames, st.data())
def test_bursts_of_up_to_16_bits_are_caught_by_the_crc(frame, data):
    # CRC-16 detects every error burst no longer than 16 bits, and every 1- to 3-bit error.
    raw = bytearray(pack_frame(frame))
    n_bits = len(raw) * 8
    length = data.draw(st.integers(1, 16))
    start = data.draw(st.integers(0, n_bits - length))
    pattern = data.draw(st.integers(0, 2 ** (length - 2) - 1)) if length > 2 else 0
    burst = (1 << (length - 1)) | (pattern << 1) | 1 if length > 1 else 1
    as_int = int.from_bytes(raw, "big") ^ (burst << (n_bits - start - length))
    with pytest.raises(FrameError, match="crc"):
        unpack_frame(as_int.to_bytes(len(raw), "big"))


@given(frames, st.data())
def test_every_truncation_is_refused(frame, data):
    body = encode_frame(frame)[:-1]
    cut = data.draw(st.integers(1, len(body) - 1))
    with pytest.raises(FrameError):
        decode_frame(body[:cut])
