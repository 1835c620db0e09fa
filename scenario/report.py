"""A pydantic validation error of a scenario as a scenario error says it: the dotted key, and
"expected …, got …" in TOML's words, with where the value came from and, for an unknown key,
the keys that would do."""

from __future__ import annotations

import difflib
import re
import typing
from collections.abc import Sequence
from typing import Any

from pydantic import BaseModel

from tidemark.scenario_error import KeyedValueError, dotted, toml_repr


def describe(
    error: Any, origins: Sequence[tuple[tuple[str | int, ...], str]], root: type[BaseModel]
) -> tuple[str, str]:
    """One pydantic error of validating `root` -> (dotted key, "expected ..., got ...");
    `origins` name where a key was set (``--set ...``, ``--cars N``)."""
    raw_loc = tuple(error["loc"])
    loc = _strip_tags(raw_loc, root)
    kind = error["type"]
    given = error.get("input")
    ctx = error.get("ctx") or {}

    if kind == "extra_forbidden":
        problem = f"unknown key{_suggest(raw_loc, root)}"
    elif kind == "missing":
        problem = "expected a value for this required key, got none"
    elif kind == "union_tag_invalid":
        loc = (*loc, "kind")
        problem = f"expected one of {ctx.get('expected_tags')}, got {toml_repr(given.get('kind'))}"
    elif kind == "union_tag_not_found":
        problem = f"expected a table with a kind, got {toml_repr(given)}"
    elif kind == "value_error" and isinstance(ctx.get("error"), KeyedValueError):
        loc = (*loc, *ctx["error"].sub_key)
        problem = str(ctx["error"])
    elif kind == "value_error":
        problem = str(ctx.get("error", error["msg"]))
    elif kind in _COMPARISONS:
        bound = ctx.get(_COMPARISONS[kind][0])
        bound_text = f"{bound:g}" if isinstance(bound, int | float) else toml_repr(bound)
        problem = f"expected {_COMPARISONS[kind][1]} {bound_text}, got {toml_repr(given)}"
    elif kind in ("too_short", "too_long"):
        bound = ctx.get("min_length") if kind == "too_short" else ctx.get("max_length")
        word = "at least" if kind == "too_short" else "at most"
        problem = f"expected {word} {bound} items, got {ctx.get('actual_length')}"
    elif kind in ("model_type", "model_attributes_type", "dict_type"):
        problem = f"expected a table, got {toml_repr(given)}"
    elif kind == "string_pattern_mismatch":
        problem = f"expected a string matching {ctx.get('pattern')}, got {toml_repr(given)}"
    else:
        message = error["msg"].split(",")[0]
        message = re.sub(r"^Input should be ", "expected ", message)
        problem = f"{message}, got {toml_repr(given)}"

    for origin_path, label in origins:
        if _overlaps(origin_path, loc):
            problem += f" (from {label})"
            break
    return dotted(loc), problem


_COMPARISONS = {
    "greater_than": ("gt", ">"),
    "greater_than_equal": ("ge", ">="),
    "less_than": ("lt", "<"),
    "less_than_equal": ("le", "<="),
}


def _strip_tags(loc: tuple[str | int, ...], root: type[BaseModel]) -> tuple[str | int, ...]:
    """Drop the union tag pydantic puts after a tagged table (``world.boundary``)."""
    out: list[str | int] = []
    for part in loc:
        if isinstance(part, str) and out and _is_tag(tuple(out), part, root):
            continue
        out.append(part)
    return tuple(out)


def _is_tag(loc: tuple[str | int, ...], part: str, root: type[BaseModel]) -> bool:
    """Whether `part` after `loc` is the kind of a tagged union, not a key."""
    model = _model_at(loc[:-1], root)
    field = model.model_fields.get(loc[-1]) if model and isinstance(loc[-1], str) else None
    if field is None:
        return False
    kinds = [
        m.model_fields["kind"].default
        for m in _models_in(field.annotation)
        if "kind" in m.model_fields
    ]
    return len(kinds) > 1 and part in kinds


def _suggest(raw_loc: tuple[str | int, ...], root: type[BaseModel]) -> str:
    """``"; expected one of a, b (did you mean 'gain'?)"`` for an unknown key."""
    model = _model_at(raw_loc[:-1], root)
    if model is None or not isinstance(raw_loc[-1], str):
        return ""
    known = [name for name in model.model_fields]
    close = difflib.get_close_matches(raw_loc[-1], known, n=1)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    return f"{hint}; expected one of: {', '.join(known)}"


def _model_at(loc: tuple[str | int, ...], root: type[BaseModel]) -> type[BaseModel] | None:
    """The model class validating the table at ``loc`` (tags included), or None."""
    model: type[BaseModel] = root
    union: dict[str, type[BaseModel]] | None = None
    for part in loc:
        if isinstance(part, int):
            continue
        if union is not None:
            if part not in union:
                return None
            model, union = union[part], None
            continue
        field = model.model_fields.get(part)
        if field is None:
            return None
        found = _models_in(field.annotation)
        if not found:
            return None
        if len(found) == 1:
            model = found[0]
        else:
            union = {m.model_fields["kind"].default: m for m in found}
    return None if union is not None else model


def _models_in(annotation: Any) -> list[type[BaseModel]]:
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return [annotation]
    found: list[type[BaseModel]] = []
    for arg in typing.get_args(annotation):
        for model in _models_in(arg):
            if model not in found:
                found.append(model)
    return found


def _overlaps(a: tuple[str | int, ...], b: tuple[str | int, ...]) -> bool:
    shorter = min(len(a), len(b))
    return a[:shorter] == b[:shorter]
