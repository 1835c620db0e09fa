"""The msgpack codec of the wire contract (DESIGN §4, principle 6).

A payload is the msgpack map ``{"v": SCHEMA_VERSION, "t": <type name>, "d": <fields>}``, the
fields being the model's JSON-mode dump (so the JSON Schemas of `schemas.export` describe ``d``
exactly). `decode` checks the envelope, then the fields, and raises nothing but `SchemaError`
for any payload, however malformed: a receiver drops it, counts it and logs it once per kind.
"""

from __future__ import annotations

import reprlib
from typing import Any, TypeVar

import msgpack
from pydantic import ValidationError

from schemas.base import Message
from schemas.errors import SchemaError
from schemas.registry import MESSAGE_TYPES
from schemas.version import SCHEMA_VERSION

M = TypeVar("M", bound=Message)

ENVELOPE_KEYS = ("v", "t", "d")

_MODELS = dict(MESSAGE_TYPES)  # a plain dict: faster lookups than the read-only proxy

_repr = reprlib.Repr()
_repr.maxstring = 40
_repr.maxother = 40


def encode(msg: Message) -> bytes:
    """The payload of one message. Raises `TypeError` for anything not a registered message."""
    name = type(msg).__name__
    if _MODELS.get(name) is not type(msg):
        raise TypeError(f"not a registered message type: {type(msg).__qualname__}")
    return msgpack.packb({"v": SCHEMA_VERSION, "t": name, "d": msg.model_dump(mode="json")})


def encode_fields(message_type: type[Message], fields: dict[str, Any]) -> bytes:
    """The payload of a `message_type` message with `fields` (every field, by name, as JSON
    values), without building the model: for a sender's hot path whose values are valid by
    construction (the world's samples, an agent's commands). It is not validated here; the
    receiver validates it as every payload. Raises `TypeError` for an unregistered type."""
    name = message_type.__name__
    if _MODELS.get(name) is not message_type:
        raise TypeError(f"not a registered message type: {message_type!r}")
    return msgpack.packb({"v": SCHEMA_VERSION, "t": name, "d": fields})


def decode(
    payload: bytes | bytearray | memoryview,
    expected: type[M] | None = None,
    *,
    context: str = "payload",
) -> M:
    """The message in a payload, validated; `SchemaError` if anything is wrong.

    ``expected``: the one type the key carries (the payload's type name must be its name);
    ``None`` accepts any registered type. ``context`` names where the payload came from,
    usually its key expression, and starts the error's message.
    """
    try:
        envelope = msgpack.unpackb(payload)
    except Exception as exc:  # msgpack raises several kinds on bad input; all mean "not msgpack"
        detail = f": {_repr.repr(str(exc))[1:-1]}" if str(exc) else ""
        raise SchemaError(context, "", f"not msgpack: {type(exc).__name__}{detail}") from None
    # The fast path: a well-formed envelope of the expected type goes straight to validation.
    if type(envelope) is dict and len(envelope) == len(ENVELOPE_KEYS):
        version = envelope.get("v")
        name = envelope.get("t")
        body = envelope.get("d")
        model = _MODELS.get(name) if type(name) is str else None
        if (
            type(version) is int
            and version == SCHEMA_VERSION
            and model is not None
            and (expected is None or model is expected)
            and type(body) is dict
        ):
            try:
                return model.model_validate(body)  # type: ignore[return-value]
            except ValidationError as exc:
                errors = [(_field(name, e["loc"]), _problem(e)) for e in exc.errors()]
                raise SchemaError(context, *errors[0], errors) from None
    _reject_envelope(envelope, expected, context)
    raise AssertionError("unreachable: _reject_envelope always raises")  # pragma: no cover


def _reject_envelope(envelope: Any, expected: type[Message] | None, context: str) -> None:
    """Raise the `SchemaError` that says what is wrong with an envelope (or `TypeError` for an
    ``expected`` that is not a message type)."""
    if expected is not None and _MODELS.get(expected.__name__) is not expected:
        raise TypeError(f"not a registered message type: {expected!r}")
    if not isinstance(envelope, dict):
        raise SchemaError(
            context, "", f"not a map: the envelope must be a msgpack map, got {_kind(envelope)}"
        )
    if "v" not in envelope:
        raise SchemaError(context, "v", "missing envelope key: the schema version")
    version = envelope["v"]
    if type(version) is not int:
        raise SchemaError(
            context, "v", f"wrong type: schema version must be an integer, got {_kind(version)}"
        )
    if version != SCHEMA_VERSION:
        raise SchemaError(
            context, "v", f"unsupported schema version {version} (expected {SCHEMA_VERSION})"
        )

    if "t" not in envelope:
        raise SchemaError(context, "t", "missing envelope key: the message type")
    name = envelope["t"]
    if type(name) is not str:
        raise SchemaError(
            context, "t", f"wrong type: message type must be a string, got {_kind(name)}"
        )
    model = _MODELS.get(name)
    if model is None:
        raise SchemaError(context, "t", f"unknown message type {_repr.repr(name)}")
    if expected is not None and model is not expected:
        raise SchemaError(
            context, "t", f"unexpected message type {name!r} (expected {expected.__name__!r})"
        )

    if "d" not in envelope:
        raise SchemaError(context, "d", "missing envelope key: the message fields")
    extra = sorted(_repr.repr(k) for k in envelope if k not in ENVELOPE_KEYS)
    if extra:
        raise SchemaError(context, "", f"unknown envelope keys: {', '.join(extra)}")
    raise SchemaError(
        context, "d", f"wrong type: message fields must be a map, got {_kind(envelope['d'])}"
    )


def _kind(value: Any) -> str:
    """What a msgpack value is, in msgpack's words where they differ from Python's."""
    names = {dict: "map", list: "array", str: "string", bytes: "binary", type(None): "nil"}
    return names.get(type(value), type(value).__name__)


def _field(name: str, loc: tuple[int | str, ...]) -> str:
    """``Type.field[2].sub`` from a pydantic error location."""
    text = name
    for part in loc:
        text += f"[{part}]" if isinstance(part, int) else f".{part}"
    return text


def _problem(error: Any) -> str:
    kind = error["type"]
    got = error.get("input")
    if kind == "missing":
        return "missing field"
    if kind == "extra_forbidden":
        return "unknown field"
    if kind == "finite_number":
        return f"not a finite number: got {got!r} (NaN and ±inf are rejected)"
    message = error["msg"]
    if kind == "value_error":  # a validator's own message already says what it got
        return message.removeprefix("Value error, ")
    message = message[:1].lower() + message[1:]
    if kind.endswith("_type"):
        message = f"wrong type: {message}"
    return f"{message}, got {_kind(got)} {_repr.repr(got)}"
