"""`FrameReader`: the valid frames in a byte stream that arrives in pieces, with what was lost.

Bytes come from a serial port split anywhere, several frames at a time, with garbage, cut-off
frames and flipped bits among them. Every 0x00 ends a chunk; each non-empty chunk is one frame
or one rejection, counted by its `FrameError` kind. A chunk longer than any frame can be is
dropped as it grows (counted once as ``oversize``), so the reader never holds more than
`MAX_ENCODED_FRAME_BYTES`.
"""

from __future__ import annotations

from radio_bridge.cobs import DELIMITER
from radio_bridge.errors import FrameError, FrameErrorKind
from radio_bridge.frames import Frame
from radio_bridge.protocol import MAX_ENCODED_FRAME_BYTES, decode_frame

_COUNTER_OF_KIND: dict[FrameErrorKind, str] = {
    "cobs": "bad_cobs",
    "crc": "bad_crc",
    "version": "bad_version",
    "malformed": "malformed",
    "oversize": "oversize",
}


class FrameReader:
    """Splits a byte stream into frames; feed it bytes as they arrive, in any pieces.

    Counters (since construction):

    - ``frames_good``: frames returned by `feed`;
    - ``bad_cobs``, ``bad_crc``, ``bad_version``, ``malformed``, ``oversize``: chunks rejected,
      one per chunk, by the first check each failed (`FrameError` kinds);
    - ``resyncs``: times the stream went bad after a good frame (or at the start): a run of
      rejected chunks with no good frame between them is one resync;
    - ``bytes_fed``: every byte given to `feed`;
    - ``bytes_discarded``: bytes not part of a returned frame: rejected chunks with their 0x00,
      and lone 0x00 (idle line fill, which is not an error).

    At any time ``bytes_fed`` = bytes of the returned frames (their 0x00 included) +
    ``bytes_discarded`` + `buffered`. ``last_error`` is the most recent rejection, for a log line.
    """

    def __init__(self, max_frame_bytes: int = MAX_ENCODED_FRAME_BYTES):
        if isinstance(max_frame_bytes, bool) or not isinstance(max_frame_bytes, int):
            raise ValueError(f"max_frame_bytes: expected an integer, got {max_frame_bytes!r}")
        if max_frame_bytes < 1:
            raise ValueError(f"max_frame_bytes: expected at least 1, got {max_frame_bytes}")
        self.max_frame_bytes = max_frame_bytes
        self.frames_good = 0
        self.bad_cobs = 0
        self.bad_crc = 0
        self.bad_version = 0
        self.malformed = 0
        self.oversize = 0
        self.resyncs = 0
        self.bytes_fed = 0
        self.bytes_discarded = 0
        self.last_error: FrameError | None = None
        self._chunk = bytearray()
        self._skipping = False  # inside an oversize chunk: drop bytes up to the next 0x00
        self._in_sync = True

    @property
    def buffered(self) -> int:
        """Bytes held of a chunk not yet ended by 0x00 [bytes, ≤ max_frame_bytes]."""
        return len(self._chunk)

    @property
    def rejected(self) -> int:
        """Chunks rejected, all kinds together."""
        return self.bad_cobs + self.bad_crc + self.bad_version + self.malformed + self.oversize

    def counts(self) -> dict[str, int]:
        """Every counter by name, for health reports."""
        names = ("frames_good", *_COUNTER_OF_KIND.values(), "resyncs")
        return {name: getattr(self, name) for name in (*names, "bytes_fed", "bytes_discarded")}

    def feed(self, data: bytes | bytearray | memoryview) -> list[Frame]:
        """The frames completed by ``data``, in order; everything else is counted."""
        if not isinstance(data, bytes | bytearray | memoryview):
            raise TypeError(f"FrameReader.feed takes bytes, got {type(data).__name__}")
        data = bytes(data)
        self.bytes_fed += len(data)
        frames: list[Frame] = []
        start = 0
        while start < len(data):
            end = data.find(DELIMITER, start)
            piece = data[start:] if end < 0 else data[start:end]
            self._take(piece)
            if end < 0:
                break
            frame = self._end_chunk()
            if frame is not None:
                frames.append(frame)
            start = end + 1
        return frames

    def _take(self, piece: bytes) -> None:
        if self._skipping:
            self.bytes_discarded += len(piece)
        elif len(self._chunk) + len(piece) > self.max_frame_bytes:
            size = len(self._chunk) + len(piece)
            self.bytes_discarded += size
            self._chunk.clear()
            self._skipping = True
            self._reject(
                FrameError(
                    "oversize",
                    f"more than {self.max_frame_bytes} bytes without a 0x00 ({size} so far)",
                )
            )
        else:
            self._chunk += piece

    def _end_chunk(self) -> Frame | None:
        chunk = bytes(self._chunk)
        self._chunk.clear()
        if self._skipping or not chunk:  # the end of an oversize chunk, or idle fill
            self._skipping = False
            self.bytes_discarded += 1
            return None
        try:
            frame = decode_frame(chunk)
        except FrameError as error:
            self.bytes_discarded += len(chunk) + 1
            self._reject(error)
            return None
        self.frames_good += 1
        self._in_sync = True
        return frame

    def _reject(self, error: FrameError) -> None:
        counter = _COUNTER_OF_KIND[error.kind]
        setattr(self, counter, getattr(self, counter) + 1)
        self.last_error = error
        if self._in_sync:
            self.resyncs += 1
            self._in_sync = False
