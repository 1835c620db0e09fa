"""benchmarks/part_memory.py reads a process's memory three ways, each bounded by the next."""

import os

from benchmarks.part_memory import part_mb


def test_a_process_reads_resident_above_proportional_above_private():
    mb = part_mb(os.getpid())
    assert mb is not None
    assert mb["resident"] >= mb["proportional"] >= mb["private"] > 0


def test_a_process_that_is_gone_reads_none():
    assert part_mb(2**22 + 1) is None  # above Linux's largest PID
