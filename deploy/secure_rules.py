"""Who may do what on a fleet's bus: each part's identity and grants, as Zenoh access control.

The router enforces this (`access_control` with ``default_permission: "deny"``, subjects by
user name from `transport.auth.usrpwd`; docs/security.md). A part is a user:

- ``world``: the simulator. Publishes each scenario car's sensor samples, the true poses and the
  clock; hears commands, telemetry, the e-stop, the estimate and camera frames (its metrics and
  recording).
- ``recorder``: the radio run's recorder. Hears the true poses, telemetry, frames, the estimate.
- ``station``: the base station, the overhead camera. Publishes camera frames and the boundary
  estimate; hears the true poses (in a simulated run they are what its camera sees) and the
  cars' crossings.
- ``car-<id>``: car id's agent. Publishes only under ``car/<id>/`` (commands, peer state,
  telemetry, crossings); hears its own sensor, every car's peer state, frames, the estimate and
  the e-stop.
- ``bridge``: the radio bridge. Publishes each car's sensor samples; hears commands, the e-stop
  and frames.
- ``emulator``: emulated radio cars (`tidemark emulate-cars`), the physical world of a radio
  run. Publishes the true poses; hears telemetry.
- ``operator``: a person's tools (`tidemark estop`, `tidemark status`). Publishes the e-stop;
  hears everything but the true poses.

Everything not granted is denied: an outsider without a user is refused by the router, and a
known user's messages beyond its grants are not delivered.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Literal, NamedTuple

from schemas import keys
from tidemark.secure_folder import ROUTER_USER, car_user

Action = Literal["publish", "subscribe", "token", "watch", "see_subscriptions", "route"]

FLEET_ROLES = ("world", "recorder", "station", "bridge", "emulator", "operator")
"""The users of a fleet that are not a car's agent (one each)."""

_ZENOH_MESSAGES: dict[Action, tuple[tuple[str, str], ...]] = {
    "publish": (("put", "ingress"),),
    "subscribe": (("declare_subscriber", "ingress"), ("put", "egress")),
    "token": (("liveliness_token", "ingress"),),
    "watch": (
        ("declare_liveliness_subscriber", "ingress"),
        ("liveliness_token", "egress"),
        ("liveliness_query", "ingress"),
        ("reply", "egress"),
    ),
    # A publisher's session sends a put only once it knows of a subscription that matches,
    # an operator's ``tidemark/<fleet>/**`` included: every part may know of every one.
    "see_subscriptions": (("declare_subscriber", "egress"),),
    # Another host's router of the fleet: it enforces the rules for its own parts, so the
    # link between the routers carries the whole fleet both ways.
    "route": tuple(
        (message, flow)
        for message in (
            "put",
            "declare_subscriber",
            "liveliness_token",
            "declare_liveliness_subscriber",
            "liveliness_query",
            "reply",
        )
        for flow in ("ingress", "egress")
    ),
}
"""What each action lets through the router: (Zenoh message, flow seen from the router)."""


class Grant(NamedTuple):
    """One thing a part may do on one key expression."""

    action: Action
    key: str


def fleet_users(car_ids: Iterable[int]) -> list[str]:
    """Every user of a fleet with these cars, in a fixed order (the router last)."""
    return [*FLEET_ROLES, *(car_user(c) for c in sorted(car_ids)), ROUTER_USER]


def grants(user: str, fleet: str, car_ids: Sequence[int]) -> list[Grant]:
    """What `user` may do on fleet `fleet` with cars `car_ids` (raises ValueError if unknown)."""
    return [*_own_grants(user, fleet, car_ids), Grant("see_subscriptions", keys.fleet_all(fleet))]


def _own_grants(user: str, fleet: str, car_ids: Sequence[int]) -> list[Grant]:
    if user == ROUTER_USER:
        return [Grant("route", keys.fleet_all(fleet))]
    sensors = [keys.car_sensor(fleet, c) for c in car_ids]
    camera, estimate = keys.camera_frame(fleet), keys.boundary_estimate(fleet)
    truth, estop = keys.truth_poses(fleet), keys.estop(fleet)
    if user == "world":
        return [
            *_each("publish", [*sensors, truth, keys.clock(fleet)]),
            *_each("subscribe", [_cars(fleet, keys.CMD), _cars(fleet, keys.TELEMETRY)]),
            *_each("subscribe", [estop, estimate, camera]),
            Grant("token", keys.alive(fleet, "world")),
            Grant("watch", keys.all_alive(fleet)),
        ]
    if user == "recorder":
        return [
            *_each("subscribe", [truth, _cars(fleet, keys.TELEMETRY), camera, estimate]),
            Grant("watch", keys.all_alive(fleet)),
        ]
    if user == "station":
        return [
            *_each("publish", [camera, estimate]),
            *_each("subscribe", [truth, _cars(fleet, keys.CROSSING)]),
            Grant("token", keys.alive(fleet, "station")),
        ]
    if user == "bridge":
        return [
            *_each("publish", sensors),
            *_each("subscribe", [_cars(fleet, keys.CMD), estop, camera]),
            Grant("token", keys.alive(fleet, "bridge")),
        ]
    if user == "emulator":
        return [
            Grant("publish", truth),
            Grant("subscribe", _cars(fleet, keys.TELEMETRY)),
            Grant("token", keys.alive(fleet, "world")),
            Grant("watch", keys.all_alive(fleet)),
        ]
    if user == "operator":
        return [
            Grant("publish", estop),
            *_each("subscribe", _everything_but_truth(fleet)),
            Grant("watch", keys.all_alive(fleet)),
        ]
    for car_id in car_ids:
        if user == car_user(car_id):
            own = [keys.CMD, keys.PEER, keys.TELEMETRY, keys.CROSSING]
            return [
                *_each(
                    "publish",
                    [keys.CAR_TEMPLATE.format(fleet=fleet, car_id=car_id, topic=t) for t in own],
                ),
                *_each("subscribe", [keys.car_sensor(fleet, car_id), _cars(fleet, keys.PEER)]),
                *_each("subscribe", [estop, camera, estimate]),
                Grant("token", keys.alive(fleet, "car", car_id)),
                Grant("watch", keys.all_alive_cars(fleet)),
            ]
    raise ValueError(f"no part of fleet {fleet!r} is called {user!r}")


def _cars(fleet: str, topic: str) -> str:
    return keys.all_cars(fleet, topic)


def _each(action: Action, key_exprs: Iterable[str]) -> list[Grant]:
    return [Grant(action, key) for key in key_exprs]


def _everything_but_truth(fleet: str) -> list[str]:
    """The keys an operator reads: a ``**`` subscription hears these and not the true poses."""
    return [
        keys.fleet_all(fleet),  # the subscription itself; the puts are granted one by one
        *(_cars(fleet, topic) for topic in keys.CAR_TOPICS),
        keys.camera_frame(fleet),
        keys.clock(fleet),
        keys.estop(fleet),
        keys.boundary_estimate(fleet),
    ]


def access_control(fleet: str, car_ids: Sequence[int], across_hosts: bool = False) -> dict:
    """The router's ``access_control`` section for the fleet: default deny, a rule per grant.
    The routers' link (`across_hosts`) is granted only for a fleet on several hosts."""
    rules, subjects, policies = [], [], []
    for user in fleet_users(car_ids):
        if user == ROUTER_USER and not across_hosts:
            continue
        subject = f"user-{user}"
        # Both must name the part: its password's user and its certificate's common name. A
        # router that was dialled gave no password to the one that dialled it (usrpwd goes one
        # way), so routers match by certificate, the dialled one checked against its address.
        # So the router's key with any password of the fleet is the whole fleet; the router's
        # files hold every password anyway (docs/security.md).
        names = {"cert_common_names": [user]}
        if user != ROUTER_USER:
            names["usernames"] = [user]
        subjects.append({"id": subject, **names})
        ids = []
        for index, (action, key) in enumerate(_merged(grants(user, fleet, car_ids))):
            for message, flow in _ZENOH_MESSAGES[action]:
                if action == "subscribe" and message == "put" and key == keys.fleet_all(fleet):
                    continue  # an operator's ** subscription: each put is granted by its key
                rule = f"{user}-{index}-{message}-{flow}"
                rules.append(
                    {
                        "id": rule,
                        "messages": [message],
                        "flows": [flow],
                        "permission": "allow",
                        "key_exprs": [key],
                    }
                )
                ids.append(rule)
        policies.append({"id": f"policy-{user}", "rules": ids, "subjects": [subject]})
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": rules,
        "subjects": subjects,
        "policies": policies,
    }


def _merged(granted: Iterable[Grant]) -> list[Grant]:
    """`granted` without repeats, in order."""
    return list(dict.fromkeys(granted))
