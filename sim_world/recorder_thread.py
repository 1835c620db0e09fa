"""A `Recorder` fed through a queue and written on a thread of its own.

A flush turns about a second of rows into Rerun columns: 15–35 ms of work for three cars. In
the world's tick loop that is a stall (under the realtime clock, every car's deadline missed
while it lasts), so the world process hands its rows over to this thread instead and goes on.
The rows are copied when they are handed over; the thread writes them in the order they came.
"""

from __future__ import annotations

import copy
import logging
import queue
import threading
from typing import Any

import numpy as np

from sim_world.recorder import Recorder

log = logging.getLogger(__name__)

QUEUE_LIMIT = 10_000
"""Calls waiting to be written; a caller blocks (up to `PUT_TIMEOUT_S`) when this many are."""
PUT_TIMEOUT_S = 30.0
JOIN_TIMEOUT_S = 60.0
_CLOSE = object()


def _copied(value: Any) -> Any:
    """`value` as it is now, for a thread that reads it later."""
    if isinstance(value, np.ndarray):
        return value.copy()
    if isinstance(value, list | tuple):
        return type(value)(_copied(v) for v in value)
    return copy.copy(value)


class RecorderThread:
    """The adding calls of a `Recorder`, run in order on a thread that owns it; `close` writes
    the rest and the footer, and raises what a call raised on the thread."""

    def __init__(self, recorder: Recorder):
        self.recorder = recorder
        self.viewer_url = recorder.viewer_url
        self._calls: queue.Queue = queue.Queue(QUEUE_LIMIT)
        self._failure: BaseException | None = None
        self._closed = False
        self._thread = threading.Thread(target=self._serve, name="recorder", daemon=True)
        self._thread.start()

    def add_world_steps(self, *args: Any, **kwargs: Any) -> None:
        self._put("add_world_steps", args, kwargs)

    def add_agent_steps(self, *args: Any, **kwargs: Any) -> None:
        self._put("add_agent_steps", args, kwargs)

    def add_camera_frames(self, *args: Any, **kwargs: Any) -> None:
        self._put("add_camera_frames", args, kwargs)

    def add_estimate(self, *args: Any, **kwargs: Any) -> None:
        self._put("add_estimate", args, kwargs)

    def add_event(self, *args: Any, **kwargs: Any) -> None:
        self._put("add_event", args, kwargs)

    def mark_obstacle(self, *args: Any, **kwargs: Any) -> None:
        self._put("mark_obstacle", args, kwargs)

    def clear_obstacle(self, *args: Any, **kwargs: Any) -> None:
        self._put("clear_obstacle", args, kwargs)

    def close(self) -> None:
        """Write everything handed over, then the file's footer; closing twice is harmless."""
        if self._closed:
            return
        self._closed = True
        self._calls.put(_CLOSE, timeout=PUT_TIMEOUT_S)
        self._thread.join(JOIN_TIMEOUT_S)
        if self._thread.is_alive():
            raise RuntimeError(
                f"recording {self.recorder.path} not written within {JOIN_TIMEOUT_S:g} s"
            )
        if self._failure is not None:
            raise self._failure

    def _put(self, method: str, args: tuple, kwargs: dict) -> None:
        if self._closed:
            raise RuntimeError(f"recording {self.recorder.path} is closed")
        call = (method, _copied(args), {k: _copied(v) for k, v in kwargs.items()})
        self._calls.put(call, timeout=PUT_TIMEOUT_S)

    def _serve(self) -> None:
        rec = self.recorder
        while True:
            try:
                call = self._calls.get(timeout=rec.flush_period_s)
            except queue.Empty:
                call = None
            try:
                if call is _CLOSE:
                    rec.close()
                    return
                if call is None:
                    rec.flush_if_due()
                else:
                    method, args, kwargs = call
                    getattr(rec, method)(*args, **kwargs)
            except Exception as exc:  # raised again by close()
                if self._failure is None:
                    log.exception("recording %s failed", rec.path)
                    self._failure = exc
                if call is _CLOSE:
                    return
