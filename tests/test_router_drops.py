"""The router counts the puts its rate caps drop (deploy/router_drops.py, issue 15): a real
router process, real client sessions on loopback, its log read back."""

from __future__ import annotations

import json
import threading

import pytest
import zenoh
from zenoh_procs import (
    LISTENING,
    endpoint,
    free_loopback_port,
    router_command,
    start_process,
    stop_process,
    wait_until,
)

from deploy.router_drops import DROP_TARGET, DropCounter, log_filter
from tidemark.zenoh_config import client_config

pytestmark = pytest.mark.timeout(60)

CAPPED = "tidemark/test/car/1/sensor"
FREE = "tidemark/test/car/1/telemetry"
CAP_HZ = 20.0
PUTS = 600


def test_a_drop_is_counted_by_its_key_across_chunks_and_colours():
    line = (
        b"\x1b[2m2026-12-24T13:37:47.98Z\x1b[0m \x1b[35mTRACE\x1b[0m rx-0 \x1b[2m"
        + DROP_TARGET.encode()
        + b"\x1b[0m\x1b[2m:\x1b[0m Message dropped by the downsampling interceptor: "
        b"Push(tidemark/f/car/1/sensor) from:south:0:client/542dbff5:2\n"
    )
    other = b"... Message dropped by the downsampling interceptor: Push(tidemark/f/car/2/peer) x"
    text = line * 3 + b"\x1b[34mDEBUG\x1b[0m New downsampler rule enabled\n" + other
    counter = DropCounter()
    for start in range(0, len(text), 7):  # lines split anywhere between two reads
        counter.feed(text[start : start + 7])
    assert dict(counter.by_key) == {"tidemark/f/car/1/sensor": 3}
    counter.finish()  # the last line had no newline
    assert dict(counter.by_key) == {"tidemark/f/car/1/sensor": 3, "tidemark/f/car/2/peer": 1}
    assert counter.total == 4


def test_the_drops_target_is_added_to_the_users_log_filter():
    assert log_filter(None) == f"{DROP_TARGET}=trace"
    assert log_filter("zenoh=info") == f"zenoh=info,{DROP_TARGET}=trace"


@pytest.mark.process
def test_every_put_is_either_delivered_or_counted_by_the_router(tmp_path):
    """A publisher puts `PUTS` payloads as fast as it can (congestion control BLOCK: none is
    lost on the way) on a capped key and on a free one. The subscriber gets every put on the
    free key; on the capped one, what it got and what the router's report counts as dropped
    add up to every put."""
    port = free_loopback_port()
    report = tmp_path / "router.json"
    router = start_process(
        [*router_command(port), "--rate-limit", f"{CAPPED}={CAP_HZ:g}", "--report", str(report)]
    )
    try:
        router.wait_for_line(LISTENING, 15.0)
        got = {CAPPED: 0, FREE: 0}
        lock = threading.Lock()

        def count(sample: zenoh.Sample) -> None:
            with lock:
                got[str(sample.key_expr)] += 1

        with (
            zenoh.open(client_config(connect=endpoint(port))) as reader,
            zenoh.open(client_config(connect=endpoint(port))) as writer,
        ):
            subscribers = [reader.declare_subscriber(k, count) for k in (CAPPED, FREE)]
            publishers = [
                writer.declare_publisher(k, congestion_control=zenoh.CongestionControl.BLOCK)
                for k in (CAPPED, FREE)
            ]
            wait_until(lambda: all(p.matching_status.matching for p in publishers), 10.0)
            for i in range(PUTS):
                for publisher in publishers:
                    publisher.put(str(i))
            wait_until(lambda: got[FREE] == PUTS, 10.0, message=f"free key: {got}")
            del subscribers
        assert stop_process(router) == 0
        health = json.loads(report.read_text())["health"]
    finally:
        stop_process(router)
    assert health["capped_by_key"] == {CAPPED: PUTS - got[CAPPED]}
    assert health["messages_capped"] == PUTS - got[CAPPED]
    assert got[CAPPED] < PUTS / 4  # the cap held most of them back
    assert "Message dropped by the downsampling interceptor" in router.output  # log kept


@pytest.mark.process
def test_a_router_without_caps_reports_none(tmp_path):
    port = free_loopback_port()
    report = tmp_path / "router.json"
    router = start_process([*router_command(port), "--report", str(report)])
    try:
        router.wait_for_line(LISTENING, 15.0)
        assert stop_process(router) == 0
    finally:
        stop_process(router)
    written = json.loads(report.read_text())
    assert written["role"] == "router" and written["exit_code"] == 0
    assert written["health"] == {"messages_capped": 0, "capped_by_key": {}}
