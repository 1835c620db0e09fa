"""The bare Zenoh chain of a lockstep tick, with no tidemark work: how fast the bus alone can go.

A lockstep tick is a chain: the world puts one message per car, each car's agent answers with
one message, and the world waits for every answer before the next tick. This benchmark runs that
shape with nothing else in it — a "world" process putting 40 bytes on ``s/<i>``, N "agent"
processes each answering every message on ``c/<i>`` at once, nothing decoded — through a router
process, as the fleet's parts go (`tidemark/zenoh/client.json5`'s transport: low latency, no QoS).
What the fleet's tick costs beyond this is tidemark's own work at the ends of the hops.

`python -m benchmarks.bare_chain ROLE PORT N [I]` is one process of the chain (``router``,
``agent`` with its index ``I``, ``world``); `ticks_per_s(n_cars)` starts the whole chain and
returns the world's ticks per second, the median of its rounds.
"""

from __future__ import annotations

import json
import statistics
import subprocess
import sys
import threading
import time

import zenoh

from tidemark.loopback import free_loopback_port

PAYLOAD = b"x" * 40
"""About a SensorSamples message's size [bytes]."""
ROUND_S = 3.0
"""Each measured round [s wall]."""
ROUNDS = 3
ANSWER_TIMEOUT_S = 1.0
"""A tick whose answers do not all come within this [s wall] counts as lost."""
READY_TIMEOUT_S = 20.0
"""Longest wait for every agent to answer a first probe [s wall]."""
RUN_TIMEOUT_S = 60.0


def chain_config(role: str, port: int) -> zenoh.Config:
    """The router's config for ``router``, a client's for the others: loopback, no scouting."""
    config = zenoh.Config()
    endpoint = json.dumps([f"tcp/127.0.0.1:{port}"])
    config.insert_json5("scouting/multicast/enabled", "false")
    config.insert_json5("scouting/gossip/enabled", "false")
    config.insert_json5("transport/unicast/lowlatency", "true")
    config.insert_json5("transport/unicast/qos/enabled", "false")
    if role == "router":
        config.insert_json5("mode", '"router"')
        config.insert_json5("listen/endpoints", endpoint)
    else:
        config.insert_json5("mode", '"client"')
        config.insert_json5("connect/endpoints", endpoint)
        config.insert_json5("connect/timeout_ms", "10000")
        config.insert_json5("connect/exit_on_failure", "true")
    return config


def serve_agent(session: zenoh.Session, index: int) -> zenoh.Subscriber:
    """Answer every message on ``s/<index>`` with one on ``c/<index>`` while the subscriber
    it returns lives."""
    answer = session.declare_publisher(f"c/{index}")
    return session.declare_subscriber(f"s/{index}", lambda sample: answer.put(sample.payload))


class World:
    """The chain's world: a tick puts one message per car and waits for every answer."""

    def __init__(self, session: zenoh.Session, n_cars: int):
        self.n_cars = n_cars
        self.out = [session.declare_publisher(f"s/{i}") for i in range(n_cars)]
        self.answered = threading.Condition()
        self.answers = 0
        self._subscriber = session.declare_subscriber("c/*", self._on_answer)

    def _on_answer(self, _sample) -> None:
        with self.answered:
            self.answers += 1
            self.answered.notify()

    def tick(self) -> bool:
        """One tick; whether every answer came within `ANSWER_TIMEOUT_S`."""
        with self.answered:
            self.answers = 0
        for publisher in self.out:
            publisher.put(PAYLOAD)
        with self.answered:
            return self.answered.wait_for(
                lambda: self.answers >= self.n_cars, timeout=ANSWER_TIMEOUT_S
            )

    def wait_ready(self) -> None:
        deadline = time.monotonic() + READY_TIMEOUT_S
        while not self.tick():
            if time.monotonic() > deadline:
                raise TimeoutError(f"not every one of {self.n_cars} agents answered")

    def rounds(self) -> list[float]:
        """Ticks per second in each of `ROUNDS` rounds of `ROUND_S`."""
        rates = []
        for _ in range(ROUNDS):
            ticks = 0
            start = time.perf_counter()
            while time.perf_counter() - start < ROUND_S:
                ticks += self.tick()
            rates.append(ticks / (time.perf_counter() - start))
        return rates


def ticks_per_s(n_cars: int) -> float:
    """Start a router, `n_cars` agents and a world as processes; the world's ticks per second
    (median of its rounds). Every process is ended by its PID."""
    port = free_loopback_port()
    command = [sys.executable, "-m", "benchmarks.bare_chain"]
    started: list[subprocess.Popen] = []
    try:
        # The clients wait for the router (connect/timeout_ms), so nothing waits here.
        started.append(subprocess.Popen([*command, "router", str(port), str(n_cars)]))
        for i in range(n_cars):
            started.append(subprocess.Popen([*command, "agent", str(port), str(n_cars), str(i)]))
        world = subprocess.run(
            [*command, "world", str(port), str(n_cars)],
            capture_output=True,
            text=True,
            timeout=RUN_TIMEOUT_S,
            check=True,
        )
        return statistics.median(json.loads(world.stdout)["ticks_per_s"])
    finally:
        for proc in started:
            proc.terminate()
        for proc in started:
            try:
                proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=5)


def main(argv: list[str]) -> int:
    role, port, n_cars = argv[0], int(argv[1]), int(argv[2])
    with zenoh.open(chain_config(role, port)) as session:
        if role == "world":
            world = World(session, n_cars)
            world.wait_ready()
            print(json.dumps({"ticks_per_s": world.rounds()}))
        else:
            _answering = serve_agent(session, int(argv[3])) if role == "agent" else None
            time.sleep(RUN_TIMEOUT_S)  # until ticks_per_s ends it by its PID
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
