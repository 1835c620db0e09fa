"""One BLAS thread a process, unless the user says otherwise.

tidemark's linear algebra is small (the boundary estimate's normal equations, a few hundred
unknowns), and a fleet runs several processes on a few cores. A multithreaded BLAS there
spins its threads against the fleet's other processes: on the 2-core test machine a 300 × 300
solve took 154 ms with OpenBLAS's default threads while two other processes ran, 3.5 ms with
one thread. The variables are read when numpy loads its BLAS, so this runs before numpy is
imported (`deploy`, `benchmarks`: the packages every command and part starts from).
"""

from __future__ import annotations

import os

THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def one_blas_thread() -> None:
    """Default each BLAS thread count to 1 (a value already set is kept)."""
    for name in THREAD_VARIABLES:
        os.environ.setdefault(name, "1")
