"""Scenario files: a TOML document validated by pydantic models (DESIGN §6).

A scenario is everything a run needs to know: the world (boundary and tape), the IR sensor, the
cars' physics, the overhead camera, the agent's filters and steering, the convoy law, and the
list of cars. Every key has a default, so an empty file is a valid scenario; unknown keys, wrong
types and out-of-range values are errors.

`load_scenario` reads a file, applies ``--set key.path=value`` overrides and the command line's
``--seed/--duration/--clock/--cars``, validates, and raises `ScenarioError` naming the file, the
dotted key and what was expected. `resolved_dict` gives every parameter back in the TOML's own
structure, for ``manifest.json["scenario"]``.

Values are checked strictly: TOML has types, so ``speed = "0.3"`` is an error rather than a
float (an integer is accepted where a float is expected).
"""

from __future__ import annotations

import re
import tomllib
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Literal

from pydantic import (
    BaseModel,
    Field,
    PrivateAttr,
    ValidationError,
    field_validator,
    model_validator,
)

from scenario.agent_config import AgentConfig
from scenario.car_config import CameraConfig, CarConfig, CarSpec, SensorConfig, default_cars
from scenario.convoy_config import ConvoyConfig
from scenario.curve import build_curve
from scenario.estimate_config import EstimateConfig
from scenario.overrides import parse_override, resize_cars, set_path
from scenario.report import describe
from scenario.section import SECTION
from scenario.world_config import WorldConfig
from tidemark.scenario_error import KeyedValueError, ScenarioError, toml_repr


class Scenario(BaseModel):
    """A whole scenario. ``source`` is the file it was loaded from (not in dumps, nor in ==)."""

    model_config = SECTION

    name: str = Field("scenario", description="Run name; default output folder runs/<name>.")
    seed: int = Field(0, ge=0, description="Seed of the world's and the station's generators.")
    duration_s: float = Field(120.0, gt=0, description="Simulated duration [s].")
    clock: Literal["lockstep", "realtime"] = "lockstep"
    fleet: str = Field("default", pattern=r"^[A-Za-z0-9_-]+$", description="Zenoh key prefix.")
    world: WorldConfig = Field(default_factory=WorldConfig)
    sensor: SensorConfig = Field(default_factory=SensorConfig)
    car: CarConfig = Field(default_factory=CarConfig)
    camera: CameraConfig = Field(default_factory=CameraConfig)
    agent: AgentConfig = Field(default_factory=AgentConfig)
    convoy: ConvoyConfig = Field(default_factory=ConvoyConfig)
    estimate: EstimateConfig = Field(default_factory=EstimateConfig)
    cars: list[CarSpec] = Field(default_factory=default_cars, min_length=1)

    _source: str = PrivateAttr("")

    @property
    def source(self) -> str:
        """The scenario file as given to `load_scenario` ("" when built in code)."""
        return self._source

    def __eq__(self, other: object) -> bool:
        """Equal parameters; where a scenario was loaded from does not matter."""
        if not isinstance(other, Scenario):
            return NotImplemented
        return self.__dict__ == other.__dict__

    @field_validator("name")
    @classmethod
    def _usable_as_folder(cls, name: str) -> str:
        if (
            not name.strip()
            or name.strip() in (".", "..")
            or any(c in "/\\" or ord(c) < 32 for c in name)
        ):
            raise ValueError(
                "expected a name usable as a folder (not empty, '.' or '..'; "
                f"no '/', '\\' or control characters), got {toml_repr(name)}"
            )
        return name

    @field_validator("cars")
    @classmethod
    def _unique_ids(cls, cars: list[CarSpec]) -> list[CarSpec]:
        first_index: dict[int, int] = {}
        for index, car in enumerate(cars):
            if car.id in first_index:
                raise KeyedValueError(
                    (index, "id"),
                    f"expected unique car ids, got id {car.id} again "
                    f"(first at cars[{first_index[car.id]}])",
                )
            first_index[car.id] = index
        return cars

    @model_validator(mode="after")
    def _order_is_permutation(self) -> Scenario:
        order = self.convoy.order
        ids = sorted(car.id for car in self.cars)
        if order and sorted(order) != ids:
            raise KeyedValueError(
                ("convoy", "order"),
                f"expected a permutation of the car ids {ids} (or []), got {order}",
            )
        return self

    @model_validator(mode="after")
    def _convoy_speeds_around_nominal(self) -> Scenario:
        """With the convoy law on for two cars or more, speed_low < agent.speed < speed_high."""
        convoy, nominal = self.convoy, self.agent.speed
        if not convoy.enabled or len(self.cars) < 2:
            return self
        if not convoy.speed_low < nominal:
            raise KeyedValueError(
                ("convoy", "speed_low"),
                f"expected speed_low < agent.speed ({nominal:g}), got {convoy.speed_low:g}",
            )
        if not nominal < convoy.speed_high:
            raise KeyedValueError(
                ("convoy", "speed_high"),
                f"expected speed_high > agent.speed ({nominal:g}), got {convoy.speed_high:g}",
            )
        return self


# ---------------------------------------------------------------------------------- loading


def load_scenario(
    path: str | Path,
    overrides: Sequence[str] = (),
    *,
    seed: int | None = None,
    duration_s: float | None = None,
    clock: str | None = None,
    cars: int | None = None,
) -> Scenario:
    """Read a scenario file, apply overrides, validate.

    ``overrides`` are ``"a.b.c=value"`` strings (list items as ``cars[0].x`` or ``cars.0.x``);
    the value is parsed as a TOML value (scalar, array, inline table), or taken as a bare string
    when it does not parse. Missing tables on the path are created; a missing list (``cars``)
    starts from its default. Then ``seed``, ``duration_s`` and ``clock`` replace the top-level
    keys, and ``cars=N`` keeps the first N ``[[cars]]`` entries (adding ids max+1, … with
    defaults) and resets ``convoy.order`` to ``[]``.

    Raises `ScenarioError` naming the file and the dotted key.
    """
    file = str(path)
    origins: list[tuple[tuple[str | int, ...], str]] = []  # key path -> where it was set
    try:
        raw = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ScenarioError(file, "", "cannot read the scenario: no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(file, "", f"cannot read the scenario: {exc}") from None
    except tomllib.TOMLDecodeError as exc:
        match = re.search(r"at line (\d+)", str(exc))
        where = f"line {match.group(1)}: " if match else ""
        raise ScenarioError(file, "", f"{where}invalid TOML: {exc}") from None

    for text in overrides:
        key_path, value = parse_override(file, text)
        set_path(file, raw, key_path, value, f"--set {text}", _defaults())
        origins.append((key_path, f"--set {text}"))

    for key, value, flag in (
        ("seed", seed, "--seed"),
        ("duration_s", duration_s, "--duration"),
        ("clock", clock, "--clock"),
    ):
        if value is not None:
            raw[key] = value
            origins.append(((key,), f"{flag} {value}"))

    if cars is not None:
        resize_cars(file, raw, cars, _defaults()["cars"])
        origins.append((("cars",), f"--cars {cars}"))
        origins.append((("convoy", "order"), f"--cars {cars}"))

    try:
        scenario = Scenario.model_validate(raw, context={"base_dir": Path(path).parent})
    except ValidationError as exc:
        errors = [describe(error, origins, Scenario) for error in exc.errors(include_url=False)]
        raise ScenarioError(file, *errors[0], errors=errors) from None
    _check_boundary_builds(file, scenario)
    scenario._source = file
    return scenario


def _defaults() -> dict[str, Any]:
    """Every key's default, in the TOML's structure."""
    return Scenario().model_dump(mode="json")


def _check_boundary_builds(file: str, scenario: Scenario) -> None:
    """A boundary valid key by key can still be no closed curve (corners that do not fit on
    their edges, a polyline file that crosses itself): say so as a scenario error."""
    try:
        build_curve(scenario.world.boundary)
    except ValueError as exc:
        raise ScenarioError(file, "world.boundary", str(exc)) from None


def resolved_dict(scenario: Scenario) -> dict[str, Any]:
    """Every parameter, after defaults and overrides, in the TOML's structure (JSON-ready).

    ``None`` (JSON null) marks a parameter left to be derived by its user. The source path is
    not included; ``Scenario.model_validate(resolved_dict(s))`` rebuilds ``s``.
    """
    return scenario.model_dump(mode="json")


def convoy_order(scenario: Scenario) -> list[int]:
    """Car ids front to back: ``convoy.order``, or the car ids ascending when it is empty."""
    if scenario.convoy.order:
        return list(scenario.convoy.order)
    return sorted(car.id for car in scenario.cars)
