"""Masks and UV-position / normal maps of one panel in its slot frame."""

from __future__ import annotations

import numpy as np
from matplotlib import tri as mtri
from matplotlib.path import Path as MplPath
from scipy import ndimage


def texel_centres(res: int) -> np.ndarray:
    """(res·res, 2) texel centres as (col, row) continuous coords, row-major."""
    r, c = np.mgrid[0:res, 0:res]
    return np.stack([c.ravel() + 0.5, r.ravel() + 0.5], axis=1)


def rasterize_mask(outline_texel: np.ndarray, res: int) -> np.ndarray:
    """(res, res) bool mask of texels whose centre lies inside the closed outline (K, 2) texels."""
    poly = np.asarray(outline_texel, dtype=np.float64)
    mask = np.zeros((res, res), dtype=bool)
    # Only texels in the outline's bounding box can be inside: test those alone.
    c0, r0 = np.clip(np.floor(poly.min(0)).astype(int), 0, res)
    c1, r1 = np.clip(np.ceil(poly.max(0)).astype(int), 0, res)
    if c1 <= c0 or r1 <= r0:
        return mask
    r, c = np.mgrid[r0:r1, c0:c1]
    pts = np.stack([c.ravel() + 0.5, r.ravel() + 0.5], axis=1)
    mask[r0:r1, c0:c1] = MplPath(poly).contains_points(pts).reshape(r1 - r0, c1 - c0)
    return mask


def bake_panel_maps(uv_texel: np.ndarray, faces: np.ndarray, positions: np.ndarray,
                    mask: np.ndarray, normals: np.ndarray | None = None
                    ) -> tuple[np.ndarray, np.ndarray | None]:
    """UV-position map (R, R, 3) cm (and normal map) of a draped panel mesh.

    `uv_texel` (V, 2) are the mesh's 2D vertices in texel coords, `faces` (F, 3) its
    triangles, `positions` (V, 3) cm the draped 3D vertices. Each masked texel takes
    the barycentric interpolation of its triangle; masked texels just outside the
    triangulation (the outline is polygonal) copy their nearest covered texel. Zero
    where the mask is 0.
    """
    res = mask.shape[0]
    t = mtri.Triangulation(uv_texel[:, 0], uv_texel[:, 1], np.asarray(faces))
    centres = texel_centres(res)
    finder = t.get_trifinder()
    tri_id = finder(centres[:, 0], centres[:, 1])
    fields = [positions] + ([normals] if normals is not None else [])
    out = []
    for f in fields:
        vals = np.zeros((res * res, 3))
        for k in range(3):
            interp = mtri.LinearTriInterpolator(t, f[:, k], trifinder=finder)
            v = interp(centres[:, 0], centres[:, 1])
            vals[:, k] = np.ma.filled(v, np.nan)
        out.append(vals.reshape(res, res, 3))
    covered = (np.asarray(tri_id) >= 0).reshape(res, res)
    need = mask & ~covered
    if need.any() and covered.any():
        _, (ri, ci) = ndimage.distance_transform_edt(~covered, return_indices=True)
        for m in out:
            m[need] = m[ri[need], ci[need]]
    for m in out:
        m[~mask] = 0.0
        np.nan_to_num(m, copy=False)
    pos_map = out[0].astype(np.float32)
    nor_map = None
    if normals is not None:
        n = out[1]
        norm = np.linalg.norm(n, axis=2, keepdims=True)
        nor_map = np.where(norm > 0, n / np.maximum(norm, 1e-12), 0).astype(np.float32)
    return pos_map, nor_map


def extend_map(pos_map: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Copy of a (R, R, C) map whose unmasked texels take their nearest masked value.

    Bilinear lookups at the outline then blend real values only, never the zeros outside.
    """
    if mask.all() or not mask.any():
        return pos_map.copy()
    _, (ri, ci) = ndimage.distance_transform_edt(~mask, return_indices=True)
    return pos_map[ri, ci]


def lookup_positions(pos_map: np.ndarray, texel: np.ndarray, mask: np.ndarray | None = None
                     ) -> np.ndarray:
    """Bilinear lookup (N, 3) of a (R, R, 3) map at continuous texel coords (N, 2) (col, row).

    With `mask`, the map is first extended past the outline (see `extend_map`).
    """
    if mask is not None:
        pos_map = extend_map(pos_map, mask)
    res = pos_map.shape[0]
    idx, w = bilinear_taps(texel, res)
    flat = pos_map.reshape(res * res, -1)
    return np.einsum("nk,nkc->nc", w, flat[idx])


def bilinear_taps(texel: np.ndarray, res: int) -> tuple[np.ndarray, np.ndarray]:
    """The four texels (N, 4) int, flat row-major, and weights (N, 4) of a bilinear lookup
    at continuous texel coords (N, 2) (col, row), clamped to the map's texel centres."""
    x = np.clip(np.asarray(texel[:, 0]) - 0.5, 0, res - 1)
    y = np.clip(np.asarray(texel[:, 1]) - 0.5, 0, res - 1)
    x0 = np.clip(np.floor(x).astype(np.int64), 0, res - 2)
    y0 = np.clip(np.floor(y).astype(np.int64), 0, res - 2)
    fx, fy = x - x0, y - y0
    i00 = y0 * res + x0
    idx = np.stack([i00, i00 + 1, i00 + res, i00 + res + 1], 1)
    w = np.stack([(1 - fx) * (1 - fy), fx * (1 - fy), (1 - fx) * fy, fx * fy], 1)
    return idx, w
