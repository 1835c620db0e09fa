"""The test cable (tests/pty_relay.py) knows what the far end has not read yet: the radio tests
wait on it instead of sleeping before they compare byte counts."""

from __future__ import annotations

import os
import select
import time

import pytest
from pty_relay import LINE_BUFFER, PtyRelay
from zenoh_procs import wait_until

pytestmark = pytest.mark.realtime  # the line is paced on the wall clock, its reader a thread


def test_bytes_toward_an_end_count_until_its_process_reads_them(tmp_path):
    relay = PtyRelay(tmp_path)
    cars = os.open(relay.path("cars"), os.O_RDWR | os.O_NOCTTY)
    bridge = os.open(relay.path("bridge"), os.O_RDWR | os.O_NOCTTY)
    try:
        os.write(cars, b"abc\x00def")
        # the kernel hands a pty's bytes to its other side a moment later
        wait_until(lambda: relay.unread_toward("bridge") == 7, 2.0, message="7 bytes queued")
        relay.start()
        with pytest.raises(AssertionError, match="7 bytes toward bridge left unread"):
            relay.wait_until_read("bridge", timeout_s=0.3)  # relayed, not read
        assert os.read(bridge, 100) == b"abc\x00def"
        relay.wait_until_read("bridge", timeout_s=1.0)
        assert relay.unread_toward("bridge") == 0 and relay.up.bytes_relayed == 7
    finally:
        os.close(cars)
        os.close(bridge)
        relay.close()


def _read_for(fd: int, want: int, timeout_s: float) -> bytes:
    got = bytearray()
    deadline = time.monotonic() + timeout_s
    while len(got) < want and time.monotonic() < deadline:
        ready, _, _ = select.select([fd], [], [], 0.05)
        if ready:
            got += os.read(fd, 4096)
    return bytes(got)


def test_a_paced_line_is_no_faster_than_its_baud_and_drops_what_its_buffer_cannot_hold(
    tmp_path,
):
    """At 9600 baud (960 bytes a second) 1,920 bytes take 2 s at least (a bound from below:
    a busy host only slows the line); 8,000 bytes at once overflow its buffer."""
    relay = PtyRelay(tmp_path, baud=9600).start()
    cars = os.open(relay.path("cars"), os.O_RDWR | os.O_NOCTTY)
    bridge = os.open(relay.path("bridge"), os.O_RDWR | os.O_NOCTTY)
    try:
        started = time.monotonic()
        os.write(cars, bytes(range(256)) * 7 + bytes(128))
        got = _read_for(bridge, 1920, timeout_s=20.0)
        assert len(got) == 1920 and got[:256] == bytes(range(256))
        assert time.monotonic() - started >= 1.9
        assert relay.up.bytes_dropped == 0
        written = 0
        while written < 8000:
            written += os.write(cars, bytes(8000 - written))
        wait_until(lambda: relay.up.bytes_dropped > 0, 5.0, message="the buffer overflowed")
        assert relay.up.bytes_dropped <= 8000 - LINE_BUFFER
    finally:
        os.close(cars)
        os.close(bridge)
        relay.close()
