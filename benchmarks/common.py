"""Shared helpers: the machine's description, timing by median of repeats, the result table."""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import deploy

DEFAULT_SCENARIO = Path(deploy.__file__).resolve().parent / "scenarios" / "default.toml"


def cpu_model() -> str:
    """The CPU's model name from /proc/cpuinfo, or what `platform` knows elsewhere."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def machine() -> dict[str, str]:
    """What the figures were measured on."""
    u = platform.uname()
    return {
        "cpu": cpu_model(),
        "cores": str(os.cpu_count() or "unknown"),
        "processor": platform.processor() or "(empty)",
        "system": f"{u.system} {u.release} {u.machine}",
        "python": platform.python_version(),
        "numpy": np.__version__,
    }


def seed_range(text: str) -> range:
    """LO-HI, both included."""
    try:
        lo, hi = (int(x) for x in text.split("-"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected seeds LO-HI, got {text!r}") from None
    if not 0 <= lo <= hi:
        raise argparse.ArgumentTypeError(f"expected seeds LO-HI with 0 <= LO <= HI, got {text!r}")
    return range(lo, hi + 1)


def add_seed_arguments(parser: argparse.ArgumentParser, default: str, what: str = "seeds") -> None:
    """``--seeds LO-HI`` (a `range`) and ``--workers N``, as the benchmarks over seeds take them."""
    parser.add_argument(
        "--seeds", type=seed_range, default=seed_range(default), help=f"{what}, LO-HI ({default})"
    )
    parser.add_argument("--workers", type=int, default=None, help="processes (default: cores)")


def machine_text() -> str:
    info = machine()
    width = max(len(key) for key in info)
    return "machine\n" + "\n".join(f"  {key:<{width}}  {value}" for key, value in info.items())


def cpu_jiffies() -> tuple[int, int] | None:
    """(stolen, total) CPU time of the whole machine so far, from /proc/stat [clock ticks];
    None where there is no /proc/stat. Stolen time is what a virtual machine's host gave to
    others while this machine wanted to run."""
    try:
        with open("/proc/stat") as stat:
            fields = [int(v) for v in stat.readline().split()[1:]]
    except (OSError, ValueError):
        return None
    # user nice system idle iowait irq softirq steal [guest guest_nice: already in user, nice]
    return (fields[7], sum(fields[:8])) if len(fields) >= 8 else None


class StealMeter:
    """The share of the machine's CPU time its host stole between `__init__` and `percent`."""

    def __init__(self) -> None:
        self.start = cpu_jiffies()

    def percent(self) -> float:
        end = cpu_jiffies()
        if self.start is None or end is None or end[1] <= self.start[1]:
            return float("nan")
        return 100.0 * (end[0] - self.start[0]) / (end[1] - self.start[1])


def median_of(measure: Callable[[], float], repeats: int) -> float:
    """Median of `repeats` calls of `measure` (each timing fresh objects itself)."""
    return statistics.median(measure() for _ in range(repeats))


def timed(work: Callable[[], object]) -> float:
    """Wall seconds `work()` takes."""
    start = time.perf_counter()
    work()
    return time.perf_counter() - start


@dataclass(frozen=True)
class Row:
    """One figure of a benchmark, with an optional floor it should meet."""

    what: str
    value: float
    unit: str
    floor: float | None = None
    higher_is_better: bool = True
    digits: int = 1

    @property
    def verdict(self) -> str:
        if self.floor is None:
            return ""
        meets = self.value >= self.floor if self.higher_is_better else self.value <= self.floor
        return "PASS" if meets else "BELOW"

    @property
    def floor_text(self) -> str:
        if self.floor is None:
            return "-"
        sign = ">=" if self.higher_is_better else "<="
        return f"{sign} {self.floor:g} {self.unit}"


def table(title: str, rows: list[Row]) -> str:
    """A small fixed-width table: what, value, unit, floor, verdict."""
    header = ("figure", "value", "unit", "floor", "")
    body = [(r.what, f"{r.value:.{r.digits}f}", r.unit, r.floor_text, r.verdict) for r in rows]
    widths = [max(len(line[i]) for line in [header, *body]) for i in range(len(header))]
    aligns = ("<", ">", "<", "<", "<")

    def line(cells: tuple[str, ...]) -> str:
        text = "  ".join(f"{c:{a}{w}}" for c, a, w in zip(cells, aligns, widths, strict=True))
        return "  " + text.rstrip()

    rule = "  " + "  ".join("-" * w for w in widths).rstrip()
    return "\n".join([title, line(header), rule, *(line(b) for b in body)])


def child_pids(parent_pid: int) -> list[int]:
    """The PIDs whose parent is `parent_pid`, from /proc."""
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
        except OSError:
            continue  # gone meanwhile
        if int(stat[stat.rindex(")") + 2 :].split()[1]) == parent_pid:
            found.append(int(entry.name))
    return found
