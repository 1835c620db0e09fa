"""How a fleet part's process ends: at once, without the interpreter's teardown.

A part leaves everything it writes — its report, its telemetry, its recording closed with its
footer, its Zenoh session closed — before its `run` returns. What would follow is Python's
teardown of the modules it loaded (numba, llvmlite, Rerun, pyarrow): 0.3–0.5 s of CPU a
process here, no output of its own. The launcher stops its children in turn (the world's end,
then the agents and the station, then the router: `deploy.launcher`), so every fleet's end
waited for that teardown two or three times over, and on a busy host longer. A part started
as ``python -m deploy.cli PART`` (how the launcher starts each) therefore flushes its logs and
standard streams and ends with ``os._exit``; the same command from the ``tidemark`` script, or
`deploy.cli.main` called in a process that goes on, returns as before.
"""

from __future__ import annotations

import logging
import os
import sys
from typing import NoReturn

_ran = {"part": False}


def note_part() -> None:
    """Called by a fleet part's handler: this process ran a part."""
    _ran["part"] = True


def part_ran() -> bool:
    return _ran["part"]


def end_now(code: int) -> NoReturn:
    """Flush what the process has written and end it with `code`, skipping the teardown."""
    logging.shutdown()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed or broken stream has nothing more to give
            pass
    os._exit(code)
