"""The samples `tidemark calibrate` reads: each car's raw IR samples with where the car was,
from a CSV (a run's trajectory.csv, or a log in its columns) or from a run's `run.rrd` (the
agents' raw samples, `cars/<id>/sensor/raw`, with the overhead camera's poses of the car,
`world/camera/<id>`, interpolated to each sample's time: what a radio run of real cars holds;
docs/recording.md)."""

from __future__ import annotations

import csv
import re
import warnings
from pathlib import Path

import numpy as np

from deploy.batch_options import UsageError

COLUMNS = ("car", "z_raw", "x", "y")
RAW = re.compile(r"^/?cars/(\d+)/sensor/raw$")
CAMERA = re.compile(r"^/?world/camera/(\d+)$")
MAX_GAP_S = 0.1
"""A sample further than this from a camera frame on either side has no position [s]."""


def read_samples(path: Path) -> dict[int, dict[str, np.ndarray]]:
    """Each car's `z_raw`, `x` and `y` in time order; UsageError naming the file and what is
    wrong."""
    if path.suffix == ".rrd":
        return read_recording(path)
    try:
        with path.open(newline="") as f:
            reader = csv.DictReader(f)
            missing = [c for c in COLUMNS if c not in (reader.fieldnames or ())]
            if missing:
                raise UsageError(
                    f"{path}: expected the columns {', '.join(COLUMNS)}; "
                    f"missing {', '.join(missing)}"
                )
            rows: dict[int, list[tuple[float, float, float]]] = {}
            for line, row in enumerate(reader, start=2):
                try:
                    car = int(row["car"])
                    values = tuple(float(row[c]) for c in COLUMNS[1:])
                except (TypeError, ValueError):
                    raise UsageError(
                        f"{path}: line {line}: expected numbers in {', '.join(COLUMNS)}"
                    ) from None
                rows.setdefault(car, []).append(values)
    except OSError as error:
        raise UsageError(f"{path}: {error.strerror or error}") from None
    if not rows:
        raise UsageError(f"{path}: no samples")
    return {
        car: dict(zip(COLUMNS[1:], np.array(values).T, strict=True)) for car, values in rows.items()
    }


def _seconds(column) -> np.ndarray:
    return np.array([t.total_seconds() for t in column.to_pylist()])


def read_recording(path: Path) -> dict[int, dict[str, np.ndarray]]:
    """Each car's raw samples and the camera's position of it interpolated to their times;
    samples more than `MAX_GAP_S` from a frame are left out."""
    from rerun.chunk import RrdReader

    raw: dict[int, list] = {}
    camera: dict[int, list] = {}
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # a file without its footer is read by a full scan
            store = RrdReader(path).stream().collect()
        for chunk in store.stream():
            if chunk.is_static or "sim_time" not in chunk.timeline_names:
                continue
            for pattern, into in ((RAW, raw), (CAMERA, camera)):
                found = pattern.match(chunk.entity_path)
                if found:
                    into.setdefault(int(found.group(1)), []).append(chunk.to_record_batch())
    except (OSError, ValueError, RuntimeError) as error:
        raise UsageError(f"{path}: not a readable recording ({error})") from None
    samples = {}
    for car in sorted(set(raw) & set(camera)):
        z_t, z = _column(raw[car], "Scalars:scalars")
        c_t, positions = _column(camera[car], "Points2D:positions")
        xy = np.array([p[0] for p in positions])
        near = _near_a_frame(z_t, c_t)
        samples[car] = {
            "z_raw": np.array([v[0] for v in z])[near],
            "x": np.interp(z_t[near], c_t, xy[:, 0]),
            "y": np.interp(z_t[near], c_t, xy[:, 1]),
        }
    if not samples:
        raise UsageError(
            f"{path}: no car has both raw samples (cars/<id>/sensor/raw) and camera poses "
            "(world/camera/<id>)"
        )
    return samples


def _column(batches, name: str) -> tuple[np.ndarray, list]:
    """A component's values and their sim_time [s], in time order."""
    t = np.concatenate([_seconds(b.column("sim_time")) for b in batches])
    values = [v for b in batches for v in b.column(name).to_pylist()]
    order = np.argsort(t, kind="stable")
    return t[order], [values[i] for i in order]


def _near_a_frame(t_s: np.ndarray, frames_s: np.ndarray) -> np.ndarray:
    after = np.searchsorted(frames_s, t_s)
    inside = (after > 0) & (after < len(frames_s))
    before_gap = t_s - frames_s[np.clip(after - 1, 0, len(frames_s) - 1)]
    after_gap = frames_s[np.clip(after, 0, len(frames_s) - 1)] - t_s
    return inside & (before_gap <= MAX_GAP_S) & (after_gap <= MAX_GAP_S)
