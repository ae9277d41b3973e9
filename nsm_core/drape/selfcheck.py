"""Self-intersection of a draped cloth mesh: how many triangle pairs pass through each other.

Cloth without self-contact can fold through itself (a flared skirt's folds crossing); the
dataset filter counts such pairs and rejects drapes above a threshold. Two triangles that
share a vertex are neighbours, not a crossing, and are never counted.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree


def _segments_hit_triangles(p0: np.ndarray, p1: np.ndarray, a: np.ndarray, b: np.ndarray,
                            c: np.ndarray, eps: float = 1e-9) -> np.ndarray:
    """(K,) bool: segment p0→p1 crosses triangle abc (Möller–Trumbore), all (K, 3) arrays."""
    d = p1 - p0
    e1, e2 = b - a, c - a
    h = np.cross(d, e2)
    det = np.einsum("ij,ij->i", e1, h)
    ok = np.abs(det) > eps
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    s = p0 - a
    u = inv * np.einsum("ij,ij->i", s, h)
    q = np.cross(s, e1)
    v = inv * np.einsum("ij,ij->i", d, q)
    t = inv * np.einsum("ij,ij->i", e2, q)
    return ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0) & (t < 1)


def candidate_pairs(centres: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """(P, 2) int face pairs i < j whose bounding spheres (centres (F, 3), radii (F,)) may
    overlap. Most faces are small; the few large ones are queried one by one so that they
    do not blow up the search radius of all the others."""
    small = float(np.percentile(radii, 95))
    tree = cKDTree(centres)
    pairs = [tree.query_pairs(2.0 * small, output_type="ndarray")]
    for i in np.flatnonzero(radii > small):
        near = np.asarray(tree.query_ball_point(centres[i], radii[i] + radii.max()), dtype=np.int64)
        near = near[near != i]
        near = near[np.linalg.norm(centres[near] - centres[i], axis=1) <= radii[i] + radii[near]]
        pairs.append(np.stack([np.minimum(near, i), np.maximum(near, i)], axis=1))
    out = np.concatenate([p.reshape(-1, 2) for p in pairs]).astype(np.int64)
    return np.unique(out, axis=0) if len(out) else out.reshape(0, 2)


def crossing_pairs(vertices: np.ndarray, faces: np.ndarray, chunk: int = 200_000
                   ) -> np.ndarray:
    """(K, 2) int face pairs i < j (not sharing a vertex) that intersect.

    vertices (N, 3) cm, faces (F, 3) int. Candidate pairs come from a k-d tree over face
    centroids within the longest face diameter; each pair is tested exactly (an edge of
    one crossing the other).
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    none = np.zeros((0, 2), dtype=np.int64)
    if len(f) < 2:
        return none
    tri = v[f]
    cen = tri.mean(axis=1)
    rad = np.linalg.norm(tri - cen[:, None], axis=2).max(axis=1)
    pairs = candidate_pairs(cen, rad)
    if len(pairs) == 0:
        return none
    fa, fb = f[pairs[:, 0]], f[pairs[:, 1]]
    shared = (fa[:, :, None] == fb[:, None, :]).any(axis=(1, 2))
    pairs = pairs[~shared]
    hits = [none]
    for s in range(0, len(pairs), chunk):
        pr = pairs[s:s + chunk]
        ta, tb = tri[pr[:, 0]], tri[pr[:, 1]]
        hit = np.zeros(len(pr), dtype=bool)
        for x, y in ((ta, tb), (tb, ta)):
            for i, j in ((0, 1), (1, 2), (2, 0)):
                hit |= _segments_hit_triangles(x[:, i], x[:, j], y[:, 0], y[:, 1], y[:, 2])
        hits.append(pr[hit])
    return np.concatenate(hits)


def self_intersections(vertices: np.ndarray, faces: np.ndarray, chunk: int = 200_000) -> int:
    """Number of triangle pairs (not sharing a vertex) that intersect (`crossing_pairs`)."""
    return len(crossing_pairs(vertices, faces, chunk))


__all__ = ["crossing_pairs", "self_intersections"]
