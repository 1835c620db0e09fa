"""The files every run writes into its output folder (DESIGN.md §5); the metrics in them are
`deploy.fleet_metrics`."""

import json
import os
import subprocess
import sys
from importlib import metadata
from pathlib import Path

import numpy as np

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


def write_json(path: Path, data: dict):
    path.write_text(json.dumps(data, indent=2, sort_keys=True, default=_json_default) + "\n")


def _json_default(value):
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"cannot write {type(value).__name__} as JSON")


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
