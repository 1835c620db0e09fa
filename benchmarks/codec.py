"""The wire codec: encode + decode of one message of each type (`schemas.codec`).

Each type's figure is the median over repeats of the mean over 2,000 round trips of a typical
message: the sizes a run sends (one sample per `SensorSamples` and 25 per `Telemetry` in
lockstep, three cars in a frame).
"""

from __future__ import annotations

import time

from benchmarks.common import Row, median_of, table
from schemas import (
    CameraFrame,
    CarPose,
    CarTruth,
    ClockTick,
    Command,
    CrossingEvent,
    EStop,
    Message,
    PeerState,
    SensorSamples,
    Telemetry,
    TelemetrySample,
    TruthPoses,
    decode,
    encode,
)

ROUND_TRIPS = 2000


def typical_messages() -> list[Message]:
    common = {"sim_time_s": 12.34, "seq": 617}
    row = {
        "z_raw": 512,
        "z_filt": 498.2,
        "u_cusum": 12.0,
        "l_cusum": -3.5,
        "side": 1,
        "crossed": False,
        "mode": "tracking",
        "turn_rate_cmd_rad_s": -1.2,
        "speed_cmd_mps": 0.3,
    }
    counters = dict.fromkeys(
        (
            "messages_received",
            "messages_invalid",
            "messages_dropped",
            "deadline_misses",
            "samples_rejected",
            "crossings_detected",
            "lost_events",
            "recoveries",
        ),
        3,
    )
    poses = [CarPose(car_id=c, x_m=0.1 * c, y_m=0.2, heading_rad=1.0) for c in (1, 2, 3)]
    truths = [
        CarTruth(car_id=c, x_m=0.1 * c, y_m=0.2, heading_rad=1.0, speed_mps=0.3) for c in (1, 2, 3)
    ]
    return [
        SensorSamples(
            **common, car_id=2, sample_period_s=0.02, samples=[512], tick=617, camera_frames=370
        ),
        Command(**common, car_id=2, turn_rate_rad_s=-1.2, speed_mps=0.3, for_tick=617),
        PeerState(
            **common,
            car_id=2,
            x_m=0.5,
            y_m=0.3,
            heading_rad=2.0,
            speed_mps=0.3,
            progress_m=3.2,
            role="follower",
            mode="tracking",
        ),
        Telemetry(
            **common,
            car_id=2,
            **counters,
            samples=[TelemetrySample(sim_time_s=12.0 + 0.02 * k, **row) for k in range(25)],
        ),
        CrossingEvent(**common, car_id=2, side=-1, crossing_time_s=12.2, x_m=0.5, y_m=0.3),
        CameraFrame(**common, frame_index=370, capture_time_s=12.3, poses=poses),
        TruthPoses(**common, cars=truths),
        ClockTick(**common, tick=617, dt_s=0.02),
        EStop(**common, source="operator", reason="bench", engaged=True),
    ]


def round_trip_us(msg: Message) -> float:
    kind = type(msg)
    start = time.perf_counter()
    for _ in range(ROUND_TRIPS):
        decode(encode(msg), kind)
    return (time.perf_counter() - start) / ROUND_TRIPS * 1e6


def main(repeats: int) -> list[Row]:
    rows = [
        Row(
            f"{type(m).__name__} encode + decode",
            median_of(lambda m=m: round_trip_us(m), repeats),
            "us",
            digits=1,
            higher_is_better=False,
        )
        for m in typical_messages()
    ]
    print(table(f"codec (median of {repeats}, {ROUND_TRIPS} round trips each)", rows))
    return rows
