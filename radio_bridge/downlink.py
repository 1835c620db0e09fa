"""`Downlink`: which frames the bridge sends the cars, and when. Pure: the caller passes time.

Per car (docs/radio.md, "The bridge"):

- **Commands.** The agent's latest `Command` goes down at once when it arrives, and is repeated
  every ``command_period_s`` (1/30 s) while it is fresh, so the car's 500 ms watchdog never
  fires on a live link. Only the latest is held: nothing is queued, a command that could not be
  sent (port closed) is not sent later.
- **A quiet agent.** Once the latest command is older than ``agent_timeout_s`` (0.5 s) it is no
  longer repeated: the bridge sends a stop instead (turn rate 0, speed 0; ``command_seq`` one
  past the agent's last) at the same rate for ``stop_for_s`` (1 s, so a stop gets through a
  noisy link), then nothing: the car's watchdog holds it stopped. A car never commanded is
  never sent a command. The agent's next command drives the car again.
- **Poses.** The overhead camera's latest pose of the car goes down once, at once (camera
  frames come at 30 Hz).
- **E-stop.** A change goes down at once to every car (car id 255); an engaged e-stop is
  repeated every ``estop_period_s`` (0.2 s) while it lasts, a release ``release_repeats`` more
  times (a lost release leaves the cars stopped, which is safe; a lost engage would not be).

Frame numbers (``seq``) count per car id, and separately for 255.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from radio_bridge.frames import (
    BROADCAST_CAR_ID,
    SEQ_MODULUS,
    CommandFrame,
    EStopFrame,
    Frame,
    PoseFrame,
)

COMMAND_PERIOD_S = 1.0 / 30.0
"""Repeat interval of the latest command [s]: the radio's 30 Hz slots."""
AGENT_TIMEOUT_S = 0.5
"""A command older than this is not repeated; the bridge sends a stop instead [s]."""
STOP_FOR_S = 1.0
"""How long the bridge sends stops after an agent went quiet [s]."""
ESTOP_PERIOD_S = 0.2
"""Repeat interval of an engaged e-stop [s] (5 Hz)."""
RELEASE_REPEATS = 3
"""Repeats of an e-stop release after the first one."""


@dataclass(frozen=True, slots=True)
class DownlinkEvent:
    """A change the operator should hear of: an agent gone ``quiet`` or ``back``."""

    kind: Literal["quiet", "back"]
    car_id: int
    at_s: float
    """When the bridge noticed [s; the bridge's clock]."""


@dataclass(slots=True)
class _HeldCommand:
    command_seq: int
    turn_rate_rad_s: float
    speed_mps: float
    sim_time_s: float
    arrived_s: float


class _CarDownlink:
    def __init__(self, car_id: int):
        self.car_id = car_id
        self.seq = 0
        self.command: _HeldCommand | None = None
        self.unsent = False  # a new command not yet sent
        self.last_sent_s = -math.inf
        self.quiet_since_s: float | None = None
        self.pose: tuple[float, float, float] | None = None  # latest unsent pose
        self.commands_sent = 0
        self.stops_sent = 0
        self.poses_sent = 0
        self.quiet_events = 0

    def next_seq(self) -> int:
        seq = self.seq
        self.seq = (seq + 1) % SEQ_MODULUS
        return seq


class Downlink:
    """The downlink of one fleet; `due(now_s)` returns the frames to send now."""

    def __init__(
        self,
        car_ids,
        *,
        command_period_s: float = COMMAND_PERIOD_S,
        agent_timeout_s: float = AGENT_TIMEOUT_S,
        stop_for_s: float = STOP_FOR_S,
        estop_period_s: float = ESTOP_PERIOD_S,
        release_repeats: int = RELEASE_REPEATS,
    ) -> None:
        for name, value in (
            ("command_period_s", command_period_s),
            ("agent_timeout_s", agent_timeout_s),
            ("estop_period_s", estop_period_s),
        ):
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name}: expected a number > 0, got {value!r}")
        if not (math.isfinite(stop_for_s) and stop_for_s >= 0):
            raise ValueError(f"stop_for_s: expected a number ≥ 0, got {stop_for_s!r}")
        self.command_period_s = float(command_period_s)
        self.agent_timeout_s = float(agent_timeout_s)
        self.stop_for_s = float(stop_for_s)
        self.estop_period_s = float(estop_period_s)
        self.release_repeats = int(release_repeats)
        self.cars = {int(c): _CarDownlink(int(c)) for c in car_ids}
        self.estop_engaged: bool | None = None  # None: no e-stop message yet
        self._estop_seq = 0
        self._estop_next_s = math.inf
        self._releases_left = 0
        self.estop_frames_sent = 0
        self.events: list[DownlinkEvent] = []

    # ------------------------------------------------------------------------- inputs

    def on_command(
        self,
        car_id: int,
        command_seq: int,
        turn_rate_rad_s: float,
        speed_mps: float,
        sim_time_s: float,
        now_s: float,
    ) -> str | None:
        """An agent's command, arrived at ``now_s`` [s]; None if taken, else why it was not.

        ``command_seq`` is the agent's message number (sent modulo 2¹⁶); a command older (by
        ``sim_time_s``) than the one held, or outside what a COMMAND frame carries, is refused.
        """
        car = self.cars.get(car_id)
        if car is None:
            return "unknown car"
        held = car.command
        if held is not None and sim_time_s < held.sim_time_s:
            return "older than the last command"
        seq = command_seq % SEQ_MODULUS
        try:
            frame = CommandFrame(car_id, 0, seq, turn_rate_rad_s, speed_mps)
        except ValueError:
            return "outside the radio's range"
        car.command = _HeldCommand(seq, frame.turn_rate_rad_s, frame.speed_mps, sim_time_s, now_s)
        car.unsent = True
        if car.quiet_since_s is not None:
            car.quiet_since_s = None
            self.events.append(DownlinkEvent("back", car_id, now_s))
        return None

    def on_pose(
        self, car_id: int, x_m: float, y_m: float, heading_rad: float, now_s: float
    ) -> str | None:
        """The camera's latest pose of a car; None if taken, else why it was not."""
        car = self.cars.get(car_id)
        if car is None:
            return "unknown car"
        try:
            PoseFrame(car_id, 0, x_m, y_m, heading_rad)
        except ValueError:
            return "outside the radio's range"
        car.pose = (x_m, y_m, heading_rad)
        return None

    def on_estop(self, engaged: bool, now_s: float) -> None:
        """An e-stop engaged or released at ``now_s`` [s]; a repeat of the state in force
        changes nothing."""
        if engaged == self.estop_engaged:
            return
        self.estop_engaged = engaged
        self._estop_next_s = now_s
        self._releases_left = 0 if engaged else self.release_repeats + 1

    # ------------------------------------------------------------------------ outputs

    def due(self, now_s: float) -> list[Frame]:
        """Every frame to send at ``now_s`` [s], e-stops first; marks them sent."""
        frames: list[Frame] = []
        if now_s >= self._estop_next_s:
            frames.append(EStopFrame(BROADCAST_CAR_ID, self._estop_seq, bool(self.estop_engaged)))
            self._estop_seq = (self._estop_seq + 1) % SEQ_MODULUS
            self.estop_frames_sent += 1
            if self.estop_engaged:
                self._estop_next_s = now_s + self.estop_period_s
            else:
                self._releases_left -= 1
                more = self._releases_left > 0
                self._estop_next_s = now_s + self.estop_period_s if more else math.inf
        for car in self.cars.values():
            command = self._command_due(car, now_s)
            if command is not None:
                frames.append(command)
            if car.pose is not None:
                frames.append(PoseFrame(car.car_id, car.next_seq(), *car.pose))
                car.pose = None
                car.poses_sent += 1
        return frames

    def _command_due(self, car: _CarDownlink, now_s: float) -> CommandFrame | None:
        held = car.command
        if held is None:
            return None
        # The same sums as in next_due_s, so that a time it names is due here.
        repeat = car.unsent or now_s >= car.last_sent_s + self.command_period_s
        if now_s < held.arrived_s + self.agent_timeout_s:
            if not repeat:
                return None
            car.unsent = False
            car.last_sent_s = now_s
            car.commands_sent += 1
            return CommandFrame(
                car.car_id,
                car.next_seq(),
                held.command_seq,
                held.turn_rate_rad_s,
                held.speed_mps,
            )
        if car.quiet_since_s is None:
            car.quiet_since_s = now_s
            car.quiet_events += 1
            self.events.append(DownlinkEvent("quiet", car.car_id, now_s))
            repeat = True
        if not repeat or now_s > car.quiet_since_s + self.stop_for_s:
            return None
        car.unsent = False
        car.last_sent_s = now_s
        car.stops_sent += 1
        stop_seq = (held.command_seq + 1) % SEQ_MODULUS
        return CommandFrame(car.car_id, car.next_seq(), stop_seq, 0.0, 0.0)

    def next_due_s(self) -> float:
        """The earliest time a frame may fall due without a new input [s] (inf: none)."""
        earliest = self._estop_next_s
        for car in self.cars.values():
            if car.pose is not None or car.unsent:
                return -math.inf
            held = car.command
            if held is None:
                continue
            quiet_at = held.arrived_s + self.agent_timeout_s
            if car.quiet_since_s is None:
                # the next repeat, or the moment the command goes stale
                earliest = min(earliest, car.last_sent_s + self.command_period_s, quiet_at)
            else:  # the next stop, while stops are still being sent
                nxt = car.last_sent_s + self.command_period_s
                if nxt <= car.quiet_since_s + self.stop_for_s:
                    earliest = min(earliest, nxt)
        return earliest

    def take_events(self) -> list[DownlinkEvent]:
        """The events since the last call, oldest first."""
        events, self.events = self.events, []
        return events

    def health(self) -> dict:
        """Counts of what went down, per car and for the fleet."""
        return {
            "cars": {
                str(c): {
                    "commands_sent": car.commands_sent,
                    "stops_sent": car.stops_sent,
                    "poses_sent": car.poses_sent,
                    "agent_quiet_events": car.quiet_events,
                    "agent_quiet": car.quiet_since_s is not None,
                }
                for c, car in self.cars.items()
            },
            "estop_engaged": self.estop_engaged,
            "estop_frames_sent": self.estop_frames_sent,
        }
