"""The exported JSON Schemas (`tidemark schema`) read by a real validator (jsonschema).

A client in another language validates payloads with these files; they must accept what a
tidemark receiver accepts and refuse what it refuses. Generated messages of every type (the
strategies of test_schemas) are valid by both; corrupted ones are judged alike by both, but for
non-finite floats, which msgpack can carry and JSON cannot: JSON Schema has no word for
"finite", so the receiver alone refuses them. (Nor can JSON Schema say "one pose per car" or
"times increasing" across the items of an array; the corruptions here do not reach those.)
"""

from __future__ import annotations

import json

import msgpack
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from jsonschema import Draft202012Validator
from referencing import Registry, Resource
from test_schemas import STRATEGIES, messages

from schemas.codec import decode, encode
from schemas.errors import SchemaError
from schemas.export import ENVELOPE_FILE, export_json_schemas
from schemas.version import SCHEMA_VERSION


class _Envelope:
    """The envelope schema's validator, with a short repr (hypothesis prints the arguments of
    a failing example)."""

    def __init__(self, validator: Draft202012Validator):
        self.iter_errors = validator.iter_errors
        self.is_valid = validator.is_valid

    def __repr__(self) -> str:
        return "<the exported envelope schema>"


@pytest.fixture(scope="module")
def validator(tmp_path_factory) -> _Envelope:
    out = tmp_path_factory.mktemp("schemas")
    export_json_schemas(out)
    documents = {p.name: json.loads(p.read_text()) for p in out.glob("*.schema.json")}
    for document in documents.values():
        Draft202012Validator.check_schema(document)
    registry = Registry().with_resources(
        (name, Resource.from_contents(document)) for name, document in documents.items()
    )
    return _Envelope(Draft202012Validator(documents[ENVELOPE_FILE], registry=registry))


def _value(msg) -> dict:
    """What a receiver's msgpack decoder makes of the payload: the value the schemas describe."""
    return msgpack.unpackb(encode(msg))


def _codec_accepts(value) -> bool:
    try:
        decode(msgpack.packb(value))
    except SchemaError:
        return False
    return True


SETTINGS = settings(
    max_examples=150,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
    deadline=None,
    derandomize=True,  # the same examples every run: CI stays deterministic
)


@pytest.mark.parametrize("model", list(STRATEGIES), ids=lambda m: m.__name__)
@SETTINGS
@given(data=st.data())
def test_every_generated_message_is_valid(validator, model, data):
    value = _value(data.draw(STRATEGIES[model]))
    errors = list(validator.iter_errors(value))
    assert not errors, [e.message for e in errors]


def _corruptions(value: dict) -> st.SearchStrategy[dict]:
    fields = sorted(value["d"])
    # NaN and ±inf are left out: JSON cannot hold them and JSON Schema cannot refuse them; the
    # receiver does (test_schemas.test_rejects_nan_and_inf_on_the_wire).
    wrong = st.sampled_from(["x", None, True, [], {}, -(2**63), 2**64 - 1, -1, 1e300])

    def without(name):
        return {**value, "d": {k: v for k, v in value["d"].items() if k != name}}

    return st.one_of(
        st.sampled_from(fields).map(without),
        st.tuples(st.sampled_from(fields), wrong).map(
            lambda kv: {**value, "d": {**value["d"], kv[0]: kv[1]}}
        ),
        st.just({**value, "d": {**value["d"], "unexpected_field": 1}}),
        st.just({**value, "v": SCHEMA_VERSION + 1}),
        st.just({**value, "t": "NoSuchMessage"}),
        st.just({k: v for k, v in value.items() if k != "d"}),
        st.just({**value, "extra": 0}),
    )


@SETTINGS
@given(data=st.data())
def test_a_corrupted_payload_is_judged_as_the_receiver_judges_it(validator, data):
    value = _value(data.draw(messages))
    corrupted = data.draw(_corruptions(value))
    assert validator.is_valid(corrupted) == _codec_accepts(corrupted), corrupted


@SETTINGS
@given(data=st.data())
def test_the_schemas_refuse_what_they_should(validator, data):
    """The agreement above would also hold for schemas and a receiver that both accept
    everything: a text in a number's place, a missing field, an extra one, another version
    are refused."""
    value = _value(data.draw(messages))
    numbers = [k for k, v in value["d"].items() if type(v) in (int, float)]
    assert numbers
    for name in numbers:
        assert not validator.is_valid({**value, "d": {**value["d"], name: "x"}}), name
    assert not validator.is_valid({**value, "d": {**value["d"], "unexpected_field": 1}})
    assert not validator.is_valid({**value, "v": SCHEMA_VERSION + 1})
    required = [k for k in value["d"] if k not in ("tick", "camera_frames", "for_tick")]
    first = required[0]
    assert not validator.is_valid(
        {**value, "d": {k: v for k, v in value["d"].items() if k != first}}
    )
