"""The fleet under a flood of invalid payloads: how fast each part rejects and sheds them.

`flood_run` starts a convoy run (`tidemark run convoy3.toml`, separate processes, the convoy
on), waits until the world's clock reaches `flood_at_s`, publishes `per_key` invalid payloads
(`tidemark.flood.junk_payloads`) on each of car 1's subscribed keys — ``sensor`` (its agent),
``cmd`` and ``telemetry`` (the world), ``peer`` (every agent); with `topics` also the
station's keys and the fleet's shared ones (`OTHER_READERS`); with `lies` valid payloads that
lie instead (`tidemark.flood.lying_payloads`) — and waits for the run to end.
The test (tests/test_flood.py) checks the outcome; this benchmark reports, per part, the rate
at which it rejected (or shed) the flood: the payloads it counted over the wall time between
its first and its last (each part's report has both times), and how long after the flooder's
last put it counted its last. The flooder is a process of its own
(`benchmarks/flooder_process.py`; on the wall clock at nice 19, a sender on another machine,
whose own CPU is not the fleet's). It publishes with congestion control BLOCK, so its puts
wait when the router's queue to a receiver is full: the flood's own rate is the rate the fleet
absorbed. Also the flooded run's deadline misses. Then the same flood on realtime runs (once
on every key, once on all but car 1's samples): deadline-miss rate, lost events, and how long
after the flood every car is back over the tape for good. Median of several runs.
"""

from __future__ import annotations

import json
import math
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import msgpack
import numpy as np

from benchmarks.common import Row, StealMeter, table
from deploy.secure_dir import init_folder
from scenario.model import load_scenario
from schemas import (
    BoundaryEstimate,
    CameraFrame,
    Command,
    CrossingEvent,
    EStop,
    PeerState,
    SensorSamples,
    Telemetry,
    TelemetrySample,
    TruthPoses,
    keys,
)
from sim_world.build import build_surface
from tidemark.flood import junk_payloads, lying_payloads
from tidemark.loopback import free_loopback_port

REPO = Path(__file__).resolve().parents[1]
CONVOY3 = REPO / "deploy" / "scenarios" / "convoy3.toml"
FLEET = "flood"
FLOODED_CAR = 1
PER_KEY = 10_000
REALTIME_S = 24.0
RUN_TIMEOUT_S = 120.0

READERS = {
    keys.SENSOR: {"agent-1": "sensor"},
    keys.CMD: {"world": "cmd"},
    keys.TELEMETRY: {"world": "telemetry"},
    keys.PEER: {"agent-1": "peer", "agent-2": "peer", "agent-3": "peer"},
}
"""Per flooded topic of car 1: which part reads it, under which kind of its bus."""
AGENTS = ("agent-1", "agent-2", "agent-3")
OTHER_READERS = {
    keys.CROSSING: {"station": "crossing"},
    "poses": {"station": "truth"},
    "frame": dict.fromkeys(AGENTS, "camera"),
    "estop": {"world": "estop", **dict.fromkeys(AGENTS, "estop")},
    "estimate": {"world": "estimate", **dict.fromkeys(AGENTS, "estimate")},
}
"""The station's key of car 1 and the fleet's shared keys (each named by its key's last
part): who reads them (convoy3 as `flood_run` starts it: no recording, the estimate used)."""
ALL_READERS = {**READERS, **OTHER_READERS}
CAR_TOPICS = (*READERS, keys.CROSSING)
"""The keys of a car (`KEY_OF`, with the car's id)."""


def readers_of(topic: str, car: int) -> dict[str, str]:
    """Who reads car `car`'s key `topic` (one of `CAR_TOPICS`), under which kind of its bus:
    as `ALL_READERS` says for car 1, with the sensor samples read by the car's own agent."""
    if topic == keys.SENSOR:
        return {f"agent-{car}": "sensor"}
    return ALL_READERS[topic]


NOT_SENSOR = (keys.CMD, keys.TELEMETRY, keys.PEER)
KEY_OF = {
    keys.SENSOR: keys.car_sensor,
    keys.CMD: keys.car_cmd,
    keys.TELEMETRY: keys.car_telemetry,
    keys.PEER: keys.car_peer,
    keys.CROSSING: keys.car_crossing,
    "poses": lambda fleet, _car: keys.truth_poses(fleet),
    "frame": lambda fleet, _car: keys.camera_frame(fleet),
    "estop": lambda fleet, _car: keys.estop(fleet),
    "estimate": lambda fleet, _car: keys.boundary_estimate(fleet),
}


def _examples(car_id: int) -> dict[str, object]:
    """A valid message of each flooded topic (the junk is made from these)."""
    row = TelemetrySample(
        sim_time_s=0.1,
        z_raw=500,
        z_filt=500.0,
        u_cusum=0.0,
        l_cusum=0.0,
        side=1,
        crossed=False,
        mode="tracking",
        turn_rate_cmd_rad_s=0.0,
        speed_cmd_mps=0.3,
    )
    common = {"sim_time_s": 1.0, "seq": 0}
    return {
        keys.CROSSING: CrossingEvent(**common, car_id=car_id, side=-1, crossing_time_s=0.9),
        "poses": TruthPoses(**common, cars=[]),
        "frame": CameraFrame(**common, frame_index=30, capture_time_s=0.97, poses=[]),
        "estop": EStop(**common, source="flood", reason="flood", engaged=True),
        "estimate": BoundaryEstimate(
            **common,
            index=2,
            closed=False,
            x_m=[0.0, 0.1],
            y_m=[0.0, 0.0],
            band_m=[0.01, 0.01],
            covered=[True, True],
            crossings_used=6,
            side_offset_m=0.0,
        ),
        keys.SENSOR: SensorSamples(
            sim_time_s=1.0, seq=0, car_id=car_id, sample_period_s=0.02, samples=[500]
        ),
        keys.CMD: Command(
            sim_time_s=1.0, seq=0, car_id=car_id, turn_rate_rad_s=0.0, speed_mps=0.3, for_tick=1
        ),
        keys.TELEMETRY: Telemetry(
            sim_time_s=0.1,
            seq=0,
            car_id=car_id,
            samples=[row],
            messages_received=0,
            messages_invalid=0,
            messages_dropped=0,
            deadline_misses=0,
            samples_rejected=0,
            crossings_detected=0,
            lost_events=0,
            recoveries=0,
        ),
        keys.PEER: PeerState(
            sim_time_s=1.0,
            seq=0,
            car_id=car_id,
            measured_at_s=0.9,
            x_m=0.5,
            y_m=0.1,
            heading_rad=1.0,
            speed_mps=0.3,
            progress_m=0.2,
            role="follower",
            mode="tracking",
        ),
    }


def flood_run(
    out_dir: Path,
    *,
    per_key: int = PER_KEY,
    flood_at_s: float = 8.0,
    duration_s: float = 24.0,
    seed: int = 3,
    clock: str = "lockstep",
    extra_args: tuple[str, ...] = (),
    topics: tuple[str, ...] = tuple(READERS),
    lies: bool = False,
    secure: Path | None = None,
    flooder: str = "car-2",
    flood_until_s: float | None = None,
    flooded_cars: tuple[int, ...] = (FLOODED_CAR,),
) -> dict:
    """One convoy run with a flood (module docstring). Returns the run's exit code and output,
    metrics.json, manifest.json, the payloads sent per flooded key, the world's sim time when
    the flood started and ended, and its wall duration. With `secure` (a `tidemark secure init`
    folder for fleet `FLEET`) the fleet runs secured and the flood comes from a session with
    the identity `flooder`; with `flood_until_s` the payloads are sent over again until the
    world's sim time reaches it."""
    port = free_loopback_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    out_dir.mkdir(parents=True, exist_ok=True)
    log_path = out_dir / "run.log"
    command = [
        *(sys.executable, "-m", "deploy.cli", "run", str(CONVOY3)),
        *("--duration", str(duration_s), "--seed", str(seed), "--clock", clock),
        *("--zenoh-port", str(port), "--fleet", FLEET, "--out", str(out_dir), "--no-record"),
        *extra_args,
        *(("--secure", str(secure)) if secure is not None else ()),
    ]
    payloads = {}
    for car in flooded_cars:
        examples = _examples(car)
        for i, topic in enumerate(ALL_READERS):
            key = KEY_OF[topic](FLEET, car)
            if topic in topics and key not in payloads:
                example, key_seed = examples[topic], seed + i + 100 * (car - FLOODED_CAR)
                payloads[key] = (
                    lying_payloads(example, per_key, key_seed, other_car=car + 1)
                    if lies
                    else junk_payloads(example, per_key, key_seed)
                )
    spec = {
        "endpoint": endpoint,
        "fleet": FLEET,
        "payloads": str(out_dir / "flood-payloads.msgpack"),
        "flood_at_s": flood_at_s,
        "flood_until_s": flood_until_s,
        "timeout_s": RUN_TIMEOUT_S,
        "secure": None if secure is None else str(secure),
        "identity": flooder,
        "nice": clock == "realtime",
    }
    Path(spec["payloads"]).write_bytes(msgpack.packb(payloads))
    spec_path = out_dir / "flood-spec.json"
    spec_path.write_text(json.dumps(spec))
    flood_command = [sys.executable, "-m", "benchmarks.flooder_process", str(spec_path)]
    with open(log_path, "w") as log:
        proc = subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT)
        flood = subprocess.Popen(
            flood_command, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, cwd=REPO
        )
        watchdog = threading.Timer(2 * RUN_TIMEOUT_S, flood.kill)
        watchdog.start()
        try:
            # The flooder keeps its session open until the run has ended: what it closed would
            # take its queued puts with it.
            line = flood.stdout.readline()
            if not line:
                raise RuntimeError(f"the flooder failed ({flood.wait(timeout=10)})")
            code = proc.wait(timeout=RUN_TIMEOUT_S)
            flood.stdin.close()
            flood.wait(timeout=30)
        finally:
            watchdog.cancel()
            for child in (flood, proc):
                if child.poll() is None:
                    child.kill()
                    child.wait()
    result = json.loads(line)
    return {
        "exit_code": code,
        "output": log_path.read_text(),
        "metrics": json.loads((out_dir / "metrics.json").read_text()),
        "manifest": json.loads((out_dir / "manifest.json").read_text()),
        **result,
    }


def counted(run: dict) -> dict[str, int]:
    """Per reading part, the flood's payloads it counted (invalid + shed, over the kinds it
    reads car 1's flooded keys under)."""
    out: dict[str, int] = {}
    flooded = {key.rsplit("/", 1)[-1] for key in run["sent"]}
    for topic, readers in ALL_READERS.items():
        if topic not in flooded:
            continue
        for part, kind in readers.items():
            health = run["metrics"]["processes"][part]
            got = health["invalid_by_kind"].get(kind, 0) + health["shed_by_kind"].get(kind, 0)
            out[part] = out.get(part, 0) + got
    return out


def rejection_rates(run: dict) -> dict[str, tuple[float, float]]:
    """Per reading part: (payloads rejected or shed per second while it rejected them, seconds
    from the flooder's last put to the part's last rejection)."""
    out = {}
    for part, n in counted(run).items():
        health = run["metrics"]["processes"][part]
        first, last = health["first_rejected_unix_s"], health["last_rejected_unix_s"]
        rate = n / (last - first) if last > first else float("nan")
        out[part] = (rate, last - run["flood_ended_unix_s"])
    return out


def back_on_tape_s(run: dict, out_dir: Path, seed: int, duration_s: float) -> float:
    """Sim seconds from the flooder's last put until every car is over the tape to the end of
    the run (inf: some car never is)."""
    scenario = load_scenario(CONVOY3, seed=seed, duration_s=duration_s)
    surface = build_surface(scenario)
    table = np.genfromtxt(out_dir / "trajectory.csv", delimiter=",", names=True)
    last_off_s = -math.inf
    for car in sorted({int(c) for c in table["car"]}):
        rows = table[table["car"] == car]
        signed, _ = surface.locate(np.stack([rows["x"], rows["y"]], axis=-1))
        off = rows["t"][~surface.on_tape(signed)]
        if off.size:
            last_off_s = max(last_off_s, float(off.max()))
    if last_off_s >= duration_s - 2.0 / scenario.sensor.rate_hz:
        return math.inf
    return max(0.0, last_off_s - run["flood_ended_s"])


def realtime_run(
    seed: int, topics: tuple[str, ...], secured: bool = False, flooded_car: int = FLOODED_CAR
) -> dict:
    """A realtime flooded run: its deadline-miss rate, lost events and `back_on_tape_s`.
    `secured`: the fleet runs with `tidemark secure init`'s identities and the flood comes
    from a session with car 2's (docs/security.md)."""
    with tempfile.TemporaryDirectory() as folder:
        secure = None
        if secured:
            secure = Path(folder) / "secure"
            init_folder(secure, FLEET, [1, 2, 3])
        run = flood_run(
            Path(folder) / "run",
            clock="realtime",
            seed=seed,
            topics=topics,
            secure=secure,
            flooded_cars=(flooded_car,),
        )
        if run["exit_code"] != 0:
            raise RuntimeError(f"the flooded run failed:\n{run['output'][-2000:]}")
        back_s = back_on_tape_s(run, Path(folder) / "run", seed, REALTIME_S)
    fleet = run["metrics"]["fleet"]
    return {"misses": fleet["deadline_miss_rate"], "lost": fleet["lost_events"], "back_s": back_s}


def main(repeats: int) -> list[Row]:
    repeats = max(1, min(repeats, 3))  # each repeat is a whole fleet of processes
    rates: dict[str, list[float]] = {}
    lags: dict[str, list[float]] = {}
    absorbed, misses = [], []
    for r in range(repeats):
        meter = StealMeter()
        with tempfile.TemporaryDirectory() as folder:
            run = flood_run(Path(folder), seed=3 + r)
        steal = meter.percent()
        if run["exit_code"] != 0:
            raise RuntimeError(f"the flooded run failed:\n{run['output'][-2000:]}")
        absorbed.append(sum(run["sent"].values()) / run["flood_wall_s"])
        misses.append(run["metrics"]["fleet"]["deadline_misses"])
        for part, (rate, lag) in rejection_rates(run).items():
            rates.setdefault(part, []).append(rate)
            lags.setdefault(part, []).append(lag)
        print(
            f"  run {r + 1}: {sum(run['sent'].values())} payloads in {run['flood_wall_s']:.2f} s, "
            f"counted {counted(run)}, {misses[-1]} deadline misses, host steal {steal:.1f} %",
            flush=True,
        )
    rows = [
        Row("flood absorbed by the fleet", statistics.median(absorbed), "msg/s", digits=0),
        Row("deadline misses of the flooded run", statistics.median(misses), "ticks", digits=0),
    ]
    for part in sorted(rates):
        rows += [
            Row(f"{part}: rejected or shed", statistics.median(rates[part]), "msg/s", digits=0),
            Row(f"{part}: last one after the flood", statistics.median(lags[part]), "s", digits=2),
        ]
    print(
        table(
            f"flood of {PER_KEY} invalid payloads per key on car 1's keys, convoy3 lockstep "
            f"(median of {repeats})",
            rows,
        )
    )
    realtime_rows = []
    cases = (
        ("every key", tuple(READERS), False, FLOODED_CAR),
        ("all but its samples", NOT_SENSOR, False, FLOODED_CAR),
        ("secured, every key, by car 2", tuple(READERS), True, FLOODED_CAR),
        ("secured, car 2 on its own peer key", (keys.PEER,), True, 2),
    )
    for name, topics, secured, car in cases:
        runs = [realtime_run(3 + r, topics, secured, car) for r in range(repeats)]
        for r in runs:
            print(f"  realtime, {name}: {r}", flush=True)
        realtime_rows += [
            Row(
                f"realtime, {name}: deadline-miss rate",
                100 * statistics.median(r["misses"] for r in runs),
                "%",
                digits=2,
            ),
            Row(
                f"realtime, {name}: lost events",
                statistics.median(r["lost"] for r in runs),
                "events",
                digits=0,
            ),
            Row(
                f"realtime, {name}: all cars on the tape after",
                statistics.median(r["back_s"] for r in runs),
                "s",
                floor=2.0,
                higher_is_better=False,
                digits=2,
            ),
        ]
    print(
        table(
            f"the same flood on a realtime convoy3 run of {REALTIME_S:g} s (median of {repeats})",
            realtime_rows,
        )
    )
    return rows + realtime_rows


if __name__ == "__main__":
    start = time.perf_counter()
    main(1)
    print(f"{time.perf_counter() - start:.1f} s")
