"""The path a car believes it drove, integrated from its own commands.

On board there is no positioning for boundary following (the paper's point): the car knows
only what it commanded. Integrating the commanded curvature over the commanded distance gives
the shape of the path, whatever the car's speed error: the steering sets the curvature, and a
speed error only changes how fast the same path is driven.
"""

import numpy as np


class DeadReckoning:
    """Commanded-path pose of each car, with a short history to look back a detection delay.

    Pose [m, rad] in the car's own path frame (it starts at the origin heading +x), and the
    distance driven along the path [m].
    """

    def __init__(self, n_cars: int, history: int = 32):
        self.history = history
        self._rows = np.zeros((history, 4, n_cars))  # x, y, heading, distance
        self.k = 0

    def now(self) -> np.ndarray:
        """(x_m, y_m, heading_rad, distance_m) of the current sample, shape (4, n_cars)."""
        return self._rows[self.k % self.history]

    def back(self, samples: float) -> np.ndarray:
        """The same, `samples` samples ago (linear between neighbours)."""
        samples = float(np.clip(samples, 0.0, self.history - 2))
        lo = int(np.floor(samples))
        frac = samples - lo
        newer = self._rows[(self.k - lo) % self.history]
        older = self._rows[(self.k - lo - 1) % self.history]
        return (1.0 - frac) * newer + frac * older

    def advance(self, turn_rate_rad_s, speed_mps, dt_s, update=None):
        """Integrate one sample period of the commands just sent (cars not in `update` hold)."""
        x, y, heading, distance = self.now()
        step_m = speed_mps * dt_s
        mid = heading + 0.5 * turn_rate_rad_s * dt_s
        nxt = np.stack(
            [
                x + step_m * np.cos(mid),
                y + step_m * np.sin(mid),
                heading + turn_rate_rad_s * dt_s,
                distance + step_m,
            ]
        )
        if update is not None:
            nxt = np.where(update, nxt, self.now())
        self.k += 1
        self._rows[self.k % self.history] = nxt
