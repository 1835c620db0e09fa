"""Where a car crossed the boundary, in the world frame: its crossings as points of the edge.

A crossing is detected `delay_samples` after the car passed the edge (`AgentParams.delay_samples`),
and the car's last camera pose is older still or newer than that instant. The car's own
dead-reckoned path (`vehicle_agent.dead_reckoning`) says how it moved between the two: the
displacement from the path's pose at the camera's capture to its pose at the crossing, turned
into the world frame by the camera's heading, is added to the camera's position. Over the few
centimetres between them the path's error is small; the point's standard deviation adds it to
the camera's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from scenario.agent_params import AgentParams
from vehicle_agent import dead_reckoning

CAMERA_SIGMA_M = 0.003
"""Standard deviation of an overhead camera position, as the testbed's camera [m]."""
PATH_DRIFT_PER_M = 0.05
"""Error of the dead-reckoned path per metre driven [m/m] (its curvature is the command's,
its length the speed setpoint's, a few per cent off)."""


@dataclass(frozen=True)
class CrossingPoint:
    t_s: float
    """Estimated time of the crossing: the detection less the expected delay [s]."""
    x_m: float
    """World position at the crossing [m]; NaN with no camera pose in the path's history."""
    y_m: float
    sigma_m: float
    """Standard deviation of the position [m]; NaN with no position."""
    side: int
    """Side crossed into: +1 teal, −1 black."""
    margin: float
    """How far the deciding sum went past the flip threshold at the detection [ADC counts]."""


def crossing_point(p: AgentParams, c, rows: np.ndarray, detected_t_s: float) -> CrossingPoint:
    """The crossing detected at `detected_t_s` by the car of state record `c` and path rows
    `rows` (read after that sample's step, whose last row is the pose one period later)."""
    dt = p.sample_period_s
    t_s = max(0.0, detected_t_s - p.delay_samples * dt)
    now_s = detected_t_s + dt
    history = rows.shape[0] - 2
    back_cross = (now_s - t_s) / dt
    back_camera = (now_s - float(c["camera_t_s"])) / dt
    side, margin = int(c["side"]), float(c["flip_margin"])
    if not (math.isfinite(back_camera) and back_camera <= history and back_cross <= history):
        return CrossingPoint(t_s, math.nan, math.nan, math.nan, side, margin)
    k = int(c["k"])
    at_cross = dead_reckoning.pose_back(rows, k, back_cross)
    at_camera = dead_reckoning.pose_back(rows, k, max(back_camera, 0.0))
    turn = float(c["camera_heading_rad"]) - at_camera[dead_reckoning.HEADING]
    dx = at_cross[dead_reckoning.X] - at_camera[dead_reckoning.X]
    dy = at_cross[dead_reckoning.Y] - at_camera[dead_reckoning.Y]
    cos_t, sin_t = math.cos(turn), math.sin(turn)
    x_m = float(c["camera_x_m"]) + cos_t * dx - sin_t * dy
    # The car's frame is the world's mirror image when it tracks clockwise (sense.py).
    y_m = float(c["sense"]) * (float(c["camera_y_m"]) + sin_t * dx + cos_t * dy)
    driven_m = abs(at_cross[dead_reckoning.DISTANCE] - at_camera[dead_reckoning.DISTANCE])
    sigma_m = math.hypot(CAMERA_SIGMA_M, PATH_DRIFT_PER_M * driven_m, 0.5 * c["speed_mps"] * dt)
    return CrossingPoint(t_s, x_m, y_m, sigma_m, side, margin)
