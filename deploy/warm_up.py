"""Compiled code warmed once, ahead of a fleet's children (DESIGN §1).

On a fresh checkout numba compiles each kernel on its first call and caches it on disk; the
launcher does that once, in its own process, so the world, the station and the agents do not
all compile the same kernels at the same time. When the cache already holds them, compiled
from the sources as they are now, the warm-up is skipped: it would only load what each child
loads anyway.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

from scenario.model import Scenario
from tidemark import jit_cache

COMPILED_PACKAGES = ("sim_world", "compiled", "base_station", "vehicle_agent")
WARM_UP_RUN_S = 0.04
"""Simulated time of the in-process run that compiles the world's and the agents' kernels."""


def compiled_package_dirs() -> list[Path]:
    dirs = []
    for name in COMPILED_PACKAGES:
        spec = importlib.util.find_spec(name)
        assert spec is not None and spec.submodule_search_locations, name
        dirs.append(Path(spec.submodule_search_locations[0]))
    return dirs


def warm_compiled_code(scenario: Scenario) -> bool:
    """Compile (or load) the world, station and agent kernels here unless numba's cache already
    holds them from today's sources; True if it warmed them."""
    dirs = compiled_package_dirs()
    if jit_cache.is_warm(dirs):
        return False
    from base_station import nearest_segment
    from deploy.inprocess import InProcessRun
    from vehicle_agent import estimate_kernels

    InProcessRun(scenario.model_copy(update={"duration_s": WARM_UP_RUN_S})).run()
    nearest_segment.warm_up()
    estimate_kernels.warm_up()
    jit_cache.mark_warm(dirs)
    return True
