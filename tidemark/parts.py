"""What every fleet process does around its own work: open the bus, report, exit cleanly.

`run_part` takes SIGTERM and SIGINT as stop requests (`tidemark.stop_signals`), opens the process's
`FleetBus`, runs the part's serve function, and whatever happens writes the part report — role,
PID, exit code, health counters, the part's own figures — as JSON to ``--report FILE``. The
launcher reads the reports of all its children into ``metrics.json`` and ``manifest.json``.
Exit codes: 0 done, 1 failed or stopped before the end, 2 bad usage or scenario.
"""

from __future__ import annotations

import argparse
import logging
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import zenoh

from tidemark.bus import FleetBus
from tidemark.error_line import print_error
from tidemark.json_file import write_json
from tidemark.scenario_error import ScenarioError
from tidemark.stop_signals import install_stop_handlers
from tidemark.zenoh_config import ZenohConfigError

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_USAGE = 2

log = logging.getLogger(__name__)


@dataclass
class PartReport:
    """The report a part leaves behind; `extra` adds the part's own figures at the end."""

    role: str
    car_id: int | None = None
    started_unix_s: float = field(default_factory=time.time)
    extra: Callable[[], dict[str, Any]] = dict

    def as_dict(self, bus: FleetBus | None, exit_code: int) -> dict[str, Any]:
        out: dict[str, Any] = {
            "role": self.role,
            "car_id": self.car_id,
            "pid": os.getpid(),
            "exit_code": exit_code,
            "started_unix_s": self.started_unix_s,
            "ended_unix_s": time.time(),
            "cpu_s": time.process_time(),
        }
        if bus is not None:
            out["health"] = bus.health.as_dict()
        try:
            out.update(self.extra())
        except Exception as exc:  # a report must be written even if a figure cannot be made
            out["extra_error"] = repr(exc)
        return out


def run_part(
    args: argparse.Namespace,
    role: str,
    serve: Callable[[argparse.Namespace, FleetBus, PartReport], int],
    config_of: Callable[[argparse.Namespace], zenoh.Config],
    car_id: int | None = None,
) -> int:
    """Run one fleet process's `serve` with its bus; the exit code."""
    report = PartReport(role, car_id)
    bus = None
    install_stop_handlers()
    try:
        config = config_of(args)
        bus = FleetBus.open(config)
        code = serve(args, bus, report)
    except (ScenarioError, ZenohConfigError) as exc:
        print_error(str(exc))
        code = EXIT_USAGE
    except zenoh.ZError as exc:
        hint = (
            "" if getattr(args, "secure", None) else " (a secured fleet admits only --secure DIR)"
        )
        print_error(f"{role}: cannot reach the fleet's router{hint}: {exc}")
        code = EXIT_FAILED
    except KeyboardInterrupt:
        code = EXIT_FAILED
    except Exception:
        log.exception("%s failed", role)
        code = EXIT_FAILED
    finally:
        if bus is not None:
            bus.close()
    if getattr(args, "report", None):
        path = Path(args.report)
        path.parent.mkdir(parents=True, exist_ok=True)
        write_json(path, report.as_dict(bus, code))
    return code
