"""What `tidemark sweep` runs: the grid's settings × seeds, and the key that names each run so
that a sweep run again skips what it has already done (docs/sweeps.md)."""

from __future__ import annotations

import itertools
import json
from collections.abc import Sequence
from dataclasses import dataclass

MAX_SEEDS = 1000


@dataclass(frozen=True)
class SweepRun:
    """One run: a setting of the grid (keys in the order given), a seed, a length."""

    setting: tuple[tuple[str, str], ...]
    seed: int
    duration_s: float

    @property
    def overrides(self) -> list[str]:
        """The setting as scenario overrides, ``key=value``."""
        return [f"{key}={value}" for key, value in self.setting]

    def key(self, base: str, fixed: Sequence[str]) -> str:
        """The run's name in the sweep's record: the base scenario, every override and the
        seed and length; a run of another sweep (or of this one with other --set) differs."""
        return json.dumps(
            [base, list(fixed), self.overrides, self.seed, self.duration_s], sort_keys=False
        )


def parse_grid(text: str) -> tuple[str, list[str]]:
    """``KEY=V1,V2,...`` → (KEY, [V1, V2, ...]); ValueError saying what is wrong. The values
    are scenario values as `--set` takes them (TOML), without commas of their own."""
    key, sep, values = text.partition("=")
    key = key.strip()
    if not sep or not key:
        raise ValueError(f"expected KEY=V1,V2,..., got {text!r}")
    items = [v.strip() for v in values.split(",")]
    if not all(items):
        raise ValueError(f"{key}: expected one or more comma-separated values, got {values!r}")
    if len(set(items)) != len(items):
        raise ValueError(f"{key}: a value given twice in {values!r}")
    return key, items


def settings(grids: Sequence[tuple[str, list[str]]]) -> list[tuple[tuple[str, str], ...]]:
    """Every combination of the grids' values, the first grid's varying slowest."""
    keys = [key for key, _ in grids]
    if len(set(keys)) != len(keys):
        raise ValueError(f"a key is swept twice: {', '.join(keys)}")
    return [
        tuple(zip(keys, values, strict=True))
        for values in itertools.product(*(v for _, v in grids))
    ]


def plan(grids: Sequence[tuple[str, list[str]]], seeds: int, duration_s: float) -> list[SweepRun]:
    """Every run: each setting × seeds 1..`seeds`, setting by setting."""
    if not 1 <= seeds <= MAX_SEEDS:
        raise ValueError(f"expected 1 to {MAX_SEEDS} seeds, got {seeds}")
    return [
        SweepRun(setting, seed, float(duration_s))
        for setting in settings(grids)
        for seed in range(1, seeds + 1)
    ]
