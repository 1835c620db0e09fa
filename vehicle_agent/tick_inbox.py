"""What one car's agent holds for the ticks to come: the camera frames by index, the fleet's
estimates by index and, in lockstep, the other cars' PeerStates by tick time, each kept as it
arrives until the tick it is due at (docs/processes.md, "Lockstep").

Pure bookkeeping: no bus and no clock. It answers what a tick still lacks and hands over what it
takes; the agent process (vehicle_agent/process.py) decides how long to wait for the rest and
counts a tick that went ahead without it as a deadline miss. Each method that refuses or sheds
a message says why, in the words the process counts it under (`Health.drop`).
"""

from __future__ import annotations

from schemas import BoundaryEstimate, CameraFrame, PeerState

PENDING_FRAMES = 64
"""Most camera frames, estimates and ticks' PeerStates held back while waiting for their
tick."""


class TickInbox:
    def __init__(self) -> None:
        self.frames: dict[int, CameraFrame] = {}
        self.frames_applied = 0
        """Frame indices below this are applied (or given up on)."""
        self.estimates: dict[int, BoundaryEstimate] = {}
        """Lockstep: by index, not yet taken."""
        self.estimate_taken = 0
        self.peers_at: dict[float, dict[int, PeerState]] = {}
        """Lockstep: by tick time."""

    # ------------------------------------------------------------------ camera frames

    def hold_frame(self, frame: CameraFrame) -> str | None:
        """Keep `frame` for its tick; why it, or the oldest held, was dropped, if one was."""
        if frame.frame_index < self.frames_applied:
            return "camera frame older than the last applied"
        return _hold(self.frames, frame.frame_index, frame, "camera frame without its tick")

    def start_at(self, wanted: int, scheduled: bool) -> None:
        """The first tick the agent acts at, whose frames below `wanted` are due: an agent
        subscribed all along (started with the fleet, or joining at a set second) takes the
        tick's last due frame, as in one process; one joining a running fleet by hand takes
        from the oldest it holds (frames published before it subscribed never come)."""
        first = wanted - 1 if scheduled else min(self.frames, default=wanted)
        self.frames_applied = max(self.frames_applied, first)

    def frames_missing(self, wanted: int) -> bool:
        """Whether the frames due below `wanted` are not all in yet."""
        return wanted > self.frames_applied and max(self.frames, default=-1) < wanted - 1

    def take_frames(self, wanted: int) -> list[CameraFrame]:
        """The held frames below `wanted`, oldest first; those below it count as applied."""
        taken = [self.frames.pop(i) for i in sorted(i for i in self.frames if i < wanted)]
        self.frames_applied = max(self.frames_applied, wanted)
        return taken

    def take_delivered(self, t_s: float) -> list[CameraFrame]:
        """Realtime: the held frames delivered by t_s (their ``sim_time_s``), oldest first."""
        due = sorted(i for i, f in self.frames.items() if f.sim_time_s <= t_s + 1e-9)
        taken = [self.frames.pop(i) for i in due]
        if due:
            self.frames_applied = due[-1] + 1
        return taken

    def stand_aside(self, t_s: float, frames_due: int | None) -> None:
        """A tick at t_s the agent does not act at (it joins later): keep only the frames it
        may still apply, and forget the others' reports of this tick and before (those of
        later ticks may be in: the world does not wait for a car that has not joined)."""
        if frames_due is not None:
            last_due = frames_due - 1
            self.frames = {i: f for i, f in self.frames.items() if i >= last_due}
        for at_s in [at for at in self.peers_at if at <= t_s]:
            del self.peers_at[at_s]

    # --------------------------------------------------------------------- estimates

    def hold_estimate(self, estimate: BoundaryEstimate) -> str | None:
        """Keep `estimate` for its tick; why it, or the oldest held, was dropped, if one was."""
        if estimate.index <= self.estimate_taken:
            return "boundary estimate older than the last taken"
        return _hold(self.estimates, estimate.index, estimate, "boundary estimate without its tick")

    def has_estimate(self, due: int) -> bool:
        return due in self.estimates

    def skip_estimates_to(self, due: int) -> None:
        """Count the estimates up to `due` as taken: they were published before the agent
        subscribed (joining a running fleet by hand) and never come."""
        self.estimate_taken = due

    def take_estimate(self, due: int) -> BoundaryEstimate | None:
        """The estimate `due` (None when it never came); it and every older one are taken."""
        estimate = self.estimates.get(due)
        for index in [i for i in self.estimates if i <= due]:
            del self.estimates[index]
        self.estimate_taken = due
        return estimate

    # -------------------------------------------------------------------- PeerStates

    def hold_peer(self, peer: PeerState) -> str | None:
        """Keep another car's report for the tick at its time; beyond `PENDING_FRAMES` ticks
        held, the one furthest ahead goes (the reports of the ticks next due are kept)."""
        t_s = peer.sim_time_s
        reason = None
        if len(self.peers_at) >= PENDING_FRAMES and t_s not in self.peers_at:
            reason = "peer state without its tick"
            furthest_s = max(self.peers_at)
            if t_s > furthest_s:
                return reason
            self.peers_at.pop(furthest_s)
        self.peers_at.setdefault(t_s, {})[peer.car_id] = peer
        return reason

    def peers_heard(self, t_s: float) -> dict[int, PeerState]:
        """The reports of the tick at t_s held so far, by car."""
        return self.peers_at.get(t_s, {})

    def take_peers(self, t_s: float) -> tuple[dict[int, PeerState], int]:
        """The reports of the tick at t_s, and how many of ticks gone by were dropped."""
        heard = self.peers_at.pop(t_s, {})
        stale = 0
        for old in [at for at in self.peers_at if at < t_s]:
            stale += len(self.peers_at.pop(old))
        return heard, stale


def _hold(held: dict, index: int, item, reason: str) -> str | None:
    """Keep `item` under `index`; beyond `PENDING_FRAMES` held, the oldest goes (`reason`)."""
    dropped = None
    if len(held) >= PENDING_FRAMES:
        held.pop(min(held))
        dropped = reason
    held[index] = item
    return dropped
