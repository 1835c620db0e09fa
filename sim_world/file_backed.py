"""Arrays whose memory is a file's pages, so that rows a long run no longer touches can be
handed back to the kernel: the process keeps resident only the rows in use, and the rest stay
readable (a read brings a page back from the file, or from the page cache)."""

from __future__ import annotations

import mmap
import tempfile
from collections.abc import Mapping
from pathlib import Path

import numpy as np

PAGE = mmap.PAGESIZE


class FileBackedArrays:
    """Named arrays of ``(rows, ...)`` shapes in one unnamed file in `folder` (gone when the
    process ends, however it ends). ``arrays[name]`` is an ordinary writable ndarray."""

    def __init__(self, folder: Path, specs: Mapping[str, tuple[tuple[int, ...], np.dtype]]):
        offsets, size = {}, 0
        for name, (shape, dtype) in specs.items():
            offsets[name] = size
            nbytes = int(np.prod(shape)) * np.dtype(dtype).itemsize
            size += -(-nbytes // PAGE) * PAGE  # each array starts on a page of its own
        with tempfile.TemporaryFile(dir=folder, prefix=".rows-") as file:
            file.truncate(max(size, PAGE))
            self._map = mmap.mmap(file.fileno(), max(size, PAGE))  # shared: the file's pages
        self._row_bytes: dict[str, int] = {}
        self._offset = offsets
        self.arrays: dict[str, np.ndarray] = {}
        for name, (shape, dtype) in specs.items():
            count = int(np.prod(shape))
            array = np.frombuffer(self._map, np.dtype(dtype), count, offsets[name])
            self.arrays[name] = array.reshape(shape)
            self._row_bytes[name] = array.itemsize * (count // shape[0] if shape[0] else 0)
        self._released_to = dict(offsets)
        """Per array, the end of the bytes handed back so far."""

    def release_rows_before(self, row: int) -> None:
        """Hand the pages wholly within rows ``[0, row)`` of every array back to the kernel
        (``MADV_DONTNEED`` on a shared mapping: the data stays in the file)."""
        for name, start in self._offset.items():
            hi = (start + row * self._row_bytes[name]) // PAGE * PAGE
            lo = self._released_to[name]
            if hi > lo:
                self._map.madvise(mmap.MADV_DONTNEED, lo, hi - lo)
                self._released_to[name] = hi
