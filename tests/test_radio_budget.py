"""The radio link budget (radio_bridge.budget) and docs/radio.md, whose tables and examples it
must match."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from radio_bridge import (
    CommandFrame,
    FrameType,
    SensorFrame,
    budget_table,
    encode_frame,
    frame_size_table,
    link_budget,
    pack_frame,
    wire_frame_size,
)

DOC = (Path(__file__).resolve().parents[1] / "docs" / "radio.md").read_text(encoding="utf-8")


def test_default_budget_by_hand():
    budget = link_budget()  # 115200 8N1, 3 cars, 50 Hz samples in 30 Hz frames, POSE on
    assert budget.capacity_bytes_per_s == 11520
    # each frame: its own 1⅔ new samples and the two frames' before: the last 5 samples
    assert budget.repeat_frames == 2 and budget.samples_per_frame == 5
    assert wire_frame_size(FrameType.SENSOR, 5) == 21
    assert budget.uplink_per_car_bytes_per_s == 30 * 21 + 18 == 648
    assert budget.downlink_per_car_bytes_per_s == 30 * 15 + 30 * 15
    assert budget.downlink_fleet_bytes_per_s == 5 * 10
    assert budget.downlink_bytes_per_s == pytest.approx(3 * 900 + 50)
    assert budget.full_duplex_load == pytest.approx(2750 / 11520)
    assert budget.half_duplex_load == pytest.approx((3 * 648 + 2750) / 11520)
    assert budget.max_cars_full_duplex == math.floor((0.8 * 11520 - 50) / 900) == 10
    assert budget.max_cars_half_duplex == math.floor((0.8 * 11520 - 50) / 1548) == 5
    plain = link_budget(repeat_frames=0)  # no repeats: 1⅔ samples, 2 frames of 17 B, 1 of 16
    assert plain.samples_per_frame == pytest.approx(5 / 3)
    assert plain.uplink_per_car_bytes_per_s == pytest.approx(30 * (16 / 3 + 2 * 17 / 3) + 18)


@given(
    baud=st.sampled_from([9600, 19200, 38400, 57600, 115200, 230400]),
    sample_rate_hz=st.floats(1.0, 400.0),
    pose_rate_hz=st.sampled_from([0.0, 10.0, 30.0]),
    max_load=st.floats(0.1, 1.0),
)
def test_the_cars_that_fit_fit_and_one_more_does_not(baud, sample_rate_hz, pose_rate_hz, max_load):
    def budget(n):
        return link_budget(
            baud, n, sample_rate_hz=sample_rate_hz, pose_rate_hz=pose_rate_hz, max_load=max_load
        )

    fit = budget(1)
    full, half = fit.max_cars_full_duplex, fit.max_cars_half_duplex
    assert half <= full
    assert budget(full).full_duplex_load <= max_load + 1e-12
    assert budget(full + 1).full_duplex_load > max_load - 1e-12
    assert budget(half).half_duplex_load <= max_load + 1e-12
    assert budget(half + 1).half_duplex_load > max_load - 1e-12


def test_sensor_frames_carry_the_samples_of_their_slot():
    # At or below the frame rate every sample goes in a frame of its own; above it, slots
    # carry ⌊r⌋ or ⌈r⌉ samples in the right mix.
    slow = link_budget(sample_rate_hz=20.0, status_rate_hz=0.0, repeat_frames=0)
    assert slow.uplink_per_car_bytes_per_s == 20 * wire_frame_size(FrameType.SENSOR, 1)
    even = link_budget(sample_rate_hz=60.0, status_rate_hz=0.0, repeat_frames=0)
    assert even.uplink_per_car_bytes_per_s == 30 * wire_frame_size(FrameType.SENSOR, 2)
    assert even.samples_per_frame == 2
    # with repeats a frame carries the new samples of the slots before it too, up to 16
    slow = link_budget(sample_rate_hz=20.0, status_rate_hz=0.0, repeat_frames=2)
    assert slow.uplink_per_car_bytes_per_s == 20 * wire_frame_size(FrameType.SENSOR, 3)
    even = link_budget(sample_rate_hz=60.0, status_rate_hz=0.0, repeat_frames=2)
    assert even.samples_per_frame == 6
    fast = link_budget(sample_rate_hz=300.0, status_rate_hz=0.0, repeat_frames=2)
    assert fast.samples_per_frame == 16
    with pytest.raises(ValueError, match="more than 16"):
        link_budget(sample_rate_hz=30.0 * 16.5)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(baud=0), "baud and bits_per_byte must be > 0"),
        (dict(baud=115200.0), "baud: expected an integer"),
        (dict(n_cars=-1), "n_cars and repeat_frames ≥ 0"),
        (dict(repeat_frames=-1), "n_cars and repeat_frames ≥ 0"),
        (dict(frame_rate_hz=0.0), "frame_rate_hz: expected a number > 0"),
        (dict(pose_rate_hz=-1.0), "pose_rate_hz: expected a number ≥ 0"),
        (dict(status_rate_hz=math.nan), "status_rate_hz: expected a finite number"),
        (dict(max_load=1.5), r"max_load: expected a share of capacity in \(0, 1\]"),
    ],
)
def test_bad_budget_inputs_are_refused(kwargs, match):
    with pytest.raises(ValueError, match=match):
        link_budget(**kwargs)


def test_the_doc_tables_are_the_code_s():
    assert frame_size_table() in DOC
    assert budget_table() in DOC


def spaced(data: bytes) -> str:
    return " ".join(f"{byte:02x}" for byte in data)


@pytest.mark.parametrize(
    "frame",
    [CommandFrame(2, 7, 3, 0.4, 0.3), SensorFrame(1, 65535, 4096, (1023, 1, 682))],
)
def test_the_doc_examples_are_the_code_s(frame):
    assert f"frame:   {spaced(pack_frame(frame))}\n" in DOC
    assert f"on wire: {spaced(encode_frame(frame))}\n" in DOC
    assert repr(frame) in DOC


def test_doc_states_the_sizes_used_in_its_arithmetic():
    for text in ("⅓ × 16 B + ⅔ × 17 B", "STATUS 1/s × 18 B", "30/s × 15 B", "5/s × 10 B"):
        assert text in DOC
    assert wire_frame_size(FrameType.STATUS) == 18
    assert wire_frame_size(FrameType.ESTOP) == 10
