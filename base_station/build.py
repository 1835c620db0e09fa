"""From a validated Scenario to the base station's objects: the overhead camera and the fleet's
boundary estimator behind its feed. Apart from `sim_world.build` so that the station starts without
importing the simulated world."""

import numpy as np

from base_station.boundary_estimate import BoundaryEstimator
from base_station.camera import Camera, CameraParams
from base_station.estimate_feed import EstimateFeed
from scenario.agent_build import build_agent, build_estimate_schedule
from scenario.model import Scenario


def build_camera(scenario: Scenario) -> CameraParams:
    c = scenario.camera
    return CameraParams(
        rate_hz=c.rate_hz,
        noise_std_m=c.noise_std_m,
        heading_noise_std_rad=float(np.deg2rad(c.heading_noise_std_deg)),
        latency_s=c.latency_s,
        dropout_prob=c.dropout_prob,
    )


def build_camera_model(scenario: Scenario, car_ids) -> Camera:
    """The overhead camera of a scenario, seeing the cars `car_ids`."""
    return Camera(build_camera(scenario), car_ids, scenario.seed)


def build_estimator(scenario: Scenario) -> BoundaryEstimator | None:
    """The fleet's boundary estimator; None when the scenario turns it off."""
    if not scenario.estimate.enabled:
        return None
    agent = build_agent(scenario)
    return BoundaryEstimator(scenario.estimate.settings(agent.speed_mps, agent.lost_after))


def build_estimate_feed(scenario: Scenario) -> EstimateFeed | None:
    """The estimator behind its feed of crossings; None when the scenario turns it off."""
    estimator = build_estimator(scenario)
    if estimator is None:
        return None
    return EstimateFeed(estimator, build_estimate_schedule(scenario), [c.id for c in scenario.cars])
