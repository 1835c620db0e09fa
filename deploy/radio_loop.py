"""A radio run on a virtual clock: every part's core, bytes between them, no I/O.

emulator → bytes → `FrameReader` → `Uplink` → `AgentCore` → `Downlink` → bytes → emulator,
in one process, time passed from one event to the next (the emulator's next step or slot, the
downlink's next repeat). The agents are told of missed samples as the agent process tells
them (`vehicle_agent.process`): the car drove on for up to its command timeout, turning for
its turn timeout, then stood, and the first batch after such a gap was read standing. Used by
the tests of the radio's cores (tests/test_bridge_core.py) and by `python -m benchmarks
outage`.
"""

from __future__ import annotations

import numpy as np

from base_station.build import build_camera_model
from radio_bridge import FrameReader, encode_frame
from radio_bridge.downlink import Downlink
from radio_bridge.emulator import CarEmulator
from radio_bridge.uplink import Uplink
from scenario.agent_build import build_agent
from scenario.model import Scenario
from sim_world.build import build_world, n_steps
from vehicle_agent.agent import AgentCore


class Noise:
    """Flips each byte with probability `rate` (to a different value), counting them."""

    def __init__(self, rate: float, seed: int):
        self.rate = rate
        self.rng = np.random.default_rng(seed)
        self.flipped = 0

    def __call__(self, data: bytes) -> bytes:
        if not self.rate or not data:
            return data
        out = np.frombuffer(data, np.uint8).copy()
        hit = self.rng.random(len(out)) < self.rate
        out[hit] ^= self.rng.integers(1, 256, int(hit.sum()), dtype=np.uint8)
        self.flipped += int(hit.sum())
        return out.tobytes()


def run(
    sc: Scenario,
    byte_error_rate: float = 0.0,
    coast: bool = True,
    outage_s: tuple[float, float] | None = None,
) -> dict:
    """Run ``sc`` over the radio on a virtual clock. With ``byte_error_rate`` each byte is
    changed with that probability both ways; without ``coast`` the agents are not told of
    missed samples; with ``outage_s`` = (from, to) on the run's clock no byte gets through
    either way meanwhile. Returns the cars' signed distances from the edge per step
    (``signed_m``, ``on_tape``), their RMS and lost events, each agent's detected crossings
    (``crossings_t_s``, by car id), the firmware state changes, and the parts (reader, uplink,
    emulator, noise) for their counters."""
    world = build_world(sc)
    emu = CarEmulator(world)
    ids = emu.car_ids
    params = build_agent(sc)
    agents = {c: AgentCore(params, 1) for c in ids}
    crossings: dict[int, list[float]] = {c: [] for c in ids}
    camera = build_camera_model(sc, ids)
    reader = FrameReader()
    up = Uplink(ids, world.dt_s)
    down = Downlink(ids)
    noise_up, noise_down = Noise(byte_error_rate, 1), Noise(byte_error_rate, 2)
    coast_samples = round(sc.car.cmd_timeout_s * sc.sensor.rate_hz)
    turn_samples = round(sc.car.turn_timeout_s * sc.sensor.rate_hz)
    first = emu.reset()
    xy = [np.stack([first.state.x_m, first.state.y_m], -1)]
    run_steps = n_steps(sc)
    seq = {c: 0 for c in ids}
    now_s = 0.0
    changes = []
    while len(xy) < run_steps:
        previous_s, now_s = now_s, max(now_s, min(emu.next_event_s(), down.next_due_s()))
        assert now_s > previous_s or emu.origin_s is None, f"the loop stalled at {now_s} s"
        data, steps = emu.advance(now_s)
        changes += emu.take_changes()
        run_s = now_s - emu.origin_s if emu.origin_s is not None else -1.0
        dark = outage_s is not None and outage_s[0] <= run_s < outage_s[1]
        if dark:
            data = b""
        for step in steps:
            s = step.state
            xy.append(np.stack([s.x_m, s.y_m], -1))
            for frame in camera.due(step.observation.t_s):
                for i, c in enumerate(ids):
                    agents[c].on_camera(
                        frame.capture_t_s, frame.x_m[i : i + 1], frame.y_m[i : i + 1],
                        frame.heading_rad[i : i + 1],
                    )  # fmt: skip
            camera.capture(step.observation.t_s, s.x_m, s.y_m, s.heading_rad)
        for frame in reader.feed(noise_up(data)):
            batch = up.on_frame(frame, now_s)
            if batch is None:
                continue
            n = len(batch.samples_adc)
            if batch.samples_skipped and coast:  # as the agent process does
                first_t_s = batch.last_sample_t_s - (n - 1) * batch.sample_period_s
                driven = min(batch.samples_skipped, coast_samples)
                stood_s = (batch.samples_skipped - driven) * batch.sample_period_s
                agents[batch.car_id].on_missed(
                    first_t_s - batch.sample_period_s,
                    [driven],
                    stood_s,
                    [min(driven, turn_samples)],
                    n if stood_s > 0 else 0,
                )
            for j, z in enumerate(batch.samples_adc):
                t_s = batch.last_sample_t_s - (n - 1 - j) * batch.sample_period_s
                out = agents[batch.car_id].on_sample(t_s, np.array([float(z)]))
                if out.crossed[0]:
                    crossings[batch.car_id].append(t_s)
            down.on_command(
                batch.car_id,
                seq[batch.car_id],
                float(out.turn_rate_cmd[0]),
                float(out.speed_cmd[0]),
                batch.last_sample_t_s,
                now_s,
            )
            seq[batch.car_id] += 1
        downlink = b"".join(encode_frame(f) for f in down.due(now_s))
        if not dark:
            emu.receive(noise_down(downlink), now_s)
    positions = np.array(xy[:run_steps])
    signed, _ = world.surface.locate(positions)
    return {
        "changes": changes,
        "crossings_t_s": crossings,
        "dt_s": world.dt_s,
        "on_tape": world.surface.on_tape(signed),
        "signed_m": signed,
        "rms_cross_track_m": np.sqrt(np.mean(signed**2, axis=0)),
        "lost_events": [int(a.counters.lost_events[0]) for a in agents.values()],
        "reader": reader,
        "uplink": up,
        "emulator": emu,
        "noise": (noise_up, noise_down),
    }
