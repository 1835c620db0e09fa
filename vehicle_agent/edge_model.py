"""The edge-model hold: between crossings, steer by a circle through the last crossing point,
and bend it while no crossing says otherwise (`hold = "edge-model"`, docs/algorithm.md §3).

At a crossing the car knows a point P of the edge (the crossing point), the edge's direction φ
there and its curvature κ (vehicle_agent/tangent.py). It models the edge as the circle through
P tangent to φ with curvature κ, in its dead-reckoned path frame. In the frame at P (u along φ,
w to its left) a point lies on the teal (left) side of that circle when
f = w − κ·(u² + w²)/2 > 0 (the sign of the exact signed distance, for any κ).

While no crossing has been detected the car is still on its declared side — as of a detection
delay ago. If the model puts that point on the other side, the model is wrong: the edge bends
away from the car more than κ says. The least bend that keeps the point on its side is that of
the circle through P, tangent to φ, through the point: κ = 2w/(u² + w²). The model takes it on,
so the car turns after an edge that curves away from it as soon as its own path says so. A bend
beyond `max_curvature_1_m` means no edge the car can follow fits: the model was wrong from the
start, and eq. 1's arc takes over until the next crossing.

Once eq. 2's turn is done the car heads θ_ref across the modelled edge, toward it:
ω = v·κ + k·(ψ_edge − side·θ_ref − ψ), ψ_edge the model's direction nearest the car.
"""

import math

from numba import njit

from vehicle_agent import dead_reckoning
from vehicle_agent.steering import arc_turn_rate, wrap_angle

STRAIGHT_1_M = 1e-3
"""Below this curvature the model is a straight line [1/m]."""


@njit(cache=True)
def start(c, x_m, y_m, direction_rad, curvature_1_m):
    """A new model at the crossing point (x_m, y_m)."""
    c.edge_x_m = x_m
    c.edge_y_m = y_m
    c.edge_dir_rad = direction_rad
    c.edge_curvature_1_m = curvature_1_m


@njit(cache=True)
def frame(c, x_m, y_m):
    """(u, w) of a point in the model's frame at its crossing point [m]."""
    dx = x_m - c.edge_x_m
    dy = y_m - c.edge_y_m
    cos_phi = math.cos(c.edge_dir_rad)
    sin_phi = math.sin(c.edge_dir_rad)
    return dx * cos_phi + dy * sin_phi, -dx * sin_phi + dy * cos_phi


@njit(cache=True)
def side_of(curvature_1_m, u_m, w_m):
    """> 0 when (u, w) lies left of (inside) the circle tangent to the u axis at the origin."""
    return w_m - 0.5 * curvature_1_m * (u_m * u_m + w_m * w_m)


@njit(cache=True)
def direction_near(c, x_m, y_m):
    """The model's direction at its point nearest (x_m, y_m) [rad]."""
    kappa = c.edge_curvature_1_m
    if abs(kappa) < STRAIGHT_1_M:
        return c.edge_dir_rad
    radius = 1.0 / kappa  # signed: the centre lies to the left for κ > 0
    centre_x = c.edge_x_m - radius * math.sin(c.edge_dir_rad)
    centre_y = c.edge_y_m + radius * math.cos(c.edge_dir_rad)
    beta = math.atan2(y_m - centre_y, x_m - centre_x)
    return beta + (0.5 * math.pi if kappa > 0.0 else -0.5 * math.pi)


@njit(cache=True)
def hold_turn(p, c, rows, speed_mps):
    """Turn rate of the hold [rad/s]; bends the model first where the car's side says so."""
    back = dead_reckoning.pose_back(rows, c.k, p.delay_samples)
    u, w = frame(c, back[0], back[1])
    r2 = u * u + w * w
    if u > 0.0 and r2 > 1e-6 and c.side * side_of(c.edge_curvature_1_m, u, w) < 0.0:
        kappa = 2.0 * w / r2
        if abs(kappa) > p.max_curvature_1_m:
            c.hold_until_m = -math.inf
            return arc_turn_rate(c.side, p.turn_rate_rad_s * speed_mps / p.speed_mps)
        c.edge_curvature_1_m = kappa
    now = dead_reckoning.pose_now(rows, c.k)
    wanted = direction_near(c, now[0], now[1]) - c.side * p.theta_ref_rad
    return speed_mps * c.edge_curvature_1_m + p.heading_gain_1_s * wrap_angle(wanted - now[2])
