"""The one error `tidemark figures` reports as bad input (exit code 2)."""


class FiguresError(ValueError):
    """A setting or a run the figures cannot be made from; the message names what is wrong."""
