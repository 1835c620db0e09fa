"""Reading recordings back in tests: `rerun.chunk.RrdReader` into per-entity Arrow tables."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pyarrow as pa
from rerun.chunk import RrdReader


def load(path: Path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a file without footer is read by a full scan
        return RrdReader(path).stream().collect()


def temporal(store) -> dict[str, pa.Table]:
    """Every entity's temporal rows, sorted by tick."""
    batches: dict[str, list[pa.RecordBatch]] = {}
    for chunk in store.stream():
        if not chunk.is_static and "tick" in chunk.timeline_names:
            batches.setdefault(chunk.entity_path, []).append(chunk.to_record_batch())
    tables = {}
    for path, parts in batches.items():
        table = pa.Table.from_batches(parts, schema=parts[0].schema).combine_chunks()
        tables[path] = table.sort_by("tick")
    return tables


def static_paths(store) -> set[str]:
    return {chunk.entity_path for chunk in store.stream() if chunk.is_static}


def ticks(table: pa.Table) -> np.ndarray:
    return table.column("tick").to_numpy()


def sim_time_s(table: pa.Table) -> np.ndarray:
    return table.column("sim_time").cast(pa.int64()).to_numpy() * 1e-9


def scalars(table: pa.Table) -> np.ndarray:
    column = table.column("Scalars:scalars").combine_chunks()
    assert np.all(column.value_lengths().to_numpy() == 1)
    return column.flatten().to_numpy()


def points(table: pa.Table, component: str = "Points2D:positions") -> np.ndarray:
    column = table.column(component).combine_chunks()
    assert np.all(column.value_lengths().to_numpy() == 1)
    return np.asarray(column.flatten().flatten().to_numpy()).reshape(-1, 2)


def rows_per_path(path: Path) -> dict[str, int]:
    """Rows of every entity path in a recording (static and temporal)."""
    counts: dict[str, int] = {}
    for chunk in load(path).stream():
        counts[chunk.entity_path] = counts.get(chunk.entity_path, 0) + chunk.num_rows
    return counts
