"""`SerialLink`: a serial port that may vanish and come back, read and written without blocking.

The bridge and the car emulator talk to their radio through one of these. It opens the port
with pyserial (raw 8N1 at the given baud), and when the port cannot be opened or goes away (a
USB radio unplugged: a read or write fails) it closes it and tries again with a growing wait,
``backoff_min_s`` doubling up to ``backoff_max_s``, logging the loss once and the reopening
once. On every (re)open pyserial discards the bytes waiting in the port: they are stale.

Writes never block and never queue: what the port cannot take at once is dropped and counted
(``bytes_dropped``), and the next write begins with a 0x00 so the receiver ends the cut frame
there. Reads return what has arrived, or nothing.
"""

from __future__ import annotations

import errno
import logging
import os

import serial

BACKOFF_MIN_S = 0.1
BACKOFF_MAX_S = 2.0
READ_CHUNK_BYTES = 4096

log = logging.getLogger(__name__)


class SerialLink:
    """One serial port, reopened with backoff whenever it is lost.

    Counters: ``opens`` (successful opens), ``losses`` (an open port failed),
    ``open_failures``, ``bytes_read``, ``bytes_written``, ``bytes_dropped`` (not written: the
    port was closed or full).
    """

    def __init__(
        self,
        port: str,
        baud: int,
        *,
        name: str = "radio",
        backoff_min_s: float = BACKOFF_MIN_S,
        backoff_max_s: float = BACKOFF_MAX_S,
    ) -> None:
        self.port = port
        self.baud = baud
        self.name = name
        self.backoff_min_s = backoff_min_s
        self.backoff_max_s = backoff_max_s
        self._serial: serial.Serial | None = None
        self._backoff_s = backoff_min_s
        self._next_attempt_s = -float("inf")
        self._failing_since_s: float | None = None
        self._cut = False  # the last write was cut short
        self.opens = 0
        self.losses = 0
        self.open_failures = 0
        self.bytes_read = 0
        self.bytes_written = 0
        self.bytes_dropped = 0

    @property
    def is_open(self) -> bool:
        return self._serial is not None

    def fileno(self) -> int | None:
        """The open port's file descriptor (for `select`), None while closed."""
        return None if self._serial is None else self._serial.fileno()

    def next_attempt_s(self) -> float:
        """When `ensure_open` will next try [s; the caller's clock]."""
        return self._next_attempt_s

    def ensure_open(self, now_s: float) -> bool:
        """Open the port if it is closed and its backoff has passed; True when open."""
        if self._serial is not None:
            return True
        if now_s < self._next_attempt_s:
            return False
        try:
            port = serial.Serial(self.port, self.baud, timeout=0, exclusive=True)
        except (serial.SerialException, OSError, ValueError) as exc:
            self.open_failures += 1
            if self._failing_since_s is None:
                self._failing_since_s = now_s
                log.warning(
                    "%s port %s: cannot open (%s); retrying, up to every %.1f s",
                    self.name,
                    self.port,
                    _reason(exc),
                    self.backoff_max_s,
                )
            self._next_attempt_s = now_s + self._backoff_s
            self._backoff_s = min(2 * self._backoff_s, self.backoff_max_s)
            return False
        self._serial = port
        self._backoff_s = self.backoff_min_s
        self._cut = True  # whatever the receiver holds of an old frame ends at our first 0x00
        self.opens += 1
        after = "" if self._failing_since_s is None else " again"
        self._failing_since_s = None
        log.warning("%s port %s open%s at %d baud", self.name, self.port, after, self.baud)
        return True

    def read(self, now_s: float) -> bytes:
        """The bytes that have arrived (b"" if none or closed); a failure closes the port."""
        if self._serial is None:
            return b""
        try:
            data = self._serial.read(READ_CHUNK_BYTES)
        except (serial.SerialException, OSError) as exc:
            self._lose(now_s, exc)
            return b""
        self.bytes_read += len(data)
        return data

    def write(self, data: bytes, now_s: float) -> int:
        """Send what the port takes at once; the rest is dropped. Returns bytes written."""
        if not data:
            return 0
        if self._serial is None:
            self.bytes_dropped += len(data)
            return 0
        if self._cut:
            data = b"\x00" + data
        try:
            # pyserial's own write spins on EAGAIN; the port's descriptor is non-blocking.
            written = os.write(self._serial.fileno(), data)
        except BlockingIOError:
            written = 0
        except OSError as exc:
            self.bytes_dropped += len(data)
            self._lose(now_s, exc)
            return 0
        self.bytes_written += written
        self.bytes_dropped += len(data) - written
        self._cut = written < len(data)
        return written

    def close(self) -> None:
        if self._serial is not None:
            try:
                self._serial.close()
            except (serial.SerialException, OSError):
                pass
            self._serial = None

    def _lose(self, now_s: float, exc: BaseException) -> None:
        self.losses += 1
        self.close()
        self._failing_since_s = now_s
        self._next_attempt_s = now_s + self._backoff_s
        log.warning(
            "%s port %s lost (%s); reopening, up to every %.1f s",
            self.name,
            self.port,
            _reason(exc),
            self.backoff_max_s,
        )

    def counts(self) -> dict[str, int | bool]:
        return {
            "port_open": self.is_open,
            "opens": self.opens,
            "losses": self.losses,
            "open_failures": self.open_failures,
            "bytes_read": self.bytes_read,
            "bytes_written": self.bytes_written,
            "bytes_dropped": self.bytes_dropped,
        }


def _reason(exc: BaseException) -> str:
    if isinstance(exc, OSError) and exc.errno is not None:
        return f"{errno.errorcode.get(exc.errno, exc.errno)}: {exc.strerror}"
    return str(exc) or type(exc).__name__
