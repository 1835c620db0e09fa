"""Making a fleet's security folder (`tidemark secure init DIR SCENARIO`), and checking that it
covers a run; its layout, and how each part reads it, are tidemark/secure_folder.py's.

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

from deploy.secure_certs import ROUTER_HOSTS, check_host, issue, make_authority
from deploy.secure_rules import access_control, fleet_users
from schemas.errors import SchemaError
from tidemark.secure_folder import (
    ACCESS,
    AUTHORITY,
    MANIFEST,
    PARTS,
    PASSWORDS,
    ROUTER_USER,
    FleetIdentity,
    SecureFolderError,
    car_user,
    check_private,
    password,
    read_identity,
)

PASSWORD_BYTES = 24
"""Random bytes in each password (URL-safe base64 of them: no ``:`` and no newline)."""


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
            for user, secret in passwords.items():
                _write_secret(draft / PARTS / f"{user}.password", secret + "\n")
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
    check_private(folder / PASSWORDS)
    if not (folder / AUTHORITY).is_file():
        raise SecureFolderError(f"{folder / AUTHORITY}: missing; every part needs the fleet's CA")
    for user in [*users_of_a_run, *(car_user(c) for c in car_ids)]:
        password(folder, user)
        if not (folder / PARTS / f"{user}.pem").is_file():
            raise SecureFolderError(f"{folder / PARTS / user}.pem: missing, the part's certificate")
        check_private(folder / PARTS / f"{user}.key")
