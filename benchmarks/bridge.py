"""The radio bridge as a process: frames decoded and published per second, and the latency it
adds from a frame's last byte into its serial port to its `SensorSamples` out of Zenoh.

Setup (not timed): a Zenoh router and ``tidemark bridge`` (the default scenario's three cars,
``--no-poses``) as subprocesses, the bridge on the slave of a pty whose master this process
writes; then this process opens its Zenoh session (after every subprocess is started: never a
fork after ``zenoh.open``) and subscribes to the cars' ``sensor`` keys.

- **Latency**: SENSOR frames of 2 samples, round robin over the three cars, one every
  1/300 s (ten cars' worth of uplink); for each, the time from just before ``os.write`` on the
  master to the subscriber's callback in this process, which includes the pty, the bridge's
  wake-up, read, decode, `SensorSamples` validation and encoding, its put, and the hop through
  the router. p50 and p99 per repeat of 1,000 frames.
- **Throughput**: 20,000 such frames written as fast as the pty takes them; frames published
  per second, from the first write to the last message received (every one must arrive; the
  bridge's report must show no frame rejected).

A serial line at 115,200 baud carries at most 720 SENSOR frames per second (16 bytes each), so
the bridge should keep up with many times that. Floors: ≥ 5,000 frames/s; p99 ≤ 5 ms (a
quarter of a sample period).
"""

from __future__ import annotations

import json
import os
import pty
import signal
import statistics
import subprocess
import sys
import tempfile
import threading
import time
import tty
from contextlib import suppress
from pathlib import Path

import zenoh

from benchmarks.common import DEFAULT_SCENARIO, Row, table
from radio_bridge import SensorFrame, encode_frame
from schemas import SensorSamples, codec, keys
from tidemark.loopback import free_loopback_port
from tidemark.zenoh_config import client_config

FLEET = "bench"
CARS = (1, 2, 3)
SAMPLE_PERIOD_S = 0.02  # the default scenario's 50 Hz
LATENCY_FRAMES = 1000
LATENCY_RATE_HZ = 300.0
THROUGHPUT_FRAMES = 20_000
FLOOR_THROUGHPUT = 5000.0
FLOOR_P99_MS = 5.0
START_TIMEOUT_S = 30.0


def _start(args: list[str], log: Path) -> subprocess.Popen:
    with open(log, "w") as out:
        return subprocess.Popen(
            [sys.executable, "-m", "deploy.cli", *args],
            stdin=subprocess.DEVNULL,
            stdout=out,
            stderr=subprocess.STDOUT,
            start_new_session=True,
            env={**os.environ, "PYTHONUNBUFFERED": "1"},
        )


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
        with suppress(subprocess.TimeoutExpired):
            proc.wait(timeout=5)
    with suppress(ProcessLookupError, PermissionError):
        os.killpg(proc.pid, signal.SIGKILL)
    with suppress(subprocess.TimeoutExpired):
        proc.wait(timeout=5)


def _wait_for(predicate, what: str, timeout_s: float = START_TIMEOUT_S) -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            raise RuntimeError(f"benchmarks.bridge: {what} not within {timeout_s:g} s")
        time.sleep(0.02)


class Inbox:
    """The subscriber's side: arrival times by (car, index of the batch's last sample), or,
    while `timing` is off (a burst), only a count: a slow callback here would slow the bridge."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.arrived: dict[tuple[int, int], int] = {}
        self.count = 0
        self.last_ns = 0
        self.timing = True

    def __call__(self, sample: zenoh.Sample) -> None:
        now = time.perf_counter_ns()
        with self.lock:
            self.count += 1
            self.last_ns = now
            if not self.timing:
                return
        msg = codec.decode(sample.payload.to_bytes(), SensorSamples)
        with self.lock:
            self.arrived[(msg.car_id, round(msg.sim_time_s / SAMPLE_PERIOD_S))] = now


class FrameSource:
    """SENSOR frames of two samples, round robin over the cars, each car counting on."""

    def __init__(self) -> None:
        self.seq = dict.fromkeys(CARS, 0)
        self.counter = dict.fromkeys(CARS, 0)
        self.turn = 0

    def next(self) -> tuple[tuple[int, int], bytes]:
        car = CARS[self.turn % len(CARS)]
        self.turn += 1
        first = self.counter[car]
        frame = SensorFrame(car, self.seq[car] % 65536, first, (300 + first % 400, 700))
        self.seq[car] += 1
        self.counter[car] += 2
        return (car, first + 1), encode_frame(frame)


def _write_all(fd: int, data: bytes) -> None:
    view = memoryview(data)
    while view:
        view = view[os.write(fd, view) :]


def latency_ms(master: int, inbox: Inbox, source: FrameSource) -> tuple[float, float]:
    """p50 and p99 [ms] of frame written → message received, over `LATENCY_FRAMES` frames."""
    written: dict[tuple[int, int], int] = {}
    period_s = 1.0 / LATENCY_RATE_HZ
    next_s = time.perf_counter()
    for _ in range(LATENCY_FRAMES):
        key, data = source.next()
        next_s += period_s
        while (left := next_s - time.perf_counter()) > 0:
            time.sleep(left)
        written[key] = time.perf_counter_ns()
        _write_all(master, data)

    def all_in() -> bool:
        with inbox.lock:
            return all(key in inbox.arrived for key in written)

    _wait_for(all_in, "every latency frame published", 10.0)
    with inbox.lock:
        ms = sorted((inbox.arrived[k] - t) / 1e6 for k, t in written.items())
    return statistics.median(ms), ms[min(len(ms) - 1, round(0.99 * (len(ms) - 1)))]


def throughput(master: int, inbox: Inbox, source: FrameSource) -> float:
    """Frames published per second for a burst of `THROUGHPUT_FRAMES` [frames/s]."""
    with inbox.lock:
        before = inbox.count
        inbox.timing = False
    frames = b"".join(source.next()[1] for _ in range(THROUGHPUT_FRAMES))
    started = time.perf_counter_ns()
    _write_all(master, frames)

    def all_in() -> bool:
        with inbox.lock:
            return inbox.count - before >= THROUGHPUT_FRAMES

    _wait_for(all_in, "every throughput frame published", 60.0)
    with inbox.lock:
        elapsed_s = (inbox.last_ns - started) / 1e9
        inbox.timing = True
    return THROUGHPUT_FRAMES / elapsed_s


def run(repeats: int = 5) -> list[Row]:
    with tempfile.TemporaryDirectory(prefix="tidemark-bench-bridge-") as tmp:
        folder = Path(tmp)
        master, slave = pty.openpty()
        tty.setraw(slave)
        port = free_loopback_port()
        endpoint = f"tcp/127.0.0.1:{port}"
        report = folder / "bridge.json"
        router = _start(["router", "--listen", endpoint], folder / "router.log")
        bridge = None
        try:
            _wait_for(lambda: (folder / "router.log").read_text().count("listening"), "router")
            bridge = _start(
                [
                    "bridge",
                    str(DEFAULT_SCENARIO),
                    "--port",
                    os.ttyname(slave),
                    "--no-poses",
                    "--fleet",
                    FLEET,
                    "--connect",
                    endpoint,
                    "--report",
                    str(report),
                ],
                folder / "bridge.log",
            )
            _wait_for(lambda: " open at " in (folder / "bridge.log").read_text(), "bridge port")
            rows = _measure(master, endpoint, repeats)
        finally:
            if bridge is not None:
                _stop(bridge)
            _stop(router)
            os.close(master)
            os.close(slave)
        figures = json.loads(report.read_text())
    p50s, p99s, rates = rows
    print(
        f"bridge: {len(CARS)} cars, SENSOR frames of 2 samples; latency over {LATENCY_FRAMES} "
        f"frames at {LATENCY_RATE_HZ:g} Hz, throughput of {THROUGHPUT_FRAMES} frames in a "
        f"burst; median of {repeats} repeats"
    )
    return [
        Row("frames decoded and published", statistics.median(rates), "frames/s",
            floor=FLOOR_THROUGHPUT, digits=0),
        Row("frame in -> message out, p50", statistics.median(p50s), "ms", digits=2),
        Row("frame in -> message out, p99", statistics.median(p99s), "ms", floor=FLOOR_P99_MS,
            higher_is_better=False, digits=2),
        Row("frames rejected by the bridge", figures["bridge"]["frames_rejected"], "frames",
            digits=0),
    ]  # fmt: skip


def _measure(master: int, endpoint: str, repeats: int) -> tuple[list, list, list]:
    inbox = Inbox()
    source = FrameSource()
    with zenoh.open(client_config(connect=endpoint)) as session:
        subscriber = session.declare_subscriber(keys.all_cars(FLEET, keys.SENSOR), inbox)

        def bridge_alive() -> bool:
            replies = session.liveliness().get(keys.alive(FLEET, "bridge"), timeout=1.0)
            return any(reply.ok is not None for reply in replies)

        _wait_for(bridge_alive, "the bridge's liveliness token")
        for _ in range(200):  # warm up: the first frames find cold caches
            _write_all(master, source.next()[1])
        _wait_for(lambda: inbox.count >= 200, "the warm-up frames")
        p50s, p99s, rates = [], [], []
        for _ in range(repeats):
            p50, p99 = latency_ms(master, inbox, source)
            p50s.append(p50)
            p99s.append(p99)
            rates.append(throughput(master, inbox, source))
        subscriber.undeclare()
    return p50s, p99s, rates


def main(repeats: int = 5) -> list[Row]:
    rows = run(repeats)
    print(table("radio bridge (a process on a pty, through a Zenoh router)", rows))
    return rows
