"""Box mesh: every panel triangulated in 2D, placed in 3D, stitched edges welded.

Each panel is triangulated with Shewchuk's Triangle (constrained Delaunay with a
minimum-angle and maximum-area constraint) inside its outline. The outline is sampled per
edge; the two edges of every stitch are sampled with the same number of points, and the
points are paired a[i] ↔ b[n−1−i] (the Korosteleva convention: two counter-clockwise
loops meet with opposite directions) unless the 3D placement clearly says a[i] ↔ b[i].
Paired points become one vertex; its start position is the mean of the placed points, and
the faces next to the seam keep their 2D rest shape, so the solver pulls the seam shut.

Two vertex tables are kept:
- the *welded* table (`vertices`, `faces`): what the simulator moves, one vertex per
  seam point;
- the *panel* table (`panel_verts`, `panel_faces`): every panel's own 2D points, seam
  points once per side, so that a panel can be baked on its own. `panel_vert_to_vertex`
  maps the second to the first, and face f has the same corners in both tables.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import GeometryError, PatternError
from ..pattern.geometry import (
    edge_points_by_spacing,
    place_points,
    sample_edge,
    signed_area,
    wind_faces,
)
from ..pattern.model import EdgeRef, Panel, SewingPattern
from ..pattern.stitching import check_stitches, pairing_reversed, sample_counts

DEFAULT_EDGE_LENGTH = 1.5  # cm, target triangle edge length
DEFAULT_MIN_ANGLE = 25.0  # degrees, Triangle's quality bound ('q')


@dataclass
class BoxMesh:
    """A pattern's panels as one welded triangle mesh in their 3D placement (cm).

    Welded table: `vertices` (N, 3) float64 cm, `faces` (F, 3) int64, `panel_id` (N,)
    int64 index into `panel_names`, `uv` (N, 2) float64 cm (2D position in the panel
    `panel_id` names; a seam vertex has one 2D position per panel, see the panel table).

    Panel table: `panel_verts` (P, 2) float64 cm panel-local 2D points, `panel_vert_panel`
    (P,) int64, `panel_vert_to_vertex` (P,) int64 into `vertices`, `panel_faces` (F, 3)
    int64 into `panel_verts` (same faces, same corner order as `faces`).

    `face_panel` (F,) int64 panel of each face; `panel_face_ids[p]` the face indices of
    panel p. `stitch_pairs` (K, 2) int64: sewn point pairs as indices into `panel_verts`
    (a-side, b-side); both map to one welded vertex. `stitch_of_pair` (K,) int64 the
    stitch index of each pair. `panel_ccw` (n_panels,) bool: the panel loop runs
    counter-clockwise (faces are wound like their loop).
    """

    vertices: np.ndarray
    faces: np.ndarray
    panel_id: np.ndarray
    uv: np.ndarray
    panel_names: list[str]
    panel_verts: np.ndarray
    panel_vert_panel: np.ndarray
    panel_vert_to_vertex: np.ndarray
    panel_faces: np.ndarray
    face_panel: np.ndarray
    panel_face_ids: list[np.ndarray]
    stitch_pairs: np.ndarray
    stitch_of_pair: np.ndarray
    panel_ccw: np.ndarray
    edge_length: float = DEFAULT_EDGE_LENGTH
    stitch_reversed: list[bool] = field(default_factory=list)

    @property
    def n_vertices(self) -> int:
        """Number of welded vertices N."""
        return int(len(self.vertices))

    @property
    def seam_vertices(self) -> np.ndarray:
        """(S,) int64 sorted welded indices of every vertex on a stitched edge."""
        if len(self.stitch_pairs) == 0:
            return np.zeros(0, dtype=np.int64)
        return np.unique(self.panel_vert_to_vertex[self.stitch_pairs.ravel()])

    def rest_uv(self) -> np.ndarray:
        """(P, 2) float64 cm panel points with clockwise panels mirrored (u → −u).

        Every face then has positive area in this table: the simulator's rest shape.
        """
        flip = ~self.panel_ccw[self.panel_vert_panel]
        out = self.panel_verts.copy()
        out[flip, 0] *= -1.0
        return out

    def edges(self) -> tuple[np.ndarray, np.ndarray]:
        """Unique mesh edges (E, 2) int64 into `vertices` and their rest lengths (E,) cm.

        The rest length is the 2D length of the edge in its faces' panels; an edge along a
        seam has one length per side (they differ on a gathered seam): the longer counts.
        """
        corner = np.array([[0, 1], [1, 2], [2, 0]])
        e3 = self.faces[:, corner].reshape(-1, 2)
        e2 = self.panel_faces[:, corner].reshape(-1, 2)
        key = np.sort(e3, axis=1)
        length = np.linalg.norm(self.panel_verts[e2[:, 0]] - self.panel_verts[e2[:, 1]], axis=1)
        uniq, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
        rest = np.zeros(len(uniq))
        np.maximum.at(rest, inverse.ravel(), length)
        order = np.argsort(first, kind="stable")  # edges in order of first appearance
        return uniq[order], rest[order]

    def panel_mesh(self, panel: int | str, positions: np.ndarray | None = None
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One panel on its own: 3D points (n, 3) cm, 2D points (n, 2) cm, faces (f, 3).

        `positions` (N, 3) cm are welded vertex positions (default: `vertices`); seam
        points appear once in this panel, with this panel's 2D position.
        """
        p = self.panel_names.index(panel) if isinstance(panel, str) else int(panel)
        pos = self.vertices if positions is None else np.asarray(positions)
        fids = self.panel_face_ids[p]
        local = np.nonzero(self.panel_vert_panel == p)[0]
        remap = np.full(len(self.panel_verts), -1, dtype=np.int64)
        remap[local] = np.arange(len(local))
        faces = remap[self.panel_faces[fids]]
        return pos[self.panel_vert_to_vertex[local]], self.panel_verts[local], faces

    def to_trimesh(self, positions: np.ndarray | None = None):
        """A `trimesh.Trimesh` of the welded mesh at `positions` (N, 3) cm (no processing)."""
        import trimesh

        pos = self.vertices if positions is None else np.asarray(positions)
        return trimesh.Trimesh(vertices=pos, faces=self.faces, process=False)


class _UnionFind:
    """Disjoint sets over 0..n−1 whose root is always the smallest member."""

    def __init__(self, n: int):
        self.parent = np.arange(n)

    def find(self, i: int) -> int:
        root = i
        while self.parent[root] != root:
            root = self.parent[root]
        while self.parent[i] != root:
            self.parent[i], i = root, self.parent[i]
        return int(root)

    def union(self, i: int, j: int) -> None:
        ri, rj = self.find(i), self.find(j)
        if ri != rj:
            lo, hi = min(ri, rj), max(ri, rj)
            self.parent[hi] = lo


def _sample_outline(panel: Panel, name: str, counts: dict[EdgeRef, int], spacing: float
                    ) -> tuple[np.ndarray, list[np.ndarray]]:
    """Boundary points (B, 2) cm of a panel and, per edge, local indices start→end."""
    pts: list[np.ndarray] = []
    for k, edge in enumerate(panel.edges):
        ref = EdgeRef(name, k)
        if ref in counts:
            pts.append(sample_edge(panel, edge, counts[ref]))
        else:
            pts.append(edge_points_by_spacing(panel, edge, spacing))
    offsets = np.cumsum([0] + [len(p) - 1 for p in pts])
    total = int(offsets[-1])
    if total < 3:
        raise GeometryError("outline has fewer than 3 points", panel=name)
    boundary = np.concatenate([p[:-1] for p in pts])
    idx = [(offsets[k] + np.arange(len(p))) % total for k, p in enumerate(pts)]
    return boundary, idx


def _triangulate(boundary: np.ndarray, name: str, max_area: float, min_angle: float
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Constrained quality triangulation of a closed outline: points (n, 2), faces (f, 3).

    The first len(boundary) output points are the boundary points (Triangle keeps input
    order; 'Y' forbids new points on the boundary so stitched counts stay). Faces are
    counter-clockwise.
    """
    import triangle

    nb = len(boundary)
    seg = np.stack([np.arange(nb), (np.arange(nb) + 1) % nb], axis=1)
    d = np.linalg.norm(boundary - np.roll(boundary, -1, axis=0), axis=1)
    if np.any(d < 1e-9):
        raise GeometryError("outline has coincident consecutive points (zero-length edge?)",
                            panel=name)
    opts = f"pq{min_angle:.3f}a{max_area:.6f}YQ"
    try:
        out = triangle.triangulate({"vertices": boundary, "segments": seg}, opts)
    except Exception as exc:  # Triangle raises bare RuntimeErrors on bad input
        raise GeometryError(f"triangulation failed ({exc})", panel=name) from exc
    verts = np.asarray(out.get("vertices", np.zeros((0, 2))), dtype=np.float64)
    faces = np.asarray(out.get("triangles", np.zeros((0, 3))), dtype=np.int64)
    if len(faces) == 0 or len(verts) < nb or not np.allclose(verts[:nb], boundary):
        raise GeometryError("triangulation lost the outline (self-intersecting?)", panel=name)
    return verts, wind_faces(verts, faces)


def build_box_mesh(pattern: SewingPattern, edge_length: float = DEFAULT_EDGE_LENGTH,
                   min_angle: float = DEFAULT_MIN_ANGLE) -> BoxMesh:
    """Triangulate, place and weld a pattern into a BoxMesh (cm); deterministic.

    `edge_length` is the target triangle edge length in cm (max area √3/4·L²) and the
    boundary point spacing; `min_angle` is Triangle's minimum angle in degrees.
    """
    if not pattern.panels:
        raise PatternError("pattern has no panels")
    if not edge_length > 0:
        raise ValueError("edge_length must be positive")
    names = pattern.panel_order
    check_stitches(pattern)
    counts = sample_counts(pattern, edge_length)
    max_area = np.sqrt(3.0) / 4.0 * edge_length**2

    local_verts: list[np.ndarray] = []
    local_faces: list[np.ndarray] = []
    edge_idx: dict[str, list[np.ndarray]] = {}
    ccw: list[bool] = []
    for name in names:
        panel = pattern.panels[name]
        boundary, idx = _sample_outline(panel, name, counts, edge_length)
        area = signed_area(boundary)
        if abs(area) < 1e-9:
            raise GeometryError("panel has zero area", panel=name)
        verts, faces = _triangulate(boundary, name, max_area, min_angle)
        if area < 0:  # wind faces like the loop
            faces = faces[:, [0, 2, 1]]
        local_verts.append(verts)
        local_faces.append(faces)
        edge_idx[name] = idx
        ccw.append(bool(area > 0))

    offsets = np.cumsum([0] + [len(v) for v in local_verts])
    panel_verts = np.concatenate(local_verts)
    panel_vert_panel = np.concatenate([np.full(len(v), p, dtype=np.int64)
                                       for p, v in enumerate(local_verts)])
    placed = np.concatenate([place_points(pattern.panels[n], v)
                             for n, v in zip(names, local_verts, strict=True)])
    pid = {n: p for p, n in enumerate(names)}

    uf = _UnionFind(len(panel_verts))
    pairs: list[np.ndarray] = []
    pair_stitch: list[np.ndarray] = []
    reversed_: list[bool] = []
    for si, s in enumerate(pattern.stitches):
        ia = edge_idx[s.a.panel][s.a.edge] + offsets[pid[s.a.panel]]
        ib = edge_idx[s.b.panel][s.b.edge] + offsets[pid[s.b.panel]]
        rev = pairing_reversed(placed[ia], placed[ib], s.right_wrong)
        if rev:
            ib = ib[::-1]
        reversed_.append(rev)
        for i, j in zip(ia.tolist(), ib.tolist(), strict=True):
            uf.union(i, j)
        pairs.append(np.stack([ia, ib], axis=1))
        pair_stitch.append(np.full(len(ia), si, dtype=np.int64))

    roots = np.array([uf.find(i) for i in range(len(panel_verts))], dtype=np.int64)
    uniq_roots, to_vertex = np.unique(roots, return_inverse=True)  # roots sorted = first seen
    n = len(uniq_roots)
    vertices = np.zeros((n, 3))
    np.add.at(vertices, to_vertex, placed)
    vertices /= np.bincount(to_vertex, minlength=n)[:, None]

    all_faces_2d = np.concatenate([f + offsets[p] for p, f in enumerate(local_faces)])
    face_panel = np.concatenate([np.full(len(f), p, dtype=np.int64)
                                 for p, f in enumerate(local_faces)])
    faces = to_vertex[all_faces_2d]
    keep = ((faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2])
            & (faces[:, 2] != faces[:, 0]))
    all_faces_2d, faces, face_panel = all_faces_2d[keep], faces[keep], face_panel[keep]

    stitch_pairs = (np.concatenate(pairs) if pairs else np.zeros((0, 2))).astype(np.int64)
    stitch_of_pair = (np.concatenate(pair_stitch) if pair_stitch
                      else np.zeros(0)).astype(np.int64)
    return BoxMesh(
        vertices=vertices,
        faces=faces.astype(np.int64),
        panel_id=panel_vert_panel[uniq_roots],
        uv=panel_verts[uniq_roots].copy(),
        panel_names=list(names),
        panel_verts=panel_verts,
        panel_vert_panel=panel_vert_panel,
        panel_vert_to_vertex=to_vertex.astype(np.int64),
        panel_faces=all_faces_2d.astype(np.int64),
        face_panel=face_panel,
        panel_face_ids=[np.nonzero(face_panel == p)[0] for p in range(len(names))],
        stitch_pairs=stitch_pairs,
        stitch_of_pair=stitch_of_pair,
        panel_ccw=np.array(ccw, dtype=bool),
        edge_length=float(edge_length),
        stitch_reversed=reversed_,
    )
