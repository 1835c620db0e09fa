"""In-process world speed: simulated seconds per wall second of `InProcessRun.run()`.

Everything a run steps is timed: the world (kinematics, IR sensor), the overhead camera and
every car's agent, plus the trajectory log. Building the run is not timed. One car runs the
default scenario cut to one car; the batch runs 1,000 cars of that scenario, spread evenly
along the boundary, stepped together as one vectorized fleet.
"""

from __future__ import annotations

from benchmarks.common import DEFAULT_SCENARIO, Row, median_of, table, timed
from deploy.inprocess import InProcessRun
from scenario.curve import build_curve
from scenario.model import Scenario, load_scenario, resolved_dict

ONE_CAR_S = 20.0
BATCH_CARS = 1000
BATCH_S = 4.0
SENSOR_HZ = 50.0
FLOOR_ONE_CAR = 200.0
FLOOR_BATCH = 5.0


def one_car_scenario(duration_s: float = ONE_CAR_S) -> Scenario:
    return load_scenario(
        DEFAULT_SCENARIO, [f"sensor.rate_hz={SENSOR_HZ}"], cars=1, duration_s=duration_s
    )


def batch_scenario(n_cars: int = BATCH_CARS, duration_s: float = BATCH_S) -> Scenario:
    """`n_cars` cars of the default scenario, start arcs spread evenly along the boundary."""
    base = load_scenario(
        DEFAULT_SCENARIO, [f"sensor.rate_hz={SENSOR_HZ}"], cars=n_cars, duration_s=duration_s
    )
    length_m = build_curve(base.world.boundary).length_m
    raw = resolved_dict(base)
    for i, car in enumerate(raw["cars"]):
        car["start_arc_m"] = i * length_m / n_cars
    return Scenario.model_validate(raw)


def real_time_factor(scenario: Scenario) -> float:
    """Simulated seconds per wall second of one fresh run (construction not timed)."""
    run = InProcessRun(scenario)
    wall_s = timed(run.run)
    return (run.n_steps / scenario.sensor.rate_hz) / wall_s


def run(repeats: int = 5) -> list[Row]:
    one = one_car_scenario()
    batch = batch_scenario()
    one_x = median_of(lambda: real_time_factor(one), repeats)
    batch_x = median_of(lambda: real_time_factor(batch), repeats)
    print(
        f"world_speed: 1 car for {ONE_CAR_S:g} s and {BATCH_CARS} cars for {BATCH_S:g} s "
        f"simulated, sensor {SENSOR_HZ:g} Hz, median of {repeats} repeats"
    )
    return [
        Row("1 car", one_x, "x real time", floor=FLOOR_ONE_CAR),
        Row(f"{BATCH_CARS} cars", batch_x, "x real time", floor=FLOOR_BATCH, digits=2),
        Row(f"{BATCH_CARS} cars, car-seconds", batch_x * BATCH_CARS, "car-s per s", digits=0),
    ]


def main(repeats: int = 5) -> list[Row]:
    rows = run(repeats)
    print(table("in-process world speed (world + camera + agents)", rows))
    return rows
