"""`SchemaError`: a payload, key expression or name that breaks the wire contract."""

from __future__ import annotations

from collections.abc import Sequence


class SchemaError(ValueError):
    """Something on the wire that breaks the contract: ``"<context>: <field>: <problem>"``.

    Attributes: ``context`` (the key expression the payload came on, or what was being done,
    e.g. ``"keys.car_cmd"``), ``field`` (``"v"``, ``"t"``, ``"d"`` for the envelope;
    ``"Command.speed_mps"`` or ``"CameraFrame.poses[2].x_m"`` inside a message; ``""`` for the
    payload as a whole), ``problem``, and ``errors``: every ``(field, problem)`` found, the first
    of which is the message.
    """

    def __init__(
        self, context: str, field: str, problem: str, errors: Sequence[tuple[str, str]] = ()
    ):
        self.context = context
        self.field = field
        self.problem = problem
        self.errors = list(errors) or [(field, problem)]
        super().__init__(first_of_many(context, field, problem, self.errors[1:], "(payload)"))


def first_of_many(
    where: str, key: str, problem: str, others: Sequence[tuple[str, str]], whole: str
) -> str:
    """``"<where>: <key>: <problem>"``, and the keys of the `others` problems found with it:
    ``" (and 2 more: cars[1].id, (file))"`` (a key ``""`` is the thing as a whole, `whole`)."""
    message = f"{where}: {key}: {problem}" if key else f"{where}: {problem}"
    more = [k or whole for k, _ in others]
    if more:
        message += f" (and {len(more)} more: {', '.join(more)})"
    return message
