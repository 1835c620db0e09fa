"""The test cable (tests/pty_relay.py) knows what the far end has not read yet: the radio tests
wait on it instead of sleeping before they compare byte counts."""

from __future__ import annotations

import os

import pytest
from pty_relay import PtyRelay
from zenoh_procs import wait_until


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
