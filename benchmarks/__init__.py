"""Benchmarks of tidemark's core: `python -m benchmarks [NAME ...]` (or `make bench`).

Each benchmark module has ``run(repeats) -> list[Row]``; `__main__` names the machine once and
prints one table per benchmark. Figures are medians over repeats, each repeat on fresh objects.
"""

from tidemark.blas_threads import one_blas_thread

one_blas_thread()

BENCHMARKS = (
    "agent_core",
    "world_speed",
    "codec",
    "convoy",
    "convoy_speed",
    "recording",
    "fleet",
    "convoy_fleet",
    "bridge",
    "acquisition",
    "bus_flood",
    "estop",
)
