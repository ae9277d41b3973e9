"""Giving freed heap memory back to the OS during long editing sessions.

Every edit allocates and frees many medium-sized arrays (maps, meshes, sparse operators);
glibc keeps the freed pages in its heap, fragmented, so a live-editing process's RSS
crept up by ~35 MB per 1,000 edits although its Python objects did not grow.
`malloc_trim(0)` now and then returns them (measured: `benchmarks/soak.py`). Before it,
a full garbage collection: a read-out trimesh holds reference cycles (its caches), so
meshes the app has replaced wait for Python's rarely-run oldest generation — ~20 of them,
40 MB, in the GUI soak.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import gc
from functools import lru_cache

TRIM_EVERY = 32  # edits between trims (a trim costs 0–5 ms)


@lru_cache(maxsize=1)
def _libc_trim():
    """glibc's malloc_trim, or None where there is none (macOS, Windows, musl)."""
    name = ctypes.util.find_library("c")
    try:
        fn = ctypes.CDLL(name).malloc_trim if name else None
    except (OSError, AttributeError):
        return None
    if fn is not None:
        fn.argtypes = [ctypes.c_size_t]
        fn.restype = ctypes.c_int
    return fn


def release_free_memory() -> bool:
    """Return free heap pages to the OS; True when the C library could do it."""
    fn = _libc_trim()
    if fn is None:
        return False
    fn(0)
    return True


class Trimmer:
    """Calls release_free_memory() on every `every`-th tick."""

    def __init__(self, every: int = TRIM_EVERY):
        self.every = int(every)
        self.count = 0
        self.frozen = False

    def tick(self) -> None:
        """Count one unit of work; collect garbage and trim when it is the every-th."""
        self.count += 1
        if self.count % self.every == 0:
            gc.collect()
            if not self.frozen:
                # What lives now (modules, the model, Qt/VTK wrappers) lives on: leave it out
                # of later collections, which then take ~1 ms instead of ~90.
                gc.freeze()
                self.frozen = True
            release_free_memory()
