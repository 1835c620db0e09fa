"""The fleet's parts one at a time, as real processes on a real router: presence and
`tidemark status`, an agent joining a running fleet, and bad payloads on every key a part reads.

The test process is a Zenoh client of the router too: it plays the parts that are not running
(sends samples, truth, commands) and listens to what the part under test publishes.
"""

from __future__ import annotations

import json
import math
import random
import signal
import time
from pathlib import Path

import msgpack
import pytest
import zenoh
from zenoh_procs import REPO_ROOT, endpoint, free_loopback_port, start_process, tidemark, wait_until

from schemas import (
    BoundaryEstimate,
    CameraFrame,
    CarPose,
    CarTruth,
    ClockTick,
    Command,
    CrossingEvent,
    EStop,
    Message,
    PeerState,
    SensorSamples,
    Telemetry,
    TelemetrySample,
    TruthPoses,
    decode,
    encode,
    keys,
)
from tidemark.zenoh_config import client_config

pytestmark = pytest.mark.realtime

DEFAULT = REPO_ROOT / "deploy" / "scenarios" / "default.toml"
FLEET = "parts"
START_S = 60.0


def part(name: str, port: int, *args: str) -> list[str]:
    return tidemark(name, *args, "--fleet", FLEET, "--connect", endpoint(port))


def alone_with_a_router(processes, tmp_path: Path, name: str, ready: str, *args: str):
    """Part `name` started with `args` on the realtime clock, with a router of its own and a
    `--report` file, once it has printed `ready`: (its process, its report's path, the port)."""
    port = free_loopback_port()
    processes.router(port)
    report = tmp_path / f"{name}.json"
    proc = processes.add(
        start_process(part(name, port, *args, "--clock", "realtime", "--report", str(report)))
    )
    proc.wait_for_line(ready, START_S)
    return proc, report, port


class Inbox:
    def __init__(self) -> None:
        self.items: list[tuple[str, bytes]] = []

    def __call__(self, sample: zenoh.Sample) -> None:
        self.items.append((str(sample.key_expr), sample.payload.to_bytes()))


def alive_parts(session: zenoh.Session) -> set[str]:
    prefix = f"tidemark/{FLEET}/alive/"
    replies = session.liveliness().get(keys.all_alive(FLEET), timeout=2.0)
    return {str(r.ok.key_expr).removeprefix(prefix) for r in replies if r.ok is not None}


def status(port: int) -> list[dict]:
    out = start_process(
        tidemark(
            "status", "--fleet", FLEET, "--connect", endpoint(port), "--json", "--listen", "0.5"
        )
    )
    try:
        assert out.wait(timeout=30) == 0, out.output
    finally:
        out.close_output()
    return json.loads(out.lines[-1])


def stop_and_report(proc, report: Path) -> dict:
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=15) == 0, proc.output
    proc.close_output()
    return json.loads(report.read_text())


def bad_payloads(valid: Message, seed: int) -> list[bytes]:
    """Payloads a receiver must reject: wrong version, a field missing, a wrong type, NaN,
    another message type, random bytes, nothing."""
    envelope = msgpack.unpackb(encode(valid))
    body = envelope["d"]
    missing = {k: v for k, v in body.items() if k != "seq"}
    rng = random.Random(seed)
    other = ClockTick(sim_time_s=1.0, seq=0, tick=1, dt_s=0.02)
    return [
        msgpack.packb({**envelope, "v": 99}),
        msgpack.packb({**envelope, "d": missing}),
        msgpack.packb({**envelope, "d": {**body, "seq": "seven"}}),
        msgpack.packb({**envelope, "d": {**body, "sim_time_s": float("nan")}}),
        encode(other),
        bytes(rng.randrange(256) for _ in range(40)),
        bytes(rng.randrange(256) for _ in range(3)),
        b"",
    ]


def publish_when_matched(session: zenoh.Session, key: str) -> zenoh.Publisher:
    publisher = session.declare_publisher(key)
    wait_until(lambda: publisher.matching_status.matching, 20.0, message=f"a reader of {key}")
    return publisher


# ------------------------------------------------------------------ presence, join, status


def test_an_agent_started_first_joins_a_running_fleet_and_leaves_status_when_killed(
    processes, tmp_path
):
    port = free_loopback_port()
    scenario = [str(DEFAULT), "--clock", "realtime", "--duration", "600"]
    agent = processes.add(start_process(part("agent", port, "--car", "1", *scenario)))
    time.sleep(1.0)
    assert agent.poll() is None and "joined" not in agent.output  # waiting for the router
    processes.router(port)
    processes.add(start_process(part("station", port, *scenario)))
    world = processes.add(
        start_process(
            part("sim", port, *scenario, "--startup-timeout", "1", "--out", str(tmp_path))
        )
    )
    agent.wait_for_line("joined fleet", START_S)
    world.wait_for_line("tidemark sim:", START_S)  # ticking

    with zenoh.open(client_config(connect=endpoint(port))) as session:
        wait_until(
            lambda: {"car/1", "world", "station"} <= alive_parts(session),
            START_S,
            message="all three parts alive",
        )
        listed = {p["part"]: p for p in status(port)}
        assert listed["car/1"]["alive"] and listed["world"]["alive"]
        assert listed["car/1"]["messages_per_s"] > 20  # commands at the sample rate
        assert listed["world"]["last_sim_time_s"] > 0

        gone = []
        watcher = session.liveliness().declare_subscriber(
            keys.alive(FLEET, "car", 1),
            lambda s: gone.append(time.monotonic()) if s.kind == zenoh.SampleKind.DELETE else None,
        )
        killed = time.monotonic()
        agent.send_signal(signal.SIGKILL)
        agent.wait(timeout=10)
        wait_until(lambda: gone, 1.0, message="the agent's token deleted")
        assert gone[0] - killed < 1.0
        listed = {p["part"] for p in status(port) if p["alive"]}
        assert "car/1" not in listed and "world" in listed
        watcher.undeclare()


# --------------------------------------------------------------------------- bad payloads


def test_an_agent_rejects_bad_payloads_on_every_key_and_still_steers(processes, tmp_path):
    agent, report, port = alone_with_a_router(
        processes, tmp_path, "agent", "joined fleet", "--car", "1", str(DEFAULT)
    )
    sample = SensorSamples(sim_time_s=0.5, seq=100, car_id=1, sample_period_s=0.02, samples=[600])
    frame = CameraFrame(
        sim_time_s=0.4,
        seq=3,
        frame_index=3,
        capture_time_s=0.37,
        poses=[CarPose(car_id=1, x_m=0.8, y_m=0.0, heading_rad=1.57)],
    )
    commands = Inbox()
    with zenoh.open(client_config(connect=endpoint(port))) as session:
        session.declare_subscriber(keys.car_cmd(FLEET, 1), commands)
        sensor = publish_when_matched(session, keys.car_sensor(FLEET, 1))
        camera = publish_when_matched(session, keys.camera_frame(FLEET))
        bad = 0
        for publisher, valid in ((sensor, sample), (camera, frame)):
            for payload in bad_payloads(valid, seed=bad):
                publisher.put(payload)
                bad += 1
        camera.put(encode(frame))
        sensor.put(encode(sample))
        wait_until(lambda: commands.items, 10.0, message="a command after the bad payloads")
        assert agent.poll() is None
        [(key, payload)] = commands.items
        command = decode(payload, Command, context=key)
        assert (command.car_id, command.sim_time_s, command.for_tick) == (1, 0.5, None)
    result = stop_and_report(agent, report)
    assert result["health"]["messages_invalid"] == bad == 16
    assert result["health"]["messages_received"] == 2
    assert result["health"]["handler_errors"] == 0


def test_the_station_rejects_bad_truth_and_still_sees_the_cars(processes, tmp_path):
    station, report, port = alone_with_a_router(
        processes, tmp_path, "station", "publishing camera frames", str(DEFAULT)
    )
    frames = Inbox()

    def truth(t_s: float, seq: int) -> TruthPoses:
        cars = [
            CarTruth(car_id=c, x_m=0.1 * c, y_m=0.0, heading_rad=0.0, speed_mps=0.3)
            for c in (1, 2, 3)
        ]
        return TruthPoses(sim_time_s=t_s, seq=seq, cars=cars)

    with zenoh.open(client_config(connect=endpoint(port))) as session:
        session.declare_subscriber(keys.camera_frame(FLEET), frames)
        poses = publish_when_matched(session, keys.truth_poses(FLEET))
        sent = bad_payloads(truth(0.0, 0), seed=7)
        for payload in sent:
            poses.put(payload)
        poses.put(encode(truth(0.0, 1)))
        poses.put(encode(truth(0.04, 2)))  # the frame captured at 0 is due 33 ms later
        wait_until(lambda: frames.items, 10.0, message="a camera frame")
        key, payload = frames.items[0]
        frame = decode(payload, CameraFrame, context=key)
        assert frame.frame_index == 0 and frame.capture_time_s == 0.0
        assert 1 <= len(frame.poses) <= 3
    result = stop_and_report(station, report)
    assert result["health"]["messages_invalid"] == len(sent)
    assert result["health"]["messages_received"] == 2


def test_the_station_estimates_the_boundary_from_crossings_and_counts_bad_ones(processes, tmp_path):
    station, report, port = alone_with_a_router(
        processes, tmp_path, "station", "publishing camera frames", str(DEFAULT)
    )
    estimates = Inbox()
    radius_m, n = 0.5, 40

    def crossing(k: int, car_id: int = 1) -> CrossingEvent:
        # A lap and a half, sides alternating 6 mm off: the half lap over the first one is
        # what shows the edge does not drift, before the estimate is handed out as closed.
        angle = 3.0 * math.pi * k / n
        side = 1 if k % 2 else -1
        r = radius_m - 0.006 * side
        return CrossingEvent(
            sim_time_s=0.3 * k + 0.03,
            seq=k,
            car_id=car_id,
            side=side,
            crossing_time_s=0.3 * k,
            x_m=r * math.cos(angle),
            y_m=r * math.sin(angle),
            sigma_m=0.004,
            margin=500.0,
        )

    def truth(t_s: float, seq: int) -> TruthPoses:
        cars = [CarTruth(car_id=1, x_m=0.5, y_m=0.0, heading_rad=0.0, speed_mps=0.3)]
        return TruthPoses(sim_time_s=t_s, seq=seq, cars=cars)

    def newest() -> BoundaryEstimate | None:
        if not estimates.items:
            return None
        key, payload = estimates.items[-1]
        return decode(payload, BoundaryEstimate, context=key)

    with zenoh.open(client_config(connect=endpoint(port))) as session:
        session.declare_subscriber(keys.boundary_estimate(FLEET), estimates)
        crossings = publish_when_matched(session, keys.car_crossing(FLEET, 1))
        stranger = publish_when_matched(session, keys.car_crossing(FLEET, 9))
        poses = publish_when_matched(session, keys.truth_poses(FLEET))
        sent = bad_payloads(crossing(0), seed=11)
        for payload in sent:
            crossings.put(payload)
        stranger.put(encode(crossing(0, car_id=9)))
        for k in range(n):
            crossings.put(encode(crossing(k)))
        # An estimate goes out each second of the truth's time; the crossings arrive on
        # another key, so the truth goes on until an estimate holds all of them.
        for seq in range(1, 60):
            poses.put(encode(truth(1.0 * seq + 0.01, seq)))
            try:
                estimate = wait_until(
                    lambda: (e := newest()) is not None and e.crossings_used == n and e, 0.5
                )
                break
            except TimeoutError:
                continue
        else:
            raise AssertionError(f"no estimate of all {n} crossings: {newest()}")
    assert estimate.closed and estimate.crossings_used == n
    distance_m = [
        abs(math.hypot(x, y) - radius_m) for x, y in zip(estimate.x_m, estimate.y_m, strict=True)
    ]
    assert max(distance_m) < 0.01
    assert estimate.side_offset_m == pytest.approx(0.006, abs=0.002)
    result = stop_and_report(station, report)
    assert result["health"]["invalid_by_kind"]["crossing"] == len(sent)
    assert result["health"]["dropped_by_reason"] == {
        "crossing of a car the scenario does not have": 1
    }
    assert result["crossings_estimated_from"] == n
    assert result["estimates_published"] == len(estimates.items)


def test_the_world_rejects_bad_commands_telemetry_and_estops_and_still_drives(processes, tmp_path):
    world, report, port = alone_with_a_router(
        processes,
        tmp_path,
        "sim",
        "tidemark sim:",
        str(DEFAULT),
        "--duration",
        "4",
        "--startup-timeout",
        "0.5",
        "--out",
        str(tmp_path),
    )
    command = Command(sim_time_s=0.1, seq=0, car_id=2, turn_rate_rad_s=0.0, speed_mps=0.3)
    row = TelemetrySample(
        sim_time_s=0.1,
        z_raw=500,
        z_filt=500.0,
        u_cusum=0.0,
        l_cusum=0.0,
        side=1,
        crossed=False,
        mode="tracking",
        turn_rate_cmd_rad_s=0.0,
        speed_cmd_mps=0.3,
    )
    telemetry = Telemetry(
        sim_time_s=0.1,
        seq=0,
        car_id=2,
        samples=[row],
        messages_received=0,
        messages_invalid=0,
        messages_dropped=0,
        deadline_misses=0,
        samples_rejected=0,
        crossings_detected=0,
        lost_events=0,
        recoveries=0,
    )
    stop = EStop(sim_time_s=0.1, seq=0, source="operator", reason="test", engaged=True)
    with zenoh.open(client_config(connect=endpoint(port))) as session:
        bad = 0
        for key, valid in (
            (keys.car_cmd(FLEET, 2), command),
            (keys.car_telemetry(FLEET, 2), telemetry),
            (keys.estop(FLEET), stop),
        ):
            publisher = publish_when_matched(session, key)
            for payload in bad_payloads(valid, seed=bad):
                publisher.put(payload)
                bad += 1
        publish_when_matched(session, keys.car_cmd(FLEET, 2)).put(encode(command))
        publish_when_matched(session, keys.car_cmd(FLEET, 99)).put(
            encode(command.model_copy(update={"car_id": 99}))
        )
        assert world.wait(timeout=30) == 0, world.output
    world.close_output()
    result = json.loads(report.read_text())
    assert result["health"]["messages_invalid"] == bad == 24
    assert result["health"]["dropped_by_reason"] == {"unknown car": 1}
    lines = (tmp_path / "trajectory.csv").read_text().splitlines()[1:]
    speeds = {
        car: max(float(r.split(",")[5]) for r in lines if r.split(",")[1] == car)
        for car in ("1", "2")
    }
    assert speeds["2"] > 0.2 and speeds["1"] == 0.0  # only car 2 was told to drive


def test_a_convoy_agent_rejects_bad_peer_states_and_keeps_its_speed(processes, tmp_path):
    convoy3 = REPO_ROOT / "deploy" / "scenarios" / "convoy3.toml"
    agent, report, port = alone_with_a_router(
        processes, tmp_path, "agent", "joined fleet", "--car", "1", str(convoy3)
    )
    peer = PeerState(
        sim_time_s=0.4,
        seq=0,
        car_id=2,
        measured_at_s=0.37,
        x_m=0.5,
        y_m=0.1,
        heading_rad=1.0,
        speed_mps=0.3,
        progress_m=0.2,
        role="follower",
        mode="tracking",
    )
    commands = Inbox()
    with zenoh.open(client_config(connect=endpoint(port))) as session:
        session.declare_subscriber(keys.car_cmd(FLEET, 1), commands)
        peers = publish_when_matched(session, keys.car_peer(FLEET, 2))
        sent = bad_payloads(peer, seed=3)
        for payload in sent:
            peers.put(payload)
        stranger = publish_when_matched(session, keys.car_peer(FLEET, 99))
        stranger.put(encode(peer.model_copy(update={"car_id": 99})))
        sensor = publish_when_matched(session, keys.car_sensor(FLEET, 1))
        sensor.put(
            encode(
                SensorSamples(sim_time_s=0.5, seq=0, car_id=1, sample_period_s=0.02, samples=[600])
            )
        )
        wait_until(lambda: commands.items, 10.0, message="a command")
        [(key, payload)] = commands.items
        assert decode(payload, Command, context=key).speed_mps == 0.3  # nominal: nothing moved
    result = stop_and_report(agent, report)
    assert result["health"]["messages_invalid"] == len(sent)
    assert result["health"]["dropped_by_reason"] == {"peer state of a car not in the convoy": 1}
