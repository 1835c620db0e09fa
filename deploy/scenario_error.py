"""The error a scenario that cannot be used raises (DESIGN §6), importable without the
scenario's models: a command that only reports it need not build them."""

from collections.abc import Sequence


class ScenarioError(Exception):
    """A scenario that cannot be used: ``"<file>: <dotted.key>: <expected, got>"``.

    Attributes: ``file`` (as given by the caller), ``key`` (dotted, list items as ``cars[0]``;
    ``""`` when the problem is the file as a whole), ``problem``, and ``errors``: every
    ``(key, problem)`` found, the first of which is the message.
    """

    def __init__(self, file: str, key: str, problem: str, errors: Sequence[tuple[str, str]] = ()):
        self.file = file
        self.key = key
        self.problem = problem
        self.errors = list(errors) or [(key, problem)]
        message = f"{file}: {key}: {problem}" if key else f"{file}: {problem}"
        more = [k or "(file)" for k, _ in self.errors[1:]]
        if more:
            message += f" (and {len(more)} more: {', '.join(more)})"
        super().__init__(message)

    def __reduce__(self):
        # Rebuilt from its fields, not its message: raised in a worker process (the suite's, a
        # benchmark's), it reaches the parent as itself rather than breaking the pool.
        return (type(self), (self.file, self.key, self.problem, self.errors))
