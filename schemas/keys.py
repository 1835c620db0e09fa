"""Key expressions of the fleet (DESIGN §4): every key is ``tidemark/<fleet>/...``.

Per car, published by the car's agent except ``sensor`` (world or radio bridge)::

    tidemark/<fleet>/car/<id>/sensor      SensorSamples
    tidemark/<fleet>/car/<id>/cmd         Command
    tidemark/<fleet>/car/<id>/peer        PeerState
    tidemark/<fleet>/car/<id>/telemetry   Telemetry
    tidemark/<fleet>/car/<id>/crossing    CrossingEvent

Fleet-wide::

    tidemark/<fleet>/camera/frame         CameraFrame   (base station)
    tidemark/<fleet>/truth/poses          TruthPoses    (simulator only)
    tidemark/<fleet>/clock                ClockTick     (world, lockstep clock)
    tidemark/<fleet>/estop                EStop         (anyone)
    tidemark/<fleet>/boundary/estimate    BoundaryEstimate (base station)

Liveliness tokens: ``tidemark/<fleet>/alive/car/<id>``, ``tidemark/<fleet>/alive/station``,
``.../alive/world``, ``.../alive/bridge``.

Everything a car publishes lives under its own ``car/<id>/``, so an access-control rule per car
is one prefix. A fleet name matches ``[A-Za-z0-9_-]+`` (at most 64 characters); a car id is a
decimal integer ≥ 1 without leading zeros. Builders raise `SchemaError` naming the builder and
the argument; `parse_car_key` / `car_id_from_key` raise it naming the key.
"""

from __future__ import annotations

import functools
import operator
import re
from typing import NamedTuple

from schemas.base import MAX_CAR_ID
from schemas.errors import SchemaError

ROOT = "tidemark"
MAX_FLEET_LENGTH = 64

SENSOR = "sensor"
CMD = "cmd"
PEER = "peer"
TELEMETRY = "telemetry"
CROSSING = "crossing"
CAR_TOPICS = (SENSOR, CMD, PEER, TELEMETRY, CROSSING)
"""The last chunk of a per-car key ``tidemark/<fleet>/car/<id>/<topic>``."""

ALIVE_ROLES = ("car", "station", "world", "bridge")
"""Who holds a liveliness token; only a car's token carries an id."""

CAR_TEMPLATE = ROOT + "/{fleet}/car/{car_id}/{topic}"
CAMERA_FRAME_TEMPLATE = ROOT + "/{fleet}/camera/frame"
TRUTH_POSES_TEMPLATE = ROOT + "/{fleet}/truth/poses"
CLOCK_TEMPLATE = ROOT + "/{fleet}/clock"
ESTOP_TEMPLATE = ROOT + "/{fleet}/estop"
BOUNDARY_ESTIMATE_TEMPLATE = ROOT + "/{fleet}/boundary/estimate"

_FLEET = re.compile(r"[A-Za-z0-9_-]+")
_CAR_ID = re.compile(r"[1-9][0-9]*")


class CarKey(NamedTuple):
    """A parsed per-car key: ``topic`` is one of `CAR_TOPICS`, or ``"alive"`` for a token."""

    fleet: str
    car_id: int
    topic: str


# ------------------------------------------------------------------------------ validation


def check_fleet(fleet: object, context: str = "keys") -> str:
    """The fleet name, or `SchemaError` if it is not ``[A-Za-z0-9_-]+`` of at most 64."""
    if not isinstance(fleet, str):
        raise SchemaError(context, "fleet", f"must be a string, got {type(fleet).__name__}")
    if len(fleet) > MAX_FLEET_LENGTH or not _FLEET.fullmatch(fleet):
        raise SchemaError(
            context,
            "fleet",
            f"must match [A-Za-z0-9_-]+ (at most {MAX_FLEET_LENGTH} characters), got {fleet!r}",
        )
    return fleet


def check_car_id(car_id: object, context: str = "keys") -> int:
    """The car id as an `int`, or `SchemaError` if it is not an integer in 1..2**31 − 1.

    Any integer type is accepted (a numpy integer too), never a bool, float or string.
    """
    try:
        if isinstance(car_id, bool):
            raise TypeError
        car_id = operator.index(car_id)
    except TypeError:
        raise SchemaError(
            context, "car_id", f"must be an integer, got {type(car_id).__name__}"
        ) from None
    if not 1 <= car_id <= MAX_CAR_ID:
        raise SchemaError(context, "car_id", f"must be in 1..{MAX_CAR_ID}, got {car_id}")
    return car_id


def _car(fleet: object, car_id: object, topic: str, context: str) -> str:
    return CAR_TEMPLATE.format(
        fleet=check_fleet(fleet, context), car_id=check_car_id(car_id, context), topic=topic
    )


# -------------------------------------------------------------------------------- builders


def car_sensor(fleet: str, car_id: int) -> str:
    """``tidemark/<fleet>/car/<id>/sensor``: the car's `SensorSamples`."""
    return _car(fleet, car_id, SENSOR, "keys.car_sensor")


def car_cmd(fleet: str, car_id: int) -> str:
    """``tidemark/<fleet>/car/<id>/cmd``: the car's `Command`."""
    return _car(fleet, car_id, CMD, "keys.car_cmd")


def car_peer(fleet: str, car_id: int) -> str:
    """``tidemark/<fleet>/car/<id>/peer``: the car's `PeerState`."""
    return _car(fleet, car_id, PEER, "keys.car_peer")


def car_telemetry(fleet: str, car_id: int) -> str:
    """``tidemark/<fleet>/car/<id>/telemetry``: the car's `Telemetry`."""
    return _car(fleet, car_id, TELEMETRY, "keys.car_telemetry")


def car_crossing(fleet: str, car_id: int) -> str:
    """``tidemark/<fleet>/car/<id>/crossing``: the car's `CrossingEvent`s."""
    return _car(fleet, car_id, CROSSING, "keys.car_crossing")


def camera_frame(fleet: str) -> str:
    """``tidemark/<fleet>/camera/frame``: the base station's `CameraFrame`s."""
    return CAMERA_FRAME_TEMPLATE.format(fleet=check_fleet(fleet, "keys.camera_frame"))


def truth_poses(fleet: str) -> str:
    """``tidemark/<fleet>/truth/poses``: the simulator's `TruthPoses`."""
    return TRUTH_POSES_TEMPLATE.format(fleet=check_fleet(fleet, "keys.truth_poses"))


def clock(fleet: str) -> str:
    """``tidemark/<fleet>/clock``: the world's `ClockTick`s."""
    return CLOCK_TEMPLATE.format(fleet=check_fleet(fleet, "keys.clock"))


def estop(fleet: str) -> str:
    """``tidemark/<fleet>/estop``: `EStop`."""
    return ESTOP_TEMPLATE.format(fleet=check_fleet(fleet, "keys.estop"))


def boundary_estimate(fleet: str) -> str:
    """``tidemark/<fleet>/boundary/estimate``: the station's `BoundaryEstimate`."""
    return BOUNDARY_ESTIMATE_TEMPLATE.format(fleet=check_fleet(fleet, "keys.boundary_estimate"))


def alive(fleet: str, role: str, car_id: int | None = None) -> str:
    """Liveliness token: ``tidemark/<fleet>/alive/car/<id>`` or ``.../alive/<role>`` for
    ``station``, ``world``, ``bridge``. A car needs its id; the others take none."""
    context = "keys.alive"
    fleet = check_fleet(fleet, context)
    if role not in ALIVE_ROLES:
        raise SchemaError(context, "role", f"must be one of {', '.join(ALIVE_ROLES)}, got {role!r}")
    if role == "car":
        if car_id is None:
            raise SchemaError(context, "car_id", "a car's token needs its car id")
        return f"{ROOT}/{fleet}/alive/car/{check_car_id(car_id, context)}"
    if car_id is not None:
        raise SchemaError(context, "car_id", f"a {role}'s token takes no car id, got {car_id!r}")
    return f"{ROOT}/{fleet}/alive/{role}"


# -------------------------------------------------------------------------------- patterns


def all_cars(fleet: str, topic: str) -> str:
    """Every car's key of one topic: ``tidemark/<fleet>/car/*/<topic>``, e.g. all peers."""
    context = "keys.all_cars"
    if topic not in CAR_TOPICS:
        raise SchemaError(
            context, "topic", f"must be one of {', '.join(CAR_TOPICS)}, got {topic!r}"
        )
    return CAR_TEMPLATE.format(fleet=check_fleet(fleet, context), car_id="*", topic=topic)


def car_all(fleet: str, car_id: int) -> str:
    """Everything of one car: ``tidemark/<fleet>/car/<id>/*`` (an access-control prefix)."""
    return _car(fleet, car_id, "*", "keys.car_all")


def all_alive(fleet: str) -> str:
    """Every liveliness token of a fleet: ``tidemark/<fleet>/alive/**``."""
    return f"{ROOT}/{check_fleet(fleet, 'keys.all_alive')}/alive/**"


def all_alive_cars(fleet: str) -> str:
    """Every car's liveliness token: ``tidemark/<fleet>/alive/car/*``."""
    return f"{ROOT}/{check_fleet(fleet, 'keys.all_alive_cars')}/alive/car/*"


def fleet_all(fleet: str) -> str:
    """Every key of a fleet: ``tidemark/<fleet>/**`` (the recorder's subscription)."""
    return f"{ROOT}/{check_fleet(fleet, 'keys.fleet_all')}/**"


# --------------------------------------------------------------------------------- parsing


def parse_car_key(key: object) -> CarKey:
    """Fleet, car id and topic of ``tidemark/<fleet>/car/<id>/<topic>`` (topic one of
    `CAR_TOPICS`) or of a car's token ``tidemark/<fleet>/alive/car/<id>`` (topic ``"alive"``).

    Raises `SchemaError` naming the key and the chunk that is wrong: not a string, another root,
    a bad fleet, an id that is not canonical decimal in 1..2**31 − 1 (``01``, ``+1``, ``*``), an
    unknown topic, missing or extra chunks.
    """
    if not isinstance(key, str):
        raise SchemaError(
            "keys.parse_car_key", "key", f"must be a string, got {type(key).__name__}"
        )
    return _parse_car_key(key)


@functools.lru_cache(maxsize=4096)  # a fleet's keys are few; every message names one
def _parse_car_key(key: str) -> CarKey:
    chunks = key.split("/")
    if chunks[0] != ROOT:
        raise SchemaError(key, "", f"not a tidemark key: must start with {ROOT + '/'!r}")
    if len(chunks) == 5 and chunks[2] == "car":
        fleet, raw_id, topic = chunks[1], chunks[3], chunks[4]
        if topic not in CAR_TOPICS:
            raise SchemaError(
                key, "topic", f"must be one of {', '.join(CAR_TOPICS)}, got {topic!r}"
            )
    elif len(chunks) == 5 and chunks[2:4] == ["alive", "car"]:
        fleet, raw_id, topic = chunks[1], chunks[4], "alive"
    else:
        raise SchemaError(
            key,
            "",
            f"not a car's key: expected {ROOT}/<fleet>/car/<id>/<topic> "
            f"or {ROOT}/<fleet>/alive/car/<id>",
        )
    check_fleet(fleet, key)
    if not _CAR_ID.fullmatch(raw_id):
        raise SchemaError(
            key, "car_id", f"must be a decimal integer ≥ 1 without leading zeros, got {raw_id!r}"
        )
    if len(raw_id) > len(str(MAX_CAR_ID)):  # before int(): huge digit strings are slow
        raise SchemaError(key, "car_id", f"must be in 1..{MAX_CAR_ID}, got {raw_id}")
    return CarKey(fleet, check_car_id(int(raw_id), key), topic)


def car_id_from_key(key: object) -> int:
    """The car id in a per-car key or a car's liveliness token (see `parse_car_key`)."""
    return parse_car_key(key).car_id
