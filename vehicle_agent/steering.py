"""The two steering laws of the paper (eqs. 1–2) in tidemark's sign convention.

Angles are counter-clockwise positive. `side` is +1 on teal (inside the boundary, z > B) and
−1 on black (z < B). The car circulates counter-clockwise, teal on its left: it turns clockwise
on teal and counter-clockwise on black (Kemp's law). docs/algorithm.md derives the convention.
Every function works on scalars and on arrays.
"""

import numpy as np
from numba import njit


@njit(cache=True)
def bang_bang_turn(side, theta_ref):
    """Eq. 1: u = −θ_ref when z > B, +θ_ref when z < B — the turn made on the side entered."""
    return -side * theta_ref


@njit(cache=True)
def crossing_turn(side, entry_angle, theta_ref):
    """Eq. 2 as a heading change at the crossing: u = −side·(α + θ_ref).

    A car that enters a side at angle α to the edge and turns by u leaves it at θ_ref: the
    turn takes back the α it came in with and the θ_ref it is to leave with. With α = 0 it is
    eq. 1's turn, −side·θ_ref.
    """
    return -side * (entry_angle + theta_ref)


@njit(cache=True)
def improved_turn(side, dt_s, turn_rate, theta_ref):
    """Eq. 2 in tidemark's convention: u(t₂) = −side·(Δt·ω + 2θ_ref)/2.

    On Kemp's arc at rate ω a car that left the other side at angle α re-enters at α after
    Δt = 2α/ω, so α = Δt·ω/2 and this is `crossing_turn(side, Δt·ω/2, θ_ref)`. Δt = 0 gives
    eq. 1 exactly.
    """
    return crossing_turn(side, dt_s * turn_rate / 2.0, theta_ref)


@njit(cache=True)
def arc_turn_rate(side, turn_rate):
    """Turn rate of the arc on a side: clockwise on teal, counter-clockwise on black [rad/s]."""
    return -side * turn_rate


@njit(cache=True)
def wrap_angle(angle):
    """Wrap to [−π, π)."""
    return (angle + np.pi) % (2.0 * np.pi) - np.pi
