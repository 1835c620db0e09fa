"""Zenoh configuration for every tidemark process (DESIGN §4, principle 7).

One helper for all: `router_config` and `client_config` load a json5 file (by default the packaged
`tidemark/zenoh/router.json5` and `tidemark/zenoh/client.json5`, which `zenohd` accepts too), apply
the endpoints given on the command line, and refuse anything that would reach beyond this host —
a non-loopback endpoint, or multicast scouting left on — unless the caller allows it explicitly
(``allow_non_loopback=True``, ``--allow-non-loopback``).

`add_zenoh_arguments(parser, mode=...)` adds the matching options to an argparse parser and
`config_from_args(args)` turns the parsed options into a `zenoh.Config`.
"""

from __future__ import annotations

import argparse
import ipaddress
import json
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Literal

import zenoh

Mode = Literal["router", "client"]

#: Transports whose address is host:port (or [v6]:port); the host must be loopback.
IP_PROTOCOLS = frozenset({"tcp", "udp", "tls", "quic", "ws"})
#: Transports that never leave the host.
LOCAL_PROTOCOLS = frozenset({"unixsock-stream", "unixpipe"})
_LOOPBACK_NAMES = frozenset({"localhost"})


class ZenohConfigError(ValueError):
    """A Zenoh config that cannot be loaded or breaks the safe defaults; the message names it."""


# ------------------------------------------------------------------------------- endpoints


def endpoint_host(endpoint: str) -> str | None:
    """The host part of an IP endpoint ``proto/host:port[?meta][#conf]``; None for a local one.

    Raises `ZenohConfigError` for an endpoint that is not of that form.
    """
    protocol, slash, rest = endpoint.partition("/")
    if not slash or not protocol or not rest:
        raise ZenohConfigError(
            f"endpoint {endpoint!r}: expected <protocol>/<address>, e.g. tcp/127.0.0.1:7447"
        )
    if protocol in LOCAL_PROTOCOLS:
        return None
    if protocol not in IP_PROTOCOLS:
        raise ZenohConfigError(
            f"endpoint {endpoint!r}: protocol {protocol!r} is not known to stay on this host; "
            f"use one of {sorted(IP_PROTOCOLS | LOCAL_PROTOCOLS)}"
        )
    address = rest.split("#", 1)[0].split("?", 1)[0]
    if address.startswith("["):  # [v6]:port
        host, bracket, _ = address[1:].partition("]")
        if not bracket:
            raise ZenohConfigError(f"endpoint {endpoint!r}: unclosed '[' in the address")
    else:
        host, colon, port = address.rpartition(":")
        if not colon or not host or not port:
            raise ZenohConfigError(f"endpoint {endpoint!r}: expected host:port after the protocol")
    return host


def is_loopback_endpoint(endpoint: str) -> bool:
    """Whether traffic to/from `endpoint` stays on this host (127.0.0.0/8, ::1, localhost)."""
    host = endpoint_host(endpoint)
    if host is None or host.lower() in _LOOPBACK_NAMES:
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:  # a host name other than localhost: it may resolve anywhere
        return False


def check_endpoints(
    endpoints: Iterable[str], *, where: str, allow_non_loopback: bool = False
) -> list[str]:
    """Return `endpoints` as a list; raise `ZenohConfigError` naming `where` for a bad one."""
    checked = []
    for endpoint in endpoints:
        if not isinstance(endpoint, str):
            raise ZenohConfigError(f"{where}: endpoint {endpoint!r} is not a string")
        try:
            loopback = is_loopback_endpoint(endpoint)
        except ZenohConfigError as exc:
            raise ZenohConfigError(f"{where}: {exc}") from None
        if not loopback and not allow_non_loopback:
            raise ZenohConfigError(
                f"{where}: endpoint {endpoint!r} is not a loopback address; tidemark stays on "
                "127.0.0.1 unless allowed explicitly (allow_non_loopback=True, "
                "--allow-non-loopback)"
            )
        checked.append(endpoint)
    return checked


def _as_list(endpoints: str | Sequence[str] | None) -> list[str]:
    if endpoints is None:
        return []
    if isinstance(endpoints, str):
        return [endpoints]
    return list(endpoints)


# ---------------------------------------------------------------------------------- configs


def default_config_path(mode: Mode) -> Path:
    """The packaged config of `mode`: ``tidemark/zenoh/<mode>.json5``."""
    return Path(__file__).resolve().parent / "zenoh" / f"{mode}.json5"


def router_config(
    path: str | Path | None = None,
    listen: str | Sequence[str] | None = None,
    *,
    allow_non_loopback: bool = False,
    connect: str | Sequence[str] | None = None,
) -> zenoh.Config:
    """The router's config from `path` (default: the packaged one), listening on `listen`,
    linked to the routers at `connect` (the other hosts of a fleet across hosts)."""
    config = _load("router", path, "listen", listen, allow_non_loopback=allow_non_loopback)
    others = check_endpoints(
        _as_list(connect), where="--connect", allow_non_loopback=allow_non_loopback
    )
    if others:
        config.insert_json5("connect/endpoints", json.dumps(others))
    return config


def client_config(
    path: str | Path | None = None,
    connect: str | Sequence[str] | None = None,
    *,
    allow_non_loopback: bool = False,
) -> zenoh.Config:
    """A client's config from `path` (default: the packaged one), connecting to `connect`."""
    return _load("client", path, "connect", connect, allow_non_loopback=allow_non_loopback)


def config_endpoints(config: zenoh.Config, section: str) -> list[str]:
    """The endpoints `config` uses under `section` (``listen`` or ``connect``) in its own mode."""
    endpoints = json.loads(config.get_json(f"{section}/endpoints"))
    if isinstance(endpoints, dict):  # mode-dependent: {router: [...], peer: [...], client: [...]}
        mode = json.loads(config.get_json("mode")) or "peer"
        endpoints = endpoints.get(mode) or []
    return list(endpoints)


def _load(
    mode: Mode,
    path: str | Path | None,
    section: str,
    overrides: str | Sequence[str] | None,
    *,
    allow_non_loopback: bool,
) -> zenoh.Config:
    overrides = check_endpoints(
        _as_list(overrides), where=f"--{section}", allow_non_loopback=allow_non_loopback
    )
    source = Path(path) if path is not None else default_config_path(mode)
    try:
        config = zenoh.Config.from_file(source)
    except zenoh.ZError as exc:
        message = f"{source}: cannot load the Zenoh config: {_one_line(exc)}"
        raise ZenohConfigError(message) from None

    file_mode = json.loads(config.get_json("mode"))
    if file_mode is None:
        config.insert_json5("mode", json.dumps(mode))
    elif file_mode != mode:
        raise ZenohConfigError(f"{source}: mode is {file_mode!r}, expected {mode!r}")

    if overrides:
        try:
            config.insert_json5(f"{section}/endpoints", json.dumps(overrides))
        except zenoh.ZError as exc:
            raise ZenohConfigError(f"--{section} {overrides}: {_one_line(exc)}") from None

    for name in ("listen", "connect"):
        check_endpoints(
            config_endpoints(config, name),
            where=f"{source}: {name}/endpoints",
            allow_non_loopback=allow_non_loopback,
        )
    if json.loads(config.get_json("scouting/multicast/enabled")) is not False:
        if not allow_non_loopback:
            raise ZenohConfigError(
                f"{source}: scouting/multicast/enabled must be false (multicast scouting sends "
                "UDP beyond this host; the Zenoh default is on)"
            )
    return config


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())


# --------------------------------------------------------------------------------- argparse


def add_zenoh_arguments(
    parser: argparse.ArgumentParser, *, mode: Mode = "client", user: str = "operator"
) -> None:
    """Add ``--zenoh-config FILE``, ``--connect``/``--listen ENDPOINT``,
    ``--allow-non-loopback`` and ``--secure DIR`` to `parser`; read them back with
    `config_from_args`. `user` is who the process is in a secured fleet (deploy.secure_rules;
    ``car`` for an agent, whose ``--car`` gives its user)."""
    group = parser.add_argument_group("zenoh")
    group.add_argument(
        "--zenoh-config",
        metavar="FILE",
        help=f"Zenoh json5 config (default: the packaged tidemark/zenoh/{mode}.json5)",
    )
    if mode == "router":
        group.add_argument(
            "--listen",
            action="append",
            metavar="ENDPOINT",
            help="endpoint to listen on, e.g. tcp/127.0.0.1:7447 (repeatable; replaces the file's)",
        )
        group.add_argument(
            "--connect",
            action="append",
            metavar="ENDPOINT",
            help="another host's router of the same fleet to link to, e.g. tcp/10.0.0.1:7447 "
            "(repeatable; needs --allow-non-loopback beyond this host)",
        )
    else:
        group.add_argument(
            "--connect",
            action="append",
            metavar="ENDPOINT",
            help="router to connect to, e.g. tcp/127.0.0.1:7447 (repeatable; replaces the file's)",
        )
    group.add_argument(
        "--allow-non-loopback",
        action="store_true",
        help="allow endpoints and multicast beyond this host (default: loopback only)",
    )
    group.add_argument(
        "--secure",
        metavar="DIR",
        help="join a secured fleet with the identities in DIR (tidemark secure init; "
        "docs/security.md)",
    )
    parser.set_defaults(zenoh_mode=mode, zenoh_user=user)


def config_from_args(args: argparse.Namespace) -> zenoh.Config:
    """The `zenoh.Config` for options added by `add_zenoh_arguments`."""
    allow = bool(getattr(args, "allow_non_loopback", False))
    if getattr(args, "zenoh_mode", "client") == "router":
        config = router_config(
            args.zenoh_config, args.listen, allow_non_loopback=allow, connect=args.connect
        )
    else:
        config = client_config(args.zenoh_config, args.connect, allow_non_loopback=allow)
    folder = getattr(args, "secure", None)
    if folder is None:
        return config
    from tidemark.secure_folder import SecureFolderError, car_user, secure_config

    user = getattr(args, "zenoh_user", "operator")
    if user == "car":
        user = car_user(args.car)
    try:
        return secure_config(config, Path(folder), user)
    except SecureFolderError as exc:
        raise ZenohConfigError(str(exc)) from None
