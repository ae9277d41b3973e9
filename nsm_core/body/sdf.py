"""Signed distance to the body, sampled on a regular grid, read back by trilinear interpolation."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

# The grid is stored as int16 in units of SDF_QUANTUM cm: exact to 0.005 cm, half the
# size of float32, and it still spans ±327 cm, far more than any grid reaches.
SDF_QUANTUM = 0.01
SDF_FORMAT = 1


@dataclass(frozen=True)
class SDFGrid:
    """Signed distances `values` (nx, ny, nz) float32 cm at `origin + spacing * (i, j, k)`."""

    origin: np.ndarray  # (3,) float64, cm: the sample (0, 0, 0)
    spacing: float  # cm between samples, the same on every axis
    values: np.ndarray  # (nx, ny, nz) float32, cm, negative inside

    @property
    def upper(self) -> np.ndarray:
        """(3,) float64, cm: the last sample of the grid."""
        return self.origin + self.spacing * (np.asarray(self.values.shape) - 1)

    def __call__(self, points: np.ndarray) -> np.ndarray:
        """Signed distance (N,) float64 cm at `points` (N, 3) cm; negative inside the body.

        Outside the grid box the value at the nearest box point plus the distance to it
        is returned: an upper bound that stays positive and grows like the true distance.
        """
        p = np.asarray(points, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] != 3:
            raise ValueError(f"points must have shape (N, 3), got {p.shape}")
        clamped = np.clip(p, self.origin, self.upper)
        outside = np.linalg.norm(p - clamped, axis=1)

        g = (clamped - self.origin) / self.spacing
        shape = np.asarray(self.values.shape)
        # The lower corner is kept one below the last sample so that i0 + 1 stays valid.
        i0 = np.clip(np.floor(g).astype(np.int64), 0, shape - 2)
        t = g - i0
        x0, y0, z0 = i0[:, 0], i0[:, 1], i0[:, 2]
        tx, ty, tz = t[:, 0], t[:, 1], t[:, 2]
        v = self.values

        def lerp(a: np.ndarray, b: np.ndarray, w: np.ndarray) -> np.ndarray:
            return a + (b - a) * w

        c00 = lerp(v[x0, y0, z0], v[x0 + 1, y0, z0], tx)
        c10 = lerp(v[x0, y0 + 1, z0], v[x0 + 1, y0 + 1, z0], tx)
        c01 = lerp(v[x0, y0, z0 + 1], v[x0 + 1, y0, z0 + 1], tx)
        c11 = lerp(v[x0, y0 + 1, z0 + 1], v[x0 + 1, y0 + 1, z0 + 1], tx)
        inside_value = lerp(lerp(c00, c10, ty), lerp(c01, c11, ty), tz)
        return inside_value.astype(np.float64) + outside

    def to_arrays(self) -> dict[str, np.ndarray]:
        """The arrays `save_npz` writes (quantised values, origin, spacing, format)."""
        q = np.round(self.values.astype(np.float64) / SDF_QUANTUM)
        if np.abs(q).max() > np.iinfo(np.int16).max:
            raise ValueError("signed distance too large to quantise as int16")
        return {
            "format": np.array(SDF_FORMAT, dtype=np.int32),
            "origin": np.asarray(self.origin, dtype=np.float64),
            "spacing": np.array(self.spacing, dtype=np.float64),
            "quantum": np.array(SDF_QUANTUM, dtype=np.float64),
            "values": q.astype(np.int16),
        }

    @staticmethod
    def from_arrays(arrays: dict[str, np.ndarray] | np.lib.npyio.NpzFile) -> SDFGrid:
        """Rebuild the grid from what `to_arrays` gave; raises KeyError/ValueError if malformed."""
        fmt = np.asarray(arrays["format"]).item()
        if fmt != SDF_FORMAT:
            raise ValueError(f"unknown SDF format {fmt}")
        origin = np.asarray(arrays["origin"], dtype=np.float64)
        spacing = float(np.asarray(arrays["spacing"]).item())
        values = np.asarray(arrays["values"])
        if origin.shape != (3,) or values.ndim != 3 or min(values.shape) < 2:
            raise ValueError("bad SDF grid shapes")
        if not (spacing > 0 and np.isfinite(origin).all()):
            raise ValueError("bad SDF grid origin/spacing")
        values = (
            values.astype(np.float32) * np.float32(np.asarray(arrays["quantum"]).item())
        ).astype(np.float32)
        return SDFGrid(origin=origin, spacing=spacing, values=values)

    @staticmethod
    def load(path: Path) -> SDFGrid:
        """Read a grid written by the body build (`body_sdf.npz`)."""
        with np.load(path, allow_pickle=False) as data:
            return SDFGrid.from_arrays({k: data[k] for k in data.files})
