"""A scenario's `[sensor]`, `[car]`, `[camera]` and `[[cars]]`: the hardware each car has, the
overhead camera, and the list of cars with their own imperfections and starts."""

from __future__ import annotations

from pydantic import (
    BaseModel,
    Field,
    model_validator,
)

from scenario.section import SECTION
from tidemark.scenario_error import KeyedValueError


class AdcLevelsConfig(BaseModel):
    """Mean IR readings over each surface [ADC counts, 0..1023]; teal high, black low."""

    model_config = SECTION

    black: float = Field(250.0, ge=0, le=1023, description="Black tape [ADC counts].")
    teal: float = Field(800.0, ge=0, le=1023, description="Teal tape [ADC counts].")
    grey: float = Field(400.0, ge=0, le=1023, description="Grey asphalt [ADC counts].")

    @model_validator(mode="after")
    def _teal_above_black(self) -> AdcLevelsConfig:
        if not self.black < self.teal:
            raise KeyedValueError(
                ("teal",), f"expected teal > black ({self.black:g}), got {self.teal:g}"
            )
        return self


class SensorConfig(BaseModel):
    """The on-board IR sensor (QRB1134 on a 10-bit ADC)."""

    model_config = SECTION

    rate_hz: float = Field(50.0, gt=0, description="Sample rate [Hz].")
    adc: AdcLevelsConfig = Field(default_factory=AdcLevelsConfig)
    noise_std: float = Field(150.0, ge=0, description="Gaussian noise std [ADC counts].")
    spike_prob: float = Field(0.03, ge=0, le=1, description="Impulse spike probability/sample.")
    spike_amplitude: float = Field(300.0, ge=0, description="Impulse spike amplitude [ADC counts].")
    footprint_diameter_m: float = Field(0.005, gt=0, description="Sensing footprint [m].")


# ------------------------------------------------------------------------------------ [car]


class CarConfig(BaseModel):
    """Kinematic bicycle shared by all cars."""

    model_config = SECTION

    wheelbase_m: float = Field(0.04, gt=0, description="Wheelbase [m].")
    max_steer_deg: float = Field(35.0, gt=0, lt=90, description="Steering limit [deg].")
    steer_rate_deg_s: float = Field(600.0, gt=0, description="Servo slew rate [deg/s].")
    speed_noise_std: float = Field(0.03, ge=0, description="Speed noise std [fraction of speed].")
    speed_noise_tau_s: float = Field(1.0, gt=0, description="Speed noise correlation time [s].")
    cmd_timeout_s: float = Field(0.5, gt=0, description="Stop when commands are this stale [s].")
    turn_timeout_s: float = Field(
        0.1, gt=0, description="Drive straight on (turn rate 0) when commands are this stale [s]."
    )
    command_delay_s: float = Field(
        0.0,
        ge=0,
        le=1.0,
        description="Extra time a command takes to act, rounded to whole world steps: a radio "
        "link's latency [s].",
    )


# --------------------------------------------------------------------------------- [camera]


class CameraConfig(BaseModel):
    """The overhead camera (poses of all cars)."""

    model_config = SECTION

    rate_hz: float = Field(30.0, gt=0, description="Frame rate [Hz].")
    noise_std_m: float = Field(0.003, ge=0, description="Position noise std [m].")
    heading_noise_std_deg: float = Field(1.0, ge=0, description="Heading noise std [deg].")
    latency_s: float = Field(0.033, ge=0, description="Frame latency [s].")
    dropout_prob: float = Field(
        0.02, ge=0, le=1, description="Probability a car is not found in a frame."
    )


class StartPose(BaseModel):
    model_config = SECTION

    x_m: float = Field(description="Start x [m; world frame].")
    y_m: float = Field(description="Start y [m; world frame].")
    heading_deg: float = Field(description="Start heading [deg; CCW from +x].")


class CarSpec(BaseModel):
    """One car: its id and its own imperfections; placed on the boundary unless ``start``."""

    model_config = SECTION

    id: int = Field(ge=1, description="Car id, used in Zenoh keys.")
    speed_bias: float = Field(0.0, gt=-1, description="Speed error [fraction of commanded].")
    adc_offset: float = Field(0.0, description="Sensor calibration offset [ADC counts].")
    adc_gain: float = Field(1.0, gt=0, description="Sensor calibration gain [factor].")
    start: StartPose | None = Field(None, description="Start pose; None = on the boundary.")
    start_arc_m: float | None = Field(None, description="Start arc length along the boundary [m].")

    @model_validator(mode="after")
    def _one_start(self) -> CarSpec:
        if self.start is not None and self.start_arc_m is not None:
            raise KeyedValueError(
                ("start_arc_m",), "expected either start or start_arc_m, got both"
            )
        return self


def default_cars() -> list[CarSpec]:
    return [CarSpec(id=1)]
