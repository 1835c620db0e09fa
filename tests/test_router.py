"""`tidemark router` and the shared Zenoh configs, with real processes and real sessions.

Everything runs on 127.0.0.1 and free ports. Routers and the "car" clients are subprocesses
(started, never forked, after `zenoh.open`); the test process opens client sessions of its own.
The `processes` fixture ends every process a test started — SIGTERM, then SIGKILL to its process
group — and fails the test if any of their PIDs is still alive afterwards.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time

import pytest
import zenoh
from zenoh_procs import (
    LISTENING,
    Processes,
    endpoint,
    free_loopback_port,
    router_command,
    start_process,
    wait_until,
)

from tidemark.zenoh_config import (
    ZenohConfigError,
    client_config,
    config_endpoints,
    default_config_path,
    router_config,
)

pytestmark = pytest.mark.timeout(60)

KEY = "tidemark/test/car/7/cmd"
ALIVE = "tidemark/test/alive/**"
TOKEN_KEY = "tidemark/test/alive/car/7"

# A client started with the packaged client config: it prints "opening", blocks in zenoh.open until
# it reaches the router, then prints every payload it receives on the key.
SUBSCRIBER_SCRIPT = """
import sys, time
import zenoh
from tidemark.zenoh_config import client_config
connect, key = sys.argv[1:3]
started = time.monotonic()
print("opening", flush=True)
with zenoh.open(client_config(connect=connect)) as session:
    print(f"connected after {time.monotonic() - started:.3f} s", flush=True)
    subscriber = session.declare_subscriber(key)
    print("subscribed", flush=True)
    while True:
        print("received " + subscriber.recv().payload.to_string(), flush=True)
"""

# A "car": declares its liveliness token and then does nothing until it is ended.
TOKEN_SCRIPT = """
import sys, threading
import zenoh
from tidemark.zenoh_config import client_config
connect, key = sys.argv[1:3]
with zenoh.open(client_config(connect=connect)) as session:
    token = session.liveliness().declare_token(key)
    print("token declared", flush=True)
    threading.Event().wait()
"""


class Inbox:
    """A Zenoh callback keeping (arrival time, kind, key, payload, timestamp) of each sample."""

    def __init__(self) -> None:
        self._items: list[tuple[float, zenoh.SampleKind, str, bytes, object]] = []
        self._lock = threading.Lock()

    def __call__(self, sample: zenoh.Sample) -> None:
        item = (
            time.monotonic(),
            sample.kind,
            str(sample.key_expr),
            sample.payload.to_bytes(),
            sample.timestamp,
        )
        with self._lock:
            self._items.append(item)

    def items(self, kind: zenoh.SampleKind | None = None) -> list:
        with self._lock:
            return [item for item in self._items if kind is None or item[1] == kind]


def open_client(port: int) -> zenoh.Session:
    return zenoh.open(client_config(connect=endpoint(port)))


def alive_tokens(session: zenoh.Session) -> list[str]:
    """The liveliness tokens under `ALIVE` the router knows of now."""
    replies = session.liveliness().get(ALIVE, timeout=2.0)
    return sorted(str(reply.ok.key_expr) for reply in replies if reply.ok is not None)


# ------------------------------------------------------------------------- through a router


def test_a_put_reaches_a_subscriber_through_the_router(processes: Processes) -> None:
    port = free_loopback_port()
    started = time.monotonic()
    processes.router(port)
    print(f"router up in {time.monotonic() - started:.3f} s")

    inbox = Inbox()
    with open_client(port) as receiver, open_client(port) as sender:
        assert receiver.info.routers_zid() and sender.info.routers_zid()
        subscriber = receiver.declare_subscriber(KEY, inbox)
        # The subscription reaches the router, then the sender, asynchronously: a put made
        # before that is routed nowhere (it happened here). Wait for the match, then put once.
        publisher = sender.declare_publisher(KEY)
        wait_until(lambda: publisher.matching_status.matching, 5.0, message="a matching subscriber")
        publisher.put(b"hello car 7")
        wait_until(inbox.items, 5.0, message="the sample to arrive")
        publisher.undeclare()
        subscriber.undeclare()

    [(_, kind, key, payload, timestamp)] = inbox.items()
    assert (kind, key, payload) == (zenoh.SampleKind.PUT, KEY, b"hello car 7")
    assert timestamp is not None  # router.json5 turns timestamping on


def test_a_client_started_before_the_router_waits_for_it(processes: Processes) -> None:
    port = free_loopback_port()
    client = processes.python(SUBSCRIBER_SCRIPT, endpoint(port), KEY)
    client.wait_for_line("opening", 10.0)
    # With connect/timeout_ms 0 (the Zenoh client default) zenoh.open fails within ~2 ms.
    with pytest.raises(subprocess.TimeoutExpired):
        client.wait(timeout=0.5)
    assert not any(line.startswith("connected") for line in client.lines), client.output

    router_started = time.monotonic()
    processes.router(port)
    router_up = time.monotonic()
    client.wait_for_line("subscribed", 10.0)
    print(
        f"router listening {router_up - router_started:.3f} s after its start; early client "
        f"subscribed {time.monotonic() - router_started:.3f} s after it"
    )

    with open_client(port) as sender:
        publisher = sender.declare_publisher(KEY)
        wait_until(
            lambda: publisher.matching_status.matching, 5.0, message="the early client's subscriber"
        )
        publisher.put(b"after the router")
        client.wait_for_line("received after the router", 5.0)
        publisher.undeclare()
    print(f"first delivery {time.monotonic() - router_up:.3f} s after the router listened")


def test_a_client_survives_a_router_restart(processes: Processes) -> None:
    port = free_loopback_port()
    first = processes.router(port)
    client = processes.python(SUBSCRIBER_SCRIPT, endpoint(port), KEY)
    client.wait_for_line("subscribed", 10.0)

    killed_at = time.monotonic()
    first.send_signal(signal.SIGKILL)
    assert first.wait(timeout=5.0) == -signal.SIGKILL
    processes.router(port)
    restarted = time.monotonic()

    with open_client(port) as sender:
        publisher = sender.declare_publisher(KEY)
        # Matching again means the client reconnected and declared its subscription anew.
        wait_until(
            lambda: publisher.matching_status.matching, 10.0, message="the re-declared subscriber"
        )
        publisher.put(b"after the restart")
        client.wait_for_line("received after the restart", 5.0)
        publisher.undeclare()
    print(
        f"router back {restarted - killed_at:.3f} s after the kill; delivery again "
        f"{time.monotonic() - restarted:.3f} s after that"
    )
    assert client.poll() is None, client.output


# ------------------------------------------------------------------------------- liveliness


@pytest.mark.parametrize("how", ["killed", "frozen"])
def test_a_lost_clients_liveliness_token_disappears(processes: Processes, how: str) -> None:
    port = free_loopback_port()
    processes.router(port)
    with open_client(port) as session:
        events = Inbox()
        watcher = session.liveliness().declare_subscriber(ALIVE, events, history=True)
        car = processes.python(TOKEN_SCRIPT, endpoint(port), TOKEN_KEY)
        car.wait_for_line("token declared", 10.0)
        wait_until(lambda: events.items(zenoh.SampleKind.PUT), 5.0, message="the token")
        # The subscriber's PUT can come before the router answers liveliness queries with the
        # token (seen once on a loaded 2-core machine), so the query is asked again until it does.
        wait_until(
            lambda: alive_tokens(session) == [TOKEN_KEY], 5.0, message="the token in a query"
        )

        if how == "killed":  # the TCP link closes at once
            os.kill(car.pid, signal.SIGKILL)
            limit_s = 1.0
        else:  # the link stays open; the router drops it after the 1 s lease of client.json5
            os.kill(car.pid, signal.SIGSTOP)
            limit_s = 3.0
        lost_at = time.monotonic()
        [(gone_at, _, key, _, _)] = wait_until(
            lambda: events.items(zenoh.SampleKind.DELETE), limit_s, message="the token's deletion"
        )
        print(f"{how} car's token gone after {gone_at - lost_at:.3f} s")
        assert key == TOKEN_KEY
        assert gone_at - lost_at < limit_s
        wait_until(lambda: alive_tokens(session) == [], 5.0, message="no token in a query")
        watcher.undeclare()

    if how == "killed":
        assert car.wait(timeout=5.0) == -signal.SIGKILL


# --------------------------------------------------------------------------------- stopping


@pytest.mark.parametrize("stop", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_the_router_exits_0_on(stop: signal.Signals, processes: Processes) -> None:
    port = free_loopback_port()
    router = processes.router(port)
    with open_client(port) as session:  # a connected client while the router stops
        wait_until(session.info.routers_zid, 5.0, message="a connection to the router")
        router.send_signal(stop)
        assert router.wait(timeout=5.0) == 0, router.output


def test_a_second_router_on_a_taken_port_exits_1(processes: Processes) -> None:
    port = free_loopback_port()
    processes.router(port)
    second = processes.add(start_process(router_command(port)))
    assert second.wait(timeout=10.0) == 1, second.output
    second.close_output()
    assert second.output.startswith("tidemark: cannot start the router"), second.output
    assert LISTENING not in second.output


def test_the_router_refuses_a_non_loopback_listen_endpoint(processes: Processes) -> None:
    command = [sys.executable, "-m", "deploy.cli", "router", "--listen", "tcp/0.0.0.0:7447"]
    router = processes.add(start_process(command))
    assert router.wait(timeout=10.0) == 2, router.output
    router.close_output()
    assert router.lines == [
        "tidemark: --listen: endpoint 'tcp/0.0.0.0:7447' is not a loopback address; tidemark "
        "stays on 127.0.0.1 unless allowed explicitly (allow_non_loopback=True, "
        "--allow-non-loopback)"
    ]


# ------------------------------------------------------------------------------------ configs

NOT_LOOPBACK = [
    "tcp/0.0.0.0:7447",
    "tcp/[::]:7447",
    "tcp/192.168.1.20:7447",
    "udp/10.0.0.1:7447",
    "tcp/router.example.com:7447",
]


@pytest.mark.parametrize("address", NOT_LOOPBACK)
def test_a_non_loopback_endpoint_is_refused(address: str) -> None:
    with pytest.raises(ValueError, match="is not a loopback address"):
        client_config(connect=address)
    with pytest.raises(ValueError, match="is not a loopback address"):
        router_config(listen=[endpoint(7447), address])


@pytest.mark.parametrize("address", ["tcp/127.0.0.1:7450", "tcp/127.0.0.2:7450", "tcp/[::1]:7450"])
def test_loopback_endpoints_override_the_files(address: str) -> None:
    assert config_endpoints(client_config(connect=address), "connect") == [address]
    assert config_endpoints(router_config(listen=address), "listen") == [address]


def test_non_loopback_is_accepted_only_when_allowed() -> None:
    config = client_config(connect="tcp/192.168.1.20:7447", allow_non_loopback=True)
    assert config_endpoints(config, "connect") == ["tcp/192.168.1.20:7447"]


def test_the_packaged_configs_are_safe_by_default() -> None:
    for mode, config in (("router", router_config()), ("client", client_config())):
        assert default_config_path(mode).is_file()
        assert config.get_json("mode") == f'"{mode}"'
        assert config.get_json("scouting/multicast/enabled") == "false"
        assert config.get_json("transport/link/tx/lease") == "1000"
    assert config_endpoints(router_config(), "listen") == ["tcp/127.0.0.1:7447"]
    assert config_endpoints(client_config(), "connect") == ["tcp/127.0.0.1:7447"]
    assert config_endpoints(client_config(), "listen") == []


def test_a_config_file_is_checked_too(tmp_path) -> None:
    wide = tmp_path / "wide.json5"
    wide.write_text(
        '{mode: "router", listen: {endpoints: ["tcp/[::]:7447"]},'
        " scouting: {multicast: {enabled: false}}}"
    )
    with pytest.raises(ZenohConfigError, match=r"wide\.json5: listen/endpoints: .*\[::\]"):
        router_config(wide)
    chatty = tmp_path / "chatty.json5"
    chatty.write_text('{mode: "client", connect: {endpoints: ["tcp/127.0.0.1:7447"]}}')
    with pytest.raises(ZenohConfigError, match=r"chatty\.json5: scouting/multicast/enabled"):
        client_config(chatty)
    with pytest.raises(ZenohConfigError, match="mode is 'client', expected 'router'"):
        router_config(chatty)
    with pytest.raises(ZenohConfigError, match="cannot load the Zenoh config"):
        client_config(tmp_path / "missing.json5")
    with pytest.raises(ZenohConfigError, match="expected <protocol>/<address>"):
        client_config(connect="127.0.0.1:7447")
