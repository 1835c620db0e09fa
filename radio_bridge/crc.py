"""CRC-16/CCITT-FALSE, the checksum at the end of every radio frame."""

from __future__ import annotations

import binascii

CRC_INIT = 0xFFFF
"""Initial value of CRC-16/CCITT-FALSE (polynomial 0x1021, not reflected, no final XOR)."""


def crc16_ccitt_false(data: bytes | bytearray | memoryview) -> int:
    """CRC-16/CCITT-FALSE of ``data`` [0..0xFFFF]; ``b"123456789"`` gives 0x29B1.

    Appended most significant byte first, it makes the CRC of the whole frame 0.
    """
    return binascii.crc_hqx(data, CRC_INIT)
