"""The files every run writes into its output folder (DESIGN.md §5); the metrics in them are
`sim_world.fleet_metrics`."""

import os
import subprocess
import sys
from importlib import metadata
from pathlib import Path

from scenario.model import Scenario, resolved_dict


def git_revision() -> str | None:
    try:
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"],
            cwd=Path(__file__).resolve().parent,
            capture_output=True,
            text=True,
            timeout=5,
        )
    except (OSError, subprocess.TimeoutExpired):
        return None
    return out.stdout.strip() or None


def tidemark_version() -> str:
    try:
        return metadata.version("tidemark")
    except metadata.PackageNotFoundError:
        return "unknown"


def manifest(scenario: Scenario, processes: list[dict], extra: dict | None = None) -> dict:
    return {
        "scenario": resolved_dict(scenario),
        "seed": scenario.seed,
        "version": tidemark_version(),
        "git_revision": git_revision(),
        "python": sys.version.split()[0],
        "launcher_pid": os.getpid(),
        "processes": processes,
        **(extra or {}),
    }
