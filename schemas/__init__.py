"""The wire contract (DESIGN §4): message models, the msgpack codec, key expressions, version.

Nothing else in tidemark defines a message, and this package imports nothing of tidemark's::

    from schemas import Command, decode, encode, keys

    payload = encode(Command(sim_time_s=1.5, seq=3, car_id=2, turn_rate_rad_s=0.4, speed_mps=0.3))
    command = decode(payload, Command, context=keys.car_cmd("demo", 2))
"""

from schemas import keys
from schemas.base import Message, Record
from schemas.boundary import BoundaryEstimate
from schemas.camera import CameraFrame, CarPose, CarTruth, TruthPoses
from schemas.car import (
    Command,
    CrossingEvent,
    PeerState,
    SensorSamples,
    Telemetry,
    TelemetrySample,
)
from schemas.codec import decode, encode
from schemas.control import ClockTick, EStop
from schemas.errors import SchemaError
from schemas.export import export_json_schemas
from schemas.registry import KEY_TEMPLATES, MESSAGE_TYPES
from schemas.version import SCHEMA_VERSION

__all__ = [
    "KEY_TEMPLATES",
    "MESSAGE_TYPES",
    "SCHEMA_VERSION",
    "BoundaryEstimate",
    "CameraFrame",
    "CarPose",
    "CarTruth",
    "ClockTick",
    "Command",
    "CrossingEvent",
    "EStop",
    "Message",
    "PeerState",
    "Record",
    "SchemaError",
    "SensorSamples",
    "Telemetry",
    "TelemetrySample",
    "TruthPoses",
    "decode",
    "encode",
    "export_json_schemas",
    "keys",
]
