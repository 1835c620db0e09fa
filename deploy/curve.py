"""From a scenario's ``[world] boundary`` to the closed curve of the tape's edge.

Its own module, free of the simulator's compiled code, so that the command line can look at a
scenario's boundary (deploy/turn_check.py) without loading the whole world.
"""

import numpy as np

from deploy.scenario import Scenario
from sim_world import boundary as shapes
from sim_world import boundary_families


def build_curve(scenario: Scenario) -> shapes.ClosedCurve:
    b = scenario.world.boundary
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
