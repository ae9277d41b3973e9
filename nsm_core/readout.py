"""Readout (the paper's appendix): UV-position maps + pattern outlines + stitches → one mesh.

Per panel: texel centres inside the outline become inner vertices, each edge gets a fixed
number of boundary samples (the same on both sides of a stitch), a constrained Delaunay
triangulation joins them in 2D, and every vertex takes its 3D position by bilinear
lookup in the panel's map. Seam strips then join the samples of every stitched pair,
so the garment is one connected mesh with no gaps.

Seam closure: the decoder predicts each panel's map on its own, so the two sides of a
stitch disagree by about a centimetre (they read out to within 0.1 cm from ground-truth
maps). The readout then moves every group of stitched vertices to its mean position and
carries that displacement into each panel with a Gaussian falloff over the 2D pattern
distance to the seam (SEAM_BLEND_CM), so seams close without a crease. The gaps before
closing stay on the result (`raw_seam_gaps`): they are the decoder's own seam error.

Outline samples sit up to a texel beyond the last masked texel centre, so the map is
extended past its mask to first order (nearest masked value + its finite-difference
slope): with the nearest value alone, every outline vertex was pulled about half a texel
into its panel, and the two sides of a seam about a texel apart (1.3 cm median at 64²).

A frame coarser than MAX_SPACING_CM per texel (the wide skirt panels at 64²) gets its
inner vertices on a sub-texel lattice, and the boundary samples follow, so no panel's
triangles are much longer than the rest (welded max edge ≤ 4× the median).

Safety net (`nsm_core.clearance`, after the seams close): spike vertices rebuilt from
their neighbours, every vertex pushed ≥ 0.3 cm outside the body by a smooth remap of its
distance, and normals summed across closed seams. `ReadoutMesh.safety` says what moved.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import triangle
import trimesh
from scipy import ndimage
from scipy.sparse import coo_matrix, csr_matrix
from scipy.sparse.csgraph import connected_components

from .clearance import CLEARANCE_CM, SafetyReport, safety_net
from .lru import LRU
from .panels import slots_of
from .pattern.geometry import edge_length, sample_edge, signed_area, wind_faces
from .pattern.model import EdgeRef, SewingPattern
from .pattern.stitching import sample_counts, stitch_reversed
from .uv.frames import SlotFrame, is_mirrored
from .uv.garment import pattern_frames
from .uv.maps import bilinear_taps

MIN_EDGE_SAMPLES = 3
EXTEND_REACH = 3  # texels (L1 distance / 2): how far past the mask the slope is used
SEAM_BLEND_CM = 4.0  # σ of the falloff that carries seam closure into a panel
BLEND_NEIGHBOURS = 12  # stitched vertices whose moves a vertex follows
# Inner vertices of a panel whose frame is coarser than this (cm per texel) sit on a
# sub-texel lattice, so its triangles stay near the size of the others' (the dress skirt
# at 64² has 4 cm texels: edges up to 8× the median before).
MAX_SPACING_CM = 2.0


@dataclass
class ReadoutMesh:
    """The read-out garment: `mesh` (trimesh, cm) plus per-vertex `panel_id` (V,),
    `slot_id` (V,) (index into registry slot order), `uv` (V, 2) panel-local pattern cm,
    `seam_pairs` (K, 2) vertex index pairs that a stitch joins, and `raw_seam_gaps` (K,)
    cm: each pair's distance before seam closure (None when it was not closed); `normals`
    (V, 3) smooth shading normals (also the mesh's `vertex_normals`) and `safety` what the
    safety net (`nsm_core.clearance`) changed, when it ran."""

    mesh: trimesh.Trimesh
    panel_id: np.ndarray
    slot_id: np.ndarray
    uv: np.ndarray
    seam_pairs: np.ndarray
    panel_names: list[str]
    raw_seam_gaps: np.ndarray | None = None
    normals: np.ndarray | None = None
    safety: SafetyReport | None = None


@lru_cache(maxsize=8)
def _texel_grid(res: int) -> tuple[np.ndarray, np.ndarray]:
    """(R, R) int row and column index grids."""
    rows, cols = np.mgrid[0:res, 0:res]
    return rows, cols


@dataclass(frozen=True)
class _Extension:
    """Where each unmasked texel near a mask takes its value from (depends on the mask only)."""

    ri: np.ndarray
    ci: np.ndarray
    band: tuple[np.ndarray, np.ndarray]
    src: tuple[np.ndarray, np.ndarray]
    right: np.ndarray
    left: np.ndarray
    down: np.ndarray
    up: np.ndarray
    offset: tuple[np.ndarray, np.ndarray]


_PLANS: LRU[_Extension | None] = LRU(64)


def _extension_plan(mask: np.ndarray) -> _Extension | None:
    """The nearest-texel and slope stencils of `extend_first_order` for one mask (memoised:
    the mask of an unchanged panel is the same from one edit to the next)."""
    def compute() -> _Extension | None:
        if mask.all() or not mask.any():
            return None
        res = mask.shape[0]
        ri, ci = ndimage.distance_transform_edt(~mask, return_distances=False,
                                                return_indices=True)
        rows, cols = _texel_grid(res)
        dr, dc = rows - ri, cols - ci
        # Only the band that bilinear lookups inside an outline can reach: far out, a slope
        # extrapolated from noisy decoder output would only add error.
        band = (np.abs(dr) + np.abs(dc) <= 2 * EXTEND_REACH) & ~mask
        br, bc = np.nonzero(band)
        r, c = ri[br, bc], ci[br, bc]
        right = np.minimum(c + 1, res - 1)
        left = np.maximum(c - 1, 0)
        down = np.minimum(r + 1, res - 1)
        up = np.maximum(r - 1, 0)
        ri, ci = ri.astype(np.int32), ci.astype(np.int32)  # kept per mask: half the memory
        return _Extension(ri, ci, (br, bc), (r, c), np.where(mask[r, right], right, c),
                          np.where(mask[r, left], left, c), np.where(mask[down, c], down, r),
                          np.where(mask[up, c], up, r), (dr[br, bc], dc[br, bc]))

    return _PLANS.get((mask.shape, mask.tobytes()), compute)


def extend_first_order(pos_map: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """(R, R, C) map whose unmasked texels near the mask take the nearest masked value plus
    its slope times the offset (further ones: the nearest value); masked texels unchanged.

    The slope at a masked texel is the central difference over its masked row / column
    neighbours (one-sided when only one is masked, 0 when none), in value per texel.
    """
    plan = _extension_plan(mask)
    if plan is None:
        return pos_map
    out = pos_map[plan.ri, plan.ci]
    (br, bc), (r, c), (dr, dc) = plan.band, plan.src, plan.offset
    gx = ((pos_map[r, plan.right] - pos_map[r, plan.left])
          / np.maximum(plan.right - plan.left, 1)[:, None])
    gy = ((pos_map[plan.down, c] - pos_map[plan.up, c])
          / np.maximum(plan.down - plan.up, 1)[:, None])
    out[br, bc] += dc[:, None] * gx + dr[:, None] * gy
    return out


def extension_stencils(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """`extend_first_order` as per-texel stencils: flat source texels (R², 5) and weights
    (R², 5) such that the extended map at texel t is Σ_k w[t, k] · map[src[t, k]] — the
    extension is linear in the map, so a readout can fold it into its lookups."""
    res = mask.shape[0]
    n = res * res
    src = np.zeros((n, 5), dtype=np.int64)
    w = np.zeros((n, 5))
    plan = _extension_plan(mask)
    w[:, 0] = 1.0
    if plan is None:
        src[:, 0] = np.arange(n)
        return src, w
    src[:, 0] = (plan.ri.astype(np.int64) * res + plan.ci).ravel()
    (br, bc), (r, c), (dr, dc) = plan.band, plan.src, plan.offset
    at = br * res + bc
    sx = dc / np.maximum(plan.right - plan.left, 1)
    sy = dr / np.maximum(plan.down - plan.up, 1)
    for k, (col, val) in enumerate(((r * res + plan.right, sx), (r * res + plan.left, -sx),
                                    (plan.down * res + c, sy), (plan.up * res + c, -sy)),
                                   start=1):
        src[at, k] = col
        w[at, k] = val
    return src, w


def lookup_operator(texel: np.ndarray, mask: np.ndarray) -> csr_matrix:
    """Sparse (N, R²) matrix: bilinear lookups at texel coords (N, 2) of the map extended
    past `mask` (R, R) to first order, applied to the flat (R², 3) map."""
    res = mask.shape[0]
    idx, w = bilinear_taps(texel, res)
    src, sw = extension_stencils(mask)
    cols = src[idx].reshape(len(idx), -1)  # (N, 4·5)
    vals = (w[:, :, None] * sw[idx]).reshape(len(idx), -1)
    indptr = np.arange(0, cols.size + 1, cols.shape[1])
    op = csr_matrix((vals.ravel(), cols.ravel(), indptr), shape=(len(idx), res * res))
    op.sum_duplicates()  # most texels are inside the mask: one entry, four zeros
    op.eliminate_zeros()
    return op


def _mirror(points: np.ndarray, mirrored: bool) -> np.ndarray:
    """Panel-local 2D points (N, 2) cm ↔ the slot's canonical layout (its own inverse)."""
    return points * [-1.0, 1.0] if mirrored else points


_LENGTHS: LRU[tuple[float, ...]] = LRU(512)


def _edge_lengths(panel) -> tuple[float, ...]:
    """Arc length (cm) of each of a panel's edges, memoised on its 2D shape."""
    return _LENGTHS.get(panel.geometry_key(),
                        lambda: tuple(edge_length(panel, e) for e in panel.edges))


def _edge_counts(pattern: SewingPattern, spacing: float) -> dict[EdgeRef, int]:
    """Boundary samples per edge (endpoints included): equal across each stitch."""
    return sample_counts(pattern, spacing, MIN_EDGE_SAMPLES, every_edge=True,
                         lengths=_edge_lengths)


def _panel_mesh(pattern: SewingPattern, name: str, frame: SlotFrame, mask: np.ndarray,
                counts: dict[EdgeRef, int], grid_step: int, mirrored: bool):
    """2D vertices (panel-local cm), faces wound like the loop, and the boundary index of
    each edge's samples (start..end inclusive)."""
    panel = pattern.panels[name]
    res = mask.shape[0]
    boundary: list[np.ndarray] = []
    edge_idx: list[np.ndarray] = []
    for i, e in enumerate(panel.edges):
        pts = sample_edge(panel, e, counts[EdgeRef(name, i)])
        start = sum(len(b) for b in boundary)
        boundary.append(pts[:-1])
        edge_idx.append(np.arange(start, start + len(pts)))
    bnd = np.concatenate(boundary)
    nb = len(bnd)
    edge_idx = [np.where(ix == nb, 0, ix) for ix in edge_idx]  # last sample closes the loop
    # Inner vertices: texel centres of the mask, one texel in from its edge (no slivers
    # against the boundary samples) and inside this outline (the mask may come from PCA).
    canon_bnd = _mirror(bnd, mirrored)
    cpt = frame.cm_per_texel(res)
    sub = _subdivision(cpt)
    if sub > 1 and grid_step == 1:
        cand = _sub_lattice(mask, frame, sub, canon_bnd, cpt / sub)
    else:
        inner_mask = ndimage.binary_erosion(mask)
        if grid_step > 1:
            step = np.zeros_like(inner_mask)
            step[::grid_step, ::grid_step] = True
            inner_mask &= step
        rows, cols = np.nonzero(inner_mask)
        cand = frame.from_texel(np.stack([cols + 0.5, rows + 0.5], 1), res)
    if len(cand) and sub == 1:
        from matplotlib.path import Path as MplPath

        cand = cand[MplPath(canon_bnd).contains_points(cand, radius=-0.3 * frame.cm_per_texel(res))]
    inner = _mirror(cand, mirrored)
    verts = np.concatenate([bnd, inner]) if len(inner) else bnd
    seg = np.stack([np.arange(nb), (np.arange(nb) + 1) % nb], 1)
    t = triangle.triangulate({"vertices": verts, "segments": seg}, "pQ")
    if len(t["vertices"]) != len(verts):
        # Triangle added Steiner points on crossing segments: keep its vertex list.
        verts = t["vertices"]
    faces = t["triangles"].astype(np.int32)  # memoised per panel: half the memory
    # Wind faces like the panel loop (outward normals for CCW-from-outside loops).
    faces = wind_faces(verts, faces, signed_area(bnd) > 0)
    return verts, faces, edge_idx


def _subdivision(cm_per_texel: float) -> int:
    """Inner lattice points per texel side for a frame of this resolution (1: texel centres)."""
    return max(1, int(np.ceil(cm_per_texel / MAX_SPACING_CM - 1e-9)))


def _sub_lattice(mask: np.ndarray, frame: SlotFrame, sub: int, outline: np.ndarray,
                 step: float) -> np.ndarray:
    """Canonical-layout points (N, 2) cm of a `sub`×`sub` lattice in every masked texel,
    kept when inside `outline` (B, 2) and at least ~0.6 `step` cm from it (no slivers
    against the boundary samples)."""
    from matplotlib.path import Path as MplPath
    from scipy.spatial import cKDTree

    res = mask.shape[0]
    rows, cols = np.nonzero(ndimage.binary_dilation(mask))
    f = (np.arange(sub) + 0.5) / sub
    fx, fy = np.meshgrid(f, f)
    tex = np.stack([(cols[:, None] + fx.ravel()).ravel(), (rows[:, None] + fy.ravel()).ravel()], 1)
    cand = frame.from_texel(tex, res)
    if not len(cand):
        return cand
    cand = cand[MplPath(outline).contains_points(cand)]
    # Boundary densified to half a step: the distance to its samples then overestimates
    # the distance to the outline by at most ~0.3 step.
    nxt = np.roll(outline, -1, axis=0)
    seg = np.linalg.norm(nxt - outline, axis=1)
    k = np.maximum(1, np.ceil(seg / (0.5 * step)).astype(int))
    t = np.concatenate([np.arange(n) / n for n in k])
    start = np.repeat(outline, k, axis=0)
    dense = start + (np.repeat(nxt, k, axis=0) - start) * t[:, None]
    far = cKDTree(dense).query(cand)[0] >= 0.6 * step
    return cand[far]


_PANELS: LRU[tuple] = LRU(128)


@dataclass(frozen=True)
class _SeamBlend:
    """How seam closure reaches into one panel: its stitched boundary vertices `seam`,
    the vertices `rows` near them, and sparse weights (len(rows), len(seam)) (panel-local
    ids)."""

    seam: np.ndarray
    rows: np.ndarray
    weights: csr_matrix


def _seam_blend(verts2: np.ndarray, edge_idx: list[np.ndarray], stitched: tuple[int, ...],
                sigma: float = SEAM_BLEND_CM) -> _SeamBlend:
    """Normalised Gaussian weights over the 2D distance (cm) to the stitched vertices, times
    a falloff in the distance to the nearest one: 1 at the seam, 0 far inside the panel."""
    if not stitched:
        empty = np.zeros(0, dtype=np.int64)
        return _SeamBlend(empty, empty, csr_matrix((0, 0), dtype=np.float32))
    seam = np.unique(np.concatenate([edge_idx[i] for i in stitched]))
    others = np.setdiff1d(np.arange(len(verts2)), seam)
    a, b = verts2[others], verts2[seam]
    d2 = np.maximum((a * a).sum(1)[:, None] + (b * b).sum(1)[None, :] - 2.0 * a @ b.T, 0.0)
    dmin2 = d2.min(axis=1)
    near = dmin2 < (3.0 * sigma) ** 2
    d2, dmin2 = d2[near], dmin2[near]
    # Memoised per panel, so keep it small: the BLEND_NEIGHBOURS nearest stitched vertices
    # of each vertex carry nearly all of its Gaussian weight.
    k = min(BLEND_NEIGHBOURS, len(seam))
    cols = np.argpartition(d2, k - 1, axis=1)[:, :k]
    dk = np.take_along_axis(d2, cols, axis=1)
    g = np.exp(-(dk - dmin2[:, None]) / (2 * sigma ** 2))  # shifted: no underflow
    w = g / g.sum(axis=1, keepdims=True) * np.exp(-dmin2 / (2 * sigma ** 2))[:, None]
    n = len(w)
    weights = csr_matrix((w.astype(np.float32).ravel(), cols.astype(np.int32).ravel(),
                          np.arange(0, n * k + 1, k)), shape=(n, len(seam)))
    return _SeamBlend(seam, others[near], weights)


def _prepared_panel(pattern: SewingPattern, name: str, frame: SlotFrame, mask: np.ndarray,
                    counts: dict[EdgeRef, int], grid_step: int, stitched: tuple[int, ...]
                    ) -> tuple:
    """The 2D part of a panel's readout — vertices, faces, edge samples, the map lookup
    operator, seam blend of its `stitched` edges — memoised on everything it depends on, so a drag
    re-triangulates one panel only."""
    panel = pattern.panels[name]
    n_edge = tuple(counts[EdgeRef(name, i)] for i in range(len(panel.edges)))

    def compute() -> tuple:
        mirrored = is_mirrored(panel)  # once per panel: it samples the whole outline
        verts2, faces, edge_idx = _panel_mesh(pattern, name, frame, mask, counts, grid_step,
                                              mirrored)
        tex = frame.to_texel(_mirror(verts2, mirrored), mask.shape[0])
        # The panel's edges and their pattern lengths: the safety net's spike test.
        edges = np.unique(np.sort(faces[:, [[0, 1], [1, 2], [2, 0]]].reshape(-1, 2), axis=1),
                          axis=0).astype(np.int32)
        rest = np.linalg.norm(verts2[edges[:, 0]] - verts2[edges[:, 1]],
                              axis=1).astype(np.float32)
        return (verts2, faces, edge_idx, lookup_operator(tex, mask),
                _seam_blend(verts2, edge_idx, stitched), (edges, rest))

    key = (panel.geometry_key(), n_edge, frame, mask.shape, mask.tobytes(), grid_step,
           stitched)
    return _PANELS.get(key, compute)


def close_seams(vertices: np.ndarray, pairs: np.ndarray,
                blends: list[tuple[int, _SeamBlend]]) -> np.ndarray:
    """Vertices (V, 3) with every group of stitched vertices (joined through `pairs`
    (K, 2)) at its mean and the moves carried into each panel by its (offset, blend)."""
    n = len(vertices)
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    _, label = connected_components(graph, directed=False)
    on_seam = np.unique(pairs)
    lab = label[on_seam]
    sums = np.zeros((n, 3))
    np.add.at(sums, lab, vertices[on_seam])
    target = sums[lab] / np.bincount(lab, minlength=n)[lab, None]
    move = np.zeros_like(vertices)
    move[on_seam] = target - vertices[on_seam]
    out = vertices.copy()
    for offset, b in blends:
        if len(b.rows):
            out[offset + b.rows] += b.weights @ move[offset + b.seam]
    out[on_seam] = target
    return out


def _strip(ia: np.ndarray, ib: np.ndarray) -> np.ndarray:
    """Triangles (2(n−1), 3) joining two equally long vertex index polylines.

    `ia` runs along its panel's loop, `ib` against its own: the strip then takes each
    boundary edge in the opposite direction to the panel face beside it, which keeps
    the orientation consistent across the seam.
    """
    tris = []
    for k in range(len(ia) - 1):
        tris.append([ia[k + 1], ia[k], ib[k]])
        tris.append([ia[k + 1], ib[k], ib[k + 1]])
    return np.array(tris, dtype=np.int64).reshape(-1, 3)


def readout(pattern: SewingPattern, maps: dict[str, np.ndarray], masks: dict[str, np.ndarray],
            frames: dict[str, SlotFrame] | None = None, spacing: float | None = None,
            grid_step: int = 1, close: bool = True, safety: bool = True,
            clearance: float | None = CLEARANCE_CM) -> ReadoutMesh:
    """One mesh (cm) from per-slot position maps (R, R, 3) and masks (R, R) of a pattern.

    `spacing` (cm) sets boundary sampling (default: one texel of the coarsest slot frame,
    or its sub-texel lattice step where that frame is coarser than MAX_SPACING_CM).
    Panels without a map are left out (with their seams). `close` closes the seams (module
    docstring); without it the seam strips keep the width the maps give them. `safety`
    runs the safety net after closing: spikes repaired, every vertex ≥ `clearance` cm
    outside the body (None: no push), smooth normals (`nsm_core.clearance`).
    """
    from .panels import load_registry

    frames = pattern_frames(pattern, frames)
    reg = load_registry()
    slot_index = {s: i for i, s in enumerate(reg.slot_names)}
    assign = slots_of(pattern)
    res = next(iter(maps.values())).shape[0]
    if spacing is None:
        spacing = max(frames[a.slot].cm_per_texel(res) / _subdivision(
            frames[a.slot].cm_per_texel(res)) for a in assign.values())
    counts = _edge_counts(pattern, spacing)
    names = list(pattern.panels)
    present = {n for n in names if n in assign and assign[n].slot in maps}
    stitched: dict[str, set[int]] = {n: set() for n in names}
    for s in pattern.stitches:
        if s.a.panel in present and s.b.panel in present:
            stitched[s.a.panel].add(s.a.edge)
            stitched[s.b.panel].add(s.b.edge)
    all_v, all_f, all_e, all_rest, pid, sid, uvs, blends = [], [], [], [], [], [], [], []
    edge_vertices: dict[EdgeRef, np.ndarray] = {}
    offset = 0
    for name in names:
        if name not in present:
            continue
        a = assign[name]
        frame = frames[a.slot]
        verts2, faces, edge_idx, lookup, blend, (pedges, rest) = _prepared_panel(
            pattern, name, frame, masks[a.slot], counts, grid_step,
            tuple(sorted(stitched[name])))
        blends.append((offset, blend))
        pmap = np.asarray(maps[a.slot])
        pos = lookup @ pmap.reshape(-1, pmap.shape[-1]).astype(np.float64)
        all_v.append(pos)
        all_f.append(faces.astype(np.int64) + offset)
        all_e.append(pedges.astype(np.int64) + offset)
        all_rest.append(rest)
        pid.append(np.full(len(pos), names.index(name)))
        sid.append(np.full(len(pos), slot_index[a.slot]))
        uvs.append(verts2)
        for i, ix in enumerate(edge_idx):
            edge_vertices[EdgeRef(name, i)] = ix + offset
        offset += len(pos)
    if not all_v:
        raise ValueError("no panel of the pattern has a map to read out")
    V = np.concatenate(all_v)
    seam_faces, pairs = [], []
    # The pairing the training data was baked with (the box mesh's), not the prediction's.
    for s, rev in zip(pattern.stitches, stitch_reversed(pattern), strict=True):
        if s.a not in edge_vertices or s.b not in edge_vertices:
            continue
        ia, ib = edge_vertices[s.a], edge_vertices[s.b]
        if rev:
            ib = ib[::-1]
        seam_faces.append(_strip(ia, ib))
        pairs.append(np.stack([ia, ib], 1))
    P = np.concatenate(pairs) if pairs else np.zeros((0, 2), np.int64)
    raw_gaps = None
    if close and len(P):
        raw_gaps = np.linalg.norm(V[P[:, 0]] - V[P[:, 1]], axis=1)
        V = close_seams(V, P, blends)
    F = np.concatenate(all_f + seam_faces)
    UV = np.concatenate(uvs)
    normals, report = None, None
    if safety:
        # Open seams keep their gaps: only closed pairs are held together.
        held = P if close else np.zeros((0, 2), np.int64)
        V, normals, report = safety_net(V, F, UV, np.concatenate(all_e), held, clearance,
                                        rest=np.concatenate(all_rest))
    mesh = trimesh.Trimesh(vertices=V, faces=F, process=False)
    if normals is not None:
        mesh.vertex_normals = normals  # type: ignore[method-assign]  # (trimesh: a settable cache)
    return ReadoutMesh(mesh, np.concatenate(pid), np.concatenate(sid), UV, P, names, raw_gaps,
                       normals, report)
