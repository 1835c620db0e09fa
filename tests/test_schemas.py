"""The wire contract (schemas/): models, codec, key expressions, JSON Schema export and its CLI."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path
from typing import Any

import msgpack
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from pydantic import BaseModel, ValidationError

from schemas import (
    KEY_TEMPLATES,
    MESSAGE_TYPES,
    SCHEMA_VERSION,
    BoundaryEstimate,
    CameraFrame,
    CarPose,
    CarTruth,
    ClockTick,
    Command,
    CrossingEvent,
    EStop,
    Message,
    PeerState,
    SchemaError,
    SensorSamples,
    Telemetry,
    TelemetrySample,
    TruthPoses,
    decode,
    encode,
    export_json_schemas,
    keys,
)
from schemas.base import MAX_CAR_ID, MAX_COUNT
from schemas.codec import encode_fields
from tidemark.flood import junk_payloads

REPO = Path(__file__).resolve().parents[1]

# ------------------------------------------------------------------------------ strategies


def finite(lo: float = -1e3, hi: float = 1e3) -> st.SearchStrategy[float]:
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


times = finite(0.0, 1e6)
ids = st.integers(1, MAX_CAR_ID)
counts = st.integers(0, MAX_COUNT)
adc = st.integers(0, 1023)
sides = st.sampled_from([-1, 0, 1])
modes = st.sampled_from(["tracking", "lost", "recovering"])
names = st.from_regex(r"[A-Za-z0-9_-]{1,64}", fullmatch=True)

car_poses = st.builds(CarPose, car_id=ids, x_m=finite(), y_m=finite(), heading_rad=finite())
car_truths = st.builds(
    CarTruth, car_id=ids, x_m=finite(), y_m=finite(), heading_rad=finite(), speed_mps=finite()
)


def crossing(x_m: st.SearchStrategy, y_m: st.SearchStrategy) -> st.SearchStrategy:
    return st.builds(
        CrossingEvent,
        sim_time_s=times,
        seq=counts,
        car_id=ids,
        side=st.sampled_from([-1, 1]),
        crossing_time_s=times,
        x_m=x_m,
        y_m=y_m,
        sigma_m=st.none() | times,
        margin=times,
    )


TELEMETRY_SAMPLE = {
    "sim_time_s": 2.0,
    "z_raw": 500,
    "z_filt": 480.5,
    "u_cusum": 10.0,
    "l_cusum": -3.0,
    "side": 1,
    "crossed": False,
    "mode": "tracking",
    "turn_rate_cmd_rad_s": 2.0,
    "speed_cmd_mps": 0.3,
}


telemetry_samples = st.builds(
    TelemetrySample,
    sim_time_s=st.just(0.0),
    z_raw=adc,
    z_filt=finite(0.0, 1023.0),
    u_cusum=finite(0.0, 1e6),
    l_cusum=finite(-1e6, 0.0),
    side=sides,
    crossed=st.booleans(),
    mode=modes,
    turn_rate_cmd_rad_s=finite(),
    speed_cmd_mps=finite(0.0, 10.0),
)

STRATEGIES: dict[type[Message], st.SearchStrategy] = {
    SensorSamples: st.builds(
        SensorSamples,
        sim_time_s=times,
        seq=counts,
        car_id=ids,
        sample_period_s=finite(1e-6, 10.0),
        samples=st.lists(adc, min_size=1, max_size=64),
        tick=st.none() | counts,
        camera_frames=st.none() | counts,
    ),
    Command: st.builds(
        Command,
        sim_time_s=times,
        seq=counts,
        car_id=ids,
        turn_rate_rad_s=finite(),
        speed_mps=finite(0.0, 10.0),
        for_tick=st.none() | counts,
    ),
    PeerState: st.builds(
        PeerState,
        sim_time_s=times,
        seq=counts,
        car_id=ids,
        measured_at_s=times,
        x_m=finite(),
        y_m=finite(),
        heading_rad=finite(),
        speed_mps=finite(0.0, 10.0),
        progress_m=finite(),
        role=st.sampled_from(["lead", "follower"]),
        mode=modes,
    ),
    Telemetry: st.builds(
        Telemetry,
        sim_time_s=times,
        seq=counts,
        car_id=ids,
        samples=st.lists(telemetry_samples, min_size=1, max_size=8).map(
            lambda rows: [r.model_copy(update={"sim_time_s": 0.02 * k}) for k, r in enumerate(rows)]
        ),
        messages_received=counts,
        messages_invalid=counts,
        messages_dropped=counts,
        deadline_misses=counts,
        samples_rejected=counts,
        crossings_detected=counts,
        lost_events=counts,
        recoveries=counts,
    ),
    CrossingEvent: crossing(st.none(), st.none()) | crossing(finite(), finite()),
    CameraFrame: st.builds(
        CameraFrame,
        sim_time_s=times,
        seq=counts,
        frame_index=counts,
        capture_time_s=times,
        poses=st.lists(car_poses, max_size=8, unique_by=lambda pose: pose.car_id),
    ),
    TruthPoses: st.builds(
        TruthPoses,
        sim_time_s=times,
        seq=counts,
        cars=st.lists(car_truths, max_size=8, unique_by=lambda car: car.car_id),
    ),
    ClockTick: st.builds(
        ClockTick,
        sim_time_s=times,
        seq=counts,
        tick=counts,
        dt_s=finite(1e-6, 10.0),
    ),
    EStop: st.builds(
        EStop,
        sim_time_s=times,
        seq=counts,
        source=names,
        reason=st.text(max_size=256),
        engaged=st.booleans(),
    ),
    BoundaryEstimate: st.sampled_from([0, 2, 3, 7, 12]).flatmap(
        lambda n: st.builds(
            BoundaryEstimate,
            sim_time_s=times,
            seq=counts,
            index=counts,
            closed=st.booleans(),
            x_m=st.lists(finite(), min_size=n, max_size=n),
            y_m=st.lists(finite(), min_size=n, max_size=n),
            band_m=st.lists(times, min_size=n, max_size=n),
            covered=st.lists(st.booleans(), min_size=n, max_size=n),
            crossings_used=counts,
            side_offset_m=finite(),
        )
    ),
}

messages = st.one_of(*STRATEGIES.values())


def command(**changes: Any) -> Command:
    fields = dict(sim_time_s=1.5, seq=3, car_id=2, turn_rate_rad_s=0.4, speed_mps=0.3)
    return Command(**(fields | changes))


def payload(envelope: Any) -> bytes:
    return msgpack.packb(envelope)


def command_envelope(**body_changes: Any) -> dict[str, Any]:
    body = command().model_dump(mode="json") | body_changes
    return {
        "v": SCHEMA_VERSION,
        "t": "Command",
        "d": {k: v for k, v in body.items() if v is not ...},
    }


# ------------------------------------------------------------------------------ the models


def test_every_message_type_has_a_strategy():
    assert set(STRATEGIES) == set(MESSAGE_TYPES.values())
    assert all(name == model.__name__ for name, model in MESSAGE_TYPES.items())


def _models() -> list[type[BaseModel]]:
    return [*MESSAGE_TYPES.values(), CarPose, CarTruth]


@pytest.mark.parametrize("model", _models(), ids=lambda m: m.__name__)
def test_every_field_says_its_unit(model):
    for name, field in model.model_fields.items():
        description = field.description or ""
        assert "[" in description and description.endswith("]"), f"{model.__name__}.{name}"
    if issubclass(model, Message):
        assert {"sim_time_s", "seq"} <= set(model.model_fields)


@pytest.mark.parametrize("model", _models(), ids=lambda m: m.__name__)
def test_models_are_frozen_strict_and_closed(model):
    config = model.model_config
    assert config["extra"] == "forbid"
    assert config["frozen"] is True
    assert config["allow_inf_nan"] is False
    assert config["strict"] is True


def test_a_message_cannot_be_changed():
    msg = command()
    with pytest.raises(ValidationError, match="frozen"):
        msg.speed_mps = 1.0  # type: ignore[misc]
    samples = SensorSamples(sim_time_s=1, seq=0, car_id=1, sample_period_s=0.02, samples=[1, 2])
    assert samples.samples == (1, 2)  # a tuple: nothing inside can change either


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_construction_rejects_non_finite_numbers(value):
    with pytest.raises(ValidationError, match="finite number"):
        command(turn_rate_rad_s=value)
    with pytest.raises(ValidationError, match="finite number"):
        CarPose(car_id=1, x_m=0.0, y_m=value, heading_rad=0.0)


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        ({"car_id": 0}, "greater than or equal to 1"),
        ({"seq": -1}, "greater than or equal to 0"),
        ({"sim_time_s": -0.1}, "greater than or equal to 0"),
        ({"speed_mps": -0.01}, "greater than or equal to 0"),
        ({"for_tick": -1}, "greater than or equal to 0"),
        ({"car_id": 1.0}, "valid integer"),
        ({"car_id": True}, "valid integer"),
        ({"speed_mps": "0.3"}, "valid number"),
    ],
)
def test_construction_enforces_bounds_and_types(changes, match):
    with pytest.raises(ValidationError, match=match):
        command(**changes)


# ------------------------------------------------------------------------------ round trip


@pytest.mark.parametrize("model", list(STRATEGIES), ids=lambda m: m.__name__)
@given(data=st.data())
def test_every_message_type_round_trips(model, data):
    msg = data.draw(STRATEGIES[model])
    encoded = encode(msg)
    assert isinstance(encoded, bytes)
    for decoded in (decode(encoded, model), decode(encoded)):
        assert type(decoded) is model
        assert decoded == msg
    assert encode(decode(encoded)) == encoded


@pytest.mark.parametrize("model", list(STRATEGIES), ids=lambda m: m.__name__)
@given(data=st.data())
def test_a_message_sent_as_its_fields_is_the_same_message(model, data):
    """`encode_fields` (a hot path's unvalidated encoding) gives what `encode` of the model
    gives, field for field, for every valid message."""
    msg = data.draw(STRATEGIES[model])
    fields = msg.model_dump(mode="json")
    assert decode(encode_fields(model, fields), model) == msg
    assert msgpack.unpackb(encode_fields(model, fields)) == msgpack.unpackb(encode(msg))


def test_fields_of_an_unregistered_type_are_refused():
    class Stranger(Message):
        pass

    with pytest.raises(TypeError, match="not a registered message type"):
        encode_fields(Stranger, {"sim_time_s": 0.0, "seq": 0})


def test_the_envelope_is_plain_msgpack():
    msg = command(for_tick=7)
    envelope = msgpack.unpackb(encode(msg))
    assert envelope == {"v": SCHEMA_VERSION, "t": "Command", "d": msg.model_dump(mode="json")}
    assert envelope["d"]["for_tick"] == 7


def test_a_client_may_send_an_integer_where_a_float_is_expected():
    raw = command_envelope(speed_mps=0, turn_rate_rad_s=-1)
    decoded = decode(payload(raw), Command)
    assert decoded.speed_mps == 0.0 and isinstance(decoded.speed_mps, float)
    assert decoded.turn_rate_rad_s == -1.0


def test_optional_fields_may_be_left_out():
    body = command_envelope(for_tick=...)
    assert "for_tick" not in body["d"]
    assert decode(payload(body), Command).for_tick is None


# ------------------------------------------------------------------------------ rejections


def test_schema_error_is_a_value_error_naming_context_field_and_problem():
    with pytest.raises(SchemaError) as caught:
        decode(payload(command_envelope(speed_mps=-1.0)), Command, context="tidemark/f/car/2/cmd")
    error = caught.value
    assert isinstance(error, ValueError)
    assert error.context == "tidemark/f/car/2/cmd"
    assert error.field == "Command.speed_mps"
    assert "greater than or equal to 0" in error.problem
    assert str(error).startswith("tidemark/f/car/2/cmd: Command.speed_mps: ")


def test_every_invalid_field_is_listed():
    raw = command_envelope(speed_mps=-1.0, car_id=0, bogus=1)
    with pytest.raises(SchemaError, match=r"and 2 more") as caught:
        decode(payload(raw), Command)
    fields = {field for field, _ in caught.value.errors}
    assert fields == {"Command.speed_mps", "Command.car_id", "Command.bogus"}


@pytest.mark.parametrize(
    ("version", "match"),
    [
        (SCHEMA_VERSION + 1, rf"v: unsupported schema version {SCHEMA_VERSION + 1} \(expected"),
        (0, r"v: unsupported schema version 0"),
        (-1, r"v: unsupported schema version -1"),
        (str(SCHEMA_VERSION), r"v: wrong type: schema version must be an integer, got string"),
        (float(SCHEMA_VERSION), r"v: wrong type: .* got float"),
        (True, r"v: wrong type: .* got bool"),
        (None, r"v: wrong type: .* got nil"),
    ],
)
def test_rejects_another_schema_version(version, match):
    raw = command_envelope() | {"v": version}
    with pytest.raises(SchemaError, match=match):
        decode(payload(raw), Command)
    with pytest.raises(SchemaError, match=match):
        decode(payload(raw))


@pytest.mark.parametrize(
    ("name", "match"),
    [
        ("Nope", r"t: unknown message type 'Nope'"),
        ("command", r"t: unknown message type 'command'"),
        ("CarPose", r"t: unknown message type 'CarPose'"),  # a part of a message, not one
        ("", r"t: unknown message type ''"),
        (7, r"t: wrong type: message type must be a string, got int"),
        (b"Command", r"t: wrong type: message type must be a string, got binary"),
    ],
)
def test_rejects_an_unknown_type_name(name, match):
    raw = command_envelope() | {"t": name}
    with pytest.raises(SchemaError, match=match):
        decode(payload(raw))


def test_rejects_a_type_the_key_does_not_carry():
    done = encode(ClockTick(sim_time_s=1.0, seq=0, tick=4, dt_s=0.02))
    with pytest.raises(SchemaError, match=r"t: unexpected message type 'ClockTick' .*'Command'"):
        decode(done, Command, context="tidemark/f/car/1/cmd")
    assert decode(done, ClockTick).tick == 4


def test_rejects_fields_of_another_type_under_a_type_name():
    raw = {"v": SCHEMA_VERSION, "t": "ClockTick", "d": command().model_dump(mode="json")}
    with pytest.raises(
        SchemaError,
        match=r"ClockTick\.tick: missing field \(and 5 more: ClockTick\.dt_s, ",
    ):
        decode(payload(raw), ClockTick)


@pytest.mark.parametrize("field", ["sim_time_s", "seq", "car_id", "turn_rate_rad_s", "speed_mps"])
def test_rejects_a_missing_field(field):
    with pytest.raises(SchemaError, match=rf"Command\.{field}: missing field") as caught:
        decode(payload(command_envelope(**{field: ...})), Command)
    assert caught.value.field == f"Command.{field}"


@pytest.mark.parametrize(
    ("model", "body", "match"),
    [
        (Command, {"speed_mps": "fast"}, r"Command\.speed_mps: wrong type: .*got string 'fast'"),
        (Command, {"speed_mps": None}, r"Command\.speed_mps: wrong type: .*got nil"),
        (Command, {"speed_mps": True}, r"Command\.speed_mps: wrong type: .*got bool"),
        (Command, {"speed_mps": [0.3]}, r"Command\.speed_mps: wrong type: .*got array"),
        (Command, {"car_id": 1.5}, r"Command\.car_id: wrong type: .*integer, got float"),
        (Command, {"car_id": 1.0}, r"Command\.car_id: wrong type: .*integer, got float"),
        (Command, {"car_id": "1"}, r"Command\.car_id: wrong type: .*integer, got string"),
        (Command, {"car_id": True}, r"Command\.car_id: wrong type: .*integer, got bool"),
        (Command, {"for_tick": 1.5}, r"Command\.for_tick: wrong type"),
        (Command, {"car_id": b"\x01"}, r"Command\.car_id: wrong type: .*got binary"),
    ],
)
def test_rejects_a_field_of_the_wrong_type(model, body, match):
    with pytest.raises(SchemaError, match=match):
        decode(payload(command_envelope(**body)), model)


def test_rejects_wrong_types_inside_sequences_and_nested_models():
    samples = {
        "v": SCHEMA_VERSION,
        "t": "SensorSamples",
        "d": {"sim_time_s": 1.0, "seq": 0, "car_id": 1},
    }
    samples["d"] |= {"sample_period_s": 0.02, "samples": [500, "501", 502.0]}
    with pytest.raises(SchemaError, match=r"SensorSamples\.samples\[1\]: wrong type") as caught:
        decode(payload(samples), SensorSamples)
    assert [field for field, _ in caught.value.errors] == [
        "SensorSamples.samples[1]",
        "SensorSamples.samples[2]",
    ]
    frame = encode(CameraFrame(sim_time_s=1, seq=0, frame_index=0, capture_time_s=1, poses=[]))
    raw = msgpack.unpackb(frame)
    raw["d"]["poses"] = [{"car_id": 1, "x_m": 0.0, "y_m": "0", "heading_rad": 0.0}]
    with pytest.raises(SchemaError, match=r"CameraFrame\.poses\[0\]\.y_m: wrong type"):
        decode(payload(raw), CameraFrame)
    raw["d"]["poses"] = {"car_id": 1}
    with pytest.raises(SchemaError, match=r"CameraFrame\.poses: wrong type"):
        decode(payload(raw), CameraFrame)


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_rejects_nan_and_inf_on_the_wire(value):
    # msgpack carries IEEE doubles, NaN and inf included: the model must refuse them.
    raw = payload(command_envelope(turn_rate_rad_s=value))
    assert not math.isfinite(msgpack.unpackb(raw)["d"]["turn_rate_rad_s"])
    with pytest.raises(SchemaError, match=r"Command\.turn_rate_rad_s: not a finite number"):
        decode(raw, Command)

    pose = {"car_id": 3, "x_m": value, "y_m": 0.0, "heading_rad": 0.0}
    body = {"sim_time_s": 1.0, "seq": 0, "frame_index": 0, "capture_time_s": 1.0, "poses": [pose]}
    raw = payload({"v": SCHEMA_VERSION, "t": "CameraFrame", "d": body})
    with pytest.raises(SchemaError, match=r"CameraFrame\.poses\[0\]\.x_m: not a finite number"):
        decode(raw, CameraFrame)


def test_rejects_nan_in_a_single_precision_float():
    raw = msgpack.packb(command_envelope(speed_mps=math.nan), use_single_float=True)
    with pytest.raises(SchemaError, match=r"Command\.speed_mps: not a finite number"):
        decode(raw, Command)


def test_rejects_an_extra_field():
    with pytest.raises(SchemaError, match=r"Command\.heading_rad: unknown field"):
        decode(payload(command_envelope(heading_rad=0.1)), Command)
    pose = {"car_id": 3, "x_m": 0.0, "y_m": 0.0, "heading_rad": 0.0, "z_m": 0.0}
    body = {"sim_time_s": 1.0, "seq": 0, "frame_index": 0, "capture_time_s": 1.0, "poses": [pose]}
    with pytest.raises(SchemaError, match=r"CameraFrame\.poses\[0\]\.z_m: unknown field"):
        decode(payload({"v": SCHEMA_VERSION, "t": "CameraFrame", "d": body}), CameraFrame)


def _sample(**change) -> dict:
    return {"samples": [TELEMETRY_SAMPLE | change]}


@pytest.mark.parametrize(
    ("model", "body", "match"),
    [
        (SensorSamples, {"samples": []}, r"SensorSamples\.samples: .*at least 1 item"),
        (SensorSamples, {"samples": [500] * 65}, r"SensorSamples\.samples: .*at most 64 items"),
        (SensorSamples, {"samples": [1024]}, r"samples\[0\]: .*less than or equal to 1023"),
        (SensorSamples, {"samples": [-1]}, r"samples\[0\]: .*greater than or equal to 0"),
        (SensorSamples, {"sample_period_s": 0.0}, r"sample_period_s: .*greater than 0"),
        (Telemetry, _sample(side=2), r"Telemetry\.samples\[0\]\.side: .*less than or equal to 1"),
        (Telemetry, _sample(u_cusum=-1.0), r"samples\[0\]\.u_cusum: .*greater than or equal to 0"),
        (Telemetry, _sample(l_cusum=1.0), r"samples\[0\]\.l_cusum: .*less than or equal to 0"),
        (Telemetry, _sample(mode="asleep"), r"samples\[0\]\.mode: .*'tracking', 'lost' or"),
        (Telemetry, {"samples": []}, r"Telemetry\.samples: .*at least 1 item"),
        (
            Telemetry,
            {"samples": [TELEMETRY_SAMPLE, TELEMETRY_SAMPLE]},
            r"Telemetry\.samples: .*sample times must increase",
        ),
        (SensorSamples, {"tick": -1}, r"SensorSamples\.tick: .*greater than or equal to 0"),
        (PeerState, {"role": "boss"}, r"PeerState\.role: .*'lead' or 'follower'"),
        (CrossingEvent, {"side": 0}, r"CrossingEvent\.side: .*not 0"),
        (CrossingEvent, {"x_m": 0.1, "y_m": None}, r"CrossingEvent: x_m and y_m .*together"),
        (ClockTick, {"dt_s": 0.0}, r"ClockTick\.dt_s: .*greater than 0"),
        (EStop, {"source": "a b"}, r"EStop\.source: .*pattern"),
        (EStop, {"reason": "x" * 257}, r"EStop\.reason: .*at most 256 characters"),
        (ClockTick, {"tick": MAX_COUNT + 1}, r"ClockTick\.tick: .*less than or equal to"),
        (BoundaryEstimate, {"band_m": [0.0] * 3}, r"BoundaryEstimate: .*one value per sample"),
        (
            BoundaryEstimate,
            {"x_m": [0.0], "y_m": [0.0], "band_m": [0.0], "covered": [True]},
            r"BoundaryEstimate: .*no samples \(none yet\) or two or more",
        ),
        (BoundaryEstimate, {"band_m": [0.01, -0.01]}, r"BoundaryEstimate\.band_m\[1\]: .*"),
    ],
)
def test_rejects_values_out_of_bounds(model, body, match):
    valid = msgpack.unpackb(encode(_example(model)))
    valid["d"] |= body
    with pytest.raises(SchemaError, match=match):
        decode(payload(valid), model)


def test_rejects_a_car_twice_in_one_frame():
    pose = {"car_id": 3, "x_m": 0.0, "y_m": 0.0, "heading_rad": 0.0}
    body = {"sim_time_s": 1.0, "seq": 0, "frame_index": 0, "capture_time_s": 1.0}
    body["poses"] = [pose, pose | {"x_m": 1.0}]
    with pytest.raises(SchemaError, match=r"CameraFrame: car ids appear more than once: \[3\]"):
        decode(payload({"v": SCHEMA_VERSION, "t": "CameraFrame", "d": body}), CameraFrame)
    truth = {"car_id": 5, "x_m": 0.0, "y_m": 0.0, "heading_rad": 0.0, "speed_mps": 0.3}
    body = {"sim_time_s": 1.0, "seq": 0, "cars": [truth, truth]}
    with pytest.raises(SchemaError, match=r"TruthPoses: car ids appear more than once: \[5\]"):
        decode(payload({"v": SCHEMA_VERSION, "t": "TruthPoses", "d": body}), TruthPoses)


@pytest.mark.parametrize("value", [[1, 2, 3], 5, "Command", None, True, 1.5, b"\x81\xa1v\x01"])
def test_rejects_msgpack_that_is_not_a_map(value):
    with pytest.raises(SchemaError, match=r"^payload: not a map: .*msgpack map, got "):
        decode(payload(value), Command)


@pytest.mark.parametrize(
    ("envelope", "match"),
    [
        ({}, r"v: missing envelope key"),
        ({"t": "Command", "d": {}}, r"v: missing envelope key"),
        ({"v": SCHEMA_VERSION, "d": {}}, r"t: missing envelope key"),
        ({"v": SCHEMA_VERSION, "t": "Command"}, r"d: missing envelope key"),
        (command_envelope() | {"x": 1}, r"unknown envelope keys: 'x'"),
        (command_envelope() | {"d": [1, 2]}, r"d: wrong type: message fields must be a map"),
        (command_envelope() | {"d": None}, r"d: wrong type: message fields must be a map"),
    ],
)
def test_rejects_a_malformed_envelope(envelope, match):
    with pytest.raises(SchemaError, match=match):
        decode(payload(envelope), Command)


@pytest.mark.parametrize(
    ("raw", "match"),
    [
        (b"", r"not msgpack"),
        (b"\xc1", r"not msgpack"),  # a byte msgpack never uses
        (b"\x83\xa1v", r"not msgpack"),  # truncated
        (encode(command()) + b"\x00", r"not msgpack: ExtraData"),
        (b"\x81\x01\x02", r"not msgpack"),  # an integer map key
        (b"\x81\xc4\x01v\x01", r"v: missing envelope key"),  # a binary key is not "v"
        (b"\xa2\xff\xfe", r"not msgpack"),  # a string that is not UTF-8
        (b"\xdd\xff\xff\xff\xff", r"not msgpack"),  # an array claiming 4 G items
        (b"\x91" * 100_000, r"not msgpack"),  # nesting deeper than msgpack's stack
    ],
)
def test_rejects_bytes_that_are_not_a_payload(raw, match):
    with pytest.raises(SchemaError, match=match):
        decode(raw)


@given(raw=st.binary(max_size=512))
def test_random_bytes_raise_schema_error_and_nothing_else(raw):
    with pytest.raises(SchemaError):
        decode(raw)
    with pytest.raises(SchemaError):
        decode(raw, Telemetry, context="tidemark/f/car/1/telemetry")


msgpack_values = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(-(2**63), 2**64 - 1)
    | st.floats()
    | st.text(max_size=8)
    | st.binary(max_size=8),
    lambda children: (
        st.lists(children, max_size=4) | st.dictionaries(st.text(max_size=8), children, max_size=4)
    ),
    max_leaves=12,
)


@given(
    value=msgpack_values,
    version=st.sampled_from([SCHEMA_VERSION, SCHEMA_VERSION + 1]),
    name=st.sampled_from([*MESSAGE_TYPES, "Nope"]),
)
def test_arbitrary_msgpack_values_raise_schema_error_and_nothing_else(value, version, name):
    for raw in (payload(value), payload({"v": version, "t": name, "d": value})):
        try:
            decoded = decode(raw)
        except SchemaError:
            continue
        assert type(decoded) in MESSAGE_TYPES.values()


@given(msg=messages, data=st.data())
def test_corrupted_payloads_decode_or_raise_schema_error(msg, data):
    raw = bytearray(encode(msg))
    position = data.draw(st.integers(0, len(raw) - 1))
    action = data.draw(st.sampled_from(["flip", "truncate", "insert"]))
    if action == "flip":
        raw[position] ^= data.draw(st.integers(1, 255))
    elif action == "truncate":
        del raw[position:]
    else:
        raw.insert(position, data.draw(st.integers(0, 255)))
    try:
        decoded = decode(bytes(raw))
    except SchemaError:
        return
    assert type(decoded) in MESSAGE_TYPES.values()


def test_decode_accepts_any_bytes_like_payload():
    raw = encode(command())
    assert decode(bytearray(raw), Command) == decode(memoryview(raw), Command) == command()


def test_decode_names_the_context_it_was_given():
    with pytest.raises(SchemaError, match=r"^tidemark/demo/car/7/cmd: not msgpack"):
        decode(b"\xc1", Command, context="tidemark/demo/car/7/cmd")


def test_misuse_by_the_programmer_is_a_type_error():
    with pytest.raises(TypeError, match="not a registered message type"):
        encode(CarPose(car_id=1, x_m=0.0, y_m=0.0, heading_rad=0.0))  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="not a registered message type"):
        decode(encode(command()), CarPose)  # type: ignore[type-var]


def _example(model: type[Message]) -> Message:
    """One valid instance of each type, for tests that change a field of it."""
    common = {"sim_time_s": 2.0, "seq": 1}
    examples: dict[type[Message], Message] = {
        SensorSamples: SensorSamples(**common, car_id=1, sample_period_s=0.02, samples=[500]),
        Command: command(),
        PeerState: PeerState(
            **common,
            car_id=1,
            measured_at_s=1.97,
            x_m=0.1,
            y_m=0.2,
            heading_rad=0.3,
            speed_mps=0.3,
            progress_m=1.0,
            role="lead",
            mode="tracking",
        ),
        Telemetry: Telemetry(
            **common,
            car_id=1,
            samples=[TELEMETRY_SAMPLE],
            messages_received=10,
            messages_invalid=0,
            messages_dropped=0,
            deadline_misses=0,
            samples_rejected=0,
            crossings_detected=2,
            lost_events=0,
            recoveries=0,
        ),
        CrossingEvent: CrossingEvent(**common, car_id=1, side=-1, crossing_time_s=1.9),
        CameraFrame: CameraFrame(**common, frame_index=60, capture_time_s=1.97, poses=[]),
        TruthPoses: TruthPoses(**common, cars=[]),
        ClockTick: ClockTick(**common, tick=100, dt_s=0.02),
        EStop: EStop(**common, source="operator", reason="test", engaged=True),
        BoundaryEstimate: BoundaryEstimate(
            **common,
            index=2,
            closed=False,
            x_m=[0.0, 0.1],
            y_m=[0.0, 0.0],
            band_m=[0.01, 0.01],
            covered=[True, True],
            crossings_used=6,
            side_offset_m=0.001,
        ),
    }
    return examples[model]


# ------------------------------------------------------------------------------------ keys


@pytest.mark.parametrize(
    ("key", "expected"),
    [
        (keys.car_sensor("demo", 1), "tidemark/demo/car/1/sensor"),
        (keys.car_cmd("demo", 2), "tidemark/demo/car/2/cmd"),
        (keys.car_peer("demo", 3), "tidemark/demo/car/3/peer"),
        (keys.car_telemetry("fleet-A_1", 12), "tidemark/fleet-A_1/car/12/telemetry"),
        (keys.car_crossing("demo", 4), "tidemark/demo/car/4/crossing"),
        (keys.camera_frame("demo"), "tidemark/demo/camera/frame"),
        (keys.truth_poses("demo"), "tidemark/demo/truth/poses"),
        (keys.clock("demo"), "tidemark/demo/clock"),
        (keys.estop("demo"), "tidemark/demo/estop"),
        (keys.boundary_estimate("demo"), "tidemark/demo/boundary/estimate"),
        (keys.alive("demo", "car", 3), "tidemark/demo/alive/car/3"),
        (keys.alive("demo", "station"), "tidemark/demo/alive/station"),
        (keys.alive("demo", "world"), "tidemark/demo/alive/world"),
        (keys.alive("demo", "bridge"), "tidemark/demo/alive/bridge"),
        (keys.all_cars("demo", "peer"), "tidemark/demo/car/*/peer"),
        (keys.car_all("demo", 3), "tidemark/demo/car/3/*"),
        (keys.all_alive("demo"), "tidemark/demo/alive/**"),
        (keys.all_alive_cars("demo"), "tidemark/demo/alive/car/*"),
        (keys.fleet_all("demo"), "tidemark/demo/**"),
        (keys.car_sensor("demo", np.int64(7)), "tidemark/demo/car/7/sensor"),
    ],
)
def test_key_builders(key, expected):
    assert key == expected


def test_key_templates_match_the_builders():
    fill = {"fleet": "demo", "car_id": 4}
    built = {
        "SensorSamples": keys.car_sensor("demo", 4),
        "Command": keys.car_cmd("demo", 4),
        "PeerState": keys.car_peer("demo", 4),
        "Telemetry": keys.car_telemetry("demo", 4),
        "CrossingEvent": keys.car_crossing("demo", 4),
        "CameraFrame": keys.camera_frame("demo"),
        "TruthPoses": keys.truth_poses("demo"),
        "ClockTick": keys.clock("demo"),
        "EStop": keys.estop("demo"),
        "BoundaryEstimate": keys.boundary_estimate("demo"),
    }
    assert set(KEY_TEMPLATES) == set(MESSAGE_TYPES) == set(built)
    for name, template in KEY_TEMPLATES.items():
        assert template.format(**fill) == built[name]


CAR_BUILDERS = {
    "sensor": keys.car_sensor,
    "cmd": keys.car_cmd,
    "peer": keys.car_peer,
    "telemetry": keys.car_telemetry,
    "crossing": keys.car_crossing,
}


def test_every_car_topic_has_a_builder():
    assert set(CAR_BUILDERS) == set(keys.CAR_TOPICS)


@given(fleet=names, car_id=ids, topic=st.sampled_from(sorted(CAR_BUILDERS)))
def test_car_id_from_key_round_trips(fleet, car_id, topic):
    key = CAR_BUILDERS[topic](fleet, car_id)
    assert keys.car_id_from_key(key) == car_id
    assert keys.parse_car_key(key) == keys.CarKey(fleet, car_id, topic)
    token = keys.alive(fleet, "car", car_id)
    assert keys.parse_car_key(token) == keys.CarKey(fleet, car_id, "alive")


@pytest.mark.parametrize(
    ("key", "match"),
    [
        ("", r"not a tidemark key"),
        ("tidemark", r"not a car's key"),
        ("other/demo/car/1/sensor", r"not a tidemark key"),
        ("Tidemark/demo/car/1/sensor", r"not a tidemark key"),
        ("tidemark/demo/car/1", r"not a car's key"),
        ("tidemark/demo/car/1/sensor/extra", r"not a car's key"),
        ("tidemark/demo/cars/1/sensor", r"not a car's key"),
        ("tidemark/demo/camera/frame", r"not a car's key"),
        ("tidemark/demo/alive/station", r"not a car's key"),
        ("tidemark/demo/alive/car/1/x", r"not a car's key"),
        ("/tidemark/demo/car/1/sensor", r"not a tidemark key"),
        ("tidemark/demo/car/1/bogus", r"topic: must be one of"),
        ("tidemark/demo/car/1/", r"topic: must be one of"),
        ("tidemark/demo/car/1/*", r"topic: must be one of"),
        ("tidemark//car/1/sensor", r"fleet: must match"),
        ("tidemark/a b/car/1/sensor", r"fleet: must match"),
        ("tidemark/*/car/1/sensor", r"fleet: must match"),
        ("tidemark/demo/car/0/sensor", r"car_id: must be a decimal integer ≥ 1"),
        ("tidemark/demo/car/01/sensor", r"car_id: .*without leading zeros, got '01'"),
        ("tidemark/demo/car/-1/sensor", r"car_id: must be a decimal integer"),
        ("tidemark/demo/car/+1/sensor", r"car_id: must be a decimal integer"),
        ("tidemark/demo/car/1_0/sensor", r"car_id: must be a decimal integer"),
        ("tidemark/demo/car/ 1/sensor", r"car_id: must be a decimal integer"),
        ("tidemark/demo/car/1.0/sensor", r"car_id: must be a decimal integer"),
        ("tidemark/demo/car/1e3/sensor", r"car_id: must be a decimal integer"),
        ("tidemark/demo/car/\u0661/sensor", r"car_id: must be a decimal integer"),  # Arabic 1
        ("tidemark/demo/car/*/sensor", r"car_id: must be a decimal integer"),
        ("tidemark/demo/car//sensor", r"car_id: must be a decimal integer"),
        ("tidemark/demo/car/2147483648/sensor", r"car_id: must be in 1\.\.2147483647"),
        ("tidemark/demo/car/" + "9" * 5000 + "/sensor", r"car_id: must be in 1\.\."),
        ("tidemark/demo/alive/car/0", r"car_id: must be a decimal integer"),
    ],
)
def test_car_id_from_key_rejects_malformed_keys(key, match):
    with pytest.raises(SchemaError, match=match) as caught:
        keys.car_id_from_key(key)
    assert caught.value.context == key


@pytest.mark.parametrize("key", [None, 1, b"tidemark/demo/car/1/sensor"])
def test_car_id_from_key_rejects_what_is_not_a_string(key):
    with pytest.raises(SchemaError, match=r"key: must be a string"):
        keys.car_id_from_key(key)


BAD_FLEETS = ["", "a/b", "a b", "*", "**", "a.b", "démo", "x" * 65, "$", "a\n", 5, None]


@pytest.mark.parametrize("fleet", BAD_FLEETS, ids=repr)
def test_bad_fleet_names_are_rejected_by_every_builder(fleet):
    builders = [
        *(lambda f, b=b: b(f, 1) for b in CAR_BUILDERS.values()),
        keys.camera_frame,
        keys.truth_poses,
        keys.clock,
        keys.estop,
        keys.all_alive,
        keys.all_alive_cars,
        keys.fleet_all,
        lambda f: keys.alive(f, "station"),
        lambda f: keys.alive(f, "car", 1),
        lambda f: keys.all_cars(f, "peer"),
        lambda f: keys.car_all(f, 1),
    ]
    for build in builders:
        with pytest.raises(SchemaError, match=r"^keys\.\w+: fleet: must"):
            build(fleet)


def test_fleet_names_up_to_64_characters_are_fine():
    assert keys.clock("x" * 64) == f"tidemark/{'x' * 64}/clock"


@pytest.mark.parametrize(
    ("car_id", "match"),
    [
        (0, r"must be in 1\.\."),
        (-1, r"must be in 1\.\."),
        (MAX_CAR_ID + 1, r"must be in 1\.\."),
        (True, r"must be an integer, got bool"),
        (1.0, r"must be an integer, got float"),
        ("1", r"must be an integer, got str"),
        (None, r"(must be an integer, got NoneType|a car's token needs its car id)"),
    ],
)
def test_bad_car_ids_are_rejected(car_id, match):
    for build in [*CAR_BUILDERS.values(), lambda f, c: keys.alive(f, "car", c), keys.car_all]:
        with pytest.raises(SchemaError, match=rf"car_id: {match}"):
            build("demo", car_id)


def test_alive_rejects_bad_roles_and_ids():
    with pytest.raises(SchemaError, match=r"keys\.alive: role: must be one of car, station"):
        keys.alive("demo", "router")
    with pytest.raises(SchemaError, match=r"keys\.alive: car_id: a car's token needs its car id"):
        keys.alive("demo", "car")
    with pytest.raises(SchemaError, match=r"keys\.alive: car_id: a station's token takes no"):
        keys.alive("demo", "station", 1)


def test_all_cars_rejects_an_unknown_topic():
    with pytest.raises(SchemaError, match=r"keys\.all_cars: topic: must be one of sensor"):
        keys.all_cars("demo", "poses")


# ---------------------------------------------------------------------------------- export


def _check_export(out: Path, written: list[Path]) -> None:
    expected = {f"{name}.schema.json" for name in MESSAGE_TYPES}
    expected |= {"envelope.schema.json", "index.json"}
    assert {path.name for path in written} == expected
    assert all(path.parent == out and path.is_file() for path in written)

    index = json.loads((out / "index.json").read_text("utf-8"))
    assert index["schema_version"] == SCHEMA_VERSION
    assert index["encoding"] == "msgpack"
    assert index["envelope"] == "envelope.schema.json"
    assert index["types"] == {name: f"{name}.schema.json" for name in MESSAGE_TYPES}
    assert index["keys"] == dict(KEY_TEMPLATES)

    for path in written:
        if path.name == "index.json":
            continue
        schema = json.loads(path.read_text("utf-8"))
        assert schema["title"] and schema["properties"], path.name
        assert schema["$schema"].startswith("https://json-schema.org/")

    envelope = json.loads((out / "envelope.schema.json").read_text("utf-8"))
    assert envelope["properties"]["v"] == {
        "const": SCHEMA_VERSION,
        "description": "schema version [-]",
    }
    assert envelope["properties"]["t"]["enum"] == list(MESSAGE_TYPES)
    assert envelope["additionalProperties"] is False
    refs = {
        branch["properties"]["t"]["const"]: branch["properties"]["d"]["$ref"]
        for branch in envelope["oneOf"]
    }
    assert refs == index["types"]
    assert all((out / ref).is_file() for ref in refs.values())


def test_export_writes_one_schema_per_message_type(tmp_path):
    out = tmp_path / "new" / "folder"
    written = export_json_schemas(out)
    _check_export(out, written)
    assert export_json_schemas(out) == written  # again, over the same files


@pytest.mark.parametrize("model", list(MESSAGE_TYPES.values()), ids=lambda m: m.__name__)
def test_exported_schema_describes_the_payload(tmp_path, model):
    export_json_schemas(tmp_path)
    schema = json.loads((tmp_path / f"{model.__name__}.schema.json").read_text("utf-8"))
    assert schema["title"] == model.__name__
    assert schema["additionalProperties"] is False
    body = msgpack.unpackb(encode(_example(model)))["d"]
    assert set(body) == set(schema["properties"])
    assert set(schema["required"]) <= set(body)
    for name, prop in schema["properties"].items():
        assert "[" in prop["description"], f"{model.__name__}.{name} has no unit"
    for definition in schema.get("$defs", {}).values():
        assert definition["additionalProperties"] is False
        assert all("[" in p["description"] for p in definition["properties"].values())


@pytest.mark.process
def test_schema_subcommand_writes_the_files(tmp_path):
    out = tmp_path / "schemas-out"
    done = subprocess.run(
        [sys.executable, "-m", "deploy.cli", "schema", "--out", str(out)],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 0, done.stderr
    printed = [Path(line) for line in done.stdout.splitlines()]
    _check_export(out, printed)


@pytest.mark.process
def test_schema_subcommand_needs_a_writable_out(tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("", "utf-8")
    done = subprocess.run(
        [sys.executable, "-m", "deploy.cli", "schema", "--out", str(blocker / "sub")],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 2
    assert done.stderr.startswith("tidemark: ") and "cannot write the schemas" in done.stderr
    missing = subprocess.run(
        [sys.executable, "-m", "deploy.cli", "schema"],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert missing.returncode == 2
    assert "--out" in missing.stderr


@pytest.mark.parametrize("seed", [0, 1])
def test_every_flood_payload_fails_to_decode_for_every_message_type(seed):
    """`tidemark.flood.junk_payloads` is what the flood test counts as rejected: not one of
    them may be a valid message (the schema version's bump to 2 once made 1 in 1,000 valid).
    One kind is a ClockTick: junk on every other key."""
    for model in MESSAGE_TYPES.values():
        if model is ClockTick:
            continue
        for payload in junk_payloads(_example(model), 3000, seed):
            with pytest.raises(SchemaError):
                decode(payload, model)
