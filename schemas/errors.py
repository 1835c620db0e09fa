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
        message = f"{context}: {field}: {problem}" if field else f"{context}: {problem}"
        more = [f or "(payload)" for f, _ in self.errors[1:]]
        if more:
            message += f" (and {len(more)} more: {', '.join(more)})"
        super().__init__(message)
