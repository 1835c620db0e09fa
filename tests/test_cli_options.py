"""Every number on the command line is checked like a scenario value (issue: options accepted
`--tick-timeout -1` and ran a lockstep run that was no longer bit for bit).

A bad value ends the command before anything starts: exit 2 and one line on stderr that names
the option and what it expected. The parser is walked, so an option added later with a bare
``type=float`` fails `test_every_numeric_option_is_checked`.
"""

from __future__ import annotations

import argparse

import pytest

from deploy import cli, cli_numbers, router, screenshot

SCENARIO = "deploy/scenarios/default.toml"
CHECKED_TYPES = {
    cli_numbers.seconds: ("-1", "0", "nan", "inf", "soon"),
    cli_numbers.seconds_or_none: ("-1", "nan", "-inf", "never"),
    cli_numbers.scale: ("-0.5", "0", "nan"),
    cli_numbers.tcp_port: ("0", "65536", "-1", "80.5"),
    cli_numbers.baud_rate: ("0", "9", "5000000", "fast"),
    cli_numbers.car_id: ("0", "-2", "one"),
    cli_numbers.whole_seconds: ("0", "1.5", "-3", "nan"),
    cli_numbers.agent_outage: ("2", "0:5", "2:0", "2:-1", "2:20-20", "2:20-80.5", "x:1", "2:nan"),
}
# Options whose range the scenario checks (it names them the same way: test_bad_scenario_option).
SCENARIO_CHECKED = {"--seed", "--duration", "--cars"}


def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return dict(action.choices)
    return {}


def _numeric_options() -> list[tuple[str, str, object]]:
    found = []
    for name, sub in _subparsers(cli.build_parser()).items():
        for action in sub._actions:
            if action.option_strings and action.type is not None:
                found.append((name, action.option_strings[-1], action.type))
    return found


NUMERIC = _numeric_options()


def _argv(command: str, option: str, value: str) -> list[str]:
    positional = {"run": [SCENARIO], "sim": [SCENARIO], "station": [SCENARIO], "agent": [SCENARIO]}
    return [command, *positional.get(command, []), f"{option}={value}"]


def test_every_numeric_option_is_checked():
    unchecked = [
        (command, option)
        for command, option, kind in NUMERIC
        if kind not in CHECKED_TYPES and option not in SCENARIO_CHECKED
    ]
    assert unchecked == []
    assert len(NUMERIC) >= 12  # the walk found the options (run, sim, agent, bridge, status …)


@pytest.mark.parametrize(
    ("command", "option", "value"),
    [
        (command, option, value)
        for command, option, kind in NUMERIC
        if kind in CHECKED_TYPES
        for value in CHECKED_TYPES[kind]
    ],
)
def test_bad_number_is_one_line_and_exit_2(capsys, command, option, value):
    code = cli.main(_argv(command, option, value))
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1, err
    assert err.startswith(f"tidemark {command}: error: argument {option}")
    assert f"got '{value}'" in err and "expected" in err


@pytest.mark.parametrize(
    ("option", "value", "key"),
    [("--seed", "-1", "seed"), ("--duration", "-5", "duration_s"), ("--cars", "0", "cars")],
)
def test_bad_scenario_option(capsys, option, value, key):
    code = cli.main(["run", SCENARIO, f"{option}={value}", "--out", "/nonexistent/never"])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1, err
    assert key in err


def test_good_numbers_parse():
    args = cli.build_parser().parse_args(
        ["run", SCENARIO, "--tick-timeout", "0.5", "--zenoh-port", "7447"]
    )
    assert (args.tick_timeout, args.zenoh_port) == (0.5, 7447)


def test_standalone_parsers_say_it_alike(capsys):
    assert router.main(["--bogus"]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
    with pytest.raises(SystemExit) as stopped:
        screenshot.main(["a.rrd", "b.png", "--timeout", "-3"])
    err = capsys.readouterr().err.strip()
    assert stopped.value.code == 2
    assert err.splitlines() == [err] and "--timeout" in err


def test_status_may_listen_for_no_time_at_all():
    args = cli.build_parser().parse_args(["status", "--fleet", "f", "--listen", "0"])
    assert args.listen_s == 0.0


def test_a_fleet_of_processes_larger_than_a_camera_frame_is_refused(capsys, tmp_path):
    """300 cars as processes: one line naming `cars` and the limit, exit 2, nothing started."""
    code = cli.main(["run", SCENARIO, "--cars", "300", "--out", str(tmp_path / "run")])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1, err
    assert "cars: expected at most 256 cars" in err and "got 300" in err
    assert not (tmp_path / "run").exists()
