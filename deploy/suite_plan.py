"""The boundary suite's plan: which runs make up each row of its table (docs/boundary-suite.md).

A row is one (family, its parameter, speed, pre-filter, start) case; its runs differ in the
shape's seed and the noise's seed. The seeds come from a fixed split, so that a follower tuned
on one half is reported on the other: run i of a row under `tune` draws shape seed i and noise
seed i, under `report` shape seed and noise seed `REPORT_BASE` + i. `all` runs both.

Starts: `edge` (the car set down on the edge, heading along it) or an off-tape start, inside or
outside the edge (alternating with i: even runs inside, odd outside), with the camera's fixes
(`off-tape`) or with every frame dropped (`off-tape-blind`). Off-tape rows run with the
pre-filter only (the project's default); the on-edge rows show what raw samples do.
"""

from __future__ import annotations

from dataclasses import dataclass

from scenario.boundary_families import FAMILIES

SPLIT_BASES: dict[str, tuple[int, ...]] = {"tune": (0,), "report": (1000,), "all": (0, 1000)}
"""First shape seed (= noise seed) of each split's runs; a split holds at most
`MAX_SEEDS` runs per row from each base, so `tune` and `report` never share a seed."""
REPORT_BASE = 1000
MAX_SEEDS = 1000

DEFAULT_SPEEDS_M_S = (0.30, 0.48)
DEFAULT_SEEDS = 20
"""Runs per row and split: 20 × 180 s is one car-hour."""
DEFAULT_DURATION_S = 180.0
DEFAULT_OFF_TAPE_DURATION_S = 60.0
"""Off-tape runs are shorter: what they measure is how soon the car takes the edge."""
DEFAULT_OFF_TAPE_BAND_M = (0.5, 1.0)
"""Distances from the edge that off-tape starts are drawn from [m]."""
MAX_OFF_TAPE_M = 1.5
"""The farthest an off-tape start may be asked for [m]: the simulated sheet's margin."""

SUITE_STRAIGHT_M = 6.0
"""The suite's `straight` is 6 m long (20 s at 0.30 m/s between its 1 m half circles): the
family's 20 m default takes ten runs' time to lay its tape (the surface's grid)."""

EDGE, OFF_TAPE, OFF_TAPE_BLIND = "edge", "off-tape", "off-tape-blind"
STARTS = (EDGE, OFF_TAPE, OFF_TAPE_BLIND)


@dataclass(frozen=True)
class Case:
    """One row of the table."""

    family: str
    parameter: float
    """The family's parameter (`scenario.boundary_families.Family`)."""
    speed_m_s: float
    prefilter: bool
    start: str
    """`EDGE`, `OFF_TAPE` or `OFF_TAPE_BLIND`."""

    @property
    def key(self) -> str:
        """The row's name, e.g. ``smooth(0.36) 0.30 m/s pre-filter edge``."""
        filt = "pre-filter" if self.prefilter else "raw"
        return f"{self.family}({self.parameter:g}) {self.speed_m_s:.2f} m/s {filt} {self.start}"


@dataclass(frozen=True)
class RunSpec:
    """One run of a row."""

    case: Case
    index: int
    """Its place in the row (0, 1, ...): even off-tape runs start inside, odd outside."""
    shape_seed: int
    noise_seed: int
    duration_s: float
    band_m: tuple[float, float] = DEFAULT_OFF_TAPE_BAND_M
    """Off the tape: the distances from the edge its start is drawn from [m]."""


def parse_families(text: str) -> list[tuple[str, float]]:
    """``"smooth,polygon:0.35"`` -> [("smooth", 0.36), ("polygon", 0.35)] (the family's
    default parameter where none is given, `SUITE_STRAIGHT_M` for `straight`); ValueError
    naming what is wrong."""
    out = []
    for item in (part.strip() for part in text.split(",")):
        name, _, value = item.partition(":")
        if name not in FAMILIES:
            raise ValueError(f"unknown family {name!r}; expected one of {', '.join(FAMILIES)}")
        if value:
            try:
                parameter = float(value)
            except ValueError:
                raise ValueError(f"{item!r}: expected family:number, got {value!r}") from None
        else:
            parameter = SUITE_STRAIGHT_M if name == "straight" else FAMILIES[name].default
        out.append((name, parameter))
    if len({name for name, _ in out}) != len(out):
        raise ValueError(f"{text!r}: a family named twice")
    return out


def seeds_of(split: str, n_seeds: int) -> list[int]:
    """The seeds (shape seed = noise seed) of a split's runs of one row, in order."""
    if split not in SPLIT_BASES:
        raise ValueError(f"unknown split {split!r}; expected one of {', '.join(SPLIT_BASES)}")
    if not 1 <= n_seeds <= MAX_SEEDS:
        raise ValueError(f"expected 1 to {MAX_SEEDS} seeds, got {n_seeds}")
    return [base + i for base in SPLIT_BASES[split] for i in range(n_seeds)]


def plan(
    families: list[tuple[str, float]],
    speeds_m_s: list[float],
    split: str,
    n_seeds: int,
    duration_s: float,
    off_tape_duration_s: float | None,
    band_m: tuple[float, float] = DEFAULT_OFF_TAPE_BAND_M,
) -> list[RunSpec]:
    """Every run: families × speeds × (pre-filter on × starts, raw × on the edge) × seeds; no
    off-tape rows when `off_tape_duration_s` is None; off-tape starts `band_m` from the edge."""
    starts = STARTS if off_tape_duration_s is not None else (EDGE,)
    seeds = seeds_of(split, n_seeds)
    specs = []
    for family, parameter in families:
        for speed in speeds_m_s:
            for prefilter in (True, False):
                for start in starts if prefilter else (EDGE,):
                    case = Case(family, parameter, speed, prefilter, start)
                    length = duration_s if start == EDGE else off_tape_duration_s
                    specs += [
                        RunSpec(case, i, seed, seed, float(length), band_m)
                        for i, seed in enumerate(seeds)
                    ]
    return specs


def parse_band(text: str) -> tuple[float, float]:
    """``"0.05-0.5"`` -> (0.05, 0.5) [m]; ValueError saying what was expected."""
    lo_text, sep, hi_text = text.partition("-")
    try:
        lo, hi = float(lo_text), float(hi_text)
    except ValueError:
        lo = hi = float("nan")
    if not sep or not (0.0 <= lo < hi <= MAX_OFF_TAPE_M):
        raise ValueError(
            f"expected LO-HI in metres with 0 <= LO < HI <= {MAX_OFF_TAPE_M:g}, got {text!r}"
        )
    return lo, hi
