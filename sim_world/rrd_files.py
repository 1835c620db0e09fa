"""Checking, repairing and merging `.rrd` files with the `rerun` command line tool, with
timeouts.

A writer killed before `Recorder.close()` leaves a file without its footer: what was flushed is
readable, but `rerun rrd verify` fails. `repair_recording` rewrites it through `rerun rrd
optimize`, which reads everything flushed and writes a complete file (footer included).
`merge_recordings` joins the files of several writers of one recording (same recording id).
"""

from __future__ import annotations

import importlib.util
import os
import shutil
import subprocess
from os import PathLike
from pathlib import Path
from typing import NamedTuple

VERIFY_TIMEOUT_S = 60.0
REPAIR_TIMEOUT_S = 120.0
MERGE_TIMEOUT_S = 120.0


class RecordingError(Exception):
    """A recording that could not be checked or repaired: names the file and what went wrong."""


class RecordingCheck(NamedTuple):
    ok: bool
    output: str
    """What `rerun rrd verify` printed (stdout and stderr)."""


def rerun_cli() -> str:
    """Path of the `rerun` executable: $RERUN_CLI_PATH, the one the rerun-sdk wheel ships
    (package `rerun_cli`), or `rerun` on PATH."""
    override = os.environ.get("RERUN_CLI_PATH")
    if override:
        return override
    spec = importlib.util.find_spec("rerun_cli")  # finds the package without importing it
    if spec is not None and spec.origin is not None:
        bundled = Path(spec.origin).parent / "rerun"
        if bundled.is_file():
            return str(bundled)
    found = shutil.which("rerun")
    if found is None:
        raise RecordingError("the rerun command line tool was not found (install rerun-sdk)")
    return found


def verify_recording(
    path: str | PathLike[str], *, timeout_s: float = VERIFY_TIMEOUT_S
) -> RecordingCheck:
    """`rerun rrd verify path`: is the file complete (footer included) and readable?"""
    done = _run_cli(["rrd", "verify", os.fspath(path)], timeout_s, path)
    return RecordingCheck(done.returncode == 0, (done.stdout + done.stderr).strip())


def repair_recording(
    path: str | PathLike[str],
    out_path: str | PathLike[str] | None = None,
    *,
    timeout_s: float = REPAIR_TIMEOUT_S,
) -> Path:
    """Rewrite a recording whose writer died (no footer) as a complete file; returns its path.

    Writes `out_path`, or replaces `path` itself when `out_path` is None (through a temporary
    file next to it, so a failed repair leaves the original). Raises RecordingError naming the
    file when the tool fails or times out.
    """
    source = Path(path)
    if not source.is_file():
        raise RecordingError(f"{source}: no such recording")
    target = Path(out_path) if out_path is not None else source
    scratch = target.with_name(f".{target.name}.repair.rrd")
    try:
        done = _run_cli(
            ["rrd", "optimize", "--continue-on-error", str(source), "-o", str(scratch)],
            timeout_s,
            source,
        )
        _check(done, source, scratch)
        os.replace(scratch, target)
    finally:
        scratch.unlink(missing_ok=True)
    return target


def merge_recordings(
    paths: list[str | PathLike[str]],
    out_path: str | PathLike[str],
    *,
    timeout_s: float = MERGE_TIMEOUT_S,
) -> Path:
    """`rerun rrd merge`: one file holding every input's data; returns its path."""
    target = Path(out_path)
    sources = [os.fspath(p) for p in paths]
    _check(
        _run_cli(["rrd", "merge", *sources, "-o", str(target)], timeout_s, target), target, target
    )
    return target


def _check(done: subprocess.CompletedProcess, path, written: Path) -> None:
    """RecordingError naming `path` unless the tool succeeded and wrote `written`."""
    if done.returncode != 0 or not written.is_file():
        command = " ".join(done.args[1:3])
        output = (done.stdout + done.stderr).strip()[-500:]
        raise RecordingError(f"{path}: rerun {command} failed ({done.returncode}): {output}")


def _run_cli(args: list[str], timeout_s: float, path) -> subprocess.CompletedProcess:
    try:
        return subprocess.run(
            [rerun_cli(), *args],
            capture_output=True,
            text=True,
            timeout=timeout_s,
            stdin=subprocess.DEVNULL,
        )
    except subprocess.TimeoutExpired:
        raise RecordingError(f"{path}: rerun {args[0]} {args[1]} took over {timeout_s} s") from None
    except OSError as exc:
        raise RecordingError(f"{path}: cannot run the rerun tool: {exc}") from None
