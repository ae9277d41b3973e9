"""OBJ / GLB / SVG exporters (nsm_core.export): every file reloads with trimesh."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import trimesh

from nsm_core.colors import panel_rgb
from nsm_core.export import (
    SEAM_GROUP,
    export_dxf,
    export_glb,
    export_mesh,
    export_obj,
    export_svg,
    face_panels,
    non_manifold_edges,
    read_dxf_pieces,
    read_glb_extras,
    uv_atlas,
    weld,
)
from nsm_core.pattern.geometry import edge_length
from nsm_core.readout import ReadoutMesh

from .patterns import two_squares


def two_panel_readout() -> ReadoutMesh:
    """Two 10 cm squares (panels 'a' at z=+1, 'b' at z=−1) and a seam strip joining them."""
    sq = np.array([[0, 0], [10, 0], [10, 10], [0, 10]], dtype=float)
    va = np.c_[sq, np.full(4, 1.0)]
    vb = np.c_[sq, np.full(4, -1.0)]
    faces = np.array([[0, 1, 2], [0, 2, 3], [4, 6, 5], [4, 7, 6],
                      [1, 5, 6], [1, 6, 2]])  # last two: the strip a(1,2) ↔ b(5,6)
    mesh = trimesh.Trimesh(np.concatenate([va, vb]), faces, process=False)
    return ReadoutMesh(mesh=mesh, panel_id=np.array([0] * 4 + [1] * 4),
                       slot_id=np.zeros(8, dtype=int), uv=np.concatenate([sq, sq]),
                       seam_pairs=np.array([[1, 5], [2, 6]]), panel_names=["a", "b"])


def test_face_panels_marks_seam_strips():
    r = two_panel_readout()
    assert face_panels(r).tolist() == [0, 0, 1, 1, -1, -1]


def test_uv_atlas_separates_panels_in_unit_square():
    r = two_panel_readout()
    uv, scale = uv_atlas(r.uv, r.panel_id)
    assert uv.min() >= 0 and uv.max() <= 1 + 1e-12
    assert uv[:4, 0].max() < uv[4:, 0].min()  # side by side, no overlap
    # True relative scale: a 10 cm side is 10/scale atlas units in both panels.
    assert np.ptp(uv[:4, 0]) * scale == pytest.approx(10.0)
    assert np.ptp(uv[4:, 1]) * scale == pytest.approx(10.0)


def test_weld_closes_the_seam_strip_and_keeps_panel_faces():
    r = two_panel_readout()
    w = weld(r)
    assert len(w.vertices) == 6  # 8 vertices, two stitched pairs merged
    assert len(w.faces) == 4 and set(w.face_panel.tolist()) == {0, 1}  # the strip is gone
    assert non_manifold_edges(w.faces) == 0
    assert np.allclose(w.vertices[w.vertex_of[1]], [10, 0, 0])  # the mean of the pair
    assert w.vertex_of[1] == w.vertex_of[5] and w.vertex_of[2] == w.vertex_of[6]


def test_obj_round_trip_groups_uvs_and_units(tmp_path):
    r = two_panel_readout()
    path = tmp_path / "g.obj"
    export_obj(r, path)
    text = path.read_text()
    assert text.splitlines()[0].startswith("# NSM Studio garment, units: cm")
    assert "g a" in text and "g b" in text and f"g {SEAM_GROUP}" not in text
    assert (tmp_path / "g.mtl").is_file()
    loaded = trimesh.load(path, process=False, force="mesh")
    assert len(loaded.faces) == 4
    assert np.unique(loaded.vertices.round(6), axis=0).shape == (6, 3)  # welded
    scene = trimesh.load(path, process=False, group_material=True)
    assert set(scene.geometry) >= {"a", "b"}
    uv = scene.geometry["a"].visual.uv
    assert uv is not None and uv.min() >= 0 and uv.max() <= 1


def test_glb_in_metres_one_garment_node_a_child_per_panel(tmp_path):
    r = two_panel_readout()
    path = tmp_path / "g.glb"
    export_glb(r, path)
    scene = trimesh.load(path, process=False)
    assert set(scene.geometry) == {"a", "b"}
    parents = {n: scene.graph.transforms.parents.get(n) for n in ("a", "b", "garment")}
    assert parents["a"] == parents["b"] == "garment"
    assert np.allclose(scene.bounds, np.array([[0, 0, -1], [10, 10, 1]]) * 0.01, atol=1e-6)
    col = scene.geometry["b"].visual.material.baseColorFactor[:3] / 255.0
    assert np.allclose(col, panel_rgb(1), atol=1 / 255)
    assert sum(len(g.faces) for g in scene.geometry.values()) == 4
    extras = read_glb_extras(path)
    assert extras["units"] == "m" and extras["panels"] == ["a", "b"]
    w = weld(r)
    assert extras["stitch_pairs"] == [["a", int(w.vertex_of[1]), "b", int(w.vertex_of[1])],
                                      ["a", int(w.vertex_of[2]), "b", int(w.vertex_of[2])]]


def _validator_env() -> dict | None:
    """NODE_PATH where npm's gltf-validator is installed (None: not available)."""
    if shutil.which("node") is None or shutil.which("npm") is None:
        return None
    root = subprocess.run(["npm", "root", "-g"], capture_output=True, text=True).stdout.strip()
    if not (Path(root) / "gltf-validator").is_dir():
        return None
    return {**os.environ, "NODE_PATH": root}


VALIDATE_JS = """
const v = require('gltf-validator');
const data = new Uint8Array(require('fs').readFileSync(process.argv[1]));
v.validateBytes(data).then(r => console.log(JSON.stringify(r.issues)));
"""


@pytest.mark.skipif(_validator_env() is None, reason="node / npm gltf-validator not installed")
def test_glb_is_clean_under_the_khronos_validator(tmp_path):
    path = tmp_path / "g.glb"
    export_glb(two_panel_readout(), path)
    out = subprocess.run(["node", "-e", VALIDATE_JS, str(path)], capture_output=True,
                         text=True, env=_validator_env(), timeout=60)
    issues = json.loads(out.stdout)
    assert (issues["numErrors"], issues["numWarnings"], issues["numInfos"]) == (0, 0, 0), \
        issues["messages"]


def test_dxf_aama_round_trip(tmp_path):
    from nsm_core import templates

    p = templates.default_pattern("tee")
    path = tmp_path / "tee.dxf"
    export_dxf(p, path)
    pieces = read_dxf_pieces(path)
    assert set(pieces) == set(p.panels)
    sewn = {}
    for s in p.stitches:
        for ref in s.sides():
            sewn[ref.panel] = sewn.get(ref.panel, 0) + 1
    for name, piece in pieces.items():
        ring = piece["boundary"]
        perimeter = np.linalg.norm(ring - np.roll(ring, -1, axis=0), axis=1).sum()
        exact = sum(edge_length(p.panels[name], e) for e in p.panels[name].edges) * 10.0
        assert abs(perimeter - exact) < 0.1, name  # mm
        assert piece["notches"] == sewn.get(name, 0) and piece["grain"]
        assert f"Piece Name: {name}" in piece["texts"]


def test_export_mesh_dispatches_and_refuses_unknown(tmp_path):
    r = two_panel_readout()
    export_mesh(r, tmp_path / "x.glb")
    export_mesh(r, tmp_path / "x.OBJ")
    assert (tmp_path / "x.glb").stat().st_size > 0 and (tmp_path / "x.OBJ").is_file()
    with pytest.raises(ValueError, match="unknown mesh format"):
        export_mesh(r, tmp_path / "x.stl")


def test_svg_export_is_valid_xml(tmp_path):
    path = tmp_path / "p.svg"
    export_svg(two_squares(), path)
    root = ET.parse(path).getroot()
    assert root.tag.endswith("svg")
    assert len([e for e in root.iter() if e.tag.endswith("path")]) >= 2


def test_atomic_write_keeps_old_file_on_failure(tmp_path, monkeypatch):
    r = two_panel_readout()
    path = tmp_path / "g.glb"
    export_glb(r, path)
    before = path.read_bytes()

    def boom(*a, **k):
        raise RuntimeError("disk full")

    monkeypatch.setattr("nsm_core.fileio.os.replace", boom)
    with pytest.raises(RuntimeError):
        export_glb(r, path)
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["g.glb"]


@pytest.fixture(scope="module")
def shipped_meshes():
    """The shipped model's mesh of every base type's default pattern."""
    from nsm_core import templates
    from nsm_core.pipeline import MODEL_DIR, GarmentModel

    if not (MODEL_DIR / "model.pt").exists():
        pytest.skip("no shipped model")
    model = GarmentModel.from_assets(threads=1)
    return {t: model.mesh(templates.default_pattern(t)).readout for t in templates.BASE_TYPES}


def test_every_base_type_welds_to_a_manifold_without_zero_area_faces(shipped_meshes):
    for name, readout in shipped_meshes.items():
        w = weld(readout)
        tri = w.vertices[w.faces]
        area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]),
                                    axis=1)
        assert non_manifold_edges(w.faces) == 0, name
        assert (area > 1e-8).all(), name
        assert (w.face_panel >= 0).all(), name  # every face belongs to a panel
        assert len(w.vertices) < len(readout.mesh.vertices)  # the seams were welded


@pytest.mark.skipif(_validator_env() is None, reason="node / npm gltf-validator not installed")
def test_real_garments_are_clean_under_the_validator_and_true_size(shipped_meshes, tmp_path):
    for name in ("tee", "wb_dress_sleeveless", "jacket_hood"):
        path = tmp_path / f"{name}.glb"
        export_glb(shipped_meshes[name], path)
        out = subprocess.run(["node", "-e", VALIDATE_JS, str(path)], capture_output=True,
                             text=True, env=_validator_env(), timeout=60)
        issues = json.loads(out.stdout)
        assert (issues["numErrors"], issues["numWarnings"], issues["numInfos"]) == (0, 0, 0)
        scene = trimesh.load(path)
        cm = np.ptp(shipped_meshes[name].mesh.vertices, axis=0)
        assert np.allclose(np.ptp(scene.bounds, axis=0), cm / 100.0, rtol=1e-3)  # metres


def test_nsm_export_writes_dxf_without_the_model(tmp_path, capsys):
    from nsm_core import templates
    from nsm_core.cli import main
    from nsm_core.pattern import save_pattern

    src = tmp_path / "dress.json"
    save_pattern(templates.default_pattern("dress"), src)
    out = tmp_path / "dress.dxf"
    assert main(["export", str(src), "--out", str(out)]) == 0
    assert set(read_dxf_pieces(out)) == set(templates.default_pattern("dress").panels)


BLENDER_CHECK = """
import json, sys
import bpy
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.import_scene.gltf(filepath=sys.argv[1])
objs = list(bpy.context.scene.objects)
pts = [o.matrix_world @ v.co for o in objs if o.type == "MESH" for v in o.data.vertices]
size = [max(p[i] for p in pts) - min(p[i] for p in pts) for i in range(3)]
print(json.dumps({"roots": [o.name for o in objs if o.parent is None],
                  "meshes": sorted(o.name for o in objs if o.type == "MESH"), "size": size}))
"""


def _blender_python() -> str | None:
    """A Python with the `bpy` wheel: this one, or $NSM_BPY_PYTHON (bpy is 1.6 GB, so the
    project does not install it)."""
    import importlib.util
    import sys

    if importlib.util.find_spec("bpy") is not None:
        return sys.executable
    return os.environ.get("NSM_BPY_PYTHON") or None


@pytest.mark.skipif(_blender_python() is None, reason="no Python with the bpy wheel")
def test_blender_opens_the_glb_as_one_garment_at_true_size(shipped_meshes, tmp_path):
    readout = shipped_meshes["tee"]
    path = tmp_path / "tee.glb"
    export_glb(readout, path)
    out = subprocess.run([_blender_python(), "-c", BLENDER_CHECK, str(path)],
                         capture_output=True, text=True, timeout=300)
    got = json.loads(out.stdout.strip().splitlines()[-1])
    assert got["roots"] == ["garment"]
    assert got["meshes"] == sorted(readout.panel_names)
    cm = np.ptp(readout.mesh.vertices, axis=0)  # y up in glTF, z up in Blender
    assert sorted(got["size"]) == pytest.approx(sorted(cm / 100.0), rel=1e-3)
