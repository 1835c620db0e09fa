"""The realtime world's deadline rule (`SimProcess.wait_for_answers`), on a real session.

The world is built in the test process on a client session of a real router (a subprocess);
the test sets which cars answered the last sample and when that sample went out, and times the
world's wait before its next step. A bound is a deadline the world must not reach (5 s away)
or one it must reach (a sample period away), never a guess at how fast the machine is.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator

import pytest
from zenoh_procs import REPO_ROOT, endpoint, free_loopback_port

from scenario.model import load_scenario
from sim_world.process import SILENT_STEPS, SimProcess
from tidemark.bus import FleetBus
from tidemark.zenoh_config import client_config

pytestmark = [pytest.mark.timeout(60), pytest.mark.realtime]

DEFAULT = REPO_ROOT / "deploy" / "scenarios" / "default.toml"
T_S = 1.0  # the sample the cars answer
FAR_S = 5.0  # a deadline this far away is one the world must not wait for


@pytest.fixture
def sim(processes) -> Iterator[SimProcess]:
    port = free_loopback_port()
    processes.router(port)
    bus = FleetBus.open(client_config(connect=endpoint(port)))
    try:
        world = SimProcess(load_scenario(DEFAULT, [], clock="realtime"), bus, "deadline", 1.0)
        world.presence.tokens.cars.update(world.car_ids)  # cars 1, 2 and 3, all live
        yield world
    finally:
        bus.close()


def waited_s(sim: SimProcess) -> float:
    started = time.monotonic()
    sim.wait_for_answers(T_S)
    return time.monotonic() - started


def test_a_world_whose_cars_all_answered_does_not_wait(sim):
    sim.cmd_t_s[:] = T_S
    sim.samples_sent_at = time.monotonic() + FAR_S
    assert waited_s(sim) < FAR_S / 2


def test_a_late_world_waits_for_a_missing_answer_until_the_cars_deadline(sim):
    sim.cmd_t_s[:] = [T_S, T_S, T_S - sim.dt_s]  # car 3 has not answered yet
    sim.samples_sent_at = time.monotonic()
    assert sim.dt_s <= waited_s(sim) < FAR_S / 2


def test_the_world_goes_on_as_soon_as_the_last_answer_comes(sim):
    sim.cmd_t_s[:] = [T_S, T_S, T_S - sim.dt_s]
    sim.samples_sent_at = time.monotonic() + FAR_S

    def answer() -> None:
        with sim.bus.lock:
            sim.cmd_t_s[2] = T_S

    timer = threading.Timer(0.1, answer)
    # Timed from before the timer starts: the answer comes no sooner than 0.1 s after this.
    started = time.monotonic()
    timer.start()
    try:
        sim.wait_for_answers(T_S)
        assert 0.1 <= time.monotonic() - started < FAR_S / 2
    finally:
        timer.cancel()


def test_a_car_silent_for_two_deadlines_in_a_row_is_not_waited_for(sim):
    sim.cmd_t_s[:] = [T_S, T_S, T_S - 3 * sim.dt_s]  # car 3 stopped answering
    sim.silent_steps[2] = SILENT_STEPS
    sim.samples_sent_at = time.monotonic() + FAR_S
    assert waited_s(sim) < FAR_S / 2


def test_a_car_that_missed_one_deadline_is_still_waited_for(sim):
    sim.cmd_t_s[:] = [T_S, T_S, T_S - 2 * sim.dt_s]
    sim.silent_steps[2] = SILENT_STEPS - 1
    sim.samples_sent_at = time.monotonic()
    assert sim.dt_s <= waited_s(sim) < FAR_S / 2


def test_a_car_that_is_not_live_is_not_waited_for(sim):
    sim.cmd_t_s[:] = [T_S, T_S, T_S - sim.dt_s]
    sim.presence.tokens.cars.discard(3)
    sim.samples_sent_at = time.monotonic() + FAR_S
    assert waited_s(sim) < FAR_S / 2
