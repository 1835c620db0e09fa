"""The per-step trajectory table of a run: collected as it goes, written as trajectory.csv."""

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from sim_world.file_backed import FileBackedArrays

_COLUMN_FORMATS = {
    "t": "%.4f",
    "car": "%d",
    "x": "%.6f",
    "y": "%.6f",
    "heading": "%.6f",
    "speed": "%.6f",
    "z_raw": "%.0f",
    "z_filt": "%.3f",
    "u_cusum": "%.3f",
    "l_cusum": "%.3f",
    "side": "%.0f",  # nan where a car sent no telemetry for the step
    "steer": "%.6f",
}
COLUMNS = tuple(_COLUMN_FORMATS)
_FORMATS = tuple(_COLUMN_FORMATS.values())


KEEP_STEPS = 1500
"""A log in a file keeps this many newest steps resident [steps]: the rows the agents'
telemetry, arriving late, and the live recording still write or read (30 s at 50 Hz)."""
RELEASE_EVERY_STEPS = 250
"""…and hands older rows back to the kernel this often [steps]."""
CSV_BLOCK_STEPS = 2000
"""trajectory.csv is written this many steps at a time, so its table is never whole in memory."""


class TrajectoryLog:
    """One row per car per world step, stored column-wise as (steps, cars) arrays.

    A row's columns hold `unset` (name -> value; 0 for any other) until set. With `spill_dir`
    the arrays are a file's pages in that folder (`FileBackedArrays`), and all but the newest
    `KEEP_STEPS` rows are handed back to the kernel as the run goes on: a long run's process
    stays at the same resident memory, and every row stays readable for the run's metrics.
    """

    def __init__(
        self,
        car_ids,
        n_steps: int,
        unset: Mapping[str, float] | None = None,
        spill_dir: Path | None = None,
    ):
        self.car_ids = np.asarray(car_ids)
        n = len(self.car_ids)
        self.n_steps = 0
        self.unset = dict(unset or {})
        specs = {name: ((n_steps, n), np.float64) for name in COLUMNS[2:]}
        specs |= {"t": ((n_steps,), np.float64), "crossed": ((n_steps, n), np.bool_)}
        if spill_dir is None:
            self._file = None
            arrays = {name: np.zeros(shape, dtype) for name, (shape, dtype) in specs.items()}
        else:
            self._file = FileBackedArrays(spill_dir, specs)
            arrays = self._file.arrays
        self.t = arrays.pop("t")
        self.crossed = arrays.pop("crossed")
        self.columns = arrays

    def add(self, t_s: float, crossed=None, **values):
        k = self.n_steps
        self.t[k] = t_s
        for name, value in self.unset.items():
            if name not in values:
                self.columns[name][k] = value
        for name, value in values.items():
            self.columns[name][k] = value
        if crossed is not None:
            self.crossed[k] = crossed
        self.n_steps += 1
        if self._file is not None and self.n_steps % RELEASE_EVERY_STEPS == 0:
            self._file.release_rows_before(self.n_steps - KEEP_STEPS)

    def set_car(self, step: int, car_index: int, crossed: bool, **values):
        """Fill one car's values of an added step (the agent's columns, arriving later)."""
        for name, value in values.items():
            self.columns[name][step, car_index] = value
        self.crossed[step, car_index] = crossed

    def column(self, name: str) -> np.ndarray:
        return self.columns[name][: self.n_steps]

    def write_csv(self, path: Path):
        n = len(self.car_ids)
        with open(path, "w") as out:
            out.write(",".join(COLUMNS) + "\n")
            for lo in range(0, self.n_steps, CSV_BLOCK_STEPS):
                hi = min(lo + CSV_BLOCK_STEPS, self.n_steps)
                table = np.empty(((hi - lo) * n, len(COLUMNS)))
                table[:, 0] = np.repeat(self.t[lo:hi], n)
                table[:, 1] = np.tile(self.car_ids, hi - lo)
                for i, name in enumerate(COLUMNS[2:], start=2):
                    table[:, i] = self.columns[name][lo:hi].reshape(-1)
                np.savetxt(out, table, fmt=",".join(_FORMATS))
