"""Reading frames from a serial byte stream (radio_bridge.stream) and link statistics from
their sequence numbers (radio_bridge.link)."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from test_radio_protocol import frames, repack, sample_frames, wire

from radio_bridge import (
    MAX_ENCODED_FRAME_BYTES,
    CommandFrame,
    Direction,
    EStopFrame,
    FrameError,
    FrameReader,
    LinkMonitor,
    LinkStats,
    SensorFrame,
    StatusFrame,
    decode_frame,
    encode_frame,
)

ERROR_COUNTERS = ("bad_cobs", "bad_crc", "bad_version", "malformed", "oversize")


def is_a_frame(chunk: bytes) -> bool:
    try:
        decode_frame(chunk)
    except FrameError:
        return False
    return True


# A stream is a list of items, each ("good", frame, bytes) or (kind, None, bytes) for a bad
# chunk (its 0x00 included), or ("idle", None, zeros).
good_items = frames.map(lambda f: ("good", f, encode_frame(f)))
garbage_items = (
    st.binary(min_size=1, max_size=2 * MAX_ENCODED_FRAME_BYTES)
    .map(lambda b: b.replace(b"\x00", b"\x5a"))
    .filter(lambda b: not is_a_frame(b))  # a random chunk with a valid CRC: not garbage
    .map(lambda b: ("garbage", None, b + b"\x00"))
)


@st.composite
def truncated_items(draw):
    body = encode_frame(draw(frames))[:-1]
    cut = draw(st.integers(1, len(body) - 1))
    return ("truncated", None, body[:cut] + b"\x00")


@st.composite
def flipped_items(draw):
    body = bytearray(encode_frame(draw(frames))[:-1])
    index = draw(st.integers(0, len(body) - 1))
    bit = draw(st.integers(0, 7).filter(lambda b: body[index] != 1 << b))  # a 0x00 would split
    body[index] ^= 1 << bit
    return ("flipped", None, bytes(body) + b"\x00")


idle_items = st.integers(1, 3).map(lambda n: ("idle", None, b"\x00" * n))
items = st.one_of(good_items, garbage_items, truncated_items(), flipped_items(), idle_items)


def feed_in_pieces(reader: FrameReader, stream: bytes, cuts: list[int]) -> list:
    out = []
    bounds = [0, *sorted(c % (len(stream) + 1) for c in cuts), len(stream)]
    for start, end in zip(bounds, bounds[1:], strict=False):
        out += reader.feed(stream[start:end])
        assert reader.buffered <= reader.max_frame_bytes
    return out


def expected_resyncs(kinds: list[str]) -> int:
    """Runs of bad chunks not separated by a good frame (idle fill separates nothing)."""
    runs, in_sync = 0, True
    for kind in kinds:
        if kind == "good":
            in_sync = True
        elif kind != "idle" and in_sync:
            runs, in_sync = runs + 1, False
    return runs


@settings(max_examples=300)
@given(st.lists(items, max_size=25), st.lists(st.integers(0, 10_000), max_size=12))
def test_a_corrupted_stream_in_random_pieces_yields_exactly_the_valid_frames(stream_items, cuts):
    stream = b"".join(data for _, _, data in stream_items)
    reader = FrameReader()
    got = feed_in_pieces(reader, stream, cuts)

    assert got == [frame for kind, frame, _ in stream_items if kind == "good"]
    kinds = [kind for kind, _, _ in stream_items]
    bad = sum(kind not in ("good", "idle") for kind in kinds)
    assert reader.frames_good == len(got)
    assert sum(getattr(reader, name) for name in ERROR_COUNTERS) == reader.rejected == bad
    assert reader.resyncs == expected_resyncs(kinds)
    good_bytes = sum(len(data) for kind, _, data in stream_items if kind == "good")
    assert reader.bytes_fed == len(stream)
    assert reader.bytes_discarded == len(stream) - good_bytes
    assert reader.buffered == 0
    if bad:
        assert isinstance(reader.last_error, FrameError)


@given(st.lists(frames, min_size=1, max_size=10), st.data())
def test_byte_by_byte_and_all_at_once_agree(frame_list, data):
    stream = b"".join(encode_frame(f) for f in frame_list)
    cut = data.draw(st.integers(0, len(stream)))
    stream = stream[:cut] + b"\x33\x00\x00" + stream[cut:]  # one bad chunk somewhere
    whole, single = FrameReader(), FrameReader()
    assert whole.feed(stream) == [
        f for i in range(len(stream)) for f in single.feed(stream[i : i + 1])
    ]
    assert whole.counts() == single.counts()


def test_counters_per_kind():
    good = CommandFrame(3, 1, 1, 0.2, 0.3)
    bad_crc = bytearray(encode_frame(good))
    bad_crc[-2] ^= 0x04  # in the CRC's low byte
    stream = (
        b"\x05\x01\x02\x00"  # a code byte running past the end: cobs
        + bytes(bad_crc)
        + encode_frame(good)
        + b"\x05" * (MAX_ENCODED_FRAME_BYTES + 10)
        + b"\x00"  # oversize
        + b"\x00\x00"  # idle fill
        + b"\x02\x01\x01\x01\x01\x01\x01\x01\x00"  # 7 bytes with a bad CRC: crc
        + b"\x01\x02\x03\x00"  # 2 bytes: malformed
        + encode_frame(good)
    )
    reader = FrameReader()
    assert reader.feed(stream) == [good, good]
    assert reader.counts() == {
        "frames_good": 2,
        "bad_cobs": 1,
        "bad_crc": 2,
        "bad_version": 0,
        "malformed": 1,
        "oversize": 1,
        "resyncs": 2,
        "bytes_fed": len(stream),
        "bytes_discarded": len(stream) - 2 * len(encode_frame(good)),
    }
    assert "2 bytes, shorter than a header and CRC" in str(reader.last_error)


def test_version_and_malformed_are_counted():
    command = CommandFrame(3, 1, 1, 0.2, 0.3)
    reader = FrameReader()
    stream = wire(repack(command, bytes={0: 9})) + wire(repack(command, bytes={1: 0x44}))
    assert reader.feed(stream) == []
    assert (reader.bad_version, reader.malformed, reader.resyncs) == (1, 1, 1)
    assert "unknown frame type 0x44" in str(reader.last_error)


def test_oversize_never_grows_the_buffer():
    reader = FrameReader()
    for _ in range(1000):
        assert reader.feed(b"\x07" * 97) == []
        assert reader.buffered <= MAX_ENCODED_FRAME_BYTES
    assert reader.oversize == 1 and reader.resyncs == 1
    frame = StatusFrame(9, 4, 7400, 1, 10, 0, 3)
    assert reader.feed(b"\x00" + encode_frame(frame)) == [frame]  # back in step after the 0x00
    assert reader.bytes_discarded == 97_000 + 1


def test_reader_started_mid_frame_is_back_in_step_at_the_next_delimiter():
    frame_list = sample_frames(30)
    stream = b"".join(encode_frame(f) for f in frame_list)
    reader = FrameReader()
    assert reader.feed(stream[5:]) == frame_list[1:]
    assert (reader.rejected, reader.resyncs) == (1, 1)


def test_a_flipped_delimiter_loses_the_two_frames_it_joins_and_nothing_else():
    frame_list = sample_frames(12)
    encoded = [bytearray(encode_frame(f)) for f in frame_list]
    encoded[4][-1] ^= 0x10  # frames 4 and 5 become one chunk
    reader = FrameReader()
    assert reader.feed(b"".join(encoded)) == frame_list[:4] + frame_list[6:]
    assert (reader.rejected, reader.resyncs) == (1, 1)


def test_a_bit_flipped_to_zero_splits_a_frame_into_two_rejected_chunks():
    frame = SensorFrame(2, 0, 0, (700, 701))
    body = bytearray(encode_frame(frame))
    index = next(i for i in range(1, len(body) - 1) if body[i] & (body[i] - 1) == 0)
    body[index] = 0  # a byte with one bit set loses it
    reader = FrameReader()
    assert reader.feed(bytes(body) + encode_frame(frame)) == [frame]
    assert (reader.rejected, reader.resyncs) == (2, 1)


def test_feed_takes_bytes_only():
    reader = FrameReader()
    with pytest.raises(TypeError, match="takes bytes, got str"):
        reader.feed("\x01\x00")
    assert reader.feed(bytearray(encode_frame(EStopFrame(255, 0, True)))) != []
    assert reader.feed(memoryview(b"")) == []


@pytest.mark.parametrize(("size", "match"), [(0, "at least 1"), (2.5, "an integer")])
def test_reader_bound_is_checked(size, match):
    with pytest.raises(ValueError, match=f"max_frame_bytes: expected {match}"):
        FrameReader(max_frame_bytes=size)


# ------------------------------------------------------------------------------ link stats


def test_seq_gaps_count_missed_frames_across_the_wrap():
    stats = LinkStats()
    assert [stats.observe_seq(s) for s in (65533, 65534, 0, 3, 3, 4)] == [0, 0, 1, 2, 0, 0]
    assert (stats.received, stats.missed, stats.duplicates, stats.restarts) == (5, 3, 1, 0)
    assert stats.last_seq == 4
    assert stats.loss_fraction == pytest.approx(3 / 8)


def test_a_jump_back_is_a_restart_not_a_loss():
    stats = LinkStats()
    for seq in (1000, 1001, 0, 1, 2):
        stats.observe_seq(seq)
    assert (stats.received, stats.missed, stats.restarts) == (5, 0, 1)
    assert LinkStats().loss_fraction == 0.0


@given(st.integers(0, 2**16 - 1), st.integers(1, 2**15 - 1))
def test_any_forward_step_loses_step_minus_one(first, step):
    stats = LinkStats()
    stats.observe_seq(first)
    assert stats.observe_seq((first + step) % 2**16) == step - 1
    assert stats.missed == step - 1 and stats.restarts == 0


def test_sample_counter_gaps_count_lost_samples():
    stats = LinkStats()
    sensor = [
        SensorFrame(1, 0, 2**32 - 2, (1, 2)),
        SensorFrame(1, 1, 0, (3,)),
        SensorFrame(1, 1, 0, (3,)),  # a duplicate: not counted twice
        SensorFrame(1, 3, 4, (4, 5)),  # frame 2 lost, with samples 1..3
    ]
    assert [stats.observe(f) for f in sensor] == [0, 0, 0, 1]
    assert (stats.samples_received, stats.samples_missed) == (5, 3)


def test_monitor_keeps_stats_per_car_for_one_direction():
    monitor = LinkMonitor(Direction.UPLINK)
    for seq in (0, 1, 5):
        monitor.observe(StatusFrame(7, seq, 7400, 1, 0, 0, 0))
    monitor.observe(SensorFrame(3, 10, 0, (1,)))
    assert monitor.observe(CommandFrame(7, 2, 0, 0.0, 0.0)) is None
    assert monitor.wrong_direction == 1
    assert monitor.car_ids() == (3, 7)
    assert (monitor[7].received, monitor[7].missed) == (3, 3)
    assert 3 in monitor and 4 not in monitor
    with pytest.raises(KeyError):
        monitor[4]
    with pytest.raises(ValueError, match="direction: expected a Direction"):
        LinkMonitor("uplink")
