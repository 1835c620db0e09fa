"""The argument parser of every tidemark command: a usage error is one line, then exit 2."""

from __future__ import annotations

import argparse
import sys
from typing import NoReturn

EXIT_USAGE = 2
ROUTER_LISTENING = "tidemark router listening on"
"""The start of the line `tidemark router` prints once it accepts connections (a launcher that
starts a router on another host waits for it)."""


class OneLineErrorParser(argparse.ArgumentParser):
    """Reports a usage error as one line naming the option and what it expected.

    argparse's own report puts the whole usage text above the message; a user who typed
    ``--tick-timeout -1`` needs the line that says what is wrong with it. Sub-parsers are built
    from the same class (argparse's ``parser_class`` default), so every subcommand says it alike.
    """

    def error(self, message: str) -> NoReturn:
        print(f"{self.prog}: error: {message} (see {self.prog} --help)", file=sys.stderr)
        raise SystemExit(EXIT_USAGE)
