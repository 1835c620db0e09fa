"""`FrameError`: bytes from the radio that are not a valid frame."""

from __future__ import annotations

from typing import Literal

FrameErrorKind = Literal["cobs", "crc", "version", "malformed", "oversize"]
"""Why a frame was rejected, one `FrameReader` counter each:

- ``cobs``: not valid COBS (a code byte running past the end, a zero inside, nothing at all);
- ``crc``: the CRC-16 does not match the bytes it covers;
- ``version``: intact, but of a protocol version other than ours;
- ``malformed``: intact and of our version, but too short, of an unknown type, of the wrong
  length for its type, or with a field value the protocol does not allow;
- ``oversize``: longer than any frame can be (counted before any decoding is tried).
"""

FRAME_ERROR_KINDS: tuple[FrameErrorKind, ...] = ("cobs", "crc", "version", "malformed", "oversize")


class FrameError(ValueError):
    """A received frame that breaks the radio protocol (docs/radio.md).

    ``kind`` says which check failed (`FrameErrorKind`); the message says what was wrong, e.g.
    ``"crc: computed 0x1d0f, frame carries 0x1d0e"``.
    """

    def __init__(self, kind: FrameErrorKind, problem: str):
        self.kind = kind
        self.problem = problem
        super().__init__(f"{kind}: {problem}")
