"""From a scenario's ``[world] boundary`` table to the closed curve of the tape's edge.

Free of the simulator's compiled code, so that loading a scenario can check that its boundary
closes, and the command line can look at it (deploy/turn_check.py), without the whole world.
"""

import numpy as np

from scenario import boundary as shapes
from scenario import boundary_families
from scenario.closed_curve import ClosedCurve
from scenario.world_config import Boundary


def build_curve(b: Boundary) -> ClosedCurve:
    placement = {"center_m": tuple(b.center_m), "rotation_rad": float(np.deg2rad(b.rotation_deg))}
    if b.kind == "ellipse":
        return shapes.ellipse(b.a_m, b.b_m, **placement)
    if b.kind == "stadium":
        return shapes.stadium(b.straight_m, b.radius_m, **placement)
    if b.kind == "polygon":
        return shapes.rounded_polygon(b.vertices_m, b.corner_radius_m, **placement)
    if b.kind == "polyline":
        return shapes.polyline_file(b.path, **placement)
    if b.kind == "straight":
        # A straight edge as the long side of a stadium whose ends lie far beyond the run.
        return shapes.stadium(b.length_m, 1.0, spacing_m=0.01, **placement)
    if b.kind == "generated":
        return boundary_families.generate(b.family, b.shape_seed, b.parameter, **placement)
    raise ValueError(f"unknown boundary kind {b.kind!r}")
