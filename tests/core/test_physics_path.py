"""The physics path: a Newton drape placed on our body, cached by digest, cancellable,
and `nsm export` saying that it is physics. One small, coarse pattern keeps it quick."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from nsm_core import templates
from nsm_core.body import body_landmarks
from nsm_core.drape import DrapeCancelled
from nsm_core.physics_path import (
    MAX_CUT_IN_SHARE,
    PhysicsMeshResult,
    garment_mesh,
    pattern_digest,
    physics_mesh,
    plausibility,
)

COARSE = {"edge_length": 5.0, "sim_seconds": 0.25}


def _off_body_skirt():
    """skirt_2_panels placed as a template-frame file would: waist 116 cm too low."""
    p = templates.default_pattern("skirt_2_panels")
    for q in p.panels.values():
        q.translation = q.translation + np.array([0.0, -116.0, 0.0])
    return p


def test_physics_mesh_is_placed_on_the_body_and_cached(tmp_path):
    steps: list[float] = []
    first = physics_mesh(_off_body_skirt(), cache_dir=tmp_path, reason="test",
                         progress=lambda f, _m: steps.append(f), **COARSE)
    assert isinstance(first, PhysicsMeshResult) and first.mask_source == "physics"
    assert not first.cached and first.reason == "test"
    assert first.correction is not None and first.correction.anchor == "waist"
    assert steps and steps[-1] == 1.0
    v = np.asarray(first.readout.mesh.vertices)
    waist = body_landmarks()["waist"]["height"]
    assert abs(v[:, 1].max() - waist) < 8.0  # it hangs from the waist, not the floor
    assert set(first.readout.panel_names) == {"front", "back"}
    assert len(list(tmp_path.glob("*.npz"))) == 1
    again = physics_mesh(_off_body_skirt(), cache_dir=tmp_path, **COARSE)
    assert again.cached and again.digest == first.digest
    np.testing.assert_allclose(again.readout.mesh.vertices, v, atol=1e-4)  # float32 on disk
    np.testing.assert_array_equal(again.readout.panel_id, first.readout.panel_id)


def test_cancel_stops_the_drape_and_caches_nothing(tmp_path):
    with pytest.raises(DrapeCancelled):
        physics_mesh(_off_body_skirt(), cache_dir=tmp_path, cancel=lambda: True, **COARSE)
    assert not list(tmp_path.glob("*.npz"))


def test_digest_follows_the_cloth_not_the_name():
    a = templates.default_pattern("skirt_2_panels")
    b = a.copy()
    b.name = "renamed"
    assert pattern_digest(a, 2.0) == pattern_digest(b, 2.0)
    b.panels["front"].vertices[0, 0] += 0.5
    assert pattern_digest(a, 2.0) != pattern_digest(b, 2.0)
    assert pattern_digest(a, 2.0) != pattern_digest(a, 3.0)


def test_unencodable_patterns_go_to_physics_with_the_reason(tmp_path, monkeypatch):
    from nsm_core.pattern.model import Edge, Panel

    p = templates.default_pattern("skirt_2_panels")
    p.panels["left_cuff"] = Panel("left_cuff", np.array([[0, 0], [8, 0], [8, 3], [0, 3.0]]),
                                  [Edge(0, 1), Edge(1, 2), Edge(2, 3), Edge(3, 0)],
                                  np.array([30.0, 100.0, 0.0]))
    import nsm_core.physics_path as pp

    real = pp.physics_mesh
    monkeypatch.setattr(pp, "physics_mesh", lambda pattern, **kw: real(pattern, **kw, **COARSE))
    got = garment_mesh(p, model=None, cache_dir=tmp_path)
    assert isinstance(got, PhysicsMeshResult)
    assert "cuffs: no slot" in got.reason
    with pytest.raises(Exception, match="no NSM slot"):
        garment_mesh(p, model=None, physics="never")


def test_plausibility_flags_exploded_and_misplaced_meshes():
    import trimesh

    body_like = trimesh.creation.icosphere(3, radius=20.0)
    body_like.apply_translation([0, 120.0, 0])
    assert plausibility(body_like).in_bounds == 1.0
    far = body_like.copy()
    far.apply_translation([0, 2000.0, 0])
    assert plausibility(far).in_bounds == 0.0 and not plausibility(far).ok
    spiky = body_like.copy()
    spiky.vertices[0] += [0, 0, 60.0]
    assert plausibility(spiky).edge_ratio > 8 and not plausibility(spiky).shape_ok


def test_plausibility_flags_faces_cutting_into_the_body():
    """Every vertex outside the body (as the safety net leaves them) but faces across it: a
    panel sunk into the body, which the vertex share cannot see."""
    import trimesh

    from nsm_core.body import body_signed_distance, load_body

    body = load_body("collision")
    shell = trimesh.Trimesh(body.vertices + 1.5 * body.vertex_normals, body.faces, process=False)
    ok = plausibility(shell)
    assert ok.cut_in < MAX_CUT_IN_SHARE / 4 and ok.shape_ok, ok.describe()
    chest = body_landmarks()["chest"]["height"]
    z = float(body.vertices[np.abs(body.vertices[:, 1] - chest) < 2, 2].mean())
    # Thin triangles across the torso from one side of it to the other.
    n = int(len(shell.faces) * 2 * MAX_CUT_IN_SHARE) + 1
    y = chest + np.linspace(-5.0, 5.0, n)  # below the armpits: the corners are in the air
    tri = np.stack([np.c_[np.full(n, -40.0), y, np.full(n, z)],
                    np.c_[np.full(n, -40.0), y + 0.6, np.full(n, z)],
                    np.c_[np.full(n, 60.0), y + 0.3, np.full(n, z)]], axis=1)  # centroid x -6.7
    assert (body_signed_distance(tri.reshape(-1, 3)) > 0).all()  # corners outside
    cut = trimesh.util.concatenate([shell, trimesh.Trimesh(tri.reshape(-1, 3),
                                                           np.arange(3 * n).reshape(-1, 3))])
    bad = plausibility(cut)
    assert bad.inside <= ok.inside and bad.cut_in > MAX_CUT_IN_SHARE
    # (These faces are also long; the cut-in share alone rejects the mesh.)
    assert not dataclasses.replace(bad, edge_ratio=ok.edge_ratio).shape_ok
    assert "cut into it" in bad.describe()


def test_garmentcode_shirt_sinks_into_the_body_only_with_unlimited_gamma(monkeypatch):
    """shirt_mean's sleeve residue whitens to ~200: with γ as it is, D sinks the back into
    the body (found by the face criterion); limited, it is the live model's garment."""
    from nsm_core.pattern.io import load_pattern
    from nsm_core.pipeline import MODEL_DIR, GarmentModel

    from ..plugins.reference import require_reference

    if not (MODEL_DIR / "model.pt").exists():
        pytest.skip("no shipped model")
    p = load_pattern(require_reference("garmentcode", "shirt_mean.json"))
    live = GarmentModel.from_assets()
    raw = GarmentModel(live.decoder, live.encoder, live.frames, space=live.space, limit=False)
    sunk = plausibility(raw.mesh(p).readout.mesh)
    assert sunk.cut_in > MAX_CUT_IN_SHARE and not sunk.shape_ok, sunk.describe()
    import nsm_core.physics_path as pp

    def no_drape(*_a, **_k):
        raise AssertionError("shirt_mean went to physics")

    monkeypatch.setattr(pp, "physics_mesh", no_drape)
    got = garment_mesh(p, live)
    assert not isinstance(got, PhysicsMeshResult) and got.limited.get("sleeves")
    assert plausibility(got.readout.mesh).shape_ok


def test_export_says_it_is_physics(tmp_path, capsys, monkeypatch):
    from nsm_core.cli import main
    from nsm_core.pattern.io import save_pattern
    from nsm_core.pipeline import MODEL_DIR

    if not (MODEL_DIR / "model.pt").exists():
        pytest.skip("no shipped model")
    import nsm_core.physics_path as pp

    real = pp.physics_mesh
    monkeypatch.setattr(pp, "physics_mesh", lambda pattern, **kw: real(pattern, **kw, **COARSE))
    path = tmp_path / "skirt.json"
    save_pattern(_off_body_skirt(), path)
    out = tmp_path / "skirt.obj"
    rc = main(["export", str(path), "--out", str(out), "--physics", "always", "--json",
               "--cache", str(tmp_path / "cache")])
    assert rc == 0 and out.is_file()
    cap = capsys.readouterr()
    info = json.loads(cap.out.strip().splitlines()[-1])
    assert info["source"] == "physics" and info["placement"]["anchor"] == "waist"
    assert "physics (Newton drape), not the live model" in cap.err
