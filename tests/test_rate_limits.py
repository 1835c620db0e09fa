"""The router's per-session cap on a realtime run's car keys (deploy/rate_limits.py, issue 15)."""

from __future__ import annotations

import subprocess
import sys

import pytest

from deploy.rate_limits import (
    EVERY_ONE_FACTOR,
    NEWEST_FACTOR,
    TELEMETRY_MARGIN,
    downsampling_section,
    limit_arguments,
    parse_limit,
    realtime_limits_hz,
)
from scenario.model import load_scenario
from schemas.car import TELEMETRY_GAP_S
from tests.test_secure_folder import CONVOY3


def test_each_car_key_is_capped_at_a_multiple_of_its_publishers_rate():
    scenario = load_scenario(CONVOY3, [])
    limits = realtime_limits_hz(scenario, "f")
    assert len(limits) == 5 * len(scenario.cars) + 2
    assert limits["tidemark/f/car/2/sensor"] == EVERY_ONE_FACTOR * scenario.sensor.rate_hz
    assert limits["tidemark/f/car/3/peer"] == NEWEST_FACTOR * scenario.camera.rate_hz
    # Ten times the most an agent puts (its batches at least TELEMETRY_GAP_S apart).
    assert limits["tidemark/f/car/1/telemetry"] == TELEMETRY_MARGIN / TELEMETRY_GAP_S
    assert "tidemark/f/estop" not in limits  # an operator's stop is never held back
    (section,) = downsampling_section(limits)
    assert section["flows"] == ["ingress"] and section["messages"] == ["put"]
    assert {r["key_expr"] for r in section["rules"]} == set(limits)  # one rule, one state a key
    arguments = limit_arguments(limits)
    assert dict(parse_limit(a) for a in arguments[1::2]) == limits


@pytest.mark.parametrize(
    ("text", "says"),
    [
        ("tidemark/f/car/1/peer", "expected KEY=HZ"),
        ("k=fast", "'fast' is not a number"),
        ("k=0", "> 0"),
    ],
)
def test_a_bad_limit_is_named(text, says):
    with pytest.raises(ValueError, match=says):
        parse_limit(text)


def test_the_router_refuses_a_bad_limit_on_one_line():
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "deploy.cli",
            "router",
            "--listen",
            "tcp/127.0.0.1:1",
            "--rate-limit",
            "k=-3",
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        "tidemark: --rate-limit 'k=-3': expected a rate > 0 [Hz]"
    ]
