"""Test helpers for runs over the radio: the command lines of `tidemark run --world radio` on
the bridge's end of a pty relay and of `tidemark emulate-cars` on the cars' end, joined to one
fleet router under the realtime clock; the relay itself; the emulator's trajectory."""

from __future__ import annotations

import csv
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from pty_relay import PtyRelay
from zenoh_procs import endpoint, tidemark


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


def radio_run(common: list[str], bridge_port: str, zenoh_port: int, out: Path, *extra: str):
    """`tidemark run --world radio` with the scenario options `common`, its bridge on the serial
    device `bridge_port`, its router on `zenoh_port`, writing into `out`."""
    return tidemark(
        "run",
        *common,
        "--world",
        "radio",
        "--port",
        bridge_port,
        "--out",
        str(out),
        "--zenoh-port",
        str(zenoh_port),
        *extra,
    )


@contextmanager
def started_relay(tmp_path: Path, seed: int, baud: float | None = None) -> Iterator[PtyRelay]:
    """A running pty relay with its two ends in ``tmp_path/ports`` (a line of `baud` if given),
    closed afterwards."""
    folder = tmp_path / "ports"
    folder.mkdir()
    cable = PtyRelay(folder, seed=seed, baud=baud).start()
    try:
        yield cable
    finally:
        cable.close()


def trajectory_rows(path: Path, cars) -> dict[int, list[dict[str, float]]]:
    """Per car (of `cars`), every row of the trajectory.csv at `path`, as numbers."""
    rows: dict[int, list[dict[str, float]]] = {car: [] for car in cars}
    with open(path) as table:
        for row in csv.DictReader(table):
            rows[int(row["car"])].append({k: float(v) for k, v in row.items()})
    return rows
