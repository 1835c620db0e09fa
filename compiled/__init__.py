"""What the compiled cores stand on: numba's decorators and types, the shaping of arrays for the
compiled loops, and the counter-based noise streams the world and the camera draw from."""

from tidemark.jit_cache import drop_stale_cache

drop_stale_cache(__path__[0])
