"""The launcher's warm-up of compiled code, and the stamp that lets it skip (deploy/warm_up.py)."""

from __future__ import annotations

from pathlib import Path

from deploy import warm_up
from scenario.model import load_scenario
from tidemark import jit_cache

DEFAULT = Path(__file__).resolve().parents[1] / "deploy" / "scenarios" / "default.toml"


def _package(tmp_path: Path, name: str, source: str) -> Path:
    package = tmp_path / name
    (package / "__pycache__").mkdir(parents=True)
    (package / "kernels.py").write_text(source)
    return package


def test_a_warm_stamp_holds_until_a_source_changes(tmp_path):
    a = _package(tmp_path, "a", "x = 1\n")
    b = _package(tmp_path, "b", "y = 2\n")
    assert not jit_cache.is_warm([a, b])
    jit_cache.mark_warm([a, b])
    assert jit_cache.is_warm([a, b])
    (b / "kernels.py").write_text("y = 3\n")
    assert not jit_cache.is_warm([a, b])
    jit_cache.mark_warm([a, b])
    (a / "more.py").write_text("z = 0\n")
    assert not jit_cache.is_warm([a, b])


def test_forget_warm_makes_the_next_launch_warm_up(tmp_path):
    a = _package(tmp_path, "a", "x = 1\n")
    jit_cache.mark_warm([a])
    jit_cache.forget_warm([a])
    assert not jit_cache.is_warm([a])
    jit_cache.forget_warm([a])  # twice is fine


def test_the_launcher_warms_once_then_skips():
    dirs = warm_up.compiled_package_dirs()
    assert [d.name for d in dirs] == list(warm_up.COMPILED_PACKAGES)
    scenario = load_scenario(DEFAULT, cars=1)
    jit_cache.forget_warm(dirs)
    assert warm_up.warm_compiled_code(scenario)
    assert jit_cache.is_warm(dirs)
    assert not warm_up.warm_compiled_code(scenario)
