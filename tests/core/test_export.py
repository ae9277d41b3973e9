"""OBJ / GLB / SVG exporters (nsm_core.export): every file reloads with trimesh."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pytest
import trimesh

from nsm_core.colors import panel_rgb
from nsm_core.export import (
    SEAM_GROUP,
    export_glb,
    export_mesh,
    export_obj,
    export_svg,
    face_panels,
    read_glb_extras,
    uv_atlas,
)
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


def test_obj_round_trip_groups_and_uvs(tmp_path):
    r = two_panel_readout()
    path = tmp_path / "g.obj"
    export_obj(r, path)
    text = path.read_text()
    assert "g a" in text and "g b" in text and f"g {SEAM_GROUP}" in text
    assert (tmp_path / "g.mtl").is_file()
    loaded = trimesh.load(path, process=False, force="mesh")
    assert len(loaded.faces) == len(r.mesh.faces)
    # The OBJ loader duplicates vertices per group; the set of positions is the same.
    got = np.unique(loaded.vertices.round(6), axis=0)
    assert np.allclose(got, np.unique(r.mesh.vertices.round(6), axis=0))
    scene = trimesh.load(path, process=False, group_material=True)
    assert set(scene.geometry) >= {"a", "b"}
    uv = scene.geometry["a"].visual.uv
    assert uv is not None and uv.min() >= 0 and uv.max() <= 1


def test_glb_round_trip_materials_and_stitch_extras(tmp_path):
    r = two_panel_readout()
    path = tmp_path / "g.glb"
    export_glb(r, path)
    scene = trimesh.load(path, process=False)
    assert {"a", "b", SEAM_GROUP} <= set(scene.geometry)
    assert len(scene.geometry["a"].vertices) == 4
    assert sum(len(g.faces) for g in scene.geometry.values()) == len(r.mesh.faces)
    col = scene.geometry["b"].visual.material.baseColorFactor[:3] / 255.0
    assert np.allclose(col, panel_rgb(1), atol=1 / 255)
    extras = read_glb_extras(path)
    assert extras["units"] == "cm"
    assert extras["panels"] == ["a", "b"]
    pairs = extras["stitch_pairs"]
    assert pairs == [["a", 1, "b", 1], ["a", 2, "b", 2]]
    # Stitched vertices coincide in x/y (the squares are stacked in z).
    a, b = scene.geometry["a"].vertices, scene.geometry["b"].vertices
    for _pa, ia, _pb, ib in pairs:
        assert np.allclose(a[ia][:2], b[ib][:2])
    assert scene.metadata.get("stitch_pairs") == pairs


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
