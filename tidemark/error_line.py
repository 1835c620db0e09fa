"""A command's error as users read it: one line on stderr, prefixed with the program's name."""

import sys


def print_error(message: str, prefix: str = "tidemark") -> None:
    """`message` on one line (its white space, newlines too, made single spaces) on stderr."""
    print(f"{prefix}: {' '.join(message.split())}", file=sys.stderr)
