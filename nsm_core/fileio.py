"""Atomic file writes: a temp file in the same folder, fsync, rename.

A crash or kill mid-write leaves the old file (or none), never half a file. The new
file gets the usual umask mode rather than mkstemp's 0600.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextmanager
def atomic_open(path: str | os.PathLike, mode: str = "wb", encoding: str | None = None
                ) -> Iterator[IO]:
    """Open a temp file for writing; on a clean exit it replaces `path`, else it is removed."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent or ".")
    try:
        os.fchmod(fd, 0o666 & ~_umask())
        with os.fdopen(fd, mode, encoding=encoding) as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        Path(tmp).replace(path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write bytes atomically."""
    with atomic_open(path, "wb") as f:
        f.write(data)


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    """Write UTF-8 text atomically."""
    with atomic_open(path, "w", encoding="utf-8") as f:
        f.write(text)


@contextmanager
def open_npz(path: str | os.PathLike) -> Iterator:
    """`np.load` of an .npz archive that closes the file even when the archive is damaged
    (np.load leaves it open when the zip directory is unreadable)."""
    import numpy as np

    with Path(path).open("rb") as f, np.load(f, allow_pickle=False) as z:
        yield z
