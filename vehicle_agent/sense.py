"""The sense a car tracks the boundary in, and the mirrored frame it runs in when clockwise.

Eqs. 1–6 have a sense: on black the arc turns left, on teal right, which holds a car going
counter-clockwise round the boundary (the shape on its left). Reflected in the world's x axis a
clockwise path is a counter-clockwise one, and the sensor reads the same surfaces along it. So a
car with `sense` −1 runs the whole algorithm unchanged in the mirror image of the world: its
turn command is negated on the way out (`step.agent_step`), camera poses are reflected on the
way in (`step.camera_update`), and whatever leaves the core in the world frame is reflected back
(the crossing points, the peer reports; `AgentCore`). Its dead-reckoned path, kept in its own
frame, is reflected once, when the sense changes (`mirror`).
"""

from numba import njit

from vehicle_agent import circling, dead_reckoning, seen_boundary, tangent


@njit(cache=True)
def mirror(c, rows):
    """Change the car's sense: reflect everything it keeps in its path frame and the camera's
    last pose in the x axis, and forget its chords and seen points (taken the other way
    round)."""
    c.sense = -c.sense
    rows[:, dead_reckoning.Y] = -rows[:, dead_reckoning.Y]
    rows[:, dead_reckoning.HEADING] = -rows[:, dead_reckoning.HEADING]
    c.turn_cmd_rad_s = -c.turn_cmd_rad_s  # the wheel stays where it is
    c.step_left_rad = -c.step_left_rad
    c.camera_y_m = -c.camera_y_m
    c.camera_heading_rad = -c.camera_heading_rad
    c.boundary_y_m = -c.boundary_y_m
    c.acq_y_m = -c.acq_y_m
    c.acq_leg_rad = -c.acq_leg_rad
    c.acq_heading_rad = -c.acq_heading_rad
    c.edge_y_m = -c.edge_y_m
    c.edge_dir_rad = -c.edge_dir_rad
    c.edge_curvature_1_m = -c.edge_curvature_1_m
    c.home_direction_rad = -c.home_direction_rad
    tangent.forget(c)
    seen_boundary.forget(c)
    circling.forget(c)
