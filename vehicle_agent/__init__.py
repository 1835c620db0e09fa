"""One car's brain: everything the paper puts on board."""

from tidemark.jit_cache import drop_stale_cache

drop_stale_cache(__path__[0])
