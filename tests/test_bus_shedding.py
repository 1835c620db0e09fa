"""The bus's bounded queues shed the oldest, counted (`tidemark.bus`; docs/processes.md,
"Threads and queues"), on real Zenoh sessions through a real router.

A receiving bus subscribes before it has a handler, so what arrives waits in its queues; a
second session in this process floods one non-essential and one essential key, paced so that
the transport itself drops nothing (every put is seen to arrive before the next batch). Then
the handler is registered and takes what the queues kept.
"""

from __future__ import annotations

import threading
from collections.abc import Iterator

import pytest
from zenoh_procs import endpoint, free_loopback_port, wait_until

from tidemark.arrival import Arrival
from tidemark.bus import ESSENTIAL_QUEUE_BOUND, QUEUE_BOUND, FleetBus
from tidemark.zenoh_config import client_config

pytestmark = [pytest.mark.timeout(60)]

TELEMETRY = "test/car/1/telemetry"
COMMANDS = "test/car/1/cmd"
BATCH = 25


@pytest.fixture
def buses(processes) -> Iterator[tuple[FleetBus, FleetBus]]:
    port = free_loopback_port()
    processes.router(port)
    receiver = FleetBus.open(client_config(connect=endpoint(port)))
    sender = FleetBus.open(client_config(connect=endpoint(port)))
    try:
        receiver.subscribe(TELEMETRY, "telemetry")
        receiver.subscribe(COMMANDS, "cmd", essential=True)
        # A put before the router knows of the subscriptions would go nowhere: wait for both.
        for key in (TELEMETRY, COMMANDS):
            probe = sender.session.declare_publisher(key)
            wait_until(lambda p=probe: p.matching_status.matching, 10.0, message=f"{key} matched")
            probe.undeclare()
        yield receiver, sender
    finally:
        sender.close()
        receiver.close()


def flood(receiver: FleetBus, sender: FleetBus, key: str, n: int) -> None:
    """`n` payloads b"0", b"1", … on `key`, in batches each seen to arrive before the next."""
    before = receiver.health.arrived
    for start in range(0, n, BATCH):
        sent = min(start + BATCH, n)
        for i in range(start, sent):
            sender.session.put(key, str(i).encode())
        wait_until(
            lambda sent=sent: receiver.health.arrived - before >= sent,
            10.0,
            message=f"{sent} payloads on {key} arriving",
        )


def test_a_full_queue_sheds_its_oldest_counted_and_the_essential_go_first(buses):
    receiver, sender = buses
    telemetry_n, command_n = 3 * QUEUE_BOUND, ESSENTIAL_QUEUE_BOUND + 40
    flood(receiver, sender, TELEMETRY, telemetry_n)
    flood(receiver, sender, COMMANDS, command_n)
    health = receiver.health
    assert health.arrived == telemetry_n + command_n
    assert health.shed_by_kind["telemetry"] == telemetry_n - QUEUE_BOUND
    assert health.shed_by_kind["cmd"] == command_n - ESSENTIAL_QUEUE_BOUND
    assert receiver.queued() == QUEUE_BOUND + ESSENTIAL_QUEUE_BOUND

    taken: list[Arrival] = []
    done = threading.Event()

    def handler(arrival: Arrival) -> None:
        taken.append(arrival)
        if len(taken) == QUEUE_BOUND + ESSENTIAL_QUEUE_BOUND:
            done.set()

    receiver.dispatch_to(handler)
    assert done.wait(10.0), f"{len(taken)} arrivals handed over"
    # The newest of each key, in the order they came; every essential one before the others.
    kinds = [a.kind for a in taken]
    assert kinds == ["cmd"] * ESSENTIAL_QUEUE_BOUND + ["telemetry"] * QUEUE_BOUND
    numbers = {k: [int(a.payload) for a in taken if a.kind == k] for k in ("cmd", "telemetry")}
    assert numbers["cmd"] == list(range(command_n - ESSENTIAL_QUEUE_BOUND, command_n))
    assert numbers["telemetry"] == list(range(telemetry_n - QUEUE_BOUND, telemetry_n))
    assert health.received + health.shed == health.arrived
    counts = health.as_dict()
    assert counts["messages_shed"] == health.shed > 0
