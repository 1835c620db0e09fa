"""Reading a fleet's security folder, for every part that runs secured (``--secure DIR``).

Layout (the folder 0700, every secret 0600; `tidemark secure init DIR SCENARIO` makes it,
deploy/secure_dir.py)::

    DIR/fleet.json              fleet name, car ids, users (what the folder was made for)
    DIR/router/passwords.txt    user:password per line (the router's usrpwd dictionary)
    DIR/router/access.json5     the router's access_control section (deploy.secure_rules)
    DIR/parts/<user>.password   one part's password, e.g. parts/car-1.password
    DIR/ca.pem                  the fleet's certificate authority (deploy.secure_certs)
    DIR/parts/<user>.pem, .key  one part's certificate (common name: its user) and key

`secure_config(config, folder, user)` gives a client its user name, password and certificate,
or a router its dictionary, access control and certificate; either then speaks mutual TLS on
the host and port it was given (a ``tcp/`` endpoint becomes ``tls/``). Every failure is a
`SecureFolderError` naming the file and what was expected.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import NamedTuple

import zenoh

from schemas import keys

MANIFEST = "fleet.json"
PASSWORDS = Path("router") / "passwords.txt"
ACCESS = Path("router") / "access.json5"
PARTS = "parts"
AUTHORITY = "ca.pem"
ROUTER_USER = "router"
"""The router's user name (its password and certificate are under parts/router.*)."""


class SecureFolderError(ValueError):
    """A security folder that cannot be made or used; the message names the file."""


class FleetIdentity(NamedTuple):
    """What a security folder was made for."""

    fleet: str
    car_ids: tuple[int, ...]
    users: tuple[str, ...]


def read_text(path: Path, what: str) -> str:
    """The text of `path`, a one-line `SecureFolderError` naming it if it cannot be read."""
    try:
        return path.read_text()
    except FileNotFoundError:
        raise SecureFolderError(f"{path}: missing, expected {what}") from None
    except OSError as exc:
        raise SecureFolderError(f"{path}: cannot read {what} ({exc.strerror or exc})") from None


def read_identity(folder: Path) -> FleetIdentity:
    """What `folder` was made for (its ``fleet.json``)."""
    path = folder / MANIFEST
    if not path.is_file():
        raise SecureFolderError(
            f"{path}: no security folder here (make one with tidemark secure init)"
        )
    text = read_text(path, "the fleet's name, car ids and users")
    try:
        data = json.loads(text)
        return FleetIdentity(
            str(data["fleet"]), tuple(int(c) for c in data["car_ids"]), tuple(data["users"])
        )
    except (ValueError, KeyError, TypeError) as exc:
        raise SecureFolderError(f"{path}: expected fleet, car_ids and users ({exc})") from None


def car_user(car_id: int) -> str:
    """The user name of car `car_id`'s agent: ``car-<id>``."""
    return f"car-{keys.check_car_id(car_id, 'secure.car_user')}"


def password(folder: Path, user: str) -> str:
    """The password of `user` in `folder`; refused if others than its owner may read it."""
    path = folder / PARTS / f"{user}.password"
    if not path.is_file():
        raise SecureFolderError(f"{path}: no password for part {user!r} in this folder")
    check_private(path)
    text = read_text(path, f"the password of {user!r}").strip()
    if not text:
        raise SecureFolderError(f"{path}: empty, expected the part's password")
    return text


def check_private(path: Path) -> None:
    """Raise `SecureFolderError` unless `path` is a file only its owner may read."""
    if not path.is_file():
        raise SecureFolderError(f"{path}: missing, expected a secret of this part")
    if path.stat().st_mode & 0o077:
        raise SecureFolderError(
            f"{path}: others than its owner may read it; chmod 600 it (a copied secret is "
            "no longer secret)"
        )


def secure_config(config: zenoh.Config, folder: Path, user: str) -> zenoh.Config:
    """`config` with the folder's security: a router's dictionary, access control and
    certificate, or client `user`'s name, password and certificate; mutual TLS on its
    endpoints."""
    mode = json.loads(config.get_json("mode"))
    if mode == "router":
        access = folder / ACCESS
        if not (folder / PASSWORDS).is_file() or not access.is_file():
            raise SecureFolderError(
                f"{folder}: expected {PASSWORDS} and {ACCESS} (make them with tidemark secure init)"
            )
        check_private(folder / PASSWORDS)
        config.insert_json5(
            "transport/auth/usrpwd/dictionary_file", json.dumps(str(folder / PASSWORDS))
        )
        try:
            config.insert_json5("access_control", read_text(access, "the access rules"))
        except zenoh.ZError as exc:
            raise SecureFolderError(
                f"{access}: not a Zenoh access_control section: {exc}"
            ) from None
        user = ROUTER_USER
    config.insert_json5("transport/auth/usrpwd/user", json.dumps(user))
    config.insert_json5("transport/auth/usrpwd/password", json.dumps(password(folder, user)))
    ends = ("listen", "connect") if mode == "router" else ("connect",)  # routers link too
    certificate, key = folder / PARTS / f"{user}.pem", folder / PARTS / f"{user}.key"
    for path in (folder / AUTHORITY, certificate):
        if not path.is_file():
            raise SecureFolderError(f"{path}: missing, expected a certificate (PEM)")
    check_private(key)
    tls: dict[str, object] = {"root_ca_certificate": str(folder / AUTHORITY), "enable_mtls": True}
    for end in ends:
        tls[f"{end}_certificate"] = str(certificate)
        tls[f"{end}_private_key"] = str(key)
    config.insert_json5("transport/link/tls", json.dumps(tls))
    for section in ("listen", "connect"):
        endpoints = json.loads(config.get_json(f"{section}/endpoints"))
        if isinstance(endpoints, list):
            secured = [_over_tls(e) for e in endpoints]
            config.insert_json5(f"{section}/endpoints", json.dumps(secured))
    return config


def _over_tls(endpoint: str) -> str:
    """``tcp/host:port`` → ``tls/host:port``; any other endpoint as it is."""
    protocol, slash, rest = endpoint.partition("/")
    return f"tls/{rest}" if slash and protocol == "tcp" else endpoint
