"""What a receiver believes of a sender: clocks and sequence numbers, and a car's limits.

A valid message can still lie. A `Command` stamped far in the future, kept as "the latest",
makes every real command after it look older; a `SensorSamples` numbered near 2⁵³ makes every
real sample after it look stale. Each receiver therefore holds what it is sent against its own
clock (docs/processes.md, "Receivers that do not believe senders"):

- the world and the radio bridge against the samples they sent: a command answers a sample, so
  one stamped more than `COMMAND_AHEAD_S` after the last sample sent to its car is refused;
- an agent against its samples' history (`SampleClock`): a sample more than `AHEAD_S` beyond
  the agent's own estimate of its sender's clock, or numbered further ahead than the time since
  the last sample allows, is refused; neither becomes the latest;
- a car's reports — its peer states to the other agents, its telemetry to the world — against
  the receiver's clock (`report_refusal`): one stamped beyond it or behind it by more than a
  bound is refused, so that a replayed or far-future report neither steers the convoy nor
  evicts the real ones;
- command values against the car's limits from the scenario (`CommandLimits`): a speed above
  the fastest the car is ever told to drive, or a turn rate beyond what its steering allows at
  that speed, is clamped to the limit and counted.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

COMMAND_AHEAD_S = 0.5
"""How far a command's time may lie beyond the last samples sent to its car [s; sim clock]: a
lie within it holds up the car's real commands for at most that long."""
AHEAD_S = 1.0
"""How far a sample's time may lie beyond the receiver's estimate of its sender's clock [s]."""
SEQ_SLACK = 8
"""Sequence numbers a sample may skip beyond one per sample period elapsed [messages]."""


@dataclass(frozen=True)
class CommandLimits:
    """The most a car may be told: speed in [0, max_speed_mps], |turn rate| ≤ max_turn."""

    max_speed_mps: float
    max_turn_rate_rad_s: float

    def clamp(self, turn_rate_rad_s: float, speed_mps: float) -> tuple[float, float, list[str]]:
        """The command within the limits, and what had to be clamped (empty: nothing)."""
        clamped = []
        if speed_mps > self.max_speed_mps:
            speed_mps = self.max_speed_mps
            clamped.append("speed above the car's limit")
        if abs(turn_rate_rad_s) > self.max_turn_rate_rad_s:
            turn_rate_rad_s = math.copysign(self.max_turn_rate_rad_s, turn_rate_rad_s)
            clamped.append("turn rate beyond the car's limit")
        return turn_rate_rad_s, speed_mps, clamped


def command_limits(scenario) -> CommandLimits:
    """A scenario's limits: the fastest an agent commands - its nominal speed, its search's
    (`agent.acquire_speed`), or the convoy's `speed_high` when the convoy law runs - and the
    turn rate of the steering's full lock at that speed, v · tan(max_steer) / wheelbase (the
    kinematic bicycle's largest)."""
    speed = max(scenario.agent.speed, scenario.agent.acquire_speed)
    if scenario.convoy.enabled and len(scenario.cars) > 1:
        speed = max(speed, scenario.convoy.speed_high)
    car = scenario.car
    turn = speed * float(np.tan(np.deg2rad(car.max_steer_deg))) / car.wheelbase_m
    return CommandLimits(max_speed_mps=speed, max_turn_rate_rad_s=turn)


def command_ahead(command_t_s: float, last_sample_t_s: float | None) -> bool:
    """Whether a command claims to answer a sample more than `COMMAND_AHEAD_S` after the last
    one sent (or comes before any was sent)."""
    return last_sample_t_s is None or command_t_s > last_sample_t_s + COMMAND_AHEAD_S


TELEMETRY_BEHIND_S = 5.0
"""How far a car's telemetry may trail the world's clock [s; sim clock]: a batch covers 0.5 s
of samples, and a flood can hold it up behind junk for a second or so."""


def report_refusal(
    what: str, t_s: float, clock_s: float | None, ahead_s: float, behind_s: float
) -> str | None:
    """Why a car's report `what` stamped `t_s` is not believed by a receiver whose own clock
    reads `clock_s` (None: none yet, and nothing is refused): more than `ahead_s` beyond it,
    or more than `behind_s` behind it; None if it is. The receiver's clock, not the car's
    last report: a lie stamped just inside the bound must not make the car's real reports
    after it look old."""
    if clock_s is None:
        return None
    if t_s > clock_s + ahead_s:
        return f"{what} ahead of the receiver's clock"
    if t_s < clock_s - behind_s:
        return f"{what} behind the receiver's clock"
    return None


class SampleClock:
    """An agent's estimate of its samples' sender's clock, from the samples it accepted.

    Lockstep (`wall_paced` False): the sender's clock advances one sample period a tick, so a
    sample more than `AHEAD_S` after the last accepted one is refused. Realtime: the sender's
    clock runs no faster than the wall clock, so a sample is refused if its time lies more than
    `AHEAD_S` beyond the first accepted sample's time plus the wall time since it arrived. In
    both, a sample numbered more than one per elapsed sample period (+ `SEQ_SLACK`) after the
    last accepted one is refused. The first sample is taken as it comes.
    """

    def __init__(self, wall_paced: bool):
        self.wall_paced = wall_paced
        self.anchor: tuple[float, float] | None = None  # (sample time, wall time) of the first
        self.last_t_s: float | None = None
        self.last_seq: int | None = None

    def refusal(self, t_s: float, seq: int, period_s: float, wall_s: float) -> str | None:
        """Why a sample stamped `t_s`, numbered `seq`, arriving at `wall_s` is not believed;
        None if it is."""
        if self.last_t_s is None or self.anchor is None or self.last_seq is None:
            return None
        if self.wall_paced:
            first_t_s, first_wall_s = self.anchor
            ahead = t_s > first_t_s + (wall_s - first_wall_s) + AHEAD_S
        else:
            ahead = t_s > self.last_t_s + AHEAD_S
        if ahead:
            return "samples ahead of the receiver's clock"
        elapsed = max(0.0, t_s - self.last_t_s)
        if seq > self.last_seq + 1 + elapsed / period_s + SEQ_SLACK:
            return "sample numbers ahead of their times"
        return None

    def accept(self, t_s: float, seq: int, wall_s: float) -> None:
        """A sample was taken as the latest."""
        if self.anchor is None:
            self.anchor = (t_s, wall_s)
        self.last_t_s = t_s
        self.last_seq = seq
