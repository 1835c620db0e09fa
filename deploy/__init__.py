"""What runs the whole fleet: the command line, the launcher, the router, the in-process runner,
status, figures, sweeps, the suite, security, and the scenario files in deploy/scenarios/."""

from tidemark.blas_threads import one_blas_thread

one_blas_thread()
