"""Scenario files: defaults, every error path naming file and key, overrides, the CLI's errors."""

from __future__ import annotations

import json
import pickle
import subprocess
import sys
from pathlib import Path

import pytest

from deploy.cli import main
from scenario.model import Scenario, convoy_order, load_scenario, resolved_dict
from scenario.world_config import (
    GENERATED_FAMILY_KEYS,
    EllipseBoundary,
    PolygonBoundary,
    PolylineBoundary,
    StadiumBoundary,
)
from tidemark.scenario_error import ScenarioError

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture
def write(tmp_path: Path):
    """write(text, name="s.toml") -> path of a scenario file holding text."""

    def _write(text: str, name: str = "s.toml") -> Path:
        path = tmp_path / name
        path.write_text(text, encoding="utf-8")
        return path

    return _write


def error_of(path: Path, *overrides: str, **kwargs) -> ScenarioError:
    with pytest.raises(ScenarioError) as info:
        load_scenario(path, overrides, **kwargs)
    return info.value


def assert_names(error: ScenarioError, path: Path, key: str) -> None:
    message = str(error)
    assert message.startswith(f"{path}: "), message
    assert error.file == str(path)
    assert error.key == key, message
    assert f": {key}: " in message, message


# ------------------------------------------------------------------------------ defaults


def test_empty_file_gives_the_defaults(write):
    path = write("")
    scenario = load_scenario(path)
    assert scenario == Scenario()
    assert scenario.source == str(path)
    assert scenario.name == "scenario"
    assert scenario.seed == 0
    assert scenario.duration_s == 120.0
    assert scenario.clock == "lockstep"
    assert scenario.fleet == "default"
    assert scenario.world.boundary == EllipseBoundary(a_m=0.80, b_m=0.55)
    assert scenario.world.tape.black_width_m == 0.05
    assert scenario.sensor.rate_hz == 50
    assert (scenario.sensor.adc.black, scenario.sensor.adc.teal) == (250, 800)
    assert scenario.agent.controller == "improved"
    assert scenario.agent.detection_delay_samples is None
    assert scenario.convoy.enabled is True
    assert [car.id for car in scenario.cars] == [1]
    assert convoy_order(scenario) == [1]


def test_models_are_frozen(write):
    scenario = load_scenario(write(""))
    with pytest.raises(ValueError):
        scenario.agent.speed = 1.0  # type: ignore[misc]


def test_a_full_file_loads(write):
    path = write(
        """
        name = "convoy3"
        seed = 7
        duration_s = 60
        clock = "realtime"
        fleet = "lab-2"

        [world]
        boundary = { kind = "stadium", straight_m = 0.5, radius_m = 0.35, center_m = [0.1, 0] }
        tape = { black_width_m = 0.04, teal_width_m = 0.06 }

        [sensor]
        rate_hz = 100
        adc = { black = 200, teal = 900, grey = 450 }

        [agent]
        controller = "bang-bang"
        decision = "threshold"

        [convoy]
        order = [3, 1, 2]

        [[cars]]
        id = 1
        speed_bias = 0.05

        [[cars]]
        id = 2
        start = { x_m = 0.8, y_m = 0.0, heading_deg = 90 }

        [[cars]]
        id = 3
        start_arc_m = 1.5
        """
    )
    scenario = load_scenario(path)
    assert scenario.duration_s == 60.0 and isinstance(scenario.duration_s, float)
    assert scenario.world.boundary == StadiumBoundary(
        straight_m=0.5, radius_m=0.35, center_m=(0.1, 0.0)
    )
    assert scenario.sensor.adc.grey == 450
    assert scenario.cars[1].start is not None and scenario.cars[1].start.heading_deg == 90
    assert scenario.cars[2].start_arc_m == 1.5
    assert convoy_order(scenario) == [3, 1, 2]


def test_the_agent_tables_defaults_are_the_algorithms_own(write):
    """[agent] says nothing: the car runs `AgentParams`' defaults, written once (what the car
    model gives, its turn limits and sample period, aside)."""
    import dataclasses

    from scenario.agent_build import build_agent
    from scenario.agent_params import AgentParams

    built, own = build_agent(load_scenario(write(""))), AgentParams()
    from_the_car = {"max_turn_rate_rad_s", "turn_slew_rad_s2", "sample_period_s"}
    differ = {
        f.name
        for f in dataclasses.fields(AgentParams)
        if getattr(built, f.name) != getattr(own, f.name)
    }
    assert differ <= from_the_car, differ - from_the_car


def test_convoy_order_defaults_to_ids_ascending(write):
    scenario = load_scenario(write("[[cars]]\nid = 4\n[[cars]]\nid = 2\n"))
    assert convoy_order(scenario) == [2, 4]


def test_polygon_and_polyline_boundaries(write, tmp_path):
    scenario = load_scenario(
        write('[world]\nboundary = { kind = "polygon", vertices_m = [[0, 0], [1, 0], [0, 1]] }\n')
    )
    assert isinstance(scenario.world.boundary, PolygonBoundary)
    assert scenario.world.boundary.vertices_m == [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0)]

    (tmp_path / "shapes").mkdir()
    (tmp_path / "shapes" / "edge.csv").write_text("0,0\n1,0\n0,1\n")
    sub = tmp_path / "sub"
    sub.mkdir()
    path = sub / "s.toml"
    path.write_text('[world]\nboundary = { kind = "polyline", path = "../shapes/edge.csv" }\n')
    boundary = load_scenario(path).world.boundary
    assert isinstance(boundary, PolylineBoundary)
    assert boundary.path == str((tmp_path / "shapes" / "edge.csv").resolve())


def test_generated_boundaries_build_the_familys_curve(write):
    from scenario import boundary_families
    from scenario.curve import build_curve

    text = '[world]\nboundary = { kind = "generated", family = "polygon", shape_seed = 4 }\n'
    boundary = load_scenario(write(text)).world.boundary
    assert (boundary.family, boundary.shape_seed, boundary.parameter) == ("polygon", 4, None)
    scenario = load_scenario(write(text), ["world.boundary.radius_m=0.35"])
    expected = boundary_families.generate("polygon", 4, 0.35)
    assert build_curve(scenario.world.boundary).points_m.tolist() == expected.points_m.tolist()
    assert set(GENERATED_FAMILY_KEYS) == set(boundary_families.FAMILIES)


@pytest.mark.parametrize(
    ("boundary", "key", "fragment"),
    [
        ('family = "ellipse", radius_m = 0.3', "radius_m", "its key is eccentricity"),
        ('family = "ellipse", eccentricity = 0.99', "eccentricity", "expected <= 0.95"),
        ('family = "blob"', "family", "expected 'smooth'"),
        ('family = "smooth", radius_m = 0.7', "", "no smooth curve with concave parts"),
    ],
)
def test_bad_generated_boundaries_name_their_key(write, boundary, key, fragment):
    path = write(f'[world]\nboundary = {{ kind = "generated", {boundary} }}\n')
    error = error_of(path)
    assert_names(error, path, "world.boundary" + (f".{key}" if key else ""))
    assert fragment in str(error)


# -------------------------------------------------------------------------------- errors

BAD_FILES = [
    # (scenario text, dotted key the error must name, a fragment of the explanation)
    ("gainz = 1", "gainz", "unknown key"),
    ("[agent]\ngainz = 0.5", "agent.gainz", "did you mean 'gain'"),
    ("[world.tape]\nred_width_m = 0.1", "world.tape.red_width_m", "unknown key"),
    (
        "[world]\nboundary = { kind = 'ellipse', radius_m = 1 }",
        "world.boundary.radius_m",
        "unknown",
    ),
    ('[agent]\nspeed = "fast"', "agent.speed", 'got "fast"'),
    ('[agent]\nspeed = "0.3"', "agent.speed", "number"),
    ("[agent]\nprefilter = 1", "agent.prefilter", "boolean"),
    ("seed = 1.5", "seed", "integer"),
    ("seed = -1", "seed", "got -1"),
    ("duration_s = 0", "duration_s", "> 0"),
    ("duration_s = nan", "duration_s", "finite"),
    ('clock = "fast"', "clock", "'lockstep' or 'realtime'"),
    ('fleet = "a/b"', "fleet", "matching"),
    ('name = "../x"', "name", "usable as a folder"),
    ('name = ".."', "name", "usable as a folder"),
    ('name = ""', "name", "usable as a folder"),
    ("agent = 3", "agent", "table"),
    ("[sensor]\nrate_hz = -5", "sensor.rate_hz", "got -5"),
    ("[sensor]\nadc = { teal = 1100 }", "sensor.adc.teal", "<= 1023"),
    ("[sensor]\nadc = { teal = 200 }", "sensor.adc.teal", "teal > black"),
    ("[sensor]\nspike_prob = 1.5", "sensor.spike_prob", "<= 1"),
    ("[sensor]\nnoise_std = -1", "sensor.noise_std", ">= 0"),
    ("[car]\nwheelbase_m = 0", "car.wheelbase_m", "> 0"),
    ("[camera]\ndropout_prob = -0.1", "camera.dropout_prob", ">= 0"),
    ("[agent]\ngain = 0", "agent.gain", "> 0"),
    ("[agent]\ntheta_ref_deg = 90", "agent.theta_ref_deg", "< 90"),
    ("[agent]\ncontroller = 'pid'", "agent.controller", "'improved' or 'bang-bang'"),
    ("[agent]\nrecovery_radius_growth = 1.0", "agent.recovery_radius_growth", "> 1"),
    ("[agent]\nlost_after_s = 0", "agent.lost_after_s", "> 0"),
    ("[world]\nboundary = { kind = 'circle' }", "world.boundary.kind", "'polygon'"),
    ("[world]\nboundary = { kind = 'ellipse', a_m = -1 }", "world.boundary.a_m", "> 0"),
    ("[world]\nboundary = { kind = 'polygon' }", "world.boundary.vertices_m", "required"),
    ("[world]\nboundary = { kind = 'polygon', vertices_m = [] }", "world.boundary.vertices_m", "3"),
    (
        "[world]\nboundary = { kind = 'polygon', vertices_m = [[0, 0], [1, 0]] }",
        "world.boundary.vertices_m",
        "at least 3 items, got 2",
    ),
    (
        "[world]\nboundary = { kind = 'polygon', vertices_m = [[0, 0], [1, 0], [2, 0]] }",
        "world.boundary.vertices_m",
        "collinear",
    ),
    (
        "[world]\nboundary = { kind = 'polygon', vertices_m = [[0, 0], [1, 0], [1, 'x']] }",
        "world.boundary.vertices_m[2][1]",
        "number",
    ),
    ("[world]\nboundary = { kind = 'polyline', path = 'nope.csv' }", "world.boundary.path", "file"),
    (  # valid key by key, but the corners do not fit on the edges
        "[world]\nboundary = { kind = 'polygon', vertices_m = [[0, 0], [0.2, 0], [0.2, 0.2], "
        "[0, 0.2]], corner_radius_m = 0.5 }",
        "world.boundary",
        "corner_radius_m=0.5 does not fit",
    ),
    (  # a polygon whose edges cross
        "[world]\nboundary = { kind = 'polygon', vertices_m = [[0, 0], [2, 0], [2, 1], [1, -1]] }",
        "world.boundary",
        "cross",
    ),
    ("[world]\nboundary = { center_m = [0, 0, 0] }", "world.boundary.center_m", ""),
    ("[world.tape]\nteal_width_m = 0", "world.tape.teal_width_m", "> 0"),
    ("[convoy]\nspeed_low = 0.5", "convoy.speed_high", "speed_high > speed_low"),
    ("[convoy]\nmin_gap_m = 0.4", "convoy.min_gap_m", "min_gap_m < d_critical_m"),
    ("[convoy]\nenabled = 'yes'", "convoy.enabled", "boolean"),
    ("[convoy]\norder = [1, 2]", "convoy.order", "permutation of the car ids [1]"),
    (
        "[convoy]\norder = [1, 1]\n[[cars]]\nid = 1\n[[cars]]\nid = 2",
        "convoy.order",
        "permutation",
    ),
    ("[[cars]]\nid = 1\n[[cars]]\nid = 2\n[[cars]]\nid = 2", "cars[2].id", "id 2 again"),
    ("[[cars]]\nid = 0", "cars[0].id", ">= 1"),
    ("[[cars]]\nspeed_bias = 0.1", "cars[0].id", "required"),
    ("[[cars]]\nid = 1\nspeed_bias = -1", "cars[0].speed_bias", "> -1"),
    ("[[cars]]\nid = 1\nadc_gain = 0", "cars[0].adc_gain", "> 0"),
    ("[[cars]]\nid = 1\ncolour = 'red'", "cars[0].colour", "unknown key"),
    ("[[cars]]\nid = 1\nstart = { x_m = 0, y_m = 0 }", "cars[0].start.heading_deg", "required"),
    (
        "[[cars]]\nid = 1\nstart_arc_m = 1\nstart = { x_m = 0, y_m = 0, heading_deg = 0 }",
        "cars[0].start_arc_m",
        "got both",
    ),
    ("cars = []", "cars", "at least 1"),
]


@pytest.mark.parametrize(("text", "key", "fragment"), BAD_FILES)
def test_bad_file_names_file_and_key(write, text, key, fragment):
    path = write(text)
    error = error_of(path)
    assert_names(error, path, key)
    assert fragment in error.problem


def test_every_error_is_reported(write):
    path = write("[agent]\nspeed = -1\ngain = 2\n")
    error = error_of(path)
    assert [key for key, _ in error.errors] == ["agent.speed", "agent.gain"]
    assert "and 1 more: agent.gain" in str(error)


def test_toml_syntax_error_names_file_and_line(write):
    path = write('name = "x"\nseed = = 3\n')
    error = error_of(path)
    message = str(error)
    assert message.startswith(f"{path}: ")
    assert "line 2" in message
    assert "invalid TOML" in message


def test_missing_file(tmp_path):
    path = tmp_path / "absent.toml"
    error = error_of(path)
    assert str(error).startswith(f"{path}: ")
    assert "no such file" in str(error)


# ----------------------------------------------------------------------------- overrides


def test_overrides_reach_nested_keys(write):
    scenario = load_scenario(
        write(""),
        ["agent.controller=bang-bang", "convoy.enabled=false", "world.boundary.a_m=0.9"],
    )
    assert scenario.agent.controller == "bang-bang"
    assert scenario.convoy.enabled is False
    assert scenario.world.boundary == EllipseBoundary(a_m=0.9, b_m=0.55)


def test_overrides_replace_values_from_the_file(write):
    path = write('[agent]\nspeed = 0.4\ncontroller = "bang-bang"\n')
    scenario = load_scenario(path, ["agent.speed=0.35", 'agent.controller="improved"'])
    assert (scenario.agent.speed, scenario.agent.controller) == (0.35, "improved")


def test_override_values_are_toml(write):
    path = write("[[cars]]\nid = 1\n[[cars]]\nid = 2\n")
    scenario = load_scenario(
        path,
        [
            "convoy.order=[2, 1]",
            "world.boundary={ kind = 'polygon', vertices_m = [[0, 0], [1, 0], [0, 1]] }",
            "name=lab run",  # not TOML: a bare string
            "cars[1].speed_bias=-0.1",
            "cars.0.start={x_m = 0.1, y_m = 0.2, heading_deg = 30}",
        ],
    )
    assert scenario.convoy.order == [2, 1]
    assert isinstance(scenario.world.boundary, PolygonBoundary)
    assert scenario.name == "lab run"
    assert scenario.cars[1].speed_bias == -0.1
    assert scenario.cars[0].start is not None and scenario.cars[0].start.y_m == 0.2


def test_override_switches_boundary_kind(write):
    scenario = load_scenario(write(""), ["world.boundary.kind=stadium"])
    assert scenario.world.boundary == StadiumBoundary()


def test_override_of_default_cars_list(write):
    scenario = load_scenario(write(""), ["cars[0].adc_offset=12"])
    assert scenario.cars[0].adc_offset == 12.0


@pytest.mark.parametrize(
    ("override", "key"),
    [
        ("agent.speed=-1", "agent.speed"),
        ("agent.speed=fast", "agent.speed"),
        ("agent.gainz=1", "agent.gainz"),
        ("nosuchsection.x=1", "nosuchsection"),
        ("world.boundary.zz=1", "world.boundary.zz"),
        ("convoy.order=[5]", "convoy.order"),
        ("sensor.adc.teal=2000", "sensor.adc.teal"),
    ],
)
def test_bad_override_is_validated_like_the_file(write, override, key):
    path = write("")
    error = error_of(path, override)
    assert_names(error, path, key)
    assert f"(from --set {override})" in str(error)


@pytest.mark.parametrize(
    ("override", "fragment"),
    [
        ("agent.speed", "expected key.path=value"),
        ("=3", "dotted key"),
        ("agent..speed=3", "dotted key"),
        ("agent.speed.x=1", "agent.speed"),
        ("cars[3].id=4", "cars[3]"),
        ("agent[0]=1", "agent"),
    ],
)
def test_malformed_override(write, override, fragment):
    path = write("")
    error = error_of(path, override)
    assert str(error).startswith(f"{path}: ")
    assert fragment in str(error)


def test_seed_duration_clock_arguments(write):
    scenario = load_scenario(write("seed = 3"), seed=11, duration_s=5, clock="realtime")
    assert (scenario.seed, scenario.duration_s, scenario.clock) == (11, 5.0, "realtime")
    path = write("")
    assert_names(error_of(path, duration_s=-1.0), path, "duration_s")
    assert "--duration -1" in str(error_of(path, duration_s=-1.0))
    assert_names(error_of(path, clock="fast"), path, "clock")


def test_cars_argument_grows_and_shrinks_the_fleet(write):
    scenario = load_scenario(write(""), cars=5)
    assert [car.id for car in scenario.cars] == [1, 2, 3, 4, 5]
    assert convoy_order(scenario) == [1, 2, 3, 4, 5]

    path = write("[convoy]\norder = [7, 3]\n[[cars]]\nid = 7\nspeed_bias = 0.1\n[[cars]]\nid = 3\n")
    grown = load_scenario(path, cars=4)
    assert [car.id for car in grown.cars] == [7, 3, 8, 9]
    assert grown.cars[0].speed_bias == 0.1
    assert grown.convoy.order == []
    shrunk = load_scenario(path, cars=1)
    assert [car.id for car in shrunk.cars] == [7]
    assert_names(error_of(path, cars=0), path, "cars")


# ----------------------------------------------------------------------------- resolved


def test_resolved_dict_round_trips(write, tmp_path):
    (tmp_path / "edge.csv").write_text("0,0\n1,0\n0,1\n")
    path = write(
        '[world]\nboundary = { kind = "polyline", path = "edge.csv" }\n'
        "[[cars]]\nid = 2\nstart = { x_m = 0, y_m = 0.5, heading_deg = 0 }\n[[cars]]\nid = 1\n"
    )
    scenario = load_scenario(path, ["agent.gain=0.5"], cars=3)
    resolved = resolved_dict(scenario)
    again = Scenario.model_validate(resolved)
    assert again == scenario
    assert again.model_dump() == scenario.model_dump()
    assert again.source == "" and scenario.source == str(path)
    assert resolved_dict(again) == resolved


def test_resolved_dict_has_every_parameter_in_toml_structure(write):
    import json

    resolved = resolved_dict(load_scenario(write(""), ["agent.speed=0.25"]))
    json.dumps(resolved)  # JSON-serializable
    assert "source" not in resolved
    assert resolved["agent"]["speed"] == 0.25
    assert resolved["world"]["boundary"] == {
        "kind": "ellipse",
        "center_m": [0.0, 0.0],
        "rotation_deg": 0.0,
        "a_m": 0.8,
        "b_m": 0.55,
    }
    assert resolved["sensor"]["adc"] == {"black": 250.0, "teal": 800.0, "grey": 400.0}
    assert resolved["agent"]["lost_after_s"] is None
    assert resolved["cars"] == [
        {
            "id": 1,
            "speed_bias": 0.0,
            "adc_offset": 0.0,
            "adc_gain": 1.0,
            "start": None,
            "start_arc_m": None,
        }
    ]
    assert set(resolved) == set(Scenario.model_fields)


def test_shipped_scenarios_load():
    for path in sorted((REPO / "deploy" / "scenarios").glob("*.toml")):
        load_scenario(path)


# ---------------------------------------------------------------------------------- CLI


def test_cli_reports_bad_scenario(write, capsys):
    path = write("[agent]\ngainz = 0.5\n")
    assert main(["run", str(path), "--in-process"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("tidemark: ")
    assert str(path) in err and "agent.gainz" in err
    assert len(err.strip().splitlines()) == 1


def test_cli_reports_bad_override(write, capsys):
    path = write("")
    assert main(["run", str(path), "--in-process", "--set", "agent.speed=-1"]) == 2
    err = capsys.readouterr().err
    assert str(path) in err and "agent.speed" in err


def test_cli_usage_errors(capsys):
    assert main([]) == 2
    assert main(["run"]) == 2
    assert main(["run", "x.toml", "--clock", "sometimes"]) == 2
    assert main(["--help"]) == 0
    capsys.readouterr()


def test_cli_in_process_prints_summary(write, tmp_path, capsys):
    out = tmp_path / "out"
    args = ["run", str(write("")), "--in-process", "--out", str(out), "--seed", "4"]
    code = main([*args, "--duration", "4", "--no-record"])
    assert code == 0
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["seed"] == 4
    car = json.loads((out / "metrics.json").read_text())["cars"]["1"]
    text = capsys.readouterr().out
    line = (
        f"car 1: laps {car['laps']:g}, rms cross-track {car['rms_cross_track_m']:.4f} m, "
        f"lost events {car['lost_events']:g}"
    )
    assert line in text
    assert not (out / "run.rrd").exists()


@pytest.mark.process
def test_cli_as_a_subprocess(write):
    path = write("[sensor]\nrate_hz = -5\n")
    done = subprocess.run(
        [sys.executable, "-m", "deploy.cli", "run", str(path), "--in-process"],
        capture_output=True,
        text=True,
        timeout=60,
        cwd=REPO,
    )
    assert done.returncode == 2, done.stderr
    assert done.stderr.startswith("tidemark: ")
    assert str(path) in done.stderr and "sensor.rate_hz" in done.stderr


def test_a_scenario_error_raised_in_a_worker_process_reaches_the_caller_as_itself():
    """Pickled (as a process pool does to a worker's exception), it keeps its fields and its
    message."""
    error = ScenarioError("s.toml", "agent.gain", "expected > 0, got 0", [("agent.gain", "x")])
    back = pickle.loads(pickle.dumps(error))
    assert type(back) is ScenarioError
    assert (back.file, back.key, back.problem, back.errors) == (
        error.file,
        error.key,
        error.problem,
        error.errors,
    )
    assert str(back) == str(error)
