"""Lockstep membership (tidemark/membership.py): a car counts from the tick every part admits
it at, whenever its token reached each of them."""

from __future__ import annotations

import argparse

import pytest

from deploy import cli
from deploy.cli_numbers import Outage, agent_outage
from tidemark.membership import Admission, Appearance

DT_S = 0.02


def test_a_token_before_the_first_tick_counts_at_once():
    admission = Admission(DT_S)
    admission.arrived(2, running=False)
    assert admission.members == {2}
    assert admission.joining == set()


@pytest.mark.parametrize("arrives_at_tick", [3951, 3975, 3999])
def test_a_token_during_the_run_counts_from_the_next_whole_second(arrives_at_tick):
    admission = Admission(DT_S)
    admission.arrived(1, running=False)
    admitted = []
    for tick in range(3950, 4060):
        admitted += [(tick, car) for car in admission.admit(tick)]
        if tick == arrives_at_tick:
            admission.arrived(2, running=True)
            assert admission.members == {1}
    assert admitted == [(4000, 2)]
    assert admission.members == {1, 2}


def test_leaving_counts_at_once_even_before_admission():
    admission = Admission(DT_S)
    admission.arrived(2, running=False)
    admission.left(2)
    assert admission.members == set()
    admission.arrived(3, running=True)
    admission.left(3)
    assert admission.admit(4000) == []


def test_a_joining_agent_declares_half_a_second_ahead_and_acts_from_its_second():
    appearance = Appearance(DT_S, join_at_s=80)
    ticks = range(3900, 4100)
    announces = [k for k in ticks if appearance.announces(k * DT_S)]
    acts = [k for k in ticks if appearance.acts(k * DT_S)]
    assert announces[0] == 3975  # 79.5 s
    assert acts[0] == 4000  # 80 s
    assert not appearance.exits(1e9)


def test_an_agent_ends_at_the_first_sample_of_its_exit_time():
    appearance = Appearance(DT_S, exit_at_s=20.0)
    assert [k for k in range(990, 1010) if appearance.exits(k * DT_S)][0] == 1000
    assert appearance.acts(0.0)


def test_a_join_off_the_whole_second_is_refused():
    with pytest.raises(ValueError, match="whole second"):
        Appearance(DT_S, join_at_s=80.5)


@pytest.mark.parametrize(
    ("text", "outage"),
    [("2:20", Outage(2, 20.0, None)), ("3:20.5-80", Outage(3, 20.5, 80))],
)
def test_an_outage_reads_car_from_and_until(text, outage):
    assert agent_outage(text) == outage


def test_an_outage_rejoining_within_a_second_is_refused():
    with pytest.raises(argparse.ArgumentTypeError, match="FROM-UNTIL"):
        agent_outage("2:79.5-80")


@pytest.mark.parametrize(
    ("extra", "problem"),
    [
        (["--agent-outage", "7:20"], "no car 7"),
        (["--agent-outage", "1:200"], "not before the run's end"),
        (["--agent-outage", "1:20-100"], "not before the run's end"),
        (["--agent-outage", "1:20", "--agent-outage", "1:30"], "one outage a car"),
        (["--agent-outage", "1:20", "--in-process"], "needs the simulated fleet as processes"),
        (["--restart", "agents", "--in-process"], "needs the fleet as processes"),
    ],
)
def test_a_bad_outage_is_one_line_and_exit_2(capsys, tmp_path, extra, problem):
    scenario = "deploy/scenarios/convoy3.toml"
    argv = ["run", scenario, "--duration", "100", "--out", str(tmp_path), *extra]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and problem in err[0], err
