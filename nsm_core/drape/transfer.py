"""Moving between a box mesh and an NSM readout mesh (both carry panel-local pattern UVs).

The physics refine starts the solver from the NSM prediction: each box vertex takes the
readout surface's position at the same pattern point.
"""

from __future__ import annotations

import numpy as np
import trimesh
from scipy.spatial import cKDTree

from ..readout import ReadoutMesh
from .boxmesh import BoxMesh

_IDW_K = 4  # readout vertices blended per box vertex


def readout_from_box(box: BoxMesh, positions: np.ndarray | None = None) -> ReadoutMesh:
    """A box mesh (welded positions (N, 3) cm, default at rest) as a ReadoutMesh.

    Uses the box's panel table, so every panel keeps its own vertices; the two sides of a
    seam are separate vertices at the same place, listed in `seam_pairs`, as in the NSM
    readout. `slot_id` is −1 (a box mesh has no slots).
    """
    pos = box.vertices if positions is None else np.asarray(positions, dtype=np.float64)
    verts = pos[box.panel_vert_to_vertex]
    mesh = trimesh.Trimesh(vertices=verts, faces=box.panel_faces, process=False)
    n = len(verts)
    return ReadoutMesh(mesh=mesh, panel_id=box.panel_vert_panel.copy(),
                       slot_id=np.full(n, -1, dtype=np.int64), uv=box.panel_verts.copy(),
                       seam_pairs=box.stitch_pairs.copy(), panel_names=list(box.panel_names))


def init_from_readout(box: BoxMesh, readout: ReadoutMesh) -> np.ndarray:
    """Start positions (N, 3) cm for `box`'s welded vertices, taken from an NSM mesh.

    Each box vertex takes the position of the readout surface at the same pattern point:
    inverse-distance blend of the K readout vertices of the same panel nearest in
    panel-local 2D (both meshes carry pattern UVs in cm). A panel the readout lacks (not
    encodable) stays at its rest placement.
    """
    out = box.vertices.copy()
    rv = np.asarray(readout.mesh.vertices, dtype=np.float64)
    rpid = np.asarray(readout.panel_id)
    for p, name in enumerate(box.panel_names):
        sel = np.nonzero(box.panel_id == p)[0]
        if len(sel) == 0:
            continue
        if name in readout.panel_names:
            rsel = np.nonzero(rpid == readout.panel_names.index(name))[0]
        else:
            rsel = np.zeros(0, dtype=np.int64)
        if len(rsel) == 0:
            continue
        k = min(_IDW_K, len(rsel))
        dist, j = cKDTree(readout.uv[rsel]).query(box.uv[sel], k=k)
        dist, j = dist.reshape(len(sel), k), j.reshape(len(sel), k)
        w = 1.0 / np.maximum(dist, 1e-6) ** 2
        w /= w.sum(1, keepdims=True)
        out[sel] = np.einsum("nk,nkd->nd", w, rv[rsel][j])
    return out
