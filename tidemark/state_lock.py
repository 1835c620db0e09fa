"""The lock of a part's state, which sends what its holder published once it is let go."""

from __future__ import annotations

import threading
from collections.abc import Callable


class StateLock:
    """The lock of a process's state (re-entrant). Leaving it for the last time sends what the
    holder published meanwhile (`on_release`), with no lock held."""

    def __init__(self, on_release: Callable[[], None]):
        self._lock = threading.RLock()
        self._on_release = on_release
        self._owner: int | None = None
        self._depth = 0

    def __enter__(self) -> StateLock:
        self._lock.acquire()
        self._depth += 1
        self._owner = threading.get_ident()
        return self

    def __exit__(self, *_exc: object) -> None:
        self._depth -= 1
        outermost = self._depth == 0
        if outermost:
            self._owner = None
        self._lock.release()
        if outermost:
            self._on_release()

    def held_here(self) -> bool:
        """Whether the calling thread holds the lock."""
        return self._owner == threading.get_ident()
