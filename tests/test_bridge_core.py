"""The bridge's and the car emulator's pure cores: sample timing, lost cars, the downlink's
schedule, the emulated firmware, and the whole loop closed in one process on a virtual clock
(emulator → bytes → `FrameReader` → `Uplink` → agent core → `Downlink` → bytes → emulator)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from deploy import radio_loop
from radio_bridge import (
    CommandFrame,
    EStopFrame,
    FrameReader,
    PoseFrame,
    SensorFrame,
    StatusFrame,
    WatchdogState,
    encode_frame,
)
from radio_bridge.downlink import Downlink
from radio_bridge.emulator import CarEmulator, check_radio_car_ids
from radio_bridge.uplink import Uplink
from scenario.agent_build import build_agent
from scenario.model import load_scenario
from sim_world.build import build_world
from vehicle_agent.agent import AgentCore

DEFAULT = Path(__file__).resolve().parents[1] / "deploy" / "scenarios" / "default.toml"
PERIOD_S = 0.02


def sensor(car_id: int, seq: int, counter: int, n: int = 2) -> SensorFrame:
    return SensorFrame(car_id, seq, counter, tuple(range(100, 100 + n)))


# --------------------------------------------------------------------------- uplink


def test_samples_are_timed_by_their_index_times_the_period():
    up = Uplink([1, 2], PERIOD_S)
    batch = up.on_frame(sensor(1, 0, 10, 2), now_s=5.0)
    assert batch is not None
    assert batch.car_id == 1 and batch.samples_adc == (100, 101)
    assert batch.last_sample_t_s == pytest.approx(11 * PERIOD_S)
    nxt = up.on_frame(sensor(1, 1, 12, 1), now_s=5.03)
    assert nxt.last_sample_t_s == pytest.approx(12 * PERIOD_S) and nxt.samples_skipped == 0


def test_a_gap_in_the_sample_counter_is_counted_and_kept_in_the_times():
    up = Uplink([1], PERIOD_S)
    up.on_frame(sensor(1, 0, 0, 2), 0.0)
    batch = up.on_frame(sensor(1, 2, 5, 2), 0.1)  # samples 2..4 and frame 1 lost
    assert batch.samples_skipped == 3
    assert batch.last_sample_t_s == pytest.approx(6 * PERIOD_S)
    health = up.health(0.1)["cars"]["1"]
    assert health["frames_missed"] == 1 and health["samples_missed"] == 3


def test_repeated_samples_are_published_once_and_fill_the_gap_of_a_lost_frame():
    up = Uplink([1], PERIOD_S)
    up.on_frame(SensorFrame(1, 0, 0, (10, 11)), 0.0)
    again = up.on_frame(SensorFrame(1, 1, 0, (10, 11, 12, 13)), 0.03)
    assert again.samples_adc == (12, 13) and again.samples_skipped == 0
    assert again.last_sample_t_s == pytest.approx(3 * PERIOD_S)
    # frame 2 (sample 14) lost: frame 3 repeats it, nothing is missing
    after = up.on_frame(SensorFrame(1, 3, 2, (12, 13, 14, 15, 16)), 0.1)
    assert after.samples_adc == (14, 15, 16) and after.samples_skipped == 0
    health = up.health(0.1)["cars"]["1"]
    assert health["frames_missed"] == 1 and health["samples_missed"] == 0
    assert health["samples_received"] == 7 and health["samples_repeated"] == 4
    assert health["frames_missed_samples_kept"] == 1
    # further back than the frame is long: the car restarted, not a repeat
    restarted = up.on_frame(SensorFrame(1, 0, 0, (20,)), 2.0)
    assert up.cars[1].clock.restarts == 1 and restarted.samples_adc == (20,)
    assert restarted.last_sample_t_s > after.last_sample_t_s


def test_the_sample_counter_unwraps_past_2_to_the_32():
    up = Uplink([1], PERIOD_S)
    up.on_frame(sensor(1, 0, 2**32 - 2, 2), 0.0)
    batch = up.on_frame(sensor(1, 1, 0, 2), 0.04)
    assert batch.last_sample_t_s == pytest.approx((2**32 + 1) * PERIOD_S)
    assert batch.samples_skipped == 0


def test_after_a_car_restart_times_go_on_from_the_last_by_the_silence():
    up = Uplink([1], PERIOD_S)
    up.on_frame(sensor(1, 500, 1000, 2), 10.0)  # samples 1000, 1001
    batch = up.on_frame(sensor(1, 0, 0, 2), 12.0)  # rebooted: counting from 0 again
    # 2 s of silence is 100 samples: the new frame's last sample is 100 after sample 1001
    assert batch.last_sample_t_s == pytest.approx(1101 * PERIOD_S)
    assert up.cars[1].clock.restarts == 1
    after = up.on_frame(sensor(1, 1, 2, 1), 12.04)
    assert after.last_sample_t_s == pytest.approx(1102 * PERIOD_S)


def test_a_silent_car_is_lost_then_back():
    up = Uplink([1, 2], PERIOD_S, silent_after_s=1.0)
    up.on_frame(sensor(1, 0, 0), 0.0)
    up.check_silent(0.9)
    assert up.take_events() == []
    up.check_silent(1.2)
    (lost,) = up.take_events()
    assert (lost.kind, lost.car_id) == ("lost", 1) and lost.silent_s == pytest.approx(1.2)
    up.check_silent(3.0)  # reported once
    assert up.take_events() == []
    assert up.health(3.0)["cars"]["1"]["lost"] is True
    up.on_frame(sensor(1, 1, 2), 3.5)
    (back,) = up.take_events()
    assert (back.kind, back.car_id) == ("back", 1) and back.silent_s == pytest.approx(3.5)
    health = up.health(3.5)["cars"]
    assert health["1"]["lost"] is False and health["1"]["lost_events"] == 1
    assert health["2"]["heard"] is False and health["2"]["lost_events"] == 0  # never heard


def test_unknown_cars_echoes_and_duplicates_are_counted_not_published():
    up = Uplink([1], PERIOD_S)
    assert up.on_frame(sensor(9, 0, 0), 0.0) is None
    assert up.on_frame(CommandFrame(1, 0, 0, 0.1, 0.3), 0.0) is None
    assert up.on_frame(sensor(1, 4, 0), 0.0) is not None
    assert up.on_frame(sensor(1, 4, 0), 0.01) is None
    status = StatusFrame(1, 5, 7400, WatchdogState.RUNNING, 10, 2, 3)
    assert up.on_frame(status, 0.02) is None
    health = up.health(0.02)
    assert health["frames_unknown_car"] == 1
    assert health["frames_wrong_direction"] == 1
    assert health["frames_duplicate"] == 1
    assert health["cars"]["1"]["car_status"]["watchdog_state"] == "running"


def test_uplink_refuses_a_bad_period():
    with pytest.raises(ValueError, match="sample_period_s"):
        Uplink([1], 0.0)


# ------------------------------------------------------------------------- downlink


def commands(frames) -> list[CommandFrame]:
    return [f for f in frames if isinstance(f, CommandFrame)]


def test_a_new_command_goes_down_at_once_then_repeats_at_30_hz():
    down = Downlink([1, 2])
    assert down.due(0.0) == []  # never commanded: nothing
    assert down.on_command(1, 70000, 0.4, 0.3, sim_time_s=1.0, now_s=0.0) is None
    (frame,) = down.due(0.0)
    assert isinstance(frame, CommandFrame)
    assert (frame.car_id, frame.command_seq, frame.turn_rate_rad_s, frame.speed_mps) == (
        1,
        70000 % 65536,
        0.4,
        0.3,
    )
    assert down.due(0.01) == []
    assert down.next_due_s() == pytest.approx(1 / 30)
    (repeat,) = down.due(1 / 30)
    assert repeat.command_seq == frame.command_seq and repeat.seq == frame.seq + 1


def test_a_quiet_agent_gets_stops_for_a_second_then_nothing():
    down = Downlink([1])
    down.on_command(1, 5, 0.4, 0.3, 1.0, 0.0)
    sent = []
    t = 0.0
    while t < 2.0:
        sent += [(t, f) for f in down.due(t)]
        t += 0.005
    moving = [t for t, f in sent if f.speed_mps > 0]
    stops = [(t, f) for t, f in sent if f.speed_mps == 0]
    assert max(moving) <= 0.5
    assert stops and min(t for t, _ in stops) == pytest.approx(0.5, abs=0.01)
    assert max(t for t, _ in stops) <= 1.5 + 0.01
    assert all(f.command_seq == 6 and f.turn_rate_rad_s == 0 for _, f in stops)
    assert len(stops) == pytest.approx(30, abs=2)  # 1 s of stops at 30 Hz
    (quiet,) = down.take_events()
    assert (quiet.kind, quiet.car_id) == ("quiet", 1)
    down.on_command(1, 7, 0.1, 0.3, 3.0, 2.0)
    (back,) = down.take_events()
    assert back.kind == "back"
    assert commands(down.due(2.0))[0].speed_mps == 0.3


def test_old_and_unencodable_commands_are_refused():
    down = Downlink([1])
    assert down.on_command(1, 1, 0.1, 0.3, 2.0, 0.0) is None
    assert down.on_command(1, 2, 0.1, 0.3, 1.0, 0.0) == "older than the last command"
    assert down.on_command(1, 3, 99.0, 0.3, 3.0, 0.0) == "outside the radio's range"
    assert down.on_command(4, 3, 0.1, 0.3, 3.0, 0.0) == "unknown car"
    (frame,) = down.due(0.0)
    assert frame.command_seq == 1


def test_estop_goes_to_every_car_at_once_repeats_and_is_released():
    down = Downlink([1, 2])
    down.on_estop(True, 1.0)
    (engage,) = down.due(1.0)
    assert isinstance(engage, EStopFrame) and engage.broadcast and engage.engaged
    assert down.due(1.1) == []
    assert len(down.due(1.2)) == 1  # 5 Hz while engaged
    down.on_estop(True, 1.25)  # the same state again changes nothing
    assert down.due(1.25) == []
    down.on_estop(False, 1.3)
    releases = []
    for k in range(40):
        releases += down.due(1.3 + 0.05 * k)
    assert [f.engaged for f in releases] == [False] * 4  # the release and 3 repeats


def test_the_latest_pose_goes_down_once():
    down = Downlink([1])
    assert down.on_pose(1, 0.1, 0.2, 3.0, 0.0) is None
    assert down.on_pose(1, 0.3, 0.2, 3.0, 0.0) is None
    (pose,) = down.due(0.0)
    assert isinstance(pose, PoseFrame) and pose.x_m == pytest.approx(0.3)
    assert down.due(0.1) == []
    assert down.on_pose(1, 9.0, 0.0, 0.0, 0.0) == "outside the radio's range"


# ------------------------------------------------------------------------- emulator


def scenario(duration_s: float = 20.0, cars: int | None = None, seed: int | None = None):
    return load_scenario(DEFAULT, [], duration_s=duration_s, clock="realtime", cars=cars, seed=seed)


def test_the_emulator_batches_50_hz_samples_into_30_hz_frames_and_reports_status():
    emu = CarEmulator(build_world(scenario(cars=2)), start_timeout_s=0.0)
    emu.reset()
    reader = FrameReader()
    frames = []
    t = 0.0
    while t <= 3.0:
        t = emu.next_event_s()
        data, _ = emu.advance(t)
        frames += reader.feed(data)
    assert reader.rejected == 0
    for car_id in (1, 2):
        sensors = [f for f in frames if isinstance(f, SensorFrame) and f.car_id == car_id]
        ends = [f.sample_counter + len(f.samples_adc) for f in sensors]
        sizes = np.diff([0, *ends])  # new samples per frame
        assert set(sizes) <= {1, 2} and sum(sizes[3:9]) == 10  # five samples per three slots
        # each frame repeats the new samples of the two before it: none skipped, none lost
        starts = [f.sample_counter for f in sensors]
        assert starts == [0, 0, 0, *ends[:-3]]
        assert emu.samples_sent[car_id - 1] == ends[-1]
        statuses = [f for f in frames if isinstance(f, StatusFrame) and f.car_id == car_id]
        assert len(statuses) == 3 or len(statuses) == 4
        assert all(s.watchdog_state == WatchdogState.IDLE for s in statuses)
        seqs = [f.seq for f in frames if f.car_id == car_id]
        assert seqs == list(range(len(seqs)))


def test_the_cars_wait_at_the_start_line_until_every_one_is_commanded():
    emu = CarEmulator(build_world(scenario(cars=2)))
    emu.reset()
    reader = FrameReader()
    data, steps = emu.advance(10.0)
    first = reader.feed(data)
    assert [(f.car_id, f.sample_counter, len(f.samples_adc)) for f in first] == [
        (1, 0, 1),
        (2, 0, 1),
    ]
    emu.receive(encode_frame(CommandFrame(1, 0, 1, 0.0, 0.3)), 11.8)
    data, steps = emu.advance(11.9)
    assert (steps, emu.origin_s) == ([], None)  # car 2 has no command yet
    (repeat,) = reader.feed(data)  # its first frame again, in case it was lost: a duplicate
    assert repeat == first[1]
    emu.receive(encode_frame(CommandFrame(2, 0, 1, 0.0, 0.3)), 12.0)
    assert emu.next_event_s() == pytest.approx(12.0 + 0.005)
    emu.advance(12.001)
    assert emu.origin_s == pytest.approx(12.001) and not emu.started_by_timeout
    data, steps = emu.advance(12.001 + 0.1)
    assert [s.observation.t_s for s in steps] == pytest.approx([0.02, 0.04, 0.06, 0.08, 0.10])
    assert all(v > 0 for v in steps[0].state.speed_mps)  # step 1 is every car's first drive
    sensors = [f for f in reader.feed(data) if isinstance(f, SensorFrame)]
    # sample 0 went up as a new sample once, at the start line; since then only as a repeat
    assert min(f.sample_counter + len(f.samples_adc) - 1 for f in sensors) >= 1


def test_without_commands_the_cars_start_after_the_timeout():
    emu = CarEmulator(build_world(scenario(cars=1)), start_timeout_s=2.0)
    emu.reset()
    emu.advance(1.0)
    emu.advance(2.9)
    assert emu.origin_s is None
    emu.advance(3.0)
    assert emu.origin_s == 3.0 and emu.started_by_timeout


def test_a_warmed_up_world_steps_as_a_fresh_one():
    from radio_bridge.emulator_process import warm_up

    fresh, warmed = build_world(scenario()), build_world(scenario())
    warm_up(warmed)
    runs = []
    for world in (fresh, warmed):
        obs = [world.reset().z_raw]
        for _ in range(50):
            obs.append(world.step(np.full(3, 0.5), np.full(3, 0.3)).z_raw)
        runs.append((np.array(obs), world.state.x_m.copy()))
    np.testing.assert_array_equal(runs[0][0], runs[1][0])
    np.testing.assert_array_equal(runs[0][1], runs[1][1])


def test_an_emulated_car_drives_its_command_and_stops_500_ms_after_the_last():
    emu = CarEmulator(build_world(scenario(cars=1)))
    emu.reset()
    emu.receive(encode_frame(CommandFrame(1, 0, 1, 0.0, 0.3)), 0.0)
    speeds = []
    t = 0.0
    while t < 1.5:
        t = emu.next_event_s()
        _, steps = emu.advance(t)
        speeds += [(s.observation.t_s, float(s.state.speed_mps[0])) for s in steps]
    assert max(v for t, v in speeds if t < 0.5) > 0.25
    assert all(v == 0.0 for t, v in speeds if t > 0.5 + 0.021)
    (running, watchdog) = emu.take_changes()
    assert (running.before, running.after) == (WatchdogState.IDLE, WatchdogState.RUNNING)
    assert watchdog.after == WatchdogState.WATCHDOG
    assert watchdog.command_age_s == pytest.approx(0.5, abs=0.021)


def test_a_late_caller_makes_the_clock_wait_instead_of_running_a_burst_of_steps():
    emu = CarEmulator(build_world(scenario(cars=1)), start_timeout_s=0.0, max_behind_s=0.03)
    emu.reset()
    t, steps = 0.0, []
    while t < 0.1:  # called on time: every step due runs, the clock never waits
        t = emu.next_event_s()
        steps += emu.advance(t)[1]
    assert len(steps) == 5 and emu.clock_slips == 0
    due_s = emu.next_event_s()
    _, late = emu.advance(due_s + 0.2)  # called 0.2 s late: at most 0.03 s caught up
    assert len(late) <= 2 and emu.clock_slips == 1
    assert emu.clock_slipped_s == pytest.approx(0.2 - 0.03)
    assert emu.next_event_s() > due_s + 0.2 - 0.03
    with pytest.raises(ValueError, match="max_behind_s"):
        CarEmulator(build_world(scenario(cars=1)), max_behind_s=-1.0)


def test_cars_beyond_the_radios_ids_are_refused():
    with pytest.raises(ValueError, match=r"ids \[300\] cannot run over the radio"):
        check_radio_car_ids([1, 300])


# ------------------------------------------------------------- samples that never came


def test_missed_samples_advance_dead_reckoning_with_the_last_command():
    from vehicle_agent.dead_reckoning import DISTANCE, pose_now

    params = build_agent(scenario())
    core = AgentCore(params, 1)
    core.on_missed(0.0, [5])  # before the first sample: nothing to drive on
    assert int(core.states[0]["k"]) == 0
    for k in range(20):
        out = core.on_sample(k * PERIOD_S, [500.0])
    k0 = int(core.states[0]["k"])
    before = pose_now(core._rows[0], k0).copy()
    core.on_missed(25 * PERIOD_S, [5])
    k1 = int(core.states[0]["k"])
    after = pose_now(core._rows[0], k1)
    assert k1 == k0 + 5
    speed = float(out.speed_cmd[0])
    assert after[DISTANCE] - before[DISTANCE] == pytest.approx(5 * speed * PERIOD_S)
    core.on_missed(26 * PERIOD_S, [0])
    assert int(core.states[0]["k"]) == k1
    # standing still after the watchdog: no motion, and the lost check's clock pauses
    last_cross, next_control = (
        float(core.states[0][f]) for f in ("last_cross_t_s", "next_control_t_s")
    )
    core.on_missed(30 * PERIOD_S, [0], 2.0)
    assert int(core.states[0]["k"]) == k1
    assert float(core.states[0]["last_cross_t_s"]) == pytest.approx(last_cross + 2.0)
    assert float(core.states[0]["next_control_t_s"]) >= next_control + 2.0
    with pytest.raises(ValueError, match="missed samples"):
        core.on_missed(0.0, [1, 2])


def test_missed_samples_turn_only_until_the_firmware_straightens_the_wheel():
    from vehicle_agent.dead_reckoning import HEADING, pose_now

    params = build_agent(scenario())
    core = AgentCore(params, 1)
    for k in range(20):
        out = core.on_sample(k * PERIOD_S, [100.0])  # black: the arc turns counter-clockwise
    turn = float(out.turn_rate_cmd[0])
    assert turn > 0
    before = pose_now(core._rows[0], int(core.states[0]["k"]))[HEADING]
    core.on_missed(30 * PERIOD_S, [10], 0.0, [5])  # 5 samples with the turn, 5 straight
    after = pose_now(core._rows[0], int(core.states[0]["k"]))[HEADING]
    assert after - before == pytest.approx(5 * turn * PERIOD_S)
    assert float(core.states[0]["turn_cmd_rad_s"]) == 0.0  # the next command slews from 0


def tracked_core(levels: list[float]) -> tuple[AgentCore, float]:
    """A core that has tracked a straight edge along x (teal above y = 0), crossing it every
    few samples; and the time of its next sample [s]."""
    params = build_agent(scenario())
    core = AgentCore(params, 1)
    rng = np.random.default_rng(3)
    t_s = 0.0
    for level in levels:
        for _ in range(12):
            core.on_sample(t_s, [level + rng.normal(0.0, 30.0)])
            t_s += PERIOD_S
    assert int(core.states[0]["crossings"]) >= 3
    return core, t_s


def tracking_core(levels: list[float]) -> AgentCore:
    """`tracked_core`, then a second of samples missed: it drove 0.5 s blind, then stood."""
    core, t_s = tracked_core(levels)
    core.on_missed(t_s + 49 * PERIOD_S, [25], 0.5, [5], 2)
    return core


@pytest.mark.parametrize(("reads", "side"), [(800.0, 1), (250.0, -1)])
def test_after_a_blind_gap_the_car_stands_reads_the_strip_and_takes_its_side_from_it(reads, side):
    """Dead reckoning cannot say which strip a car stopped on beside the edge; a few samples
    read standing can (vehicle_agent/resume.py): teal is the teal side, black the black side,
    whatever side the car believed it was on before the gap."""
    for before in ([250.0, 800.0] * 3 + [250.0], [250.0, 800.0] * 4):
        core = tracking_core(before)
        look = build_agent(scenario()).resume_look_samples
        t_s = float(core.states[0]["last_cross_t_s"]) + 2.0
        rng = np.random.default_rng(5)
        k0 = int(core.states[0]["k"])
        for j in range(look - 1):
            z = min(max(reads + rng.normal(0.0, 150.0), 0.0), 1023.0)  # the ADC clips
            out = core.on_sample(t_s + j * PERIOD_S, [z])
            assert float(out.speed_cmd[0]) == 0.0 and float(out.turn_rate_cmd[0]) == 0.0
        assert int(core.states[0]["k"]) - k0 == look - 1  # rows added, but standing
        out = core.on_sample(t_s + look * PERIOD_S, [reads])
        assert float(out.speed_cmd[0]) > 0.0  # the look is over: it drives
        assert int(out.side[0]) == side
        assert int(core.states[0]["lost_events"]) == 0


def test_after_a_gap_too_short_to_stop_the_car_the_car_drives_on_at_once():
    """Samples missed for 0.3 s: the car drove blind but never stopped (its command had not
    timed out), so there is nothing to read standing: it decides at the next sample."""
    core, t_s = tracked_core([250.0, 800.0] * 4)
    core.on_missed(t_s + 14 * PERIOD_S, [15], 0.0, [5])
    out = core.on_sample(t_s + 15 * PERIOD_S, [250.0])
    assert float(out.speed_cmd[0]) > 0.0
    assert not bool(core.states[0]["resync"])


def test_a_car_that_reads_grey_after_a_gap_keeps_the_side_dead_reckoning_gives():
    """On grey asphalt the reading cannot say which side: the dead-reckoned position against
    the edge estimate does, and on the teal side no black reading counts before a teal one."""
    from vehicle_agent.resume import GREY_ASPHALT, surface_read

    core = tracking_core([250.0, 800.0] * 4)  # last seen on teal, heading for black
    look = build_agent(scenario()).resume_look_samples
    t_s = float(core.states[0]["last_cross_t_s"]) + 2.0
    for j in range(look):
        out = core.on_sample(t_s + j * PERIOD_S, [400.0])
    assert surface_read(core.states[0]) == GREY_ASPHALT
    assert np.isfinite(float(core.states[0]["approach_until_m"]))
    side = int(out.side[0])
    assert side in (-1, 1)
    assert bool(core.states[0]["black_held"]) == (side == 1)


# ----------------------------------------------------------------- the closed loop


def closed_loop(duration_s: float, seed: int | None = None, **options) -> dict:
    """`deploy.radio_loop.run` of the default scenario on the realtime clock's settings."""
    return radio_loop.run(scenario(duration_s, seed=seed), **options)


@pytest.fixture(scope="module")
def in_process_reference():
    from deploy.inprocess import InProcessRun

    # The loop's agents hold no estimate, so they keep the nominal speed from the start: the
    # reference does too (estimate.unmapped_speed_factor).
    reference = load_scenario(
        DEFAULT, ["estimate.unmapped_speed_factor=1.0"], duration_s=20.0, clock="realtime"
    )
    run = InProcessRun(reference)
    run.run()
    return run.metrics()


def test_the_loop_over_the_radio_tracks_like_the_simulated_run(in_process_reference):
    result = closed_loop(20.0)
    reference = [in_process_reference["cars"][str(c)] for c in (1, 2, 3)]
    assert result["lost_events"] == [0, 0, 0]
    for rms, ref in zip(result["rms_cross_track_m"], reference, strict=True):
        assert rms <= 2 * ref["rms_cross_track_m"], (rms, ref["rms_cross_track_m"])
    assert result["reader"].rejected == 0


def test_after_an_outage_most_cars_track_again_within_2_5_s():
    """1.7 s of silence both ways 8 s into the run (the cars on the ellipse's flanks, the
    hardest place found): each car drives 0.5 s blind, stands, and once the link is back reads
    the surface standing, then heads for the edge (vehicle_agent/resume.py). Back is the
    process test's rule (`benchmarks.outage`). Over seeds 0–59, 56 % were back within 2.5 s
    before the look and 84 % with it (docs/radio.md, "Looking before moving"); seeds 0–7: 19
    of 24."""
    from benchmarks.outage import BACK_WITHIN_S, one

    times = [t for seed in range(8) for t in one((seed, 8.0, 1.7))]
    back = sum(t <= BACK_WITHIN_S for t in times)
    assert back >= 0.6 * len(times), times


def test_line_noise_is_counted_and_tracking_holds(in_process_reference):
    result = closed_loop(20.0, byte_error_rate=1e-3)
    reader, up, emu = result["reader"], result["uplink"], result["emulator"]
    noise_up, noise_down = result["noise"]
    assert noise_up.flipped > 0 and noise_down.flipped > 0
    assert reader.rejected > 0 and reader.resyncs > 0
    missed = sum(up.monitor[c].missed for c in up.monitor.car_ids())
    # every flipped byte costs a frame or two (a flipped delimiter merges two frames)
    assert noise_up.flipped <= missed <= 2 * noise_up.flipped + 3
    assert reader.frames_good + missed == pytest.approx(emu.frames_sent, abs=3 * 3)
    firmware_bad = sum(fw.frames_bad for fw in emu.firmware)
    assert firmware_bad >= noise_down.flipped  # every car hears every downlink byte
    # About 2 % of the frames each way are lost: now and then (about one car-run of 20 s in 60)
    # a car loses samples or a command at a crossing, overshoots and must recover. So two of
    # the three cars track as in the reference run; a fault of the link would hit them all.
    reference = [in_process_reference["cars"][str(c)] for c in (1, 2, 3)]
    tracking = [
        lost == 0 and rms <= 2 * ref["rms_cross_track_m"]
        for lost, rms, ref in zip(
            result["lost_events"], result["rms_cross_track_m"], reference, strict=True
        )
    ]
    assert sum(tracking) >= 2, (result["lost_events"], result["rms_cross_track_m"])
