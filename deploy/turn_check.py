"""Whether a scenario's cars can turn with its boundary (DESIGN §6, docs/scenarios.md).

A tracking car's base turn is eq. 1's arc, of radius v/ω at its speed setpoint v and arc rate ω
(`agent.speed`, `agent.turn_rate_rad_s`; the agent scales ω with v, so the radius holds at any
speed). Where the boundary bends tighter than that, the car runs wide of the edge at every pass,
and a car far off the edge soon loses the tape. The check warns; it does not refuse: a scenario
may be written to show exactly that failure.
"""

from __future__ import annotations

from scenario.curve import build_curve
from scenario.model import Scenario


def arc_radius_m(scenario: Scenario) -> float:
    """Radius of eq. 1's arc at the agent's nominal speed [m]."""
    return scenario.agent.speed / scenario.agent.turn_rate_rad_s


def turn_warnings(scenario: Scenario) -> list[str]:
    """What a user should hear before the run: empty when the cars can turn with the boundary."""
    tightest_m = build_curve(scenario.world.boundary).min_radius_of_curvature_m()
    arc_m = arc_radius_m(scenario)
    if tightest_m >= arc_m:
        return []
    return [
        f"world.boundary: its tightest bend has a radius of {tightest_m:.3f} m, less than the "
        f"{arc_m:.3f} m of the cars' arc (agent.speed / agent.turn_rate_rad_s): the cars cannot "
        "turn with the boundary there and will run wide of it; give the boundary gentler bends "
        "(a polygon's corner_radius_m), or slow the cars or raise their turn rate"
    ]
