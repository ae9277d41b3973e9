"""Dataset shards on disk: compressed .npz files of draped garments, written atomically.

A shard holds up to `SHARD_SIZE` consecutive garment indices of one type. `meta` is a
JSON list with one entry per attempted garment (accepted or not, with the reason);
accepted garments also carry `pos_<i>`: draped vertex positions quantised to
1/POS_SCALE cm as int16, and every garment its pattern JSON as `pattern_<i>`.
"""

from __future__ import annotations

import hashlib
import json
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import DatasetError
from ..fileio import atomic_open, open_npz

SHARD_SIZE = 10
POS_SCALE = 20.0  # int16 steps per cm: 0.05 cm resolution, ±1638 cm range
SHARD_GLOB = "shard_*.npz"


@dataclass
class GarmentRecord:
    """One attempted garment: identity, verdict, sim statistics, and where its arrays are."""

    type: str
    index: int
    seed: list[int]
    accepted: bool
    reason: str
    stats: dict[str, Any] = field(default_factory=dict)
    n_vertices: int = 0
    faces_sha1: str = ""
    edge_length: float = 1.5
    # Design space v2: which space made the design ("v1" for dataset v1's sampler) and how
    # (parameters, template, editor moves), and which body it was draped on.
    space: str = "v1"
    source: dict[str, Any] = field(default_factory=dict)
    body: dict[str, Any] = field(default_factory=lambda: dict(V1_BODY))
    shard: str = ""
    split: str = ""

    @property
    def id(self) -> str:
        """Stable garment id, e.g. 'tee_00042' (v1) or 'own_tee_00042' (design space v2)."""
        if self.space == "v1":
            return f"{self.type}_{self.index:05d}"
        return f"{self.space}_{self.type}_{self.index:05d}"


V1_BODY: dict[str, Any] = {"name": "nsm_tpose", "kind": "collision"}
"""The body of every v1 record (v1 shards did not say; there was only this one)."""


def shard_name(garment_type: str, k: int, space: str = "v1") -> str:
    """File name of shard k of a type (and, in design space v2, of a space)."""
    if space == "v1":
        return f"shard_{garment_type}_{k:04d}.npz"
    return f"shard_{space}_{garment_type}_{k:04d}.npz"


def faces_digest(faces: np.ndarray) -> str:
    """SHA-1 of a face array (int64), to check a rebuilt box mesh is the same mesh."""
    return hashlib.sha1(np.ascontiguousarray(faces, dtype=np.int64).tobytes()).hexdigest()


def encode_positions(pos: np.ndarray) -> np.ndarray:
    """(N, 3) cm → int16 steps of 1/POS_SCALE cm."""
    q = np.round(np.asarray(pos, dtype=np.float64) * POS_SCALE)
    if np.abs(q).max(initial=0) > np.iinfo(np.int16).max:
        raise DatasetError("draped positions out of the int16 range")
    return q.astype(np.int16)


def decode_positions(q: np.ndarray) -> np.ndarray:
    """int16 steps → (N, 3) float32 cm."""
    return q.astype(np.float32) / POS_SCALE


def write_shard(path: Path, records: list[GarmentRecord], patterns: dict[int, str],
                positions: dict[int, np.ndarray]) -> None:
    """Write one shard atomically (temp file + rename): a killed run leaves no half shard."""
    arrays: dict[str, Any] = {}  # (Any: np.savez types **arrays as its own options)
    meta = []
    for r in records:
        d = {k: v for k, v in vars(r).items() if k not in ("shard", "split")}
        meta.append(d)
        if r.index in patterns:
            arrays[f"pattern_{r.index}"] = np.frombuffer(patterns[r.index].encode(), np.uint8)
        if r.accepted:
            arrays[f"pos_{r.index}"] = encode_positions(positions[r.index])
    arrays["meta"] = np.frombuffer(json.dumps(meta).encode(), np.uint8)
    with atomic_open(path) as f:
        np.savez_compressed(f, **arrays)


def read_meta(path: Path) -> list[GarmentRecord]:
    """The records of one shard (metadata only)."""
    try:
        with open_npz(path) as z:
            meta = json.loads(z["meta"].tobytes().decode())
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as exc:
        raise DatasetError(f"{path}: unreadable shard ({exc})") from None
    out = []
    for d in meta:
        r = GarmentRecord(**d)
        r.shard = path.name
        out.append(r)
    return out


def read_arrays(path: Path, index: int) -> tuple[str, np.ndarray | None]:
    """(pattern JSON text, draped positions (N, 3) float32 cm or None) of one garment."""
    try:
        with open_npz(path) as z:
            text = z[f"pattern_{index}"].tobytes().decode()
            pos = decode_positions(z[f"pos_{index}"]) if f"pos_{index}" in z.files else None
    except (OSError, ValueError, KeyError) as exc:
        raise DatasetError(f"{path}: garment {index} unreadable ({exc})") from None
    return text, pos


def read_shard(path: Path) -> tuple[list[GarmentRecord], dict[int, str], dict[int, np.ndarray]]:
    """(records, pattern JSON per index, draped positions (N, 3) float32 cm per accepted
    index) of one shard."""
    records = read_meta(path)
    patterns, positions = {}, {}
    try:
        with open_npz(path) as z:
            for r in records:
                if f"pattern_{r.index}" in z.files:
                    patterns[r.index] = z[f"pattern_{r.index}"].tobytes().decode()
                if r.accepted:
                    positions[r.index] = decode_positions(z[f"pos_{r.index}"])
    except (OSError, ValueError, KeyError) as exc:
        raise DatasetError(f"{path}: unreadable shard ({exc})") from None
    return records, patterns, positions
