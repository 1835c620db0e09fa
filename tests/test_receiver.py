"""Receivers that do not believe senders (issue 15), each part alone with a real router.

The three probes that locked a car out or drove it too fast: a `Command` stamped
``sim_time_s = 1e9``, a `SensorSamples` numbered ``2**53 - 1``, and a command of 20 m/s. Each
is refused or clamped, counted, and the real traffic after it is taken.
"""

from __future__ import annotations

import json
import threading
import time

import zenoh
from test_parts import (
    DEFAULT,
    FLEET,
    Inbox,
    alone_with_a_router,
    publish_when_matched,
    stop_and_report,
)
from zenoh_procs import endpoint, wait_until

from scenario.model import load_scenario
from schemas import Command, SensorSamples, decode, encode, keys
from tidemark.trust import command_limits
from tidemark.zenoh_config import client_config

HUGE_SEQ = 2**53 - 1


class LatestSample:
    """The latest sample time seen on each car's sensor key."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.t_s: dict[int, float] = {}

    def __call__(self, sample: zenoh.Sample) -> None:
        msg = decode(sample.payload.to_bytes(), SensorSamples)
        with self.lock:
            self.t_s[msg.car_id] = max(self.t_s.get(msg.car_id, -1.0), msg.sim_time_s)

    def get(self, car_id: int) -> float | None:
        with self.lock:
            return self.t_s.get(car_id)


def test_the_world_refuses_a_command_from_the_future_and_clamps_one_too_fast(processes, tmp_path):
    world, report, port = alone_with_a_router(
        processes,
        tmp_path,
        "sim",
        "tidemark sim:",
        str(DEFAULT),
        "--duration",
        "5",
        "--startup-timeout",
        "0.5",
        "--out",
        str(tmp_path),
    )
    limits = command_limits(load_scenario(DEFAULT))
    samples = LatestSample()
    sent = {2: 0, 3: 0}
    with zenoh.open(client_config(connect=endpoint(port))) as session:
        for car in (2, 3):
            session.declare_subscriber(keys.car_sensor(FLEET, car), samples)
        out = {car: publish_when_matched(session, keys.car_cmd(FLEET, car)) for car in (2, 3)}
        wait_until(lambda: samples.get(2) is not None, 10.0, message="car 2's samples")
        future = Command(sim_time_s=1e9, seq=0, car_id=2, turn_rate_rad_s=0.0, speed_mps=0.3)
        out[2].put(encode(future))
        answered = {2: -1.0, 3: -1.0}
        # Play the agents of cars 2 (plain commands) and 3 (20 m/s, 50 rad/s) to the end.
        while world.poll() is None:
            for car, (turn, speed) in {2: (0.0, 0.3), 3: (50.0, 20.0)}.items():
                t_s = samples.get(car)
                if t_s is not None and t_s > answered[car]:
                    answered[car] = t_s
                    sent[car] += 1
                    cmd = Command(
                        sim_time_s=t_s,
                        seq=sent[car],
                        car_id=car,
                        turn_rate_rad_s=turn,
                        speed_mps=speed,
                    )
                    out[car].put(encode(cmd))
            time.sleep(0.005)
    assert world.wait(timeout=30) == 0, world.output
    world.close_output()
    health = json.loads(report.read_text())["health"]
    assert health["dropped_by_reason"].get("command ahead of the world's clock") == 1
    taken_3 = health["clamped_by_reason"]["speed above the car's limit"]
    assert taken_3 > 0.5 * sent[3] and sent[3] > 50
    assert health["clamped_by_reason"]["turn rate beyond the car's limit"] == taken_3
    assert health["messages_clamped"] == taken_3  # car 2's commands were never clamped

    lines = [r.split(",") for r in (tmp_path / "trajectory.csv").read_text().splitlines()[1:]]
    speed = {car: [float(r[5]) for r in lines if r[1] == car] for car in ("2", "3")}
    # Car 2 kept taking its commands after the one from the future: it drove to the end.
    assert min(speed["2"][-50:]) > 0.2
    # Car 3 never went faster than its limit (speed noise aside), far from 20 m/s.
    assert max(speed["3"]) < 1.2 * limits.max_speed_mps


def test_an_agent_refuses_samples_numbered_or_stamped_beyond_its_clock(processes, tmp_path):
    agent, report, port = alone_with_a_router(
        processes, tmp_path, "agent", "joined fleet", "--car", "1", str(DEFAULT)
    )
    period_s = 0.02

    def sample(k: int, seq: int, t_s: float | None = None) -> bytes:
        t_s = round(k * period_s, 6) if t_s is None else t_s
        return encode(
            SensorSamples(
                sim_time_s=t_s, seq=seq, car_id=1, sample_period_s=period_s, samples=[600]
            )
        )

    commands = Inbox()
    with zenoh.open(client_config(connect=endpoint(port))) as session:
        session.declare_subscriber(keys.car_cmd(FLEET, 1), commands)
        sensor = publish_when_matched(session, keys.car_sensor(FLEET, 1))
        for k in range(1, 21):
            sensor.put(sample(k, seq=k - 1))
        sensor.put(sample(21, seq=HUGE_SEQ))  # numbered far beyond its time
        sensor.put(sample(21, seq=20, t_s=1e9))  # stamped far beyond the agent's clock
        for k in range(21, 41):
            sensor.put(sample(k, seq=k - 1))
        wait_until(lambda: len(commands.items) >= 40, 15.0, message="40 commands")
        time.sleep(0.2)  # a command for a refused sample would come within this
        answered = [decode(p, Command, context=k).sim_time_s for k, p in commands.items]
    assert answered == [round(k * period_s, 6) for k in range(1, 41)]
    health = stop_and_report(agent, report)["health"]
    assert health["dropped_by_reason"] == {
        "sample numbers ahead of their times": 1,
        "samples ahead of the receiver's clock": 1,
    }
