"""A fleet's security folder (`tidemark secure init DIR SCENARIO`) and its use by each part.

Layout (the folder 0700, every secret 0600)::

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

import datetime
import json
import os
import secrets
import shutil
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import NamedTuple

import zenoh

from deploy.secure_certs import ROUTER_HOSTS, check_host, issue, make_authority
from deploy.secure_rules import ROUTER_USER, access_control, car_user, fleet_users
from schemas.errors import SchemaError

MANIFEST = "fleet.json"
PASSWORDS = Path("router") / "passwords.txt"
ACCESS = Path("router") / "access.json5"
PARTS = "parts"
AUTHORITY = "ca.pem"
PASSWORD_BYTES = 24
"""Random bytes in each password (URL-safe base64 of them: no ``:`` and no newline)."""


class SecureFolderError(ValueError):
    """A security folder that cannot be made or used; the message names the file."""


class FleetIdentity(NamedTuple):
    """What a security folder was made for."""

    fleet: str
    car_ids: tuple[int, ...]
    users: tuple[str, ...]


def init_folder(
    folder: Path, fleet: str, car_ids: Sequence[int], router_hosts: Sequence[str] = ()
) -> FleetIdentity:
    """Write a new security folder for `fleet` with `car_ids` at `folder`, which must not exist
    or be empty; the routers' certificate names loopback and `router_hosts` (the addresses
    other hosts' routers dial). Everything is written in a new folder beside it first and
    moved into place at once, so a failure leaves no secret behind."""
    try:
        hosts = [check_host(h) for h in router_hosts]
        # Checks the fleet name and the car ids too.
        rules = access_control(fleet, car_ids, across_hosts=bool(hosts))
    except (SchemaError, ValueError) as exc:
        raise SecureFolderError(f"{folder}: {exc}") from None
    if folder.exists() and (not folder.is_dir() or any(folder.iterdir())):
        raise SecureFolderError(f"{folder}: already here and not empty; give a new folder")
    users = fleet_users(car_ids)
    passwords = {user: secrets.token_urlsafe(PASSWORD_BYTES) for user in users}
    identity = FleetIdentity(fleet, tuple(sorted(car_ids)), tuple(users))
    manifest = {"fleet": fleet, "car_ids": list(identity.car_ids), "users": users}
    try:
        folder.parent.mkdir(parents=True, exist_ok=True)
        draft = Path(tempfile.mkdtemp(prefix=f".{folder.name}-", dir=folder.parent))  # 0700
        try:
            for sub in ("router", PARTS):
                (draft / sub).mkdir(mode=0o700)
            _write_secret(draft / PASSWORDS, "".join(f"{u}:{p}\n" for u, p in passwords.items()))
            now = datetime.datetime.now(datetime.UTC)
            authority = make_authority(fleet, now)  # its key is dropped: a new fleet, a new CA
            (draft / AUTHORITY).write_bytes(authority.certificate_pem)
            for user, password in passwords.items():
                _write_secret(draft / PARTS / f"{user}.password", password + "\n")
                names = (*ROUTER_HOSTS, *hosts) if user == ROUTER_USER else ()
                issued = issue(authority, fleet, user, now, names)
                (draft / PARTS / f"{user}.pem").write_bytes(issued.certificate_pem)
                _write_secret(draft / PARTS / f"{user}.key", issued.key_pem.decode())
            _write_secret(draft / ACCESS, json.dumps(rules, indent=1) + "\n")
            (draft / MANIFEST).write_text(json.dumps(manifest, indent=2) + "\n")
            if folder.exists():
                folder.rmdir()  # empty, checked above
            draft.rename(folder)
        except BaseException:
            shutil.rmtree(draft, ignore_errors=True)
            raise
    except OSError as exc:
        raise SecureFolderError(f"{folder}: cannot write the security folder ({exc})") from None
    return identity


def _write_secret(path: Path, text: str) -> None:
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "w") as file:
        file.write(text)


def _read(path: Path, what: str) -> str:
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
    text = _read(path, "the fleet's name, car ids and users")
    try:
        data = json.loads(text)
        return FleetIdentity(
            str(data["fleet"]), tuple(int(c) for c in data["car_ids"]), tuple(data["users"])
        )
    except (ValueError, KeyError, TypeError) as exc:
        raise SecureFolderError(f"{path}: expected fleet, car_ids and users ({exc})") from None


def check_covers(
    folder: Path, fleet: str, car_ids: Sequence[int], users_of_a_run: Sequence[str] = ()
) -> None:
    """Raise `SecureFolderError` unless `folder` was made for `fleet` and every one of
    `car_ids`, and holds the router's files and the passwords of `users_of_a_run` and of the
    cars' agents."""
    identity = read_identity(folder)
    path = folder / MANIFEST
    if identity.fleet != fleet:
        raise SecureFolderError(
            f"{path}: fleet: made for {identity.fleet!r}, this run is fleet {fleet!r}"
        )
    missing = sorted(set(car_ids) - set(identity.car_ids))
    if missing:
        raise SecureFolderError(
            f"{path}: car_ids: no identity for car {', '.join(map(str, missing))} "
            f"(made for {list(identity.car_ids)}; run tidemark secure init for this fleet)"
        )
    for needed in (PASSWORDS, ACCESS):
        if not (folder / needed).is_file():
            raise SecureFolderError(f"{folder / needed}: missing; the router of a run needs it")
    _check_private(folder / PASSWORDS)
    if not (folder / AUTHORITY).is_file():
        raise SecureFolderError(f"{folder / AUTHORITY}: missing; every part needs the fleet's CA")
    for user in [*users_of_a_run, *(car_user(c) for c in car_ids)]:
        password(folder, user)
        if not (folder / PARTS / f"{user}.pem").is_file():
            raise SecureFolderError(f"{folder / PARTS / user}.pem: missing, the part's certificate")
        _check_private(folder / PARTS / f"{user}.key")


def password(folder: Path, user: str) -> str:
    """The password of `user` in `folder`; refused if others than its owner may read it."""
    path = folder / PARTS / f"{user}.password"
    if not path.is_file():
        raise SecureFolderError(f"{path}: no password for part {user!r} in this folder")
    _check_private(path)
    text = _read(path, f"the password of {user!r}").strip()
    if not text:
        raise SecureFolderError(f"{path}: empty, expected the part's password")
    return text


def _check_private(path: Path) -> None:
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
        _check_private(folder / PASSWORDS)
        config.insert_json5(
            "transport/auth/usrpwd/dictionary_file", json.dumps(str(folder / PASSWORDS))
        )
        try:
            config.insert_json5("access_control", _read(access, "the access rules"))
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
    _check_private(key)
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
