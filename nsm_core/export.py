"""Garment exporters: OBJ (cm, one group per panel, pattern UVs), GLB (metres, a garment
node with a child node per panel, one material each, stitched vertices in `extras`),
DXF-AAMA and SVG of the pattern. Pure functions, no Qt.

Every mesh writer takes a `ReadoutMesh` and writes it *welded*: the two vertices of each
stitched pair become one, the zero-area seam strips between panels go, so the garment is
one manifold surface whose panels share their seam vertices (`weld`). Every writer is
atomic: a temp file in the target folder, then a rename.
"""

from __future__ import annotations

import io
import json
import os
import struct
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import trimesh

from .colors import panel_rgb
from .fileio import atomic_write_bytes
from .pattern.model import SewingPattern
from .pattern.svg import save_svg
from .readout import ReadoutMesh

SEAM_GROUP = "seams"  # faces joining two panels that welding could not close
ATLAS_GAP_CM = 4.0  # gap between panels in the UV atlas
GLTF_METRES = 0.01  # glTF's unit is the metre; the readout is in cm
ZERO_AREA_CM2 = 1e-8


@dataclass
class WeldedGarment:
    """A welded garment: `vertices` (W, 3) float64 cm, `faces` (F, 3) into them,
    `face_panel` (F,) panel index of each face (−1: a seam face), `corner_source` (F, 3)
    the unwelded readout vertex of each face corner (for per-panel UVs), `vertex_of`
    (V,) the welded index of each readout vertex."""

    vertices: np.ndarray
    faces: np.ndarray
    face_panel: np.ndarray
    corner_source: np.ndarray
    vertex_of: np.ndarray

    def trimesh(self) -> trimesh.Trimesh:
        """The welded surface as one trimesh (cm, no processing)."""
        return trimesh.Trimesh(self.vertices, self.faces, process=False)


def weld(readout: ReadoutMesh) -> WeldedGarment:
    """Merge every stitched vertex pair (and chains of them, at seam junctions) into one
    vertex at their mean position; drop the faces that collapse or have no area."""
    v = np.asarray(readout.mesh.vertices, dtype=np.float64)
    f = np.asarray(readout.mesh.faces, dtype=np.int64).reshape(-1, 3)
    n = len(v)
    parent = np.arange(n)

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for a, b in np.asarray(readout.seam_pairs, dtype=np.int64).reshape(-1, 2):
        ra, rb = root(int(a)), root(int(b))
        if ra != rb:
            parent[max(ra, rb)] = min(ra, rb)
    roots = np.array([root(i) for i in range(n)], dtype=np.int64)
    uniq, vertex_of = np.unique(roots, return_inverse=True)
    counts = np.bincount(vertex_of, minlength=len(uniq)).astype(np.float64)
    welded = np.zeros((len(uniq), 3))
    np.add.at(welded, vertex_of, v)
    welded /= counts[:, None]
    wf = vertex_of[f]
    fp = face_panels(readout)
    keep = (wf[:, 0] != wf[:, 1]) & (wf[:, 1] != wf[:, 2]) & (wf[:, 0] != wf[:, 2])
    tri = welded[wf]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    keep &= area > ZERO_AREA_CM2
    # The same triangle twice (a strip folded onto a panel) would make its edges
    # non-manifold: keep the first, which is a panel face when there is one.
    order = np.argsort(fp < 0, kind="stable")
    key = np.sort(wf, axis=1)
    seen: set[tuple[int, int, int]] = set()
    for i in order:
        if not keep[i]:
            continue
        k = tuple(key[i])
        if k in seen:
            keep[i] = False
        seen.add(k)
    return WeldedGarment(welded, wf[keep], fp[keep], f[keep], vertex_of)


def non_manifold_edges(faces: np.ndarray) -> int:
    """Number of edges shared by more than two faces."""
    e = np.sort(np.asarray(faces, dtype=np.int64)[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    _, counts = np.unique(e, axis=0, return_counts=True)
    return int((counts > 2).sum())


def face_panels(readout: ReadoutMesh) -> np.ndarray:
    """(F,) int64 panel index of each face; −1 for seam-strip faces whose corners differ."""
    pid = np.asarray(readout.panel_id, dtype=np.int64)[np.asarray(readout.mesh.faces)]
    same = (pid[:, 0] == pid[:, 1]) & (pid[:, 1] == pid[:, 2])
    return np.where(same, pid[:, 0], -1)


def uv_atlas(uv: np.ndarray, panel_id: np.ndarray, gap: float = ATLAS_GAP_CM
             ) -> tuple[np.ndarray, float]:
    """Pattern UVs (V, 2) cm, panel-local → one atlas (V, 2) in [0, 1] and its cm per unit.

    Panels sit side by side in one row at true relative scale (no overlap), so a texture
    drawn on the flat pattern maps onto the garment.
    """
    uv = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
    pid = np.asarray(panel_id, dtype=np.int64).reshape(-1)
    out = np.zeros_like(uv)
    x = 0.0
    height = 0.0
    for p in np.unique(pid):
        sel = pid == p
        lo, hi = uv[sel].min(0), uv[sel].max(0)
        out[sel] = uv[sel] - lo + np.array([x, 0.0])
        x += (hi - lo)[0] + gap
        height = max(height, (hi - lo)[1])
    scale = max(x - gap, height, 1e-9)  # cm per atlas unit (square atlas)
    return out / scale, float(scale)


def _panel_name(readout: ReadoutMesh, p: int) -> str:
    return readout.panel_names[p] if 0 <= p < len(readout.panel_names) else f"panel_{p}"


def _hex(rgb: tuple[float, float, float]) -> str:
    return " ".join(f"{c:.4f}" for c in rgb)


def obj_text(readout: ReadoutMesh, mtl_name: str | None = None) -> tuple[str, str]:
    """OBJ and MTL text of the welded garment: `g <panel>` + `usemtl <panel>` per panel.

    Vertices are in cm (stated in the first line) and shared between groups, so the
    seams are closed; `vt` are the panel UVs packed by `uv_atlas`, one per readout
    vertex, so a seam vertex keeps each panel's own pattern coordinates.
    """
    w = weld(readout)
    vt, scale = uv_atlas(readout.uv, readout.panel_id)
    lines = ["# NSM Studio garment, units: cm (1 unit = 1 cm; GLB exports are in metres)",
             f"# vt: pattern UVs packed side by side, 1 unit = {scale:.4f} cm"]
    if mtl_name:
        lines.append(f"mtllib {mtl_name}")
    lines += [f"v {a:.6f} {b:.6f} {c:.6f}" for a, b, c in w.vertices]
    lines += [f"vt {a:.6f} {b:.6f}" for a, b in vt]
    mtl = ["# NSM Studio panel materials"]
    for p in [*sorted(set(w.face_panel.tolist()) - {-1}), -1]:
        sel = w.face_panel == p
        if not sel.any():
            continue
        name = SEAM_GROUP if p < 0 else _panel_name(readout, p)
        rgb = (0.35, 0.35, 0.35) if p < 0 else panel_rgb(p)
        lines += [f"g {name}", f"usemtl {name}"]
        fv, ft = w.faces[sel] + 1, w.corner_source[sel] + 1
        lines += [f"f {a}/{x} {b}/{y} {c}/{z}" for (a, b, c), (x, y, z) in zip(fv, ft,
                                                                              strict=True)]
        mtl += [f"newmtl {name}", f"Kd {_hex(rgb)}", "Ka 0 0 0", "d 1", ""]
    return "\n".join(lines) + "\n", "\n".join(mtl) + "\n"


def export_obj(readout: ReadoutMesh, path: str | os.PathLike) -> None:
    """Write `path` (.obj) and a `.mtl` beside it with one colour per panel."""
    path = Path(path)
    mtl_path = path.with_suffix(".mtl")
    obj, mtl = obj_text(readout, mtl_name=mtl_path.name)
    atomic_write_bytes(mtl_path, mtl.encode("utf-8"))
    atomic_write_bytes(path, obj.encode("utf-8"))


def _unit_normals(mesh: trimesh.Trimesh) -> np.ndarray:
    n = np.array(mesh.vertex_normals, dtype=np.float64)
    length = np.linalg.norm(n, axis=1)
    bad = ~np.isfinite(length) | (length < 1e-6)
    n[bad] = (0.0, 1.0, 0.0)
    length[bad] = 1.0
    return (n / length[:, None]).astype(np.float32)


def gltf_document(readout: ReadoutMesh) -> tuple[dict, bytes]:
    """The glTF JSON and binary buffer of the welded garment, in metres.

    One root node (the garment) with a child node per panel; every panel's mesh reads
    the shared POSITION / NORMAL accessors with its own indices and material, so seam
    vertices are shared. Scene extras: `units` ('m'), `panels`, and `stitch_pairs`
    rows [panel_a, vertex, panel_b, vertex] (vertex: index into the shared vertices,
    the same on both sides once welded).
    """
    w = weld(readout)
    pos = (w.vertices * GLTF_METRES).astype(np.float32)
    nrm = _unit_normals(w.trimesh())
    blob = bytearray()
    views: list[dict] = []
    accessors: list[dict] = []

    def add_view(data: bytes, target: int) -> int:
        while len(blob) % 4:
            blob.append(0)
        views.append({"buffer": 0, "byteOffset": len(blob), "byteLength": len(data),
                      "target": target})
        blob.extend(data)
        return len(views) - 1

    def add_accessor(view: int, count: int, ctype: int, kind: str, **extra) -> int:
        accessors.append({"bufferView": view, "componentType": ctype, "count": count,
                          "type": kind, **extra})
        return len(accessors) - 1

    a_pos = add_accessor(add_view(pos.tobytes(), 34962), len(pos), 5126, "VEC3",
                         min=pos.min(0).tolist(), max=pos.max(0).tolist())
    a_nrm = add_accessor(add_view(nrm.tobytes(), 34962), len(nrm), 5126, "VEC3")
    children: list[int] = []
    materials: list[dict[str, Any]] = []
    meshes: list[dict[str, Any]] = []
    nodes: list[dict[str, Any]] = [{"name": "garment", "children": children}]
    for p in sorted(set(w.face_panel.tolist())):
        faces = w.faces[w.face_panel == p].astype(np.uint32)
        name = SEAM_GROUP if p < 0 else _panel_name(readout, p)
        r, g, b = (0.35, 0.35, 0.35) if p < 0 else panel_rgb(p)
        materials.append({"name": name, "doubleSided": True, "pbrMetallicRoughness": {
            "baseColorFactor": [float(r), float(g), float(b), 1.0], "metallicFactor": 0.0,
            "roughnessFactor": 0.9}})
        idx = add_accessor(add_view(faces.tobytes(), 34963), faces.size, 5125, "SCALAR")
        meshes.append({"name": name, "primitives": [{
            "attributes": {"POSITION": a_pos, "NORMAL": a_nrm}, "indices": idx,
            "material": len(materials) - 1}]})
        children.append(len(nodes))
        nodes.append({"name": name, "mesh": len(meshes) - 1})
    while len(blob) % 4:
        blob.append(0)
    pid = np.asarray(readout.panel_id, dtype=np.int64)
    pairs = np.asarray(readout.seam_pairs, dtype=np.int64).reshape(-1, 2)
    extras = {"units": "m", "panels": list(readout.panel_names), "stitch_pairs": [
        [_panel_name(readout, int(pid[a])), int(w.vertex_of[a]),
         _panel_name(readout, int(pid[b])), int(w.vertex_of[b])] for a, b in pairs]}
    doc = {"asset": {"version": "2.0", "generator": "NSM Studio"}, "scene": 0,
           "scenes": [{"name": "garment", "nodes": [0], "extras": extras}], "nodes": nodes,
           "meshes": meshes, "materials": materials, "accessors": accessors,
           "bufferViews": views, "buffers": [{"byteLength": len(blob)}]}
    return doc, bytes(blob)


def glb_bytes(readout: ReadoutMesh) -> bytes:
    """A binary glTF (GLB 2.0 container: JSON chunk, then BIN chunk)."""
    doc, blob = gltf_document(readout)
    js = json.dumps(doc, separators=(",", ":")).encode("utf-8")
    js += b" " * (-len(js) % 4)
    total = 12 + 8 + len(js) + 8 + len(blob)
    return (struct.pack("<4sII", b"glTF", 2, total) + struct.pack("<I4s", len(js), b"JSON")
            + js + struct.pack("<I4s", len(blob), b"BIN\x00") + blob)


def export_glb(readout: ReadoutMesh, path: str | os.PathLike) -> None:
    """Write the welded garment as a binary glTF in metres (see `gltf_document`)."""
    atomic_write_bytes(path, glb_bytes(readout))


def export_svg(pattern: SewingPattern, path: str | os.PathLike) -> None:
    """Write the pattern as a true-scale SVG (1 unit = 1 cm)."""
    save_svg(pattern, path)


AAMA_BOUNDARY, AAMA_TURN, AAMA_NOTCH, AAMA_GRAIN, AAMA_TEXT = "1", "2", "4", "7", "15"
DXF_SPACING_CM = 0.1  # outline sampling: the polyline's perimeter is within 0.01 mm/cm
NOTCH_MM = 6.0


def _outline_mm(panel) -> np.ndarray:
    from .pattern.geometry import edge_points_by_spacing

    pts = [edge_points_by_spacing(panel, e, DXF_SPACING_CM)[:-1] for e in panel.edges]
    return np.concatenate(pts) * 10.0


def export_dxf(pattern: SewingPattern, path: str | os.PathLike, size: str = "base") -> None:
    """Write the pattern as DXF-AAMA (R12, millimetres): one block per piece with its
    boundary (layer 1), turn points (2), a notch at the middle of every sewn edge (4),
    a grain line (7, along the piece's y axis) and the AAMA annotations (15: piece
    name, size, quantity); each block is inserted at its flat-lay position."""
    import ezdxf

    from .pattern.geometry import sample_edge
    from .pattern.svg import layout_panels

    doc = ezdxf.new("R12")
    doc.header["$MEASUREMENT"] = 1  # metric
    for layer in (AAMA_BOUNDARY, AAMA_TURN, AAMA_NOTCH, AAMA_GRAIN, AAMA_TEXT):
        doc.layers.add(layer)
    sewn = {(ref.panel, ref.edge) for s in pattern.stitches for ref in s.sides()}
    offsets = layout_panels(pattern)
    msp = doc.modelspace()
    for name, panel in pattern.panels.items():
        block = doc.blocks.new(name=name)
        ring = _outline_mm(panel)
        block.add_polyline2d([tuple(q) for q in ring], close=True,
                             dxfattribs={"layer": AAMA_BOUNDARY})
        for q in panel.vertices * 10.0:
            block.add_point(tuple(q), dxfattribs={"layer": AAMA_TURN})
        for i, e in enumerate(panel.edges):
            if (name, i) not in sewn:
                continue
            a, m, b = sample_edge(panel, e, 3) * 10.0
            d = (b - a) / max(float(np.linalg.norm(b - a)), 1e-9)
            inward = np.array([-d[1], d[0]]) * NOTCH_MM  # left of a counter-clockwise loop
            block.add_line(tuple(m), tuple(m + inward), dxfattribs={"layer": AAMA_NOTCH})
        lo, hi = ring.min(0), ring.max(0)
        cx, h = (lo[0] + hi[0]) / 2, hi[1] - lo[1]
        block.add_line((cx, lo[1] + 0.2 * h), (cx, hi[1] - 0.2 * h),
                       dxfattribs={"layer": AAMA_GRAIN})
        text_h = max(min(h, hi[0] - lo[0]) / 25.0, 4.0)
        for k, line in enumerate((f"Piece Name: {name}", f"Size: {size}", "Quantity: 1")):
            block.add_text(line, dxfattribs={"layer": AAMA_TEXT, "height": text_h}).set_placement(
                (cx - 8 * text_h, (lo[1] + hi[1]) / 2 - k * 1.6 * text_h))
        msp.add_blockref(name, tuple(offsets[name] * 10.0))
    stream = io.StringIO()
    doc.write(stream)
    atomic_write_bytes(path, stream.getvalue().encode("utf-8"))


def read_dxf_pieces(path: str | os.PathLike) -> dict[str, dict]:
    """The pieces of a DXF-AAMA file: {block name: {'boundary': (N, 2) mm, 'notches': n,
    'texts': [...], 'grain': bool}} for every block inserted in model space."""
    import ezdxf

    doc = ezdxf.readfile(str(path))
    out: dict[str, dict] = {}
    for ref in doc.modelspace().query("INSERT"):
        block = doc.blocks.get(ref.dxf.name)
        piece: dict[str, Any] = {"boundary": None, "notches": 0, "texts": [], "grain": False}
        for ent in block:
            layer = ent.dxf.layer
            if ent.dxftype() == "POLYLINE" and layer == AAMA_BOUNDARY:
                piece["boundary"] = np.array([(v.dxf.location[0], v.dxf.location[1])
                                              for v in ent.vertices])  # type: ignore[attr-defined]
            elif ent.dxftype() == "LINE" and layer == AAMA_NOTCH:
                piece["notches"] += 1
            elif ent.dxftype() == "LINE" and layer == AAMA_GRAIN:
                piece["grain"] = True
            elif ent.dxftype() == "TEXT" and layer == AAMA_TEXT:
                piece["texts"].append(ent.dxf.text)
        out[ref.dxf.name] = piece
    return out


def read_glb_extras(path: str | os.PathLike) -> dict:
    """The scene extras of a GLB written by `export_glb` (JSON chunk, no geometry parsing)."""
    data = Path(path).read_bytes()
    stream = io.BytesIO(data)
    stream.seek(12)  # magic, version, length
    length = int.from_bytes(stream.read(4), "little")
    stream.read(4)  # chunk type 'JSON'
    tree = json.loads(stream.read(length).decode("utf-8"))
    return tree["scenes"][tree.get("scene", 0)].get("extras", {})


MESH_WRITERS: dict[str, Callable[[ReadoutMesh, str | os.PathLike], None]] = {
    "obj": export_obj,
    "glb": export_glb,
}
"""Mesh writers by file suffix (without the dot)."""


def export_mesh(readout: ReadoutMesh, path: str | os.PathLike) -> None:
    """Write the mesh in the format its suffix names (.obj or .glb)."""
    suffix = Path(path).suffix.lower().lstrip(".")
    try:
        writer = MESH_WRITERS[suffix]
    except KeyError:
        raise ValueError(f"unknown mesh format '.{suffix}' (known: "
                         f"{', '.join('.' + k for k in MESH_WRITERS)})") from None
    writer(readout, path)
