"""A secured fleet's router (issue 19): who may publish and hear what, on a real router.

`tidemark secure init` makes the folder; `tidemark router --secure DIR` runs as a process; each
part's identity is a client session here. The expectations are the issue's, written out below
(not read back from deploy.secure_rules): only the world or the bridge publishes a car's
samples, only car i's agent car i's commands, peer state, telemetry and crossings, only the
station camera frames and the estimate, only an operator the e-stop; the true poses reach the
recorder and the station (the simulated camera) and no one else. A session without the fleet's
credentials is not let in.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import threading
from pathlib import Path

import pytest
import zenoh

from deploy.secure_dir import init_folder
from schemas import EStop, keys
from schemas.codec import decode
from tests.zenoh_procs import LISTENING, endpoint, free_loopback_port, start_process, wait_until
from tidemark.secure_folder import password, secure_config
from tidemark.zenoh_config import client_config

FLEET = "sec"
CARS = (1, 2)
WAIT_S = 10.0
SECURE_INIT = (sys.executable, "-m", "deploy.cli", "secure", "init")


def _publishers(key: str) -> set[str]:
    """Who may publish on `key` (the issue's rules)."""
    topic = key.rsplit("/", 1)[-1]
    if "/car/" in key:
        car = int(key.split("/")[3])
        return {"world", "bridge"} if topic == keys.SENSOR else {f"car-{car}"}
    return {
        keys.camera_frame(FLEET): {"station"},
        keys.boundary_estimate(FLEET): {"station"},
        keys.truth_poses(FLEET): {"world", "emulator"},
        keys.clock(FLEET): {"world"},
        keys.estop(FLEET): {"operator"},
    }[key]


CONCRETE_KEYS = [
    *(
        keys.CAR_TEMPLATE.format(fleet=FLEET, car_id=c, topic=t)
        for c in CARS
        for t in keys.CAR_TOPICS
    ),
    keys.camera_frame(FLEET),
    keys.boundary_estimate(FLEET),
    keys.truth_poses(FLEET),
    keys.clock(FLEET),
    keys.estop(FLEET),
]
USERS = ["world", "recorder", "station", "bridge", "emulator", "operator", "car-1", "car-2"]
MARKER = {  # a key each publishing user may use: its puts before this one have been routed
    "world": keys.clock(FLEET),
    "station": keys.camera_frame(FLEET),
    "bridge": keys.car_sensor(FLEET, 1),
    "emulator": keys.truth_poses(FLEET),
    "operator": keys.estop(FLEET),
    "car-1": keys.car_cmd(FLEET, 1),
    "car-2": keys.car_cmd(FLEET, 2),
}


@pytest.fixture
def secured_router(tmp_path, processes):
    scenario = tmp_path / "two.toml"
    scenario.write_text("[[cars]]\nid = 1\n[[cars]]\nid = 2\n")
    folder = tmp_path / "secure"
    made = subprocess.run(
        [*SECURE_INIT, str(folder), str(scenario), "--fleet", FLEET],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert made.returncode == 0, made.stderr
    port = free_loopback_port()
    command = [sys.executable, "-m", "deploy.cli", "router", "--listen", endpoint(port)]
    router = processes.add(start_process([*command, "--secure", str(folder)]))
    router.wait_for_line(LISTENING, 20.0)
    return folder, port


def _session(
    port: int,
    folder: Path | None = None,
    user: str | None = None,
    *,
    as_user: str | None = None,
    secret: str | None = None,
) -> zenoh.Session:
    """A client as part `user` of the folder (its password, its certificate, TLS); with no
    folder a plain client. `as_user` and `secret` replace the name and password it gives."""
    config = client_config(connect=endpoint(port))
    config.insert_json5("connect/timeout_ms", "2000")
    if folder is not None:
        secure_config(config, folder, user)
    if as_user is not None:
        config.insert_json5("transport/auth/usrpwd/user", json.dumps(as_user))
    if secret is not None:
        config.insert_json5("transport/auth/usrpwd/password", json.dumps(secret))
    return zenoh.open(config)


class Heard:
    """What one session heard, by payload."""

    def __init__(self) -> None:
        self.payloads: set[str] = set()
        self.raw: list[bytes] = []
        self.changed = threading.Condition()

    def __call__(self, sample: zenoh.Sample) -> None:
        raw = sample.payload.to_bytes()
        with self.changed:
            self.raw.append(raw)
            self.payloads.add(raw.decode("utf-8", "replace"))
            self.changed.notify_all()

    def wait_for(self, payload: str) -> None:
        with self.changed:
            if not self.changed.wait_for(lambda: payload in self.payloads, WAIT_S):
                raise TimeoutError(f"{payload!r} never heard")


def test_each_key_carries_only_the_puts_of_the_parts_that_may_publish_it(secured_router):
    folder, port = secured_router
    sessions = {u: _session(port, folder, u) for u in USERS}
    try:
        # Listeners of their own: an operator's hears everything but the true poses, a
        # recorder's hears those.
        heard, kept = Heard(), []
        for user, key in (
            ("operator", keys.fleet_all(FLEET)),
            ("recorder", keys.truth_poses(FLEET)),
        ):
            listener = _session(port, folder, user)
            sessions[f"{user} listening"] = listener
            kept.append(listener.declare_subscriber(key, heard))
        publishers = {
            (u, k): sessions[u].declare_publisher(k) for u in USERS for k in CONCRETE_KEYS
        }
        wait_until(
            lambda: all(publishers[u, MARKER[u]].matching_status.matching for u in MARKER),
            WAIT_S,
            message="every user's marker key has a subscriber",
        )
        for user in USERS:  # the recorder first: it has no marker of its own
            for key in CONCRETE_KEYS:
                publishers[user, key].put(f"{user} {key}")
            if user in MARKER:
                publishers[user, MARKER[user]].put(f"{user} done")
        for user in MARKER:
            heard.wait_for(f"{user} done")
        expected = {f"{u} {k}" for u in USERS for k in CONCRETE_KEYS if u in _publishers(k)}
        got = {p for p in heard.payloads if not p.endswith(" done")}
        assert got == expected
    finally:
        for session in sessions.values():
            session.close()


def test_the_true_poses_reach_only_the_recorder_and_the_station(secured_router):
    folder, port = secured_router
    sessions = {u: _session(port, folder, u) for u in USERS}
    try:
        heard = {u: Heard() for u in USERS if u != "world"}
        kept = [
            sessions[u].declare_subscriber(keys.truth_poses(FLEET), h) for u, h in heard.items()
        ]
        # A car's samples: its own agent hears them, the other car's does not.
        samples = {u: Heard() for u in ("car-1", "car-2")}
        kept += [
            sessions[u].declare_subscriber(keys.car_sensor(FLEET, 1), h) for u, h in samples.items()
        ]
        truth = sessions["world"].declare_publisher(keys.truth_poses(FLEET))
        sensor = sessions["world"].declare_publisher(keys.car_sensor(FLEET, 1))
        wait_until(
            lambda: truth.matching_status.matching and sensor.matching_status.matching, WAIT_S
        )
        truth.put("truth")
        sensor.put("samples")
        heard["recorder"].wait_for("truth")
        heard["station"].wait_for("truth")
        samples["car-1"].wait_for("samples")
        # The others' subscriptions were refused at the router (declare_subscriber, ingress),
        # but the operator's ``**``, whose puts are refused on the way out, as the router routes
        # this one put to the recorder and the station: nothing is still on its way.
        assert {u for u, h in heard.items() if "truth" in h.payloads} == {"recorder", "station"}
        assert "samples" not in samples["car-2"].payloads
    finally:
        for session in sessions.values():
            session.close()


@pytest.mark.parametrize(
    "outsider",
    [
        {},  # no certificate, no password: plain TCP to a TLS port
        {"user": "car-1", "secret": "not-its-password"},  # its certificate, a wrong password
        {"user": "car-1", "as_user": "intruder", "secret": "x"},  # an unknown user
    ],
    ids=["nothing", "wrong-password", "unknown-user"],
)
def test_a_session_without_the_fleets_credentials_is_not_let_in(secured_router, outsider):
    folder, port = secured_router
    with pytest.raises(zenoh.ZError):
        _session(port, folder if outsider else None, **outsider)


def test_a_certificate_of_another_fleet_is_not_let_in(secured_router, tmp_path):
    folder, port = secured_router
    other = tmp_path / "other"
    init_folder(other, FLEET, list(CARS))  # the same names, another CA
    config = client_config(connect=endpoint(port))
    config.insert_json5("connect/timeout_ms", "2000")
    secure_config(config, other, "car-1")
    config.insert_json5("transport/auth/usrpwd/password", json.dumps(password(folder, "car-1")))
    with pytest.raises(zenoh.ZError):
        zenoh.open(config)


def _with_certificate_of(folder: Path, copy: Path, user: str, owner: str) -> Path:
    """A copy of `folder` where `user`'s certificate and key are `owner`'s."""
    shutil.copytree(folder, copy)
    for suffix in (".pem", ".key"):
        shutil.copy2(copy / "parts" / f"{owner}{suffix}", copy / "parts" / f"{user}{suffix}")
    return copy


def _assert_no_rights(port: int, folder: Path, impostor: Path, user: str, key: str, real: str):
    """`user` from the `impostor` folder is let in, but is told of no subscription to `key`
    and what it puts there is not heard, while the `real` part's put is."""
    listener = _session(port, folder, "world")
    heard = Heard()
    kept = listener.declare_subscriber(key, heard)
    impostor_session = _session(port, impostor, user)  # let in: CA, password and user are real
    real_session = _session(port, folder, real)
    try:
        impostor_pub = impostor_session.declare_publisher(key)
        real_pub = real_session.declare_publisher(key)
        wait_until(lambda: real_pub.matching_status.matching, WAIT_S)
        impostor_pub.put("impostor")
        real_pub.put("real")
        heard.wait_for("real")
        # Told of no subscription (a rule it lacks), so it sends nothing; and were it to, the
        # router would drop it: the same rule.
        assert not impostor_pub.matching_status.matching
        assert "impostor" not in heard.payloads
    finally:
        kept.undeclare()
        for session in (listener, impostor_session, real_session):
            session.close()


def test_a_password_with_another_parts_certificate_has_no_rights(secured_router, tmp_path):
    """The access rules name both: the password's user and the certificate's common name."""
    folder, port = secured_router
    mixed = _with_certificate_of(folder, tmp_path / "mixed", "car-2", owner="car-1")
    _assert_no_rights(port, folder, mixed, "car-2", keys.car_cmd(FLEET, 2), real="car-2")


def test_secure_init_refuses_to_overwrite_a_folder(secured_router, tmp_path):
    folder, _ = secured_router
    before = (folder / "router" / "passwords.txt").read_text()
    again = subprocess.run(
        [*SECURE_INIT, str(folder), str(tmp_path / "two.toml")],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert again.returncode == 2
    assert "already here" in again.stderr
    assert (folder / "router" / "passwords.txt").read_text() == before
    assert (folder / "parts" / "car-1.password").stat().st_mode & 0o077 == 0
    assert Path(folder).stat().st_mode & 0o077 == 0


def test_tidemark_estop_with_the_folder_stops_the_cars_as_the_operator(secured_router):
    folder, port = secured_router
    car = _session(port, folder, "car-1")
    try:
        heard = Heard()
        kept = car.declare_subscriber(keys.estop(FLEET), heard)
        engaged = subprocess.run(
            [sys.executable, "-m", "deploy.cli", "estop", "--fleet", FLEET]
            + ["--connect", endpoint(port), "--secure", str(folder), "--reason", "drill"],
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert engaged.returncode == 0, engaged.stderr
        with heard.changed:
            assert heard.changed.wait_for(lambda: heard.raw, WAIT_S)
        (payload,) = heard.raw
        stop = decode(payload, EStop)
        assert stop.engaged and stop.reason == "drill"
        kept.undeclare()
    finally:
        car.close()


def test_the_routers_certificate_with_a_parts_password_has_no_rights_on_one_host(
    secured_router, tmp_path
):
    """A one-host folder grants the routers' link nothing: the router's key is no master key."""
    folder, port = secured_router
    stolen = _with_certificate_of(folder, tmp_path / "stolen", "car-1", owner="router")
    _assert_no_rights(port, folder, stolen, "car-1", keys.estop(FLEET), real="operator")
