"""Consistent Overhead Byte Stuffing (Cheshire & Baker, 1999): frames without zero bytes.

An encoded frame contains no 0x00, so 0x00 can delimit frames on the serial line: a receiver
that starts mid-frame, or loses bytes, is back in step at the next 0x00.

The encoding is a series of blocks, each a code byte ``k`` (1..255) followed by ``k − 1``
non-zero data bytes; every block with ``k < 255`` stands for its data followed by one zero,
except the last block, whose zero is not part of the data. Data of ``n`` bytes encodes to
``n + 1 + ⌊n / 254⌋`` bytes at most: one byte more for any frame shorter than 254 bytes.
"""

from __future__ import annotations

from radio_bridge.errors import FrameError

DELIMITER = 0x00
"""The byte that ends every frame on the wire."""
_FULL_BLOCK = 254
"""Data bytes in a block whose code is 0xFF (a block with no implied zero)."""


def cobs_encode(data: bytes | bytearray | memoryview) -> bytes:
    """``data`` (any bytes) as COBS blocks, with no 0x00 in them; the delimiter is not added."""
    out = bytearray()
    runs = bytes(data).split(b"\x00")
    for index, run in enumerate(runs):
        start = 0
        while len(run) - start >= _FULL_BLOCK:
            out.append(0xFF)
            out += run[start : start + _FULL_BLOCK]
            start += _FULL_BLOCK
        rest = run[start:]
        if index == len(runs) - 1 and start > 0 and not rest:
            break  # data ending in a full block needs no empty block after it
        out.append(len(rest) + 1)
        out += rest
    return bytes(out)


def cobs_decode(encoded: bytes | bytearray | memoryview) -> bytes:
    """The data ``encoded`` (one frame's COBS blocks, without the delimiter) stands for.

    Raises `FrameError` (kind ``"cobs"``) when ``encoded`` is empty, holds a 0x00, or has a
    code byte that runs past its end.
    """
    encoded = bytes(encoded)
    if not encoded:
        raise FrameError("cobs", "empty frame: no COBS code byte")
    out = bytearray()
    position = 0
    while position < len(encoded):
        code = encoded[position]
        if code == DELIMITER:
            raise FrameError("cobs", f"0x00 at offset {position} inside a frame")
        end = position + code
        if end > len(encoded):
            raise FrameError(
                "cobs",
                f"code byte {code} at offset {position} runs past the frame's end "
                f"({len(encoded)} bytes)",
            )
        block = encoded[position + 1 : end]
        if DELIMITER in block:
            raise FrameError(
                "cobs", f"0x00 at offset {position + 1 + block.index(0)} inside a frame"
            )
        out += block
        position = end
        if code != 0xFF and position < len(encoded):
            out.append(0)
    return bytes(out)
