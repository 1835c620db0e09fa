"""JSON files a run writes (metrics.json, manifest.json, a part's report): sorted keys, two
spaces, and numpy's numbers and arrays written as plain JSON numbers and lists."""

import json
from pathlib import Path
from typing import Any


def write_json(path: Path, data: dict) -> None:
    path.write_text(json.dumps(data, indent=2, sort_keys=True, default=plain) + "\n")


def plain(value: Any) -> Any:
    """A numpy scalar or array as the Python number or list JSON can hold."""
    if hasattr(value, "item") and getattr(value, "ndim", 0) == 0:
        return value.item()
    if hasattr(value, "tolist"):
        return value.tolist()
    raise TypeError(f"cannot write {type(value).__name__} as JSON")
