"""SIGTERM, SIGINT and SIGHUP as requests to stop, taken by the main loop of every fleet process.

SIGHUP is the one a part on another host gets when its launch was ``ssh -tt`` and the launcher
ended that ssh (docs/hosts.md): a hang-up stops a part as cleanly as a SIGTERM.

`install_stop_handlers()` replaces the default action (die at once) by a Python handler that
only records the signal. Whichever thread the kernel delivers it to — a Zenoh or BLAS thread
included — Python runs the handler in the main thread at its next step, and every main loop
waits for messages with a short timeout, so `stop_requested()` sees the signal within one poll
interval. The loop then ends cleanly: session closed, report and outputs written.
"""

from __future__ import annotations

import signal

STOP_SIGNALS = frozenset({signal.SIGINT, signal.SIGTERM, signal.SIGHUP})

_received: list[signal.Signals] = []


def _record(signum: int, _frame: object) -> None:
    _received.append(signal.Signals(signum))


def install_stop_handlers() -> None:
    """Record the stop signals instead of dying; call from the main thread."""
    for signum in STOP_SIGNALS:
        signal.signal(signum, _record)


def stop_requested() -> signal.Signals | None:
    """The first stop signal received so far, or None."""
    return _received[0] if _received else None
