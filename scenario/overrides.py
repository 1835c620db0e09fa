"""``--set key.path=value`` and ``--cars N`` on a scenario's raw TOML, which
`scenario.model.load_scenario` applies before it validates."""

from __future__ import annotations

import copy
import re
import tomllib
from typing import Any

from tidemark.scenario_error import ScenarioError, dotted, toml_repr

_SEGMENT = re.compile(r"^(?P<name>[A-Za-z0-9_-]+)(?P<indices>(?:\[\d+\])*)$")


def parse_override(file: str, text: str) -> tuple[tuple[str | int, ...], Any]:
    """``"a.b[0].c=value"`` -> (("a", "b", 0, "c"), parsed value)."""
    if "=" not in text:
        raise ScenarioError(file, "", f"--set {text!r}: expected key.path=value, got no '='")
    key_text, value_text = text.split("=", 1)
    key_path: list[str | int] = []
    for segment in key_text.strip().split("."):
        match = _SEGMENT.match(segment.strip())
        if match is None:
            raise ScenarioError(
                file,
                "",
                f"--set {text!r}: expected a dotted key like agent.speed, got {key_text!r}",
            )
        name = match.group("name")
        key_path.append(int(name) if name.isdigit() else name)
        key_path.extend(int(i) for i in re.findall(r"\[(\d+)\]", match.group("indices")))
    if isinstance(key_path[0], int):
        raise ScenarioError(file, "", f"--set {text!r}: expected a key name first, got an index")
    return tuple(key_path), _parse_value(value_text.strip())


def _parse_value(text: str) -> Any:
    """A TOML value (``0.9``, ``false``, ``[1, 2]``, ``{kind = "stadium"}``) or a bare string."""
    try:
        document = tomllib.loads(f"v = {text}")
    except tomllib.TOMLDecodeError:
        return text
    if set(document) != {"v"}:  # e.g. a newline smuggling in another key
        return text
    return document["v"]


def set_path(
    file: str,
    raw: dict[str, Any],
    key_path: tuple[str | int, ...],
    value: Any,
    label: str,
    defaults: dict[str, Any],
) -> None:
    """Set `key_path` in the raw TOML `raw` to `value` (`label` says where it came from),
    making the tables on the way, and a list on the way from its default in `defaults`."""
    node: Any = raw
    for depth, part in enumerate(key_path):
        here = dotted(key_path[:depth]) or "the top level"
        last = depth == len(key_path) - 1
        if isinstance(node, dict):
            if isinstance(part, int):
                raise ScenarioError(
                    file,
                    dotted(key_path[:depth]),
                    f"expected a list to index with [{part}], got a table (from {label})",
                )
            if last:
                node[part] = value
                return
            if node.get(part) is None:
                node[part] = (
                    _default_list(defaults, key_path[: depth + 1])
                    if _next_is_index(key_path, depth)
                    else {}
                )
            node = node[part]
        elif isinstance(node, list):
            if not isinstance(part, int):
                raise ScenarioError(
                    file,
                    here,
                    f"expected an index [n] into this list, got key {part!r} (from {label})",
                )
            if not 0 <= part < len(node):
                raise ScenarioError(
                    file,
                    dotted(key_path[: depth + 1]),
                    f"expected an index below {len(node)}, got {part} (from {label})",
                )
            if last:
                node[part] = value
                return
            node = node[part]
        else:
            raise ScenarioError(
                file,
                here,
                f"expected a table to set {dotted(key_path)} in, got {toml_repr(node)} "
                f"(from {label})",
            )


def _next_is_index(key_path: tuple[str | int, ...], depth: int) -> bool:
    return depth + 1 < len(key_path) and isinstance(key_path[depth + 1], int)


def _default_list(defaults: dict[str, Any], key_path: tuple[str | int, ...]) -> Any:
    """The default at ``key_path`` when it is a list (e.g. ``cars``); otherwise an empty table."""
    node: Any = defaults
    for part in key_path:
        if isinstance(node, dict) and part in node:
            node = node[part]
        else:
            return {}
    return copy.deepcopy(node) if isinstance(node, list) else {}


def resize_cars(
    file: str, raw: dict[str, Any], count: int, default_cars: list[dict[str, Any]]
) -> None:
    """``--cars N``: the first N ``[[cars]]`` of `raw` (`default_cars` when it has none), more
    with ids max+1, … and defaults, and ``convoy.order`` reset to ``[]``."""
    if isinstance(count, bool) or not isinstance(count, int) or count < 1:
        raise ScenarioError(file, "cars", f"--cars expected a count >= 1, got {count!r}")
    cars = raw.get("cars")
    if cars is None:
        cars = copy.deepcopy(default_cars)
    if not isinstance(cars, list):
        return  # validation reports it
    cars = cars[:count]
    ids = [c.get("id") for c in cars if isinstance(c, dict)]
    next_id = max((i for i in ids if isinstance(i, int) and not isinstance(i, bool)), default=0)
    while len(cars) < count:
        next_id += 1
        cars.append({"id": next_id})
    raw["cars"] = cars
    convoy = raw.setdefault("convoy", {})
    if isinstance(convoy, dict):
        convoy["order"] = []
