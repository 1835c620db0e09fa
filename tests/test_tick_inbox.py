"""What an agent holds for the ticks to come (vehicle_agent/tick_inbox.py): frames, estimates and
the other cars' PeerStates kept until due, bounded, and the reasons for what it sheds."""

from schemas import BoundaryEstimate, CameraFrame, PeerState
from vehicle_agent.tick_inbox import PENDING_FRAMES, TickInbox


def frame(index: int, t_s: float | None = None) -> CameraFrame:
    t_s = index / 30.0 if t_s is None else t_s
    return CameraFrame(sim_time_s=t_s, seq=index, frame_index=index, capture_time_s=t_s, poses=[])


def estimate(index: int) -> BoundaryEstimate:
    return BoundaryEstimate(
        sim_time_s=float(index),
        seq=index,
        index=index,
        closed=False,
        x_m=[0.0, 0.1],
        y_m=[0.0, 0.0],
        band_m=[0.01, 0.01],
        covered=[True, True],
        crossings_used=6,
        side_offset_m=0.0,
    )


def peer(car_id: int, t_s: float) -> PeerState:
    return PeerState(
        sim_time_s=t_s,
        seq=0,
        car_id=car_id,
        measured_at_s=t_s,
        x_m=0.0,
        y_m=0.0,
        heading_rad=0.0,
        speed_mps=0.3,
        progress_m=0.0,
        role="follower",
        mode="tracking",
    )


def test_a_ticks_frames_are_missing_until_the_last_due_one_is_in():
    inbox = TickInbox()
    inbox.start_at(3, scheduled=True)  # subscribed all along: from frame 2, the last due
    assert inbox.frames_missing(3)
    assert inbox.hold_frame(frame(1)) == "camera frame older than the last applied"
    assert inbox.frames_missing(3)
    assert inbox.hold_frame(frame(2)) is None
    assert not inbox.frames_missing(3)
    assert [f.frame_index for f in inbox.take_frames(3)] == [2]
    assert inbox.frames_applied == 3
    assert inbox.hold_frame(frame(2)) == "camera frame older than the last applied"
    assert not inbox.frames_missing(3)  # nothing more is due


def test_joining_by_hand_takes_from_the_oldest_frame_it_holds():
    inbox = TickInbox()
    for index in (7, 8, 9):
        inbox.hold_frame(frame(index))
    inbox.start_at(10, scheduled=False)
    assert inbox.frames_applied == 7
    assert [f.frame_index for f in inbox.take_frames(10)] == [7, 8, 9]


def test_held_frames_and_estimates_are_bounded_oldest_out():
    inbox = TickInbox()
    reasons = [inbox.hold_frame(frame(i)) for i in range(PENDING_FRAMES + 2)]
    assert reasons.count("camera frame without its tick") == 2
    assert min(inbox.frames) == 2 and len(inbox.frames) == PENDING_FRAMES
    reasons = [inbox.hold_estimate(estimate(i)) for i in range(1, PENDING_FRAMES + 3)]
    assert reasons.count("boundary estimate without its tick") == 2
    assert min(inbox.estimates) == 3


def test_an_estimate_due_is_taken_with_every_older_one():
    inbox = TickInbox()
    for index in (1, 2, 4):
        inbox.hold_estimate(estimate(index))
    assert inbox.take_estimate(2).index == 2
    assert set(inbox.estimates) == {4} and inbox.estimate_taken == 2
    assert inbox.hold_estimate(estimate(2)) == "boundary estimate older than the last taken"
    assert inbox.take_estimate(3) is None  # never came: the tick goes on without it
    assert inbox.estimate_taken == 3 and set(inbox.estimates) == {4}
    assert inbox.has_estimate(4) and not inbox.has_estimate(5)
    inbox.skip_estimates_to(5)  # joined by hand: published before it subscribed
    assert inbox.hold_estimate(estimate(5)) == "boundary estimate older than the last taken"


def test_peer_states_wait_for_their_tick_and_older_ticks_are_counted_out():
    inbox = TickInbox()
    for t_s in (1.0, 2.0, 3.0):
        assert inbox.hold_peer(peer(2, t_s)) is None
    inbox.hold_peer(peer(3, 2.0))
    assert set(inbox.peers_heard(2.0)) == {2, 3}
    heard, stale = inbox.take_peers(2.0)
    assert set(heard) == {2, 3} and stale == 1  # tick 1.0's report of car 2
    assert set(inbox.peers_at) == {3.0}


def test_beyond_the_bound_the_tick_furthest_ahead_goes():
    inbox = TickInbox()
    for k in range(PENDING_FRAMES):
        inbox.hold_peer(peer(2, float(k)))
    assert inbox.hold_peer(peer(2, 100.0)) == "peer state without its tick"
    assert 100.0 not in inbox.peers_at  # further ahead than every tick held: not kept
    assert inbox.hold_peer(peer(2, 10.5)) == "peer state without its tick"
    assert 10.5 in inbox.peers_at and float(PENDING_FRAMES - 1) not in inbox.peers_at


def test_standing_aside_keeps_only_the_frames_still_of_use():
    inbox = TickInbox()
    for index in range(5):
        inbox.hold_frame(frame(index))
    inbox.hold_peer(peer(2, 0.1))
    inbox.hold_peer(peer(2, 0.3))
    inbox.stand_aside(0.2, frames_due=4)
    assert set(inbox.frames) == {3, 4}
    assert set(inbox.peers_at) == {0.3}


def test_realtime_takes_the_frames_delivered_by_now():
    inbox = TickInbox()
    inbox.hold_frame(frame(0, 0.0))
    inbox.hold_frame(frame(1, 0.5))
    assert [f.frame_index for f in inbox.take_delivered(0.2)] == [0]
    assert inbox.frames_applied == 1
    assert inbox.take_delivered(0.2) == []
    assert inbox.frames_applied == 1
