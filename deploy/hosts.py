"""A fleet across hosts, as ``tidemark run SCENARIO --hosts HOSTS.toml`` reads it (issue 19).

The hosts file lists the hosts in ``[[hosts]]`` tables. Each names the parts it runs
(``"world"``, ``"station"``, ``"car/<id>"``, or ``"cars"`` for every car no host names), the
address the other hosts' routers dial it at, its router's port, and how the launcher starts a
command there (``launch``: a prefix such as ``["ssh", "-tt", "pi@10.0.0.2"]`` or
``["ip", "netns", "exec", "b"]``; none for the launcher's own host). The first host's router is
the hub the others dial (docs/security.md, "Across hosts").

A file that cannot be used raises `HostsError`: the file, the dotted key, what was expected.
"""

from __future__ import annotations

import tomllib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    PrivateAttr,
    ValidationError,
    field_validator,
)

from deploy.secure_certs import check_host
from scenario.report import describe
from tidemark.scenario_error import ScenarioError

WORLD, STATION, EVERY_CAR = "world", "station", "cars"
"""Part names of a hosts file besides ``car/<id>``. ``world`` is whatever the agents drive: the
simulated world, or on a radio run the bridge and the recorder."""
ROUTER_PORT = 7447


class HostsError(ScenarioError):
    """A hosts file that cannot be used: ``"<file>: <dotted.key>: <expected, got>"``."""


class Host(BaseModel):
    """One host of the fleet and the parts it runs."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    name: str = Field(pattern=r"^[a-z0-9][a-z0-9_-]{0,31}$", description="Host's name.")
    address: str = Field(
        description="IP address or host name at which the other hosts' routers reach this "
        "host's router (the first host's: the others dial it)."
    )
    port: int = Field(ROUTER_PORT, ge=1, le=65535, description="Port of the host's router.")
    launch: list[str] = Field(
        [], description="Prefix that runs a command on the host; [] runs it here."
    )
    command: list[str] = Field(
        [],
        description="Command that starts one of tidemark's parts on the host (the part and "
        "its options follow); [] is `python -m deploy.cli` with the launcher's interpreter.",
    )
    parts: list[str] = Field(min_length=1, description="What runs on the host.")

    @field_validator("address")
    @classmethod
    def _address_is_a_host(cls, address: str) -> str:
        try:
            return check_host(address)
        except ValueError:
            raise ValueError(
                f"expected an IP address or a host name (no port, no protocol), got {address!r}"
            ) from None

    @field_validator("parts")
    @classmethod
    def _known_parts(cls, parts: list[str]) -> list[str]:
        for part in parts:
            if part not in (WORLD, STATION, EVERY_CAR) and _car_id(part) is None:
                raise ValueError(
                    f'expected "world", "station", "cars" or "car/<id>" for each part, got {part!r}'
                )
        return parts

    @property
    def local(self) -> bool:
        """Whether the launcher runs this host's commands itself (no launch prefix)."""
        return not self.launch


class HostsPlan(BaseModel):
    """Every host of a fleet; the first one's router is the hub."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    hosts: list[Host] = Field(min_length=1, description="The fleet's hosts, the hub first.")
    _source: str = PrivateAttr("(hosts)")

    @field_validator("hosts")
    @classmethod
    def _unique_names(cls, hosts: list[Host]) -> list[Host]:
        names = [h.name for h in hosts]
        for index, name in enumerate(names):
            if name in names[:index]:
                raise ValueError(f"expected unique host names, got {name!r} twice")
        ports = [h.port for h in hosts if h.local]
        if len(set(ports)) < len(ports):
            raise ValueError(
                "expected a port of its own for each host run here (launch = []): their "
                f"routers share this machine, got ports {ports}"
            )
        return hosts

    @property
    def hub(self) -> Host:
        return self.hosts[0]


def endpoint(address: str, port: int) -> str:
    """A Zenoh TCP endpoint: ``tcp/10.0.0.1:7447``, ``tcp/[fd00::1]:7447``."""
    return f"tcp/[{address}]:{port}" if ":" in address else f"tcp/{address}:{port}"


def _car_id(part: str) -> int | None:
    prefix, _, number = part.partition("/")
    if prefix != "car" or not number.isdigit():
        return None
    return int(number)


def load_hosts(path: str | Path) -> HostsPlan:
    """The hosts file at `path`, validated; `HostsError` naming the file and key otherwise."""
    file = str(path)
    try:
        raw = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise HostsError(file, "", "cannot read the hosts file: no such file") from None
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise HostsError(file, "", f"cannot read the hosts file: {exc}") from None
    try:
        plan = HostsPlan.model_validate(raw)
    except ValidationError as exc:
        errors = [describe(error, (), HostsPlan) for error in exc.errors(include_url=False)]
        raise HostsError(file, *errors[0], errors=errors) from None
    plan._source = file
    return plan


def placement(plan: HostsPlan, car_ids: Sequence[int]) -> dict[str, Host]:
    """Where each part of a run with `car_ids` runs: ``"world"``, ``"station"`` and
    ``"car/<id>"`` -> its host. Every part is placed exactly once; `HostsError` otherwise."""
    file = plan._source
    placed: dict[str, Host] = {}
    every_car: Host | None = None
    for h, host in enumerate(plan.hosts):
        for p, part in enumerate(host.parts):
            key = f"hosts[{h}].parts[{p}]"
            if part == EVERY_CAR:
                if every_car is not None:
                    raise HostsError(file, key, f'"cars" is on host {every_car.name!r} already')
                every_car = host
                continue
            car = _car_id(part)
            if car is not None and car not in car_ids:
                raise HostsError(
                    file, key, f"expected a car of the scenario {sorted(car_ids)}, got {part!r}"
                )
            if part in placed:
                raise HostsError(file, key, f"{part!r} is on host {placed[part].name!r} already")
            placed[part] = host
    for car in sorted(car_ids):
        if f"car/{car}" not in placed and every_car is not None:
            placed[f"car/{car}"] = every_car
    missing = [
        p for p in (WORLD, STATION, *(f"car/{c}" for c in sorted(car_ids))) if p not in placed
    ]
    if missing:
        raise HostsError(
            file, "hosts", f"expected every part on a host, got none for {', '.join(missing)}"
        )
    return placed


@dataclass(frozen=True)
class RouterSeat:
    """A router the launcher starts: its part name, its host (None: the launcher's machine, on a
    run on one host), its options, and the loopback port its host's parts connect to."""

    name: str
    host: Host | None
    options: tuple[str, ...]
    port: int

    @property
    def parts_connect(self) -> str:
        return endpoint("127.0.0.1", self.port)

    @classmethod
    def alone(cls, port: int) -> RouterSeat:
        """The one router of a run on one host, on loopback `port`."""
        return cls("router", None, ("--listen", endpoint("127.0.0.1", port)), port)


def router_seats(plan: HostsPlan) -> list[RouterSeat]:
    """A router per host, the hub first: each listens on loopback for its own host's parts;
    the hub also listens on its address, and every other router dials it there. The file names
    those addresses, so the routers may use them (``--allow-non-loopback``)."""
    hub = plan.hub
    seats = []
    for host in plan.hosts:
        local = endpoint("127.0.0.1", host.port)
        options = ["--listen", local]
        if host is hub:
            outward = endpoint(hub.address, hub.port)
            options += ["--listen", outward] if outward != local else []
        else:
            options += ["--connect", endpoint(hub.address, hub.port)]
        options.append("--allow-non-loopback")
        seats.append(RouterSeat(f"router-{host.name}", host, tuple(options), host.port))
    return seats
