"""The `TruthPoses` message of a world step: every car's true pose and speed, for the base
station's camera (and the recorder). The simulated world and the car emulator both send it."""

from __future__ import annotations

from collections.abc import Sequence

from schemas import CarTruth, TruthPoses


def truth_poses(t_s: float, seq: int, car_ids: Sequence[int], state) -> TruthPoses:
    """The true poses in `state` (a `CarState`: arrays in the order of `car_ids`) at `t_s` [s]."""
    return TruthPoses(
        sim_time_s=t_s,
        seq=seq,
        cars=[
            CarTruth(
                car_id=int(c),
                x_m=float(state.x_m[i]),
                y_m=float(state.y_m[i]),
                heading_rad=float(state.heading_rad[i]),
                speed_mps=float(state.speed_mps[i]),
            )
            for i, c in enumerate(car_ids)
        ],
    )
