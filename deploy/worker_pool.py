"""Where the worker processes of `tidemark suite` and `tidemark sweep` come from.

Not forked from the command itself: the command (or a program that calls it, or a test
process) may hold Zenoh sessions, whose threads and locks a fork copies mid-step (DESIGN
principle 5: never fork once Zenoh is open; a sweep forked from a process with open sessions
hung in a worker). Workers are forked from a fresh server process instead (``forkserver``),
which has imported `preload` (the simulator, its compiled kernels loaded from their cache), so
each still starts warm; where there is no forkserver, they are spawned.
"""

from __future__ import annotations

import multiprocessing
from collections.abc import Sequence
from multiprocessing.context import BaseContext


def worker_context(preload: Sequence[str]) -> BaseContext:
    """The multiprocessing context for a pool of simulation workers."""
    if "forkserver" in multiprocessing.get_all_start_methods():
        context = multiprocessing.get_context("forkserver")
        context.set_forkserver_preload(list(preload))
        return context
    return multiprocessing.get_context("spawn")
