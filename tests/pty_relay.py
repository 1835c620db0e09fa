"""A serial cable for tests: two pseudo-terminals whose masters a thread joins, with line noise.

Each end is a pty pair (`pty.openpty`, the slave in raw mode) reached through a symlink in a
test folder — ``<folder>/cars`` and ``<folder>/bridge`` — so a process opens the symlink with
pyserial as it would ``/dev/ttyUSB0``. The relay thread copies bytes from one master to the
other, never blocking: what the other side cannot take at once is dropped (as a radio link does
when nobody listens). With ``byte_error_rate`` each byte is replaced by a different one with
that probability (seeded), counted per direction.

On the uplink (cars → bridge) the relay also counts frames as the bridge should see them: a
frame (the bytes up to a 0x00 in the clean stream) is *intact* when none of its bytes, its 0x00
nor the 0x00 before it was changed (a changed 0x00 merges two frames into one bad chunk).

`unplug(end)` closes an end's pty and removes its symlink (the process on it sees its port
fail, then cannot reopen it); `plug(end)` makes a new pty behind the same symlink.

With ``baud`` the relay is a line of that rate (8N1: 10 bits a byte), each direction on its own
(full duplex): bytes wait in a buffer of `LINE_BUFFER` bytes and leave it no faster than
baud / 10 a second; what does not fit in the buffer is dropped, as a radio modem's buffer
drops what its air rate cannot carry.
"""

from __future__ import annotations

import fcntl
import os
import pty
import random
import select
import struct
import termios
import threading
import time
import tty
from dataclasses import dataclass, field
from pathlib import Path

ENDS = ("cars", "bridge")
SETTLE_S = 0.05
"""How long the queues toward an end must stay empty for its process to have read all [s]."""
LINE_BUFFER = 4096
"""Bytes a paced line holds on their way, each direction [bytes]."""
PACED_POLL_S = 0.001


@dataclass
class Direction:
    """What the relay did with the bytes going one way."""

    bytes_relayed: int = 0
    bytes_dropped: int = 0
    bytes_flipped: int = 0
    frames: int = 0
    frames_damaged: int = 0
    _frame_damaged: bool = field(default=False, repr=False)
    _delimiter_damaged: bool = field(default=False, repr=False)
    _frame_bytes: int = field(default=0, repr=False)

    @property
    def frames_intact(self) -> int:
        return self.frames - self.frames_damaged

    def account(self, clean: bytes, sent: bytes) -> None:
        """Count frames in ``clean`` as delivered (changed into ``sent``)."""
        for before, after in zip(clean, sent, strict=True):
            if before != 0:
                self._frame_bytes += 1
                self._frame_damaged |= before != after
                continue
            if self._frame_bytes:
                self.frames += 1
                damaged = self._frame_damaged or self._delimiter_damaged or after != 0
                self.frames_damaged += damaged
            self._delimiter_damaged = after != 0
            self._frame_damaged = False
            self._frame_bytes = 0


class PtyRelay:
    """Two ptys joined by a relay thread; `start` it, `close` it at the end."""

    def __init__(
        self, folder: Path, byte_error_rate: float = 0.0, seed: int = 0, baud: float | None = None
    ) -> None:
        self.folder = Path(folder)
        self.byte_error_rate = byte_error_rate
        self.baud = baud
        self._queued: dict[str, tuple[bytearray, bytearray]] = {
            end: (bytearray(), bytearray()) for end in ENDS
        }
        """Per target end, the paced line's bytes on their way: as sent, and as they arrive."""
        self._credit = dict.fromkeys(ENDS, 0.0)
        self._clock = dict.fromkeys(ENDS, 0.0)
        """Per target end, when its line's credit was last counted: from the first byte queued
        on an idle line, so that no byte is sent on time that passed before it came."""
        self._rng = random.Random(seed)
        self._lock = threading.Lock()
        self._fds: dict[str, tuple[int, int] | None] = dict.fromkeys(ENDS)
        self.up = Direction()  # cars → bridge
        self.down = Direction()  # bridge → cars
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="pty-relay", daemon=True)
        for end in ENDS:
            self.plug(end)

    def path(self, end: str) -> str:
        return str(self.folder / end)

    def plug(self, end: str) -> None:
        """A new pty for ``end`` behind its symlink."""
        master, slave = pty.openpty()
        tty.setraw(slave)  # no echo, no line editing: bytes pass as they are
        os.set_blocking(master, False)
        link = self.folder / end
        tmp = self.folder / f".{end}.tmp"
        tmp.unlink(missing_ok=True)
        tmp.symlink_to(os.ttyname(slave))
        os.replace(tmp, link)
        with self._lock:
            self._fds[end] = (master, slave)

    def unplug(self, end: str) -> None:
        """Close ``end``'s pty and remove its symlink."""
        with self._lock:
            fds, self._fds[end] = self._fds[end], None
        (self.folder / end).unlink(missing_ok=True)
        if fds is not None:
            for fd in fds:
                os.close(fd)

    def unread_toward(self, target: str) -> int:
        """Bytes on their way to the process on ``target`` that it has not read yet: written
        at the other end and not relayed, or relayed and not read."""
        source = ENDS[1 - ENDS.index(target)]
        with self._lock:
            fds = {end: self._fds[end] for end in ENDS}
        master_of_source = fds[source][0] if fds[source] is not None else None
        slave_of_target = fds[target][1] if fds[target] is not None else None
        on_the_line = len(self._queued[target][0])
        ends = (master_of_source, slave_of_target)
        return on_the_line + sum(_unread(fd) for fd in ends if fd is not None)

    def wait_until_read(self, target: str, timeout_s: float = 5.0) -> None:
        """Until the process on ``target`` has read every byte sent toward it (it is still
        reading): nothing unread on the way, twice `SETTLE_S` apart with nothing relayed in
        between (a pty hands written bytes to its other side a moment later, so an empty
        queue can be a passing one). AssertionError after `timeout_s`."""
        direction = self.up if target == "bridge" else self.down
        deadline = time.monotonic() + timeout_s
        seen: int | None = None  # bytes relayed when the queues were last seen empty
        while True:
            unread = self.unread_toward(target)
            if unread == 0 and seen == direction.bytes_relayed:
                return
            seen = direction.bytes_relayed if unread == 0 else None
            if time.monotonic() > deadline:
                raise AssertionError(f"{unread} bytes toward {target} left unread")
            time.sleep(SETTLE_S)

    def start(self) -> PtyRelay:
        self._thread.start()
        return self

    def close(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(2.0)
        for end in ENDS:
            self.unplug(end)

    def _noisy(self, data: bytes, direction: Direction) -> bytes:
        if not self.byte_error_rate:
            return data
        out = bytearray(data)
        for i in range(len(out)):
            if self._rng.random() < self.byte_error_rate:
                out[i] ^= self._rng.randrange(1, 256)
                direction.bytes_flipped += 1
        return bytes(out)

    def _run(self) -> None:
        routes = (("cars", "bridge", self.up), ("bridge", "cars", self.down))
        while not self._stop.is_set():
            with self._lock:
                masters = {end: fds[0] for end, fds in self._fds.items() if fds is not None}
            waiting = any(clean for clean, _ in self._queued.values())
            try:
                timeout_s = PACED_POLL_S if waiting else 0.05
                ready, _, _ = select.select(list(masters.values()), [], [], timeout_s)
            except (OSError, ValueError):  # an end was unplugged meanwhile
                continue
            for source, target, direction in routes:
                fd = masters.get(source)
                if fd is None or fd not in ready:
                    continue
                try:
                    data = os.read(fd, 4096)
                except OSError:
                    continue
                sent = self._noisy(data, direction)
                if self.baud is None:
                    self._deliver(target, direction, data, sent)
                    continue
                clean, noisy = self._queued[target]
                if not clean:  # an idle line starts counting now
                    self._credit[target], self._clock[target] = 0.0, time.monotonic()
                room = max(LINE_BUFFER - len(clean), 0)
                clean += data[:room]
                noisy += sent[:room]
                direction.bytes_dropped += len(data) - min(len(data), room)
            if self.baud is not None:
                self._pace(routes)

    def _pace(self, routes) -> None:
        """Let each direction's queue out at the line's rate."""
        now = time.monotonic()
        for _, target, direction in routes:
            clean, noisy = self._queued[target]
            if not clean:
                continue
            self._credit[target] += (now - self._clock[target]) * self.baud / 10.0
            self._clock[target] = now
            n = min(int(self._credit[target]), len(clean))
            if n == 0:
                continue
            self._credit[target] -= n
            data, sent = bytes(clean[:n]), bytes(noisy[:n])
            del clean[:n], noisy[:n]
            self._deliver(target, direction, data, sent)

    def _deliver(self, target: str, direction: Direction, data: bytes, sent: bytes) -> None:
        written = 0
        with self._lock:
            out = self._fds[target]
            if out is not None:
                try:
                    written = os.write(out[0], sent)
                except OSError:
                    written = 0
        direction.bytes_relayed += written
        direction.bytes_dropped += len(sent) - written
        if written:
            direction.account(data[:written], sent[:written])


def _unread(fd: int) -> int:
    """Bytes waiting to be read on a terminal's fd (its input queue)."""
    try:
        got = fcntl.ioctl(fd, termios.FIONREAD, b"\0\0\0\0")
    except OSError:
        return 0
    return struct.unpack("i", got)[0]
