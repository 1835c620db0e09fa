"""Every message type on the wire, by the name the envelope's ``"t"`` carries, and its key.

The name is the model's class name. A message type exists on the wire only once it is listed
here: `schemas.codec` encodes and decodes exactly these, `schemas.export` exports exactly these.
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType

from schemas import keys
from schemas.base import Message
from schemas.boundary import BoundaryEstimate
from schemas.camera import CameraFrame, TruthPoses
from schemas.car import Command, CrossingEvent, PeerState, SensorSamples, Telemetry
from schemas.control import ClockTick, EStop

_KEYS: dict[type[Message], str] = {
    SensorSamples: keys.CAR_TEMPLATE.replace("{topic}", keys.SENSOR),
    Command: keys.CAR_TEMPLATE.replace("{topic}", keys.CMD),
    PeerState: keys.CAR_TEMPLATE.replace("{topic}", keys.PEER),
    Telemetry: keys.CAR_TEMPLATE.replace("{topic}", keys.TELEMETRY),
    CrossingEvent: keys.CAR_TEMPLATE.replace("{topic}", keys.CROSSING),
    CameraFrame: keys.CAMERA_FRAME_TEMPLATE,
    TruthPoses: keys.TRUTH_POSES_TEMPLATE,
    ClockTick: keys.CLOCK_TEMPLATE,
    EStop: keys.ESTOP_TEMPLATE,
    BoundaryEstimate: keys.BOUNDARY_ESTIMATE_TEMPLATE,
}

MESSAGE_TYPES: Mapping[str, type[Message]] = MappingProxyType({m.__name__: m for m in _KEYS})
"""Type name (the envelope's ``"t"``) → model."""

KEY_TEMPLATES: Mapping[str, str] = MappingProxyType({m.__name__: k for m, k in _KEYS.items()})
"""Type name → the key expression it is published on, with ``{fleet}`` and ``{car_id}``."""
