"""Garment exporters: OBJ (one group per panel, pattern UVs), GLB (one material per panel,
stitched vertex pairs in `extras`) and SVG of the pattern. Pure functions, no Qt.

Every writer takes a `ReadoutMesh` (the NSM readout, or any mesh wrapped in one) and
writes atomically: a temp file in the target folder, then a rename.
"""

from __future__ import annotations

import io
import json
import os
from collections.abc import Callable
from pathlib import Path

import numpy as np
import trimesh

from .colors import panel_rgb
from .fileio import atomic_write_bytes
from .pattern.model import SewingPattern
from .pattern.svg import save_svg
from .readout import ReadoutMesh

SEAM_GROUP = "seams"  # faces joining two panels (the readout's seam strips)
ATLAS_GAP_CM = 4.0  # gap between panels in the UV atlas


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
    """OBJ and MTL text: `g <panel>` + `usemtl <panel>` per panel, seams in group 'seams'.

    Vertices (cm) are shared between groups; `vt` are the panel UVs packed by `uv_atlas`.
    """
    v = np.asarray(readout.mesh.vertices, dtype=np.float64)
    f = np.asarray(readout.mesh.faces, dtype=np.int64)
    vt, scale = uv_atlas(readout.uv, readout.panel_id)
    fp = face_panels(readout)
    lines = ["# NSM Studio garment, units: cm",
             f"# vt: pattern UVs packed side by side, 1 unit = {scale:.4f} cm"]
    if mtl_name:
        lines.append(f"mtllib {mtl_name}")
    lines += [f"v {a:.6f} {b:.6f} {c:.6f}" for a, b, c in v]
    lines += [f"vt {a:.6f} {b:.6f}" for a, b in vt]
    mtl = ["# NSM Studio panel materials"]
    for p in [*sorted(set(fp.tolist()) - {-1}), -1]:
        sel = f[fp == p]
        if len(sel) == 0:
            continue
        name = SEAM_GROUP if p < 0 else _panel_name(readout, p)
        rgb = (0.35, 0.35, 0.35) if p < 0 else panel_rgb(p)
        lines += [f"g {name}", f"usemtl {name}"]
        lines += [f"f {a}/{a} {b}/{b} {c}/{c}" for a, b, c in (sel + 1)]
        mtl += [f"newmtl {name}", f"Kd {_hex(rgb)}", "Ka 0 0 0", "d 1", ""]
    return "\n".join(lines) + "\n", "\n".join(mtl) + "\n"


def export_obj(readout: ReadoutMesh, path: str | os.PathLike) -> None:
    """Write `path` (.obj) and a `.mtl` beside it with one colour per panel."""
    path = Path(path)
    mtl_path = path.with_suffix(".mtl")
    obj, mtl = obj_text(readout, mtl_name=mtl_path.name)
    atomic_write_bytes(mtl_path, mtl.encode("utf-8"))
    atomic_write_bytes(path, obj.encode("utf-8"))


def glb_scene(readout: ReadoutMesh) -> trimesh.Scene:
    """A scene with one mesh (and PBR material) per panel, plus 'seams' for seam strips.

    Scene extras: `panels` (names), `units` ('cm') and `stitch_pairs`: rows
    [panel_a, vertex_a, panel_b, vertex_b], vertex indices local to each panel's mesh.
    """
    v = np.asarray(readout.mesh.vertices, dtype=np.float64)
    f = np.asarray(readout.mesh.faces, dtype=np.int64)
    pid = np.asarray(readout.panel_id, dtype=np.int64)
    vt, _ = uv_atlas(readout.uv, pid)
    fp = face_panels(readout)
    local = np.full(len(v), -1, dtype=np.int64)  # vertex → index in its panel's mesh
    scene = trimesh.Scene()
    for p in sorted(set(pid.tolist())):
        verts = np.nonzero(pid == p)[0]
        local[verts] = np.arange(len(verts))
        faces = local[f[fp == p]]
        name = _panel_name(readout, p)
        r, g, b = panel_rgb(p)
        mat = trimesh.visual.material.PBRMaterial(
            name=name, baseColorFactor=[int(r * 255), int(g * 255), int(b * 255), 255],
            metallicFactor=0.0, roughnessFactor=0.9, doubleSided=True)
        m = trimesh.Trimesh(vertices=v[verts], faces=faces.reshape(-1, 3), process=False,
                            visual=trimesh.visual.TextureVisuals(uv=vt[verts], material=mat),
                            metadata={"panel": name, "panel_index": int(p)})
        scene.add_geometry(m, geom_name=name, node_name=name)
    seam_faces = f[fp < 0]
    if len(seam_faces):
        used, inv = np.unique(seam_faces, return_inverse=True)
        mat = trimesh.visual.material.PBRMaterial(name=SEAM_GROUP,
                                                  baseColorFactor=[90, 90, 90, 255],
                                                  doubleSided=True)
        m = trimesh.Trimesh(vertices=v[used], faces=inv.reshape(-1, 3), process=False,
                            visual=trimesh.visual.TextureVisuals(uv=vt[used], material=mat),
                            metadata={"panel": SEAM_GROUP})
        scene.add_geometry(m, geom_name=SEAM_GROUP, node_name=SEAM_GROUP)
    pairs = np.asarray(readout.seam_pairs, dtype=np.int64).reshape(-1, 2)
    scene.metadata["units"] = "cm"
    scene.metadata["panels"] = list(readout.panel_names)
    scene.metadata["stitch_pairs"] = [
        [_panel_name(readout, int(pid[a])), int(local[a]), _panel_name(readout, int(pid[b])),
         int(local[b])] for a, b in pairs]
    return scene


def export_glb(readout: ReadoutMesh, path: str | os.PathLike) -> None:
    """Write a binary glTF: one material per panel, stitched vertex pairs in scene extras."""
    data = glb_scene(readout).export(file_type="glb")
    atomic_write_bytes(path, data)


def export_svg(pattern: SewingPattern, path: str | os.PathLike) -> None:
    """Write the pattern as a true-scale SVG (1 unit = 1 cm)."""
    save_svg(pattern, path)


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
