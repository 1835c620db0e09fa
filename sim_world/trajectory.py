"""The per-step trajectory table of a run: collected in memory, written as trajectory.csv."""

from pathlib import Path

import numpy as np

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


class TrajectoryLog:
    """One row per car per world step, stored column-wise as (steps, cars) arrays."""

    def __init__(self, car_ids, n_steps: int):
        self.car_ids = np.asarray(car_ids)
        n = len(self.car_ids)
        self.n_steps = 0
        self.t = np.zeros(n_steps)
        self.columns = {name: np.zeros((n_steps, n)) for name in COLUMNS[2:]}
        self.crossed = np.zeros((n_steps, n), bool)

    def add(self, t_s: float, crossed=None, **values):
        k = self.n_steps
        self.t[k] = t_s
        for name, value in values.items():
            self.columns[name][k] = value
        if crossed is not None:
            self.crossed[k] = crossed
        self.n_steps += 1

    def set_car(self, step: int, car_index: int, crossed: bool, **values):
        """Fill one car's values of an added step (the agent's columns, arriving later)."""
        for name, value in values.items():
            self.columns[name][step, car_index] = value
        self.crossed[step, car_index] = crossed

    def column(self, name: str) -> np.ndarray:
        return self.columns[name][: self.n_steps]

    def write_csv(self, path: Path):
        steps, n = self.n_steps, len(self.car_ids)
        table = np.empty((steps * n, len(COLUMNS)))
        table[:, 0] = np.repeat(self.t[:steps], n)
        table[:, 1] = np.tile(self.car_ids, steps)
        for i, name in enumerate(COLUMNS[2:], start=2):
            table[:, i] = self.columns[name][:steps].reshape(-1)
        with open(path, "w") as out:
            out.write(",".join(COLUMNS) + "\n")
            np.savetxt(out, table, fmt=",".join(_FORMATS))
