"""`sim_world.stall_watch`: a stall of the whole process is seen (tests/test_bus_faults.py
stops a world with SIGSTOP); a busy thread of the same process is not one."""

from __future__ import annotations

import threading
import time

from sim_world.stall_watch import STALL_S, StallWatch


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
