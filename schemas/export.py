"""JSON Schema files of the wire contract, for clients in other languages (DESIGN §4).

`export_json_schemas(out_dir)` writes, for schema version `SCHEMA_VERSION`:

- ``<Type>.schema.json`` per message type: the fields a payload's ``"d"`` carries;
- ``envelope.schema.json``: the msgpack map ``{"v", "t", "d"}`` around them, referring to the
  files above by relative ``$ref``;
- ``index.json``: ``{"schema_version", "encoding", "envelope", "types": {type name: file},
  "keys": {type name: key expression template}}``.

The schemas describe the decoded msgpack value, which is what JSON would hold: maps, arrays,
strings, integers, floats (finite only), booleans and nil.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from schemas.registry import KEY_TEMPLATES, MESSAGE_TYPES
from schemas.version import SCHEMA_VERSION

DIALECT = "https://json-schema.org/draft/2020-12/schema"
ENVELOPE_FILE = "envelope.schema.json"
INDEX_FILE = "index.json"


def schema_file(type_name: str) -> str:
    """The file name of one message type's schema."""
    return f"{type_name}.schema.json"


def message_schema(type_name: str) -> dict[str, Any]:
    """The JSON Schema of one message type's fields."""
    model = MESSAGE_TYPES[type_name]
    return {"$schema": DIALECT, **model.model_json_schema(), "x-schema-version": SCHEMA_VERSION}


def envelope_schema() -> dict[str, Any]:
    """The JSON Schema of the msgpack map every payload is."""
    names = list(MESSAGE_TYPES)
    return {
        "$schema": DIALECT,
        "title": "Envelope",
        "description": (
            "Every tidemark payload: a msgpack map of the schema version, the message type's "
            "name and the message's fields. A receiver rejects any other version, an unknown "
            "type, a type its key does not carry, and fields that do not match the type's schema."
        ),
        "type": "object",
        "properties": {
            "v": {"const": SCHEMA_VERSION, "description": "schema version [-]"},
            "t": {"enum": names, "description": "message type's name [-]"},
            "d": {"type": "object", "description": "the message's fields, per type [-]"},
        },
        "required": ["v", "t", "d"],
        "additionalProperties": False,
        "oneOf": [
            {
                "properties": {"t": {"const": name}, "d": {"$ref": schema_file(name)}},
                "required": ["t", "d"],
            }
            for name in names
        ],
        "x-schema-version": SCHEMA_VERSION,
    }


def index() -> dict[str, Any]:
    """What `export_json_schemas` writes to ``index.json``."""
    return {
        "schema_version": SCHEMA_VERSION,
        "encoding": "msgpack",
        "envelope": ENVELOPE_FILE,
        "types": {name: schema_file(name) for name in MESSAGE_TYPES},
        "keys": dict(KEY_TEMPLATES),
    }


def export_json_schemas(out_dir: str | Path) -> list[Path]:
    """Write every schema file and the index into ``out_dir`` (created if missing); the paths
    written, the index last. Existing files of the same names are replaced; others are left."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    documents = {schema_file(name): message_schema(name) for name in MESSAGE_TYPES}
    documents[ENVELOPE_FILE] = envelope_schema()
    documents[INDEX_FILE] = index()
    written = []
    for file_name, document in documents.items():
        path = out / file_name
        path.write_text(json.dumps(document, indent=2, ensure_ascii=False) + "\n", "utf-8")
        written.append(path)
    return written
