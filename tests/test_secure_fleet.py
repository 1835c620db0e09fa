"""A secured fleet as processes (issue 19): it runs as it does unsecured, and an outsider holding
car 2's identity delivers nothing of car 1's or the operator's.

The outsider publishes lies that would show if any got through (`tidemark.flood.lying_payloads`:
commands, samples, telemetry and peer states of car 1 in car 2's name, stamped far ahead or
numbered near 2⁵³, and engaged e-stops) through 10 s of a lockstep convoy3 run.
No part counts one of them (invalid, refused or shed), and the cars' trajectories are those of
the same run unsecured and without the outsider, byte for byte.
"""

from __future__ import annotations

import subprocess
import sys

import pytest

from benchmarks.bus_flood import CONVOY3, FLEET, flood_run
from schemas import keys
from tests.test_flood import FLOOD_AT_S

FLOOD_S = 10.0
DURATION_S = FLOOD_AT_S + FLOOD_S + 2.0
PER_KEY = 2_000
SEED = 3


@pytest.mark.process
def test_an_outsider_with_car_2s_identity_delivers_nothing_and_the_run_is_unchanged(tmp_path):
    folder = tmp_path / "secure"
    made = subprocess.run(
        [sys.executable, "-m", "deploy.cli", "secure", "init", str(folder), str(CONVOY3)]
        + ["--fleet", FLEET],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert made.returncode == 0, made.stderr
    secured = flood_run(
        tmp_path / "secured",
        per_key=PER_KEY,
        flood_at_s=FLOOD_AT_S,
        duration_s=DURATION_S,
        seed=SEED,
        topics=(keys.SENSOR, keys.CMD, keys.TELEMETRY, keys.PEER, "estop"),
        lies=True,
        secure=folder,
        flooder="car-2",
        flood_until_s=FLOOD_AT_S + FLOOD_S,
    )
    assert secured["exit_code"] == 0, secured["output"][-3000:]
    assert secured["manifest"]["outcome"] == "finished"
    assert secured["manifest"]["secured_by"] == str(folder)
    assert secured["flood_started_s"] <= FLOOD_AT_S + 0.5
    assert secured["flood_ended_s"] >= FLOOD_AT_S + FLOOD_S
    assert min(secured["sent"].values()) >= PER_KEY
    for part, health in secured["metrics"]["processes"].items():
        for counter in ("messages_invalid", "messages_dropped", "messages_shed"):
            assert health[counter] == 0, (part, counter, health)

    plain_dir = tmp_path / "plain"
    plain = subprocess.run(
        [sys.executable, "-m", "deploy.cli", "run", str(CONVOY3), "--clock", "lockstep"]
        + ["--duration", str(DURATION_S), "--seed", str(SEED), "--fleet", FLEET]
        + ["--out", str(plain_dir), "--no-record"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert plain.returncode == 0, plain.stderr[-3000:]
    trajectory = (tmp_path / "secured" / "trajectory.csv").read_bytes()
    assert trajectory == (plain_dir / "trajectory.csv").read_bytes()
