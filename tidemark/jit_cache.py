"""Keeps numba's on-disk cache of compiled code true to the sources.

numba checks only the file that defines a cached function: when a function it calls lives
in another file and changes, the stale machine code would be loaded. Each compiled package
therefore drops its whole cache whenever any of its sources differs from the last run's.

A second stamp (`mark_warm`, `is_warm`) notes that a command compiled every kernel into the
cache from today's sources, so the next command can skip compiling them ahead of its children.
"""

import contextlib
import hashlib
import platform
import sys
from pathlib import Path

_STAMP = "tidemark-sources.sha256"


def sources_digest(package_dir: Path) -> str:
    h = hashlib.sha256()
    for path in sorted(package_dir.glob("*.py")):
        h.update(path.name.encode())
        h.update(path.read_bytes())
    return h.hexdigest()


def drop_stale_cache(package_dir: str | Path, inlined: tuple[str, ...] = ()) -> bool:
    """Delete the package's cached compiled code if its sources, or those of the `inlined`
    packages (sibling folders whose compiled functions its kernels inline), changed; True if
    it did."""
    package_dir = Path(package_dir)
    cache = package_dir / "__pycache__"
    stamp = cache / _STAMP
    digest = sources_digest(package_dir)
    for name in inlined:
        digest += sources_digest(package_dir.parent / name)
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


_WARM_STAMP = "tidemark-warm.sha256"


def warm_digest(package_dirs: list[Path]) -> str:
    """What a warm cache was compiled from: the packages' sources, numba and this Python."""
    from importlib import metadata

    h = hashlib.sha256()
    for package_dir in package_dirs:
        h.update(sources_digest(package_dir).encode())
    h.update(metadata.version("numba").encode())
    h.update(sys.version.encode())
    h.update(platform.machine().encode())
    return h.hexdigest()


def is_warm(package_dirs: list[Path]) -> bool:
    """True when every kernel of the packages was compiled into numba's cache from the
    sources as they are now (`mark_warm` was called since the last change)."""
    try:
        stamp = (package_dirs[0] / "__pycache__" / _WARM_STAMP).read_text()
    except OSError:
        return False
    return stamp == warm_digest(package_dirs)


def mark_warm(package_dirs: list[Path]) -> None:
    """Note that the packages' kernels are in numba's cache (a no-op on a read-only install)."""
    with contextlib.suppress(OSError):
        (package_dirs[0] / "__pycache__" / _WARM_STAMP).write_text(warm_digest(package_dirs))


def forget_warm(package_dirs: list[Path]) -> None:
    """Make the next `is_warm` false."""
    (package_dirs[0] / "__pycache__" / _WARM_STAMP).unlink(missing_ok=True)
