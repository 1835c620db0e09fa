"""Keeps numba's on-disk cache of compiled code true to the sources.

numba checks only the file that defines a cached function: when a function it calls lives
in another file and changes, the stale machine code would be loaded. Each compiled package
therefore drops its whole cache whenever any of its sources differs from the last run's.
"""

import hashlib
from pathlib import Path

_STAMP = "tidemark-sources.sha256"


def sources_digest(package_dir: Path) -> str:
    h = hashlib.sha256()
    for path in sorted(package_dir.glob("*.py")):
        h.update(path.name.encode())
        h.update(path.read_bytes())
    return h.hexdigest()


def drop_stale_cache(package_dir: str | Path) -> bool:
    """Delete the package's cached compiled code if its sources changed; True if it did."""
    package_dir = Path(package_dir)
    cache = package_dir / "__pycache__"
    stamp = cache / _STAMP
    digest = sources_digest(package_dir)
    try:
        if stamp.read_text() == digest:
            return False
    except OSError:
        pass
    try:
        cache.mkdir(exist_ok=True)
        for path in cache.glob("*.nb[ic]"):
            path.unlink(missing_ok=True)
        stamp.write_text(digest)
    except OSError:
        return False  # a read-only install: numba caches elsewhere, and sources do not change
    return True
