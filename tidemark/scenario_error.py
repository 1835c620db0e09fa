"""The error a scenario that cannot be used raises (DESIGN §6), importable without the
scenario's models: a command that only reports it need not build them."""

import json
import math
from collections.abc import Sequence
from typing import Any

from schemas.errors import first_of_many


class ScenarioError(Exception):
    """A scenario that cannot be used: ``"<file>: <dotted.key>: <expected, got>"``.

    Attributes: ``file`` (as given by the caller), ``key`` (dotted, list items as ``cars[0]``;
    ``""`` when the problem is the file as a whole), ``problem``, and ``errors``: every
    ``(key, problem)`` found, the first of which is the message.
    """

    def __init__(self, file: str, key: str, problem: str, errors: Sequence[tuple[str, str]] = ()):
        self.file = file
        self.key = key
        self.problem = problem
        self.errors = list(errors) or [(key, problem)]
        super().__init__(first_of_many(file, key, problem, self.errors[1:], "(file)"))

    def __reduce__(self):
        # Rebuilt from its fields, not its message: raised in a worker process (the suite's, a
        # benchmark's), it reaches the parent as itself rather than breaking the pool.
        return (type(self), (self.file, self.key, self.problem, self.errors))


class KeyedValueError(ValueError):
    """A cross-field check's failure, pointing at ``sub_key`` under the validated model."""

    def __init__(self, sub_key: tuple[str | int, ...], message: str):
        super().__init__(message)
        self.sub_key = sub_key


def dotted(loc: tuple[str | int, ...]) -> str:
    """A key path as a scenario error names it: ``cars[0].start.x``."""
    text = ""
    for part in loc:
        text += f"[{part}]" if isinstance(part, int) else (f".{part}" if text else str(part))
    return text


def toml_repr(value: Any, limit: int = 60) -> str:
    """A value as it would be written in TOML (``"fast"``, ``true``, ``[1, 2]``), shortened."""
    if isinstance(value, bool):
        text = "true" if value else "false"
    elif value is None:
        text = "nothing"
    elif isinstance(value, float) and not math.isfinite(value):
        text = "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf")
    elif isinstance(value, int | float):
        text = repr(value)
    elif isinstance(value, str):
        text = json.dumps(value, ensure_ascii=False)
    elif isinstance(value, dict):
        text = "{" + ", ".join(f"{k} = {toml_repr(v, limit)}" for k, v in value.items()) + "}"
    elif isinstance(value, list | tuple):
        text = "[" + ", ".join(toml_repr(v, limit) for v in value) + "]"
    else:
        text = repr(value)
    return text if len(text) <= limit else text[: limit - 1] + "…"
