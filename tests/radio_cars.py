"""Test helper: the command line of `tidemark emulate-cars` on the cars' end of a pty relay,
joined to a fleet's router, under the realtime clock."""

from __future__ import annotations

import sys
from pathlib import Path

from zenoh_procs import endpoint


def tidemark(*args: str) -> list[str]:
    return [sys.executable, "-m", "deploy.cli", *args]


def emulate_cars(common: list[str], cars_port: str, zenoh_port: int, out: Path) -> list[str]:
    """`tidemark emulate-cars` with the scenario options `common`, on the serial device
    `cars_port`, connected to the router on `zenoh_port`, writing into `out`."""
    return tidemark(
        "emulate-cars",
        *common,
        "--clock",
        "realtime",
        "--port",
        cars_port,
        "--connect",
        endpoint(zenoh_port),
        "--out",
        str(out),
    )
