"""The overhead camera and the fleet's estimate of the boundary (the base station)."""

from tidemark.jit_cache import drop_stale_cache

drop_stale_cache(__path__[0])
