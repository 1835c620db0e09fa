"""From a validated Scenario to the simulated world's objects: the tape, the sensor, the cars'
physics and starts, the boundary's motion (the agent's builders are in scenario/agent_build.py
and vehicle_agent/build.py, the station's in base_station/build.py)."""

from pathlib import Path

import numpy as np

from scenario.closed_curve import ClosedCurve
from scenario.curve import build_curve
from scenario.model import Scenario, convoy_order
from sim_world.boundary_motion import STILL, BoundaryMotion
from sim_world.kinematics import CarPhysics
from sim_world.sensor import AdcLevels
from sim_world.surface import TapeSurface
from sim_world.world import CarSetup, SensorParams, World

SURFACES_KEPT = 8
"""Surfaces one process keeps for the scenarios it builds again (a sweep's or suite's runs, a
test module's): building one takes a few hundred milliseconds, reading it none."""
_surfaces: dict[str, TapeSurface] = {}


def build_surface(scenario: Scenario) -> TapeSurface:
    """The tape of `scenario`'s [world] (which decides it whole). A surface is never changed
    once built, so a process hands out the same one for the same [world] again; a boundary read
    from a file is read again when the file has changed."""
    key = _surface_key(scenario)
    surface = _surfaces.get(key)
    if surface is None:
        tape = scenario.world.tape
        surface = TapeSurface(
            build_curve(scenario.world.boundary), tape.black_width_m, tape.teal_width_m
        )
        if len(_surfaces) >= SURFACES_KEPT:
            del _surfaces[next(iter(_surfaces))]  # the oldest
        _surfaces[key] = surface
    return surface


def _surface_key(scenario: Scenario) -> str:
    world = scenario.world
    key = world.model_dump_json(exclude={"boundary_motion"})
    path = getattr(world.boundary, "path", None)
    if path is not None:
        stat = Path(path).stat()
        key += f"|{stat.st_mtime_ns}|{stat.st_size}"
    return key


def build_sensor(scenario: Scenario) -> SensorParams:
    s = scenario.sensor
    return SensorParams(
        rate_hz=s.rate_hz,
        levels=AdcLevels(black=s.adc.black, teal=s.adc.teal, grey=s.adc.grey),
        noise_std=s.noise_std,
        spike_prob=s.spike_prob,
        spike_amplitude=s.spike_amplitude,
        footprint_diameter_m=s.footprint_diameter_m,
    )


def build_physics(scenario: Scenario) -> CarPhysics:
    c = scenario.car
    return CarPhysics(
        wheelbase_m=c.wheelbase_m,
        max_steer_rad=float(np.deg2rad(c.max_steer_deg)),
        steer_rate_rad_s=float(np.deg2rad(c.steer_rate_deg_s)),
        speed_noise_std=c.speed_noise_std,
        speed_noise_tau_s=c.speed_noise_tau_s,
        cmd_timeout_s=c.cmd_timeout_s,
        turn_timeout_s=c.turn_timeout_s,
        command_delay_steps=round(c.command_delay_s * scenario.sensor.rate_hz),
    )


def build_cars(scenario: Scenario, curve: ClosedCurve) -> CarSetup:
    """Per-car constants; cars without a start pose stand on the edge, heading along it.

    Unplaced cars line up behind the first car of the convoy order, d_critical apart, in
    the direction of travel (counter-clockwise, increasing arc length).
    """
    order = convoy_order(scenario)
    spacing = scenario.convoy.d_critical_m
    xs, ys, hs = [], [], []
    for car in scenario.cars:
        if car.start is not None:
            xs.append(car.start.x_m)
            ys.append(car.start.y_m)
            hs.append(np.deg2rad(car.start.heading_deg))
            continue
        arc = car.start_arc_m if car.start_arc_m is not None else -order.index(car.id) * spacing
        xy, heading = curve.point_at(np.array([arc]))
        xs.append(float(xy[0, 0]))
        ys.append(float(xy[0, 1]))
        hs.append(float(heading[0]))
    return CarSetup(
        car_ids=np.array([c.id for c in scenario.cars]),
        start_x_m=np.array(xs),
        start_y_m=np.array(ys),
        start_heading_rad=np.array(hs),
        speed_bias=np.array([c.speed_bias for c in scenario.cars]),
        adc_gain=np.array([c.adc_gain for c in scenario.cars]),
        adc_offset=np.array([c.adc_offset for c in scenario.cars]),
    )


def build_motion(scenario: Scenario, curve: ClosedCurve) -> BoundaryMotion:
    """The tape's drift (`world.boundary_motion`); it turns about the edge's centroid (the mean
    of its evenly spaced points) unless the scenario names a pivot."""
    m = scenario.world.boundary_motion
    motion = BoundaryMotion(
        velocity_mps=tuple(m.velocity_mps),
        angular_rate_rad_s=float(np.deg2rad(m.angular_rate_deg_s)),
    )
    if motion.still:
        return STILL
    pivot = m.pivot_m if m.pivot_m is not None else curve.points_m.mean(axis=0)
    return BoundaryMotion(motion.velocity_mps, motion.angular_rate_rad_s, tuple(map(float, pivot)))


def build_world(scenario: Scenario) -> World:
    """The simulated testbed of a scenario (not yet reset)."""
    surface = build_surface(scenario)
    return World(
        surface,
        build_cars(scenario, surface.curve),
        build_sensor(scenario),
        build_physics(scenario),
        scenario.seed,
        build_motion(scenario, surface.curve),
    )


def n_steps(scenario: Scenario) -> int:
    """World steps of a run: one per sensor sample over `duration_s`, at least one."""
    return max(1, round(scenario.duration_s * scenario.sensor.rate_hz))
