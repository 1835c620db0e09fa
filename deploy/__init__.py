"""Scenarios, the command line, the launcher and the in-process runner."""

from tidemark.blas_threads import one_blas_thread

one_blas_thread()
