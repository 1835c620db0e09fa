"""Messages a car's keys carry: its sensor samples, its commands, and what its agent publishes.

Keys (schemas.keys): ``tidemark/<fleet>/car/<id>/{sensor,cmd,peer,telemetry,crossing}``.
"""

from __future__ import annotations

from typing import Annotated

from pydantic import AfterValidator, ConfigDict, Field, model_validator

from schemas.base import (
    AdcSample,
    CarId,
    Count,
    Message,
    Mode,
    NonNegative,
    Positive,
    Record,
    Role,
    Side,
)

MAX_SAMPLES = 64
"""Most samples in one `SensorSamples` (the radio sends several per frame), and rows in one
`Telemetry`."""
TELEMETRY_GAP_S = 0.02
"""Realtime: the least wall time between two of an agent's `Telemetry` puts [s] (but for a
batch of `MAX_SAMPLES` // 2 rows or more). The router's cap on the key (deploy/rate_limits.py)
is set well above the rate this allows."""


class SensorSamples(Message):
    """Raw IR readings of one car since its last batch, oldest first (world or radio bridge → car).

    Sample ``i`` of ``n`` was taken at ``sim_time_s − (n − 1 − i) · sample_period_s``. Under the
    lockstep clock the world also says which tick the samples belong to (the agent's `Command`
    answers it) and how many camera frames the agent applies before them.
    """

    car_id: CarId = Field(description="car whose sensor took the samples [id]")
    sim_time_s: NonNegative = Field(
        description="time the last sample was taken [s; sender's sim clock]"
    )
    sample_period_s: Positive = Field(
        description="time between consecutive samples [s; sender's sim clock]"
    )
    samples: Annotated[
        tuple[AdcSample, ...], Field(min_length=1, max_length=MAX_SAMPLES, strict=False)
    ] = Field(
        description=f"raw readings, oldest first, 1..{MAX_SAMPLES} of them "
        "[ADC counts, 0..1023; the car's IR sensor]"
    )
    tick: Count | None = Field(
        default=None,
        description="lockstep: the world tick of these samples; null under the realtime clock "
        "and from the radio bridge [tick]",
    )
    camera_frames: Count | None = Field(
        default=None,
        description="lockstep: camera frames due by this tick — frame indices below this are "
        "applied before these samples; null when there is no camera or no lockstep [frames]",
    )


class Command(Message):
    """What a car is told to do until the next command (car's agent → world or radio bridge)."""

    car_id: CarId = Field(description="car the command is for (and whose agent sent it) [id]")
    turn_rate_rad_s: float = Field(
        description="yaw rate to drive at, positive counter-clockwise [rad/s; body frame]"
    )
    speed_mps: NonNegative = Field(description="forward speed to drive at [m/s; body frame]")
    for_tick: Count | None = Field(
        default=None,
        description="lockstep tick this command answers; null under the realtime clock [tick]",
    )


class PeerState(Message):
    """A car's own estimate of where it is and how it is doing, for the other cars' convoy law
    (eq. 7) (car's agent → the other agents).

    The position is the overhead camera's latest pose of the car, measured at
    ``measured_at_s``; before the camera has seen the car the position fields are null. Under
    the lockstep clock an agent sends one at every tick where it applied camera frames
    (``sim_time_s`` is that tick's time) and the others wait for it before they act.
    """

    car_id: CarId = Field(description="car the state is of (the sender) [id]")
    measured_at_s: NonNegative | None = Field(
        description="capture time of the camera pose below; null before the first "
        "[s; sender's sim clock]"
    )
    x_m: float | None = Field(description="x position, null before the first pose [m; world frame]")
    y_m: float | None = Field(description="y position, null before the first pose [m; world frame]")
    heading_rad: float | None = Field(
        description="heading, counter-clockwise from +x, not wrapped; null before the first "
        "pose [rad; world frame]"
    )
    speed_mps: NonNegative = Field(description="speed setpoint [m/s; body frame]")
    progress_m: float = Field(
        description="path driven since the start, as the car estimates it from its camera "
        "poses [m; along its path]"
    )
    role: Role = Field(description="place in the convoy: 'lead' or 'follower' [-]")
    mode: Mode = Field(description="'tracking', 'lost' or 'recovering' [-]")

    @model_validator(mode="after")
    def _position_with_its_time(self) -> PeerState:
        given = [v is not None for v in (self.measured_at_s, self.x_m, self.y_m, self.heading_rad)]
        if any(given) and not all(given):
            raise ValueError("measured_at_s, x_m, y_m and heading_rad are given together or not")
        return self


class TelemetrySample(Record):
    """A car's filter state and command after one sensor sample."""

    sim_time_s: NonNegative = Field(description="time of the sample [s; sender's sim clock]")
    z_raw: AdcSample = Field(description="raw sample [ADC counts, 0..1023; IR sensor]")
    z_filt: Annotated[float, Field(ge=0.0, le=1023.0)] = Field(
        description="pre-filtered reading ẑ (eqs. 5–6) [ADC counts, 0..1023; IR sensor]"
    )
    u_cusum: NonNegative = Field(description="upper CUSUM U ≥ 0 (eq. 3) [ADC counts]")
    l_cusum: Annotated[float, Field(le=0.0)] = Field(
        description="lower CUSUM L ≤ 0 (eq. 4) [ADC counts]"
    )
    side: Side = Field(description="declared side: +1 teal (inside), −1 black, 0 undecided [-]")
    crossed: bool = Field(description="the declared side flipped at this sample (a crossing) [-]")
    mode: Mode = Field(description="'tracking', 'lost' or 'recovering' [-]")
    turn_rate_cmd_rad_s: float = Field(
        description="commanded yaw rate, positive counter-clockwise [rad/s; body frame]"
    )
    speed_cmd_mps: NonNegative = Field(description="commanded forward speed [m/s; body frame]")


def _increasing_times(samples: tuple[TelemetrySample, ...]) -> tuple[TelemetrySample, ...]:
    times = [s.sim_time_s for s in samples]
    if any(later <= earlier for earlier, later in zip(times, times[1:], strict=False)):
        raise ValueError("sample times must increase")
    return samples


class Telemetry(Message):
    """A car's filter state and command at each sample since its last telemetry, oldest first,
    and its health counters (car's agent → world's trajectory and recording, station).

    ``sim_time_s`` is the last sample's time. An agent sends a batch every few samples (and
    when it goes idle), so telemetry costs a fraction of a message per sample.
    """

    car_id: CarId = Field(description="car the telemetry is of (the sender) [id]")
    samples: Annotated[
        tuple[TelemetrySample, ...],
        Field(min_length=1, max_length=MAX_SAMPLES, strict=False),
        AfterValidator(_increasing_times),
    ] = Field(description=f"state after each sample, oldest first, 1..{MAX_SAMPLES} of them [-]")
    messages_received: Count = Field(description="messages received since start [count]")
    messages_invalid: Count = Field(
        description="messages dropped as invalid (failed decoding) since start [count]"
    )
    messages_dropped: Count = Field(
        description="valid messages dropped (stale, out of order, queue full) since start [count]"
    )
    deadline_misses: Count = Field(description="control steps that missed their deadline [count]")
    samples_rejected: Count = Field(
        description="sensor samples rejected (out of range, duplicated, out of order) [count]"
    )
    crossings_detected: Count = Field(description="boundary crossings detected [count]")
    lost_events: Count = Field(description="times the car declared itself lost [count]")
    recoveries: Count = Field(description="recoveries completed [count]")


def _not_undecided(side: int) -> int:
    if side == 0:
        raise ValueError("a crossing's new side is +1 (teal) or -1 (black), not 0")
    return side


class CrossingEvent(Message):
    """A boundary crossing a car detected (car's agent → station's estimator, recorder).

    ``x_m``/``y_m`` are where the car was at ``crossing_time_s``: the overhead camera's last
    position of it, moved along its own dead-reckoned path to that time (docs/estimation.md);
    both or neither (null when no camera pose was recent enough), with ``sigma_m`` beside them.
    """

    # The JSON Schema says "both or neither" too: both numbers, or each null or absent.
    model_config = ConfigDict(
        json_schema_extra={
            "anyOf": [
                {
                    "properties": {"x_m": {"type": "number"}, "y_m": {"type": "number"}},
                    "required": ["x_m", "y_m"],
                },
                {"properties": {"x_m": {"type": "null"}, "y_m": {"type": "null"}}},
            ]
        }
    )

    car_id: CarId = Field(description="car that crossed (the sender) [id]")
    side: Annotated[
        Side, AfterValidator(_not_undecided), Field(json_schema_extra={"not": {"const": 0}})
    ] = Field(
        description="side the car is on after the crossing: +1 teal (it crossed black → "
        "teal), −1 black (teal → black) [-]"
    )
    crossing_time_s: NonNegative = Field(
        description="estimated time of the crossing, detection delay removed "
        "[s; sender's sim clock]"
    )
    x_m: float | None = Field(
        default=None, description="estimated x position at the crossing [m; world frame]"
    )
    y_m: float | None = Field(
        default=None, description="estimated y position at the crossing [m; world frame]"
    )
    sigma_m: NonNegative | None = Field(
        default=None, description="standard deviation of the position, null without one [m]"
    )
    margin: NonNegative = Field(
        default=0.0,
        description="how far the deciding CUSUM sum went past the flip threshold at the "
        "detection (the margin of the decision) [ADC counts]",
    )

    @model_validator(mode="after")
    def _position_both_or_neither(self) -> CrossingEvent:
        if (self.x_m is None) != (self.y_m is None):
            raise ValueError("x_m and y_m are given together or not at all")
        return self
