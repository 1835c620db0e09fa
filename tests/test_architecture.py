"""The house's import rules (docs/architecture.md), read from the sources' own imports.

Each rule names what may import what. Where a file breaks a rule today it is listed by name, as
the debt still to pay: a new file that breaks it fails, and so does a listed file that no longer
does (take it off the list).
"""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = (
    "schemas",
    "tidemark",
    "scenario",
    "compiled",
    "vehicle_agent",
    "base_station",
    "sim_world",
    "analysis",
    "radio_bridge",
    "deploy",
)

SHELLS = {
    "vehicle_agent/process.py",
    "vehicle_agent/car_reports.py",
    "base_station/process.py",
    "base_station/build.py",
    "vehicle_agent/build.py",
    "sim_world/build.py",
    "sim_world/run_log.py",
    "sim_world/world_presence.py",
    "sim_world/process.py",
    "sim_world/recorder_process.py",
    "radio_bridge/process.py",
    "radio_bridge/emulator_process.py",
}
"""The parts' process shells and builders: a core's only files that open the bus or read a
scenario."""
RECORDING = {
    "sim_world/recorder.py",
    "sim_world/recorder_thread.py",
    "sim_world/recording_blueprint.py",
    "sim_world/recording_style.py",
    "sim_world/recording_static.py",
    "sim_world/recording_rows.py",
    "sim_world/rrd_files.py",
    "sim_world/fleet_recording.py",
    "sim_world/message_recording.py",
}
"""The recording: the only files below deploy/ that may import Rerun."""
BUS = {
    "tidemark/bus.py",
    "tidemark/flood.py",
    "tidemark/parts.py",
    "tidemark/zenoh_config.py",
    "tidemark/secure_folder.py",
}
"""The bus: the only files below deploy/ that may import Zenoh."""

REACHING_UP: dict[str, set[str]] = {}
"""Files that import a package above their own floor, outside the shells (issue 17)."""

FLOORS = {
    "schemas": 1,
    "tidemark": 2,
    "scenario": 3,
    "compiled": 3,
    "vehicle_agent": 4,
    "base_station": 4,
    "sim_world": 5,
    "analysis": 6,
    "radio_bridge": 6,
    "deploy": 7,
}
"""Each package's floor: it may import what stands on a lower floor."""


def imports_of(path: Path) -> set[str]:
    """The top-level names of every module `path` imports, at any depth of its code."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            found.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.add(node.module.split(".")[0])
    return found


def modules_of(path: Path) -> set[str]:
    """The whole dotted names of every module `path` imports from (``a.b`` of ``from a.b
    import c``; ``a.c`` where ``from a import c`` names a module of a package)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.add(node.module)
            found.update(f"{node.module}.{alias.name}" for alias in node.names)
    return found


def sources() -> dict[str, set[str]]:
    """Every source file of the packages (relative path) → the names it imports."""
    return {
        str(path.relative_to(ROOT)): imports_of(path)
        for package in PACKAGES
        for path in sorted((ROOT / package).rglob("*.py"))
    }


SOURCES = sources()


def test_the_rules_read_every_package():
    assert {path.split("/")[0] for path in SOURCES} == set(PACKAGES)
    assert {path for path in SOURCES if path.startswith("vehicle_agent/")} >= {
        "vehicle_agent/agent.py",
        "vehicle_agent/process.py",
    }


def test_the_wire_contract_imports_nothing_of_the_fleet():
    for path, names in SOURCES.items():
        if path.startswith("schemas/"):
            assert not names & set(PACKAGES) - {"schemas"}, path


@pytest.mark.parametrize("library, allowed", [("zenoh", BUS), ("rerun", RECORDING)])
def test_below_deploy_only_the_bus_imports_zenoh_and_only_the_recording_rerun(library, allowed):
    below = (p for p in SOURCES if FLOORS[p.split("/")[0]] < FLOORS["deploy"])
    users = {p for p in below if library in SOURCES[p]}
    assert users and users - SHELLS <= allowed


def test_no_file_imports_a_higher_floor_but_the_shells_and_the_listed_debt():
    reaching_up = {}
    for path, names in SOURCES.items():
        if path in SHELLS:
            continue
        floor = FLOORS[path.split("/")[0]]
        higher = {n for n in names if n in FLOORS and n != path.split("/")[0]}
        higher = {n for n in higher if FLOORS[n] >= floor}
        if higher:
            reaching_up[path] = higher
    assert reaching_up == REACHING_UP


def test_the_functional_cores_never_open_the_bus_or_read_a_scenario():
    for path, names in SOURCES.items():
        package = path.split("/")[0]
        if package in ("vehicle_agent", "base_station", "sim_world") and path not in SHELLS:
            assert "zenoh" not in names, path
            assert "deploy" not in names, path


def test_the_part_shells_stand_below_deploy():
    """A part can be read and run without the launcher's package (issue 17)."""
    for path in sorted(SHELLS):
        assert "deploy" not in SOURCES[path], path
    for path, names in SOURCES.items():
        if FLOORS[path.split("/")[0]] < FLOORS["deploy"]:
            assert "deploy" not in names, path


CORE_TAKES_OF_THE_SCENARIO = {
    "scenario.agent_params",
    "scenario.estimator_settings",
    "scenario.boundary",
    "scenario.closed_curve",
    "scenario.boundary_families",
}
"""What a functional core may take from the ground floor's scenario package: the parameter
records it is built with and the boundary shapes, never the model, its loading or the part
arguments."""


def test_a_core_takes_records_and_shapes_from_the_scenario_package_never_a_scenario():
    scenario_modules = {f"scenario.{path.stem}" for path in (ROOT / "scenario").glob("*.py")} - {
        "scenario.__init__"
    }
    assert CORE_TAKES_OF_THE_SCENARIO < scenario_modules
    for path in SOURCES:
        package = path.split("/")[0]
        if package in ("vehicle_agent", "base_station", "sim_world") and path not in SHELLS:
            taken = modules_of(ROOT / path) & scenario_modules
            assert taken <= CORE_TAKES_OF_THE_SCENARIO, (path, taken)
