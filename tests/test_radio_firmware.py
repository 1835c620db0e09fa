"""The car firmware's model (radio_bridge.firmware): the 500 ms command watchdog, the e-stop
latch, what it accepts, and the uplink frames it builds."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from radio_bridge import (
    BROADCAST_CAR_ID,
    COMMAND_TIMEOUT_S,
    TURN_TIMEOUT_S,
    CarFirmware,
    CommandFrame,
    DriveOutput,
    EStopFrame,
    FrameReader,
    LinkMonitor,
    PoseFrame,
    SensorFrame,
    StatusFrame,
    WatchdogState,
    encode_frame,
)
from radio_bridge.frames import Direction

CAR = 3


def command(seq: int = 0, command_seq: int = 1, turn: float = 0.5, speed: float = 0.3):
    return CommandFrame(CAR, seq, command_seq, turn, speed)


def test_the_car_straightens_at_100_ms_and_the_watchdog_stops_it_at_500_ms():
    assert (TURN_TIMEOUT_S, COMMAND_TIMEOUT_S) == (0.1, 0.5)
    car = CarFirmware(CAR)
    assert car.on_frame(command(), now_s=10.0)
    straight_at = 10.0 + 0.1
    assert car.drive(math.nextafter(straight_at, 0.0)) == DriveOutput(
        0.5, 0.3, WatchdogState.RUNNING
    )
    assert car.drive(straight_at) == DriveOutput(0.0, 0.3, WatchdogState.RUNNING)
    deadline = 10.0 + 0.5
    just_before = math.nextafter(deadline, 0.0)
    assert car.drive(just_before) == DriveOutput(0.0, 0.3, WatchdogState.RUNNING)
    assert car.drive(deadline) == DriveOutput(0.0, 0.0, WatchdogState.WATCHDOG)
    assert car.state(20.0) is WatchdogState.WATCHDOG
    car.on_frame(command(seq=1), 20.0)  # a fresh command turns again
    assert car.drive(20.05) == DriveOutput(0.5, 0.3, WatchdogState.RUNNING)


@given(
    t_s=st.floats(0.0, 1e5),
    age_s=st.floats(0.0, 2.0),
    timeout_s=st.floats(0.01, 1.0),
)
def test_the_car_drives_exactly_while_the_command_is_younger_than_the_timeout(
    t_s, age_s, timeout_s
):
    car = CarFirmware(CAR, command_timeout_s=timeout_s, turn_timeout_s=timeout_s / 5)
    car.on_frame(command(speed=0.4), t_s)
    now_s = t_s + age_s
    output = car.drive(now_s)
    if now_s < t_s + timeout_s:
        assert (output.speed_mps, output.state) == (0.4, WatchdogState.RUNNING)
        turning = now_s < t_s + timeout_s / 5
        assert output.turn_rate_rad_s == (0.5 if turning else 0.0)
    else:
        assert (output.speed_mps, output.turn_rate_rad_s) == (0.0, 0.0)
        assert output.state is WatchdogState.WATCHDOG


def test_repeated_commands_keep_the_car_running_and_a_new_one_restarts_it():
    car = CarFirmware(CAR)
    assert car.state(0.0) is WatchdogState.IDLE
    assert car.drive(0.0).speed_mps == 0.0
    for k in range(30):  # the bridge repeats the latest command every 1/30 s
        car.on_frame(command(seq=k, command_seq=7), k / 30)
        assert car.state(k / 30 + 1 / 60) is WatchdogState.RUNNING
    assert car.state(29 / 30 + 0.49) is WatchdogState.RUNNING
    assert car.state(29 / 30 + 0.5) is WatchdogState.WATCHDOG
    car.on_frame(command(seq=30, command_seq=8, speed=0.25), 2.0)
    assert car.drive(2.0) == DriveOutput(0.5, 0.25, WatchdogState.RUNNING)
    assert car.last_command_seq == 8


def test_estop_latches_until_released_and_the_car_then_waits_for_a_new_command():
    car = CarFirmware(CAR)
    car.on_frame(command(), 0.0)
    assert car.on_frame(EStopFrame(CAR, 1, engaged=True), 0.1)
    assert car.drive(0.1) == DriveOutput(0.0, 0.0, WatchdogState.ESTOPPED)
    for k in range(10):  # fresh commands do not move an e-stopped car
        car.on_frame(command(seq=2 + k, command_seq=2), 0.2 + k * 0.1)
        assert car.drive(0.2 + k * 0.1).state is WatchdogState.ESTOPPED
    assert car.commands_ignored == 10
    assert car.last_command_seq == 1
    assert car.state(60.0) is WatchdogState.ESTOPPED  # the latch does not time out
    car.on_frame(EStopFrame(CAR, 20, engaged=False), 61.0)
    assert car.drive(61.0) == DriveOutput(
        0.0, 0.0, WatchdogState.IDLE
    )  # not the command from before
    car.on_frame(command(seq=21, command_seq=3), 61.1)
    assert car.drive(61.15) == DriveOutput(0.5, 0.3, WatchdogState.RUNNING)


def test_a_release_without_an_estop_does_not_stop_a_running_car():
    car = CarFirmware(CAR)
    car.on_frame(command(), 0.0)
    car.on_frame(EStopFrame(BROADCAST_CAR_ID, 0, engaged=False), 0.1)
    assert car.state(0.2) is WatchdogState.RUNNING


def test_broadcast_estop_applies_and_other_cars_frames_do_not():
    car = CarFirmware(CAR)
    car.on_frame(command(), 0.0)
    assert not car.on_frame(EStopFrame(CAR + 1, 0, engaged=True), 0.05)
    assert not car.on_frame(CommandFrame(CAR + 1, 0, 5, 1.0, 1.0), 0.05)
    assert not car.on_frame(StatusFrame(CAR, 0, 7400, 1, 0, 0, 0), 0.05)  # uplink: not for a car
    assert car.drive(0.09) == DriveOutput(0.5, 0.3, WatchdogState.RUNNING)
    assert car.frames_received == 1
    assert car.on_frame(EStopFrame(BROADCAST_CAR_ID, 0, engaged=True), 0.3)
    assert car.state(0.3) is WatchdogState.ESTOPPED
    assert car.frames_received == 2


def test_pose_is_held():
    car = CarFirmware(CAR)
    pose = PoseFrame(CAR, 0, 0.5, -0.25, 1.0)
    car.on_frame(pose, 1.5)
    assert (car.pose, car.pose_time_s) == (pose, 1.5)
    assert car.state(1.6) is WatchdogState.IDLE  # a pose is not a command


def test_bytes_from_the_radio_with_garbage_and_other_cars():
    car = CarFirmware(CAR)
    data = (
        b"\x11\x22\x33\x00"
        + encode_frame(CommandFrame(CAR + 1, 0, 1, 2.0, 0.4))
        + encode_frame(command(seq=5, command_seq=9, turn=-0.25, speed=0.35))[:-1]
    )
    assert car.receive(data, 0.0) == []
    got = car.receive(b"\x00" + encode_frame(PoseFrame(CAR, 6, 0.1, 0.2, 0.3)), 0.01)
    assert [f.seq for f in got] == [5, 6]
    assert car.drive(0.02) == DriveOutput(-0.25, 0.35, WatchdogState.RUNNING)
    assert (car.frames_received, car.frames_bad) == (2, 1)
    assert (car.downlink[CAR].received, car.downlink[CAR].missed) == (2, 0)


def test_time_that_goes_back_or_is_not_a_number_is_refused():
    car = CarFirmware(CAR)
    car.state(5.0)
    with pytest.raises(ValueError, match=r"now_s: 4.0 s is before the time last given, 5.0 s"):
        car.drive(4.0)
    with pytest.raises(ValueError, match="now_s: expected a number"):
        car.on_frame(command(), math.nan)
    with pytest.raises(ValueError, match="now_s: expected a number"):
        car.state("6")
    assert car.state(5.0) is WatchdogState.IDLE  # the same time again is fine


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(car_id=0), "car_id: 0 is out of range 1..254"),
        (dict(car_id=255), "car_id: 255 is out of range"),
        (dict(car_id="3"), "car_id: expected an integer"),
        (dict(car_id=3, command_timeout_s=0.0), "command_timeout_s: expected a finite number > 0"),
        (dict(car_id=3, command_timeout_s=math.inf), "command_timeout_s: expected a finite"),
        (dict(car_id=3, command_timeout_s=None), "command_timeout_s: expected a number"),
        (dict(car_id=3, turn_timeout_s=-0.1), "turn_timeout_s: expected a finite number > 0"),
        (dict(car_id=3, repeat_frames=-1), "repeat_frames: expected an integer ≥ 0"),
        (dict(car_id=3, repeat_frames=1.0), "repeat_frames: expected an integer"),
    ],
)
def test_bad_configuration_is_refused(kwargs, match):
    with pytest.raises(ValueError, match=match):
        CarFirmware(**kwargs)


# ------------------------------------------------------------------------- uplink frames


def test_sensor_frames_number_samples_and_frames():
    car = CarFirmware(CAR, repeat_frames=0)
    batches = [[500, 501], [502, 503], [504], [], [505, 506]]
    made = [car.sensor_frame(batch) for batch in batches]
    assert made[3] is None
    sent = [f for f in made if f is not None]
    assert [f.seq for f in sent] == [0, 1, 2, 3]
    assert [f.sample_counter for f in sent] == [0, 2, 4, 5]
    assert [f.samples_adc for f in sent] == [(500, 501), (502, 503), (504,), (505, 506)]


def test_sensor_frames_repeat_the_samples_of_the_two_frames_before():
    car = CarFirmware(CAR)
    batches = [[500, 501], [502, 503], [504], [], [505, 506]]
    sent = [f for f in map(car.sensor_frame, batches) if f is not None]
    assert [f.sample_counter for f in sent] == [0, 0, 0, 2]
    assert [f.samples_adc for f in sent] == [
        (500, 501),
        (500, 501, 502, 503),
        (500, 501, 502, 503, 504),
        (502, 503, 504, 505, 506),
    ]
    # the bridge's count: every sample once, none missed, whichever frames are lost
    for lost in ((), (1,), (2,), (1, 2)):
        stats = LinkMonitor(Direction.UPLINK)
        for i, frame in enumerate(sent):
            if i not in lost:
                stats.observe(frame)
        assert (stats[CAR].samples_received, stats[CAR].samples_missed) == (7, 0), lost
        assert stats[CAR].missed == len(lost)


def test_more_samples_than_fit_drop_the_oldest_and_show_as_a_gap():
    car = CarFirmware(CAR)
    first = car.sensor_frame(range(20))
    second = car.sensor_frame([7])
    assert first.sample_counter == 4 and first.samples_adc == tuple(range(4, 20))
    # 16 fit: the oldest repeat makes way for the new sample
    assert second.sample_counter == 5 and second.samples_adc == (*range(5, 20), 7)
    stats = LinkMonitor(Direction.UPLINK)
    stats.observe(SensorFrame(CAR, 2**16 - 1, 0, (1,)))  # the frame before: sample 0
    stats.observe(first)
    assert stats[CAR].samples_missed == 3
    stats.observe(second)
    assert (stats[CAR].samples_received, stats[CAR].samples_missed) == (18, 3)


def test_bad_samples_are_refused_and_change_nothing():
    car = CarFirmware(CAR)
    with pytest.raises(ValueError, match=r"samples_adc\[1\]: 1024 is out of range 0..1023"):
        car.sensor_frame([1, 1024])
    assert car.sensor_frame([1]) == SensorFrame(CAR, 0, 0, (1,))


def test_status_frame_reports_the_watchdog_state_and_counters():
    car = CarFirmware(CAR)
    assert car.status_frame(0.0, battery_mv=7400) == StatusFrame(
        CAR, 0, 7400, WatchdogState.IDLE, 0, 0, 0
    )
    car.receive(encode_frame(command(seq=0, command_seq=41)) + b"\x07\x00", 1.0)
    status = car.status_frame(1.2, battery_mv=7350)
    assert status == StatusFrame(CAR, 1, 7350, WatchdogState.RUNNING, 1, 1, 41)
    assert car.status_frame(1.5, 7300).watchdog_state is WatchdogState.WATCHDOG
    car.on_frame(EStopFrame(CAR, 1, engaged=True), 1.6)
    assert car.status_frame(1.6, 7300).watchdog_state is WatchdogState.ESTOPPED
    with pytest.raises(ValueError, match="StatusFrame.battery_mv: 70000 is out of range"):
        car.status_frame(1.7, 70_000)


def test_status_counters_wrap_at_16_bits():
    car = CarFirmware(CAR)
    car.frames_received = 2**16 + 5
    assert car.status_frame(0.0, 7400).frames_received == 5


def test_bridge_and_car_talk_through_the_wire():
    # The bridge's side encodes, the car's side decodes and answers, the bridge reads it back.
    car, bridge = CarFirmware(CAR), FrameReader()
    car.receive(encode_frame(command(seq=0, command_seq=12, turn=1.25, speed=0.3)), 0.0)
    uplink = encode_frame(car.sensor_frame([300, 310])) + encode_frame(car.status_frame(0.05, 7400))
    sensor, status = bridge.feed(uplink)
    assert sensor.samples_adc == (300, 310)
    assert status.last_command_seq == 12 and status.watchdog_state is WatchdogState.RUNNING
    assert car.drive(0.05).turn_rate_rad_s == 1.25
