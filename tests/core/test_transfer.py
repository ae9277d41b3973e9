"""Box mesh <-> readout mesh (nsm_core.drape.transfer), the physics refine's start."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from nsm_core.assets import EXAMPLES_DIR
from nsm_core.drape import build_box_mesh
from nsm_core.drape.transfer import init_from_readout, readout_from_box
from nsm_core.pattern import load_pattern


@pytest.fixture(scope="module")
def tee():
    return load_pattern(EXAMPLES_DIR / "tee.json")


def test_readout_from_box_and_init_mapping_are_exact_on_the_same_mesh(tee):
    box = build_box_mesh(tee, edge_length=3.0)
    r = readout_from_box(box, box.vertices + [0.0, 0.0, 5.0])
    assert len(r.mesh.vertices) == len(box.panel_verts)
    assert set(np.unique(r.panel_id)) == set(range(len(tee.panels)))
    init = init_from_readout(box, r)
    assert np.allclose(init, box.vertices + [0, 0, 5], atol=1e-6)


def test_init_mapping_keeps_rest_for_panels_the_mesh_lacks(tee):
    box = build_box_mesh(tee, edge_length=3.0)
    r = readout_from_box(box)
    keep = [i for i, n in enumerate(r.panel_names) if n != "front"]
    sel = np.isin(r.panel_id, keep)
    faces = r.mesh.faces[np.all(sel[r.mesh.faces], axis=1)]
    remap = -np.ones(len(sel), dtype=int)
    remap[sel] = np.arange(sel.sum())
    r.mesh = trimesh.Trimesh((r.mesh.vertices + [0, 0, 3.0])[sel], remap[faces], process=False)
    r.panel_id, r.uv = r.panel_id[sel], r.uv[sel]
    init = init_from_readout(box, r)
    front = box.panel_id == box.panel_names.index("front")
    assert np.allclose(init[front], box.vertices[front])
    assert np.allclose(init[~front], box.vertices[~front] + [0, 0, 3.0], atol=1e-6)
