"""The simulated testbed: tape, cars, IR sensors and time."""

from tidemark.jit_cache import drop_stale_cache

drop_stale_cache(__path__[0], inlined=("compiled",))
