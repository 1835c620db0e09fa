"""The serial radio link to real cars: frames, their byte encoding, a stream reader, link
statistics, the car firmware's behaviour and the link budget (docs/radio.md); the bridge's
up- and downlink (`radio_bridge.uplink`, `radio_bridge.downlink`) and the car emulator
(`radio_bridge.emulator`).

All of that is pure code, no I/O and no clock reads. The shells are apart and not imported
here: ``tidemark bridge`` (`radio_bridge.process`), ``tidemark emulate-cars``
(`radio_bridge.emulator_process`) and their serial port (`radio_bridge.serial_link`). The
bridge feeds `FrameReader` what the serial port delivers and writes what `encode_frame`
returns; the car emulator runs `CarFirmware`::

    from radio_bridge import CommandFrame, FrameReader, encode_frame

    wire = encode_frame(CommandFrame(car_id=2, seq=7, command_seq=3, turn_rate_rad_s=0.4,
                                     speed_mps=0.3))
    frames = FrameReader().feed(wire)
"""

from radio_bridge.budget import LinkBudget, budget_table, frame_size_table, link_budget
from radio_bridge.cobs import cobs_decode, cobs_encode
from radio_bridge.crc import crc16_ccitt_false
from radio_bridge.errors import FRAME_ERROR_KINDS, FrameError
from radio_bridge.firmware import (
    COMMAND_TIMEOUT_S,
    REPEAT_FRAMES,
    TURN_TIMEOUT_S,
    CarFirmware,
    DriveOutput,
)
from radio_bridge.frames import (
    BROADCAST_CAR_ID,
    MAX_RADIO_CAR_ID,
    MAX_SAMPLES_PER_FRAME,
    MIN_RADIO_CAR_ID,
    PROTOCOL_VERSION,
    CommandFrame,
    Direction,
    EStopFrame,
    Frame,
    FrameType,
    PoseFrame,
    SensorFrame,
    StatusFrame,
    WatchdogState,
)
from radio_bridge.link import LinkMonitor, LinkStats
from radio_bridge.protocol import (
    MAX_ENCODED_FRAME_BYTES,
    decode_frame,
    encode_frame,
    pack_frame,
    raw_frame_size,
    unpack_frame,
    wire_frame_size,
)
from radio_bridge.stream import FrameReader

__all__ = [
    "BROADCAST_CAR_ID",
    "COMMAND_TIMEOUT_S",
    "REPEAT_FRAMES",
    "TURN_TIMEOUT_S",
    "FRAME_ERROR_KINDS",
    "MAX_ENCODED_FRAME_BYTES",
    "MAX_RADIO_CAR_ID",
    "MAX_SAMPLES_PER_FRAME",
    "MIN_RADIO_CAR_ID",
    "PROTOCOL_VERSION",
    "CarFirmware",
    "CommandFrame",
    "Direction",
    "DriveOutput",
    "EStopFrame",
    "Frame",
    "FrameError",
    "FrameReader",
    "FrameType",
    "LinkBudget",
    "LinkMonitor",
    "LinkStats",
    "PoseFrame",
    "SensorFrame",
    "StatusFrame",
    "WatchdogState",
    "budget_table",
    "cobs_decode",
    "cobs_encode",
    "crc16_ccitt_false",
    "decode_frame",
    "encode_frame",
    "frame_size_table",
    "link_budget",
    "pack_frame",
    "raw_frame_size",
    "unpack_frame",
    "wire_frame_size",
]
