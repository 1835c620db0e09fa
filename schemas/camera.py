"""Poses of the cars: the overhead camera's measurements and, in simulation, the truth.

Keys (schemas.keys): ``tidemark/<fleet>/camera/frame``, ``tidemark/<fleet>/truth/poses``.
"""

from __future__ import annotations

from typing import Annotated

from pydantic import Field, model_validator

from schemas.base import CarId, Count, Message, NonNegative, Record

MAX_CARS = 256
"""Most cars in one frame."""


class CarPose(Record):
    """One car's pose as measured by the overhead camera."""

    car_id: CarId = Field(description="car the pose is of [id]")
    x_m: float = Field(description="x position [m; world frame]")
    y_m: float = Field(description="y position [m; world frame]")
    heading_rad: float = Field(
        description="heading, counter-clockwise from +x, not wrapped [rad; world frame]"
    )


class CarTruth(Record):
    """One car's true pose and speed (simulation only)."""

    car_id: CarId = Field(description="car the state is of [id]")
    x_m: float = Field(description="true x position [m; world frame]")
    y_m: float = Field(description="true y position [m; world frame]")
    heading_rad: float = Field(
        description="true heading, counter-clockwise from +x, not wrapped [rad; world frame]"
    )
    speed_mps: float = Field(description="true forward speed, negative backwards [m/s; body frame]")


def _unique_cars(items: tuple[CarPose, ...] | tuple[CarTruth, ...]) -> None:
    ids = [item.car_id for item in items]
    if len(set(ids)) != len(ids):
        repeated = sorted({i for i in ids if ids.count(i) > 1})
        raise ValueError(f"car ids appear more than once: {repeated}")


class CameraFrame(Message):
    """One overhead-camera frame: the poses of the cars it saw (base station → every agent).

    ``sim_time_s`` is when the station published the frame, ``capture_time_s`` when the image
    was taken (earlier by the camera's latency). A car not seen is absent.
    """

    frame_index: Count = Field(description="camera's frame counter; skips a dropped frame [frame]")
    capture_time_s: NonNegative = Field(
        description="time the image was taken [s; sender's sim clock]"
    )
    poses: Annotated[tuple[CarPose, ...], Field(max_length=MAX_CARS, strict=False)] = Field(
        description="poses of the cars seen, one per car, any order [m, rad; world frame]"
    )

    @model_validator(mode="after")
    def _one_pose_per_car(self) -> CameraFrame:
        _unique_cars(self.poses)
        return self


class TruthPoses(Message):
    """Every car's true state at one world step (simulator → base station, recorder; sim only).

    The agents never read it.
    """

    cars: Annotated[tuple[CarTruth, ...], Field(max_length=MAX_CARS, strict=False)] = Field(
        description="true state of every car, one per car, any order [m, rad, m/s; world frame]"
    )

    @model_validator(mode="after")
    def _one_state_per_car(self) -> TruthPoses:
        _unique_cars(self.cars)
        return self
