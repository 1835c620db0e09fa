"""The crossings on their way to the estimator, held until the estimate they count for is made
(`tidemark.estimate_schedule`): the station and the in-process loop both feed the estimator
through one, so both make estimate n from the same crossings in the same order."""

from __future__ import annotations

from collections.abc import Sequence

from base_station.boundary_estimate import BoundaryEstimator, Crossing, CurveEstimate
from tidemark.estimate_schedule import EstimateSchedule


class EstimateFeed:
    def __init__(
        self, estimator: BoundaryEstimator, schedule: EstimateSchedule, car_ids: Sequence[int]
    ):
        self.estimator = estimator
        self.schedule = schedule
        self._order = {int(c): i for i, c in enumerate(car_ids)}
        self._held: list[tuple[float, int, Crossing]] = []
        self.made = 0
        """The last estimate made (0: none yet)."""

    def add(self, detected_t_s: float, crossing: Crossing) -> None:
        """A crossing detected at detected_t_s [s] (its car one of `car_ids`)."""
        self._held.append((detected_t_s, self._order[crossing.car_id], crossing))

    def make(self, n: int) -> CurveEstimate | None:
        """Estimate n (after n − 1): the held crossings in time for it go to the estimator, by
        detection time and then the cars' order, and it refits at n · period."""
        ready = [h for h in self._held if self.schedule.in_time(h[0], n)]
        self._held = [h for h in self._held if not self.schedule.in_time(h[0], n)]
        self._hand_over(ready)
        self.made = n
        return self.estimator.update(self.schedule.made_at_s(n))

    def settle(self, now_s: float) -> CurveEstimate | None:
        """The estimate from every crossing so far, refitted to rest (the run's end)."""
        self._hand_over(self._held)
        self._held = []
        return self.estimator.update(now_s, settle=True)

    def _hand_over(self, held: list[tuple[float, int, Crossing]]) -> None:
        """Crossings to the estimator by detection time, then the cars' order."""
        for _, _, crossing in sorted(held, key=lambda h: (h[0], h[1])):
            self.estimator.add(crossing)
