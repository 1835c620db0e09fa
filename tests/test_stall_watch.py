"""`tidemark.stall_watch`: a stall of the whole process is seen (tests/test_bus_faults.py
stops a world with SIGSTOP); a busy thread of the same process is not one."""

from __future__ import annotations

import threading
import time

import pytest

from tidemark.stall_watch import LISTED, STALL_S, StallWatch

pytestmark = pytest.mark.realtime  # a stall is seen on the wall clock: a starved host makes one


def test_a_watch_not_running_never_says_the_process_was_away():
    watch = StallWatch(lambda: 0.0)
    time.sleep(STALL_S + 0.1)  # overdue, were it watching
    assert not watch.was_away()


def test_a_busy_thread_of_the_process_is_not_a_stall():
    watch = StallWatch(lambda: 0.0)
    watch.start()
    done = threading.Event()

    def spin() -> None:
        n = 0
        while not done.is_set():
            n += 1

    busy = threading.Thread(target=spin, daemon=True)
    try:
        busy.start()
        time.sleep(3 * STALL_S)
        assert not watch.was_away()
    finally:
        done.set()
        busy.join(5.0)
        watch.stop()
    assert watch.stalls == []
    assert not watch.was_away()  # stopped


def watched_for(now_s, wakes: int) -> StallWatch:
    """A watch for which every wake is a stall (`stall_s` 0), run until it woke `wakes` times."""
    woke = 0

    def counted() -> float | None:
        nonlocal woke
        woke += 1
        return now_s()

    watch = StallWatch(counted, stall_s=0.0, period_s=0.001)
    watch.start()
    try:
        deadline = time.monotonic() + 10.0
        while woke < wakes and time.monotonic() < deadline:
            time.sleep(0.01)
    finally:
        watch.stop()
    assert woke >= wakes
    return watch


def test_stalls_beyond_the_listed_are_counted_and_none_before_duty():
    on_duty = watched_for(lambda: 1.5, LISTED + 20)
    assert on_duty.count >= LISTED + 20
    assert len(on_duty.stalls) == LISTED
    assert all(s["sim_time_s"] == 1.5 for s in on_duty.stalls)
    off_duty = watched_for(lambda: None, 20)
    assert off_duty.count == 0 and off_duty.stalls == []
