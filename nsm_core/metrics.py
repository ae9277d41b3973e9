"""Garment accuracy in cm: Chamfer distance, point-to-surface distance, and MGLE; and the
surface checks of the readout's safety net (max-edge ratio, share inside the body,
self-crossing edges).

MGLE (the NSM paper's mean geodesic length error): K corresponding points on the two
garments (same panel, same 2D pattern position), heat-method geodesic distances between
every pair on each mesh (Crane et al. 2017, via potpourri3d), mean absolute difference.
The normal error compares the two surfaces' vertex normals at corresponding points.
"""

from __future__ import annotations

import numpy as np
import trimesh
from scipy.spatial import cKDTree

N_SAMPLES = 20000
MGLE_POINTS = 20
NORMAL_POINTS = 2000


def sample_surface(mesh: trimesh.Trimesh, n: int = N_SAMPLES, seed: int = 0) -> np.ndarray:
    """n points (n, 3) cm uniformly on the surface, reproducibly."""
    pts, _ = trimesh.sample.sample_surface(mesh, n, seed=seed)
    return np.asarray(pts)


def chamfer(a: trimesh.Trimesh, b: trimesh.Trimesh, n: int = 5000, seed: int = 0) -> float:
    """Symmetric Chamfer distance, cm: the mean of the two point-to-surface distances.

    Surface-based, so two identical garments read 0 (point cloud to point cloud, as
    `chamfer_points`, reads ~0.4 cm on them from the sampling alone).
    """
    return 0.5 * (point_to_surface(a, b, n, seed) + point_to_surface(b, a, n, seed + 1))


def chamfer_points(a: trimesh.Trimesh, b: trimesh.Trimesh, n: int = N_SAMPLES, seed: int = 0
                   ) -> float:
    """Point-cloud Chamfer distance, cm: mean of the two directed mean nearest distances."""
    pa, pb = sample_surface(a, n, seed), sample_surface(b, n, seed + 1)
    da = cKDTree(pb).query(pa)[0]
    db = cKDTree(pa).query(pb)[0]
    return float(0.5 * (da.mean() + db.mean()))


def surface_distances(a: trimesh.Trimesh, b: trimesh.Trimesh, n: int = 5000, seed: int = 0
                      ) -> np.ndarray:
    """(n,) distances, cm, from points sampled on `a` to the surface of `b`."""
    pts = sample_surface(a, n, seed)
    _, dist, _ = trimesh.proximity.closest_point(b, pts)
    return np.asarray(dist)


def point_to_surface(pred: trimesh.Trimesh, gt: trimesh.Trimesh, n: int = 5000,
                     seed: int = 0) -> float:
    """Mean distance, cm, from points sampled on `pred` to the surface of `gt`."""
    return float(np.mean(surface_distances(pred, gt, n, seed)))


def welded(mesh: trimesh.Trimesh) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(vertices, faces, old → new vertex index): coincident vertices (a closed seam's two
    sides) merged and the zero-width faces between them dropped, so geodesics cross seams.

    A vertex left without faces by the drop is dropped too (the heat method's mesh refuses
    unreferenced vertices: a v2 gpg jacket failed `nsm eval`); its old indices map to the
    nearest kept vertex."""
    v = np.asarray(mesh.vertices, dtype=np.float64)
    _, first, inverse = np.unique(np.round(v, 6), axis=0, return_index=True,
                                  return_inverse=True)
    inverse = inverse.reshape(-1)
    f = inverse[np.asarray(mesh.faces, dtype=np.int64)]
    f = f[(f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])]
    w = v[first]
    used = np.zeros(len(w), dtype=bool)
    used[f.ravel()] = True
    if used.all() or not used.any():
        return w, f, inverse
    kept = np.flatnonzero(used)
    compact = np.cumsum(used) - 1
    lost = np.flatnonzero(~used)
    from scipy.spatial import cKDTree

    compact[lost] = compact[kept[cKDTree(w[kept]).query(w[lost])[1]]]
    return w[kept], compact[f], compact[inverse]


def _geodesics(mesh: trimesh.Trimesh, sources: np.ndarray) -> np.ndarray:
    """(K, K) heat-method geodesic distances between source vertices, cm."""
    import potpourri3d as pp3d

    v, f, new = welded(mesh)
    solver = pp3d.MeshHeatMethodDistanceSolver(v, f)
    src = new[np.asarray(sources)]
    d = np.stack([solver.compute_distance(int(s))[src] for s in src])
    return 0.5 * (d + d.T)  # the heat method is not exactly symmetric


def corresponding_vertices(pred_panel: np.ndarray, pred_uv: np.ndarray, gt_panel: np.ndarray,
                           gt_uv: np.ndarray, k: int = MGLE_POINTS, seed: int = 0
                           ) -> tuple[np.ndarray, np.ndarray]:
    """K vertex pairs (pred index, gt index) at the same panel and nearest 2D pattern point."""
    rng = np.random.default_rng(seed)
    common = np.intersect1d(np.unique(pred_panel), np.unique(gt_panel))
    cand = np.nonzero(np.isin(pred_panel, common))[0]
    if len(cand) < 2:
        raise ValueError("the two garments share no panel")
    pick = rng.choice(cand, size=min(k, len(cand)), replace=False)
    gt_idx = np.empty(len(pick), dtype=np.int64)
    for p in np.unique(pred_panel[pick]):
        mine = pred_panel[pick] == p
        on = np.nonzero(gt_panel == p)[0]
        gt_idx[mine] = on[cKDTree(gt_uv[on]).query(pred_uv[pick[mine]])[1]]
    return pick, gt_idx



def normal_error(pred: trimesh.Trimesh, pred_panel: np.ndarray, pred_uv: np.ndarray,
                 gt: trimesh.Trimesh, gt_panel: np.ndarray, gt_uv: np.ndarray,
                 k: int = NORMAL_POINTS, seed: int = 0) -> float:
    """Mean angle, degrees, between the vertex normals of K corresponding points (same
    panel, nearest pattern point): how well the surface's orientation (folds, creases) is
    predicted, which the distances above barely see (0 = same, 90 = perpendicular)."""
    ip, ig = corresponding_vertices(pred_panel, pred_uv, gt_panel, gt_uv, k, seed)
    a = np.asarray(pred.vertex_normals)[ip]
    b = np.asarray(gt.vertex_normals)[ig]
    cos = np.einsum("ij,ij->i", a, b) / np.maximum(
        np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1), 1e-12)
    return float(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))).mean())


def mgle(pred: trimesh.Trimesh, pred_panel: np.ndarray, pred_uv: np.ndarray,
         gt: trimesh.Trimesh, gt_panel: np.ndarray, gt_uv: np.ndarray,
         k: int = MGLE_POINTS, seed: int = 0) -> float:
    """Mean geodesic length error, cm, over the K·(K−1)/2 pairs of corresponding points."""
    ip, ig = corresponding_vertices(pred_panel, pred_uv, gt_panel, gt_uv, k, seed)
    dp = _geodesics(pred, ip)
    dg = _geodesics(gt, ig)
    iu = np.triu_indices(len(ip), 1)
    return float(np.mean(np.abs(dp[iu] - dg[iu])))


# ---- surface checks (the readout's safety net) -------------------------------------------

def welded_edges(mesh: trimesh.Trimesh) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(vertices (W, 3) cm, faces (F', 3), unique edges (E, 2)) of the welded mesh."""
    v, f, _ = welded(mesh)
    e = np.unique(np.sort(f[:, [[0, 1], [1, 2], [2, 0]]].reshape(-1, 2), axis=1), axis=0)
    return v, f, e


def max_edge_ratio(mesh: trimesh.Trimesh) -> float:
    """Longest edge ÷ median edge of the welded mesh (closed seams merged): a spike or a
    tear at a hem shows as a ratio far above the ~2–3 of a clean readout."""
    v, _, e = welded_edges(mesh)
    if len(e) == 0:
        return 0.0
    length = np.linalg.norm(v[e[:, 0]] - v[e[:, 1]], axis=1)
    med = float(np.median(length))
    return float(length.max() / med) if med > 0 else float("inf")


def inside_share(mesh: trimesh.Trimesh | np.ndarray, sdf=None) -> float:
    """Share of vertices inside the body (signed distance < 0; default the body's grid)."""
    from .clearance import clearance_of

    v = np.asarray(mesh.vertices if hasattr(mesh, "vertices") else mesh, dtype=np.float64)
    if len(v) == 0:
        return 0.0
    return float(np.mean(clearance_of(v, sdf) < 0))


def _flatten_hits(hits) -> tuple[np.ndarray, np.ndarray]:
    """(query index, hit index) arrays from a cKDTree.query_ball_point list of lists."""
    counts = np.fromiter((len(h) for h in hits), dtype=np.int64, count=len(hits))
    qi = np.repeat(np.arange(len(hits)), counts)
    hi = np.fromiter((j for h in hits for j in h), dtype=np.int64, count=int(counts.sum()))
    return qi, hi


def self_crossing_edges(mesh: trimesh.Trimesh, eps: float = 1e-6) -> int:
    """How many edges of the welded mesh pass through one of its triangles (not one they
    share a vertex with): the surface crosses itself there."""
    return len(crossing_edges(mesh, eps)[1])


def crossing_edges(mesh: trimesh.Trimesh, eps: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """(welded vertices (W, 3) cm, the welded edges (C, 2) that pass through a triangle)."""
    v, f, e = welded_edges(mesh)
    if len(f) == 0 or len(e) == 0:
        return v, np.zeros((0, 2), np.int64)
    tri = v[f]
    centre = tri.mean(axis=1)
    radius = np.linalg.norm(tri - centre[:, None], axis=2).max(axis=1)
    p0, p1 = v[e[:, 0]], v[e[:, 1]]
    mid = 0.5 * (p0 + p1)
    half = 0.5 * np.linalg.norm(p1 - p0, axis=1)
    # Candidate (edge, face) pairs: centres within half the edge + the face's radius. One
    # radius for all would be as large as the longest spike, so the typical edges and faces
    # are paired in one C-level search and the few long edges / large faces apart.
    r_face, r_edge = np.percentile(radius, 95), np.percentile(half, 95)
    small_f, big_f = np.nonzero(radius <= r_face)[0], np.nonzero(radius > r_face)[0]
    small_e, big_e = np.nonzero(half <= r_edge)[0], np.nonzero(half > r_edge)[0]
    near = cKDTree(mid[small_e]).sparse_distance_matrix(
        cKDTree(centre[small_f]), r_edge + r_face + eps, output_type="ndarray")
    ei_parts, fi_parts = [small_e[near["i"]]], [small_f[near["j"]]]
    if len(big_e):
        q, h = _flatten_hits(cKDTree(centre[small_f]).query_ball_point(
            mid[big_e], half[big_e] + r_face + eps))
        ei_parts.append(big_e[q])
        fi_parts.append(small_f[h])
    if len(big_f):
        q, h = _flatten_hits(cKDTree(mid[small_e]).query_ball_point(
            centre[big_f], radius[big_f] + r_edge + eps))
        ei_parts.append(small_e[h])
        fi_parts.append(big_f[q])
        ei_parts.append(np.repeat(big_e, len(big_f)))
        fi_parts.append(np.tile(big_f, len(big_e)))
    ei, fi = np.concatenate(ei_parts), np.concatenate(fi_parts)
    if len(ei) == 0:
        return v, np.zeros((0, 2), np.int64)
    # (the four sets are disjoint) — keep pairs whose bounding balls really meet
    gap = mid[ei] - centre[fi]
    meet = np.einsum("ij,ij->i", gap, gap) <= (half[ei] + radius[fi] + eps) ** 2
    ei, fi = ei[meet], fi[meet]
    fe = f[fi]
    shares = ((fe == e[ei, 0:1]) | (fe == e[ei, 1:2])).any(axis=1)
    ei, fi = ei[~shares], fi[~shares]
    # Möller–Trumbore, segment version: strictly inside the triangle and the segment.
    a, b, c = v[f[fi, 0]], v[f[fi, 1]], v[f[fi, 2]]
    o = v[e[ei, 0]]
    d = v[e[ei, 1]] - o
    e1, e2 = b - a, c - a
    pv = np.cross(d, e2)
    det = np.einsum("ij,ij->i", e1, pv)
    ok = np.abs(det) > 1e-12
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    tv = o - a
    u = np.einsum("ij,ij->i", tv, pv) * inv
    qv = np.cross(tv, e1)
    w = np.einsum("ij,ij->i", d, qv) * inv
    t = np.einsum("ij,ij->i", e2, qv) * inv
    cross = ok & (u > eps) & (w > eps) & (u + w < 1 - eps) & (t > eps) & (t < 1 - eps)
    return v, e[np.unique(ei[cross])]
