"""The `TruthPoses` message of a world step: every car's true pose and speed, for the base
station's camera (and the recorder). The simulated world and the car emulator both send it."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any


def truth_poses(t_s: float, seq: int, car_ids: Sequence[int], state) -> dict[str, Any]:
    """The fields of the `TruthPoses` of `state` (a `CarState`: arrays in the order of
    `car_ids`) at `t_s` [s], for `Sender.put_fields` (the receivers validate them)."""
    x_m, y_m = state.x_m.tolist(), state.y_m.tolist()
    heading_rad, speed_mps = state.heading_rad.tolist(), state.speed_mps.tolist()
    return {
        "sim_time_s": float(t_s),
        "seq": seq,
        "cars": [
            {
                "car_id": int(c),
                "x_m": x_m[i],
                "y_m": y_m[i],
                "heading_rad": heading_rad[i],
                "speed_mps": speed_mps[i],
            }
            for i, c in enumerate(car_ids)
        ],
    }
