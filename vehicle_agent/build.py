"""From a validated Scenario to the agent's objects beyond its parameter record
(`scenario.agent_build.build_agent`): the convoy law's parameters, and what the core does with
the fleet's estimate. Apart from the world's builders so that an agent starts without importing
the world, the camera or the station's estimator."""

from scenario.model import Scenario, convoy_order
from vehicle_agent.convoy import ConvoyParams, gap_band_m


def use_estimate(core, scenario: Scenario) -> None:
    """What the agents' core (`vehicle_agent.agent.AgentCore`) does with the fleet's estimate,
    from the scenario's `[estimate]` keys, and the prior it holds from the start."""
    e = scenario.estimate
    core.map_use.home_lost = e.home_lost
    core.map_use.home_set_down = e.home_set_down
    core.map_use.inner_check = e.inner_check
    core.map_use.curvature_ahead = e.curvature_ahead
    if e.agents_use:  # otherwise no map ever comes
        core.map_use.unmapped_speed_factor = e.unmapped_speed_factor
    if e.prior is not None and (e.home_lost or e.home_set_down or e.inner_check):
        from scenario.boundary import polyline_file

        curve = polyline_file(e.prior)
        core.on_prior(curve.points_m[:, 0], curve.points_m[:, 1])


def build_convoy(scenario: Scenario) -> ConvoyParams | None:
    """The convoy law's parameters; None when it is off or there is only one car."""
    c = scenario.convoy
    if not c.enabled or len(scenario.cars) < 2:
        return None
    return ConvoyParams(
        order=tuple(convoy_order(scenario)),
        speed_nominal_mps=scenario.agent.speed,
        speed_low_mps=c.speed_low,
        speed_high_mps=c.speed_high,
        d_critical_m=c.d_critical_m,
        hysteresis_m=c.hysteresis_m,
        slow_gap_m=c.slow_gap_m,
        stop_gap_m=c.stop_gap_m,
        min_gap_m=c.min_gap_m,
        rate_hz=c.rate_hz,
        stale_after_s=c.stale_after_s,
        coast_s=scenario.car.cmd_timeout_s,
    )


def gap_band(scenario: Scenario) -> tuple[float, float]:
    """The band the convoy law keeps each gap in [m] (docs/convoy.md)."""
    c = scenario.convoy
    return gap_band_m(c.min_gap_m, c.d_critical_m, c.hysteresis_m)
