"""Ctrl-C and SIGTERM to a ``tidemark`` command, from the first line of `deploy.cli.main` on.

A command is in one of two states. Until it has children to stop, a signal *raises* `Stopped`
where the main thread is (`raising()`): nothing has started yet, so unwinding is the whole of
stopping, and `main` turns it into one line and the exit code. Once the launcher is about to
start its children it calls `noting()`: from then on a signal is only *noted*
(`StopRequest.signal`), the launcher's loops see it within one poll and stop every child by
PID, write what exists, and return the same exit code. A second signal while the fleet stops
is noted too and changes nothing: teardown is never cut short.

Exit code rule (docs/processes.md): a command stopped by signal N exits 128 + N (130 for SIGINT,
143 for SIGTERM), whichever phase it was in. Fleet parts (`tidemark.stop_signals`) are not cut
short by a signal but ended by it, and exit 0.
"""

from __future__ import annotations

import os
import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager

from tidemark.stop_signals import STOP_SIGNALS


def exit_code(signal_number: int) -> int:
    """The exit code of a command stopped by `signal_number`: 128 + N."""
    return 128 + int(signal_number)


class Stopped(BaseException):
    """A stop signal arrived before the command had anything to stop.

    A BaseException, like KeyboardInterrupt, so that no ``except Exception`` on the way up
    mistakes it for a failure.
    """

    def __init__(self, signal_number: int):
        self.signal_number = int(signal_number)
        self.exit_code = exit_code(signal_number)
        super().__init__(signal.Signals(signal_number).name)


class StopRequest:
    """The first stop signal noted while the command's children run, or None."""

    def __init__(self) -> None:
        self.signal: int | None = None

    def note(self, signum: int, _frame: object) -> None:
        if self.signal is None:
            self.signal = int(signum)


_raising_in_pid: list[int] = []


def _raise(signum: int, _frame: object) -> None:
    if os.getpid() not in _raising_in_pid:
        # A forked child (a worker pool of the command) inherited the handler: it is stopped
        # the default way, as if the command had never installed one.
        signal.signal(signum, signal.SIG_DFL)
        os.kill(os.getpid(), signum)
        return
    raise Stopped(signum)


@contextmanager
def _handled_by(handler) -> Iterator[None]:
    """`handler` for the stop signals while inside; off the main thread, where Python cannot
    install one, the handlers stay as they are."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {signum: signal.signal(signum, handler) for signum in STOP_SIGNALS}
    try:
        yield
    finally:
        for signum, before in previous.items():
            signal.signal(signum, before)


@contextmanager
def raising() -> Iterator[None]:
    """While inside, stop signals raise `Stopped` in the main thread; `main`'s first line."""
    _raising_in_pid.append(os.getpid())
    try:
        with _handled_by(_raise):
            yield
    finally:
        _raising_in_pid.pop()


@contextmanager
def noting() -> Iterator[StopRequest]:
    """While inside, stop signals are noted on the request it yields; then as before."""
    request = StopRequest()
    with _handled_by(request.note):
        yield request
