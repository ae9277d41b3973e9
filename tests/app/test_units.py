"""Qt-free helpers of the app (edits, physics mapping) and the coalescing worker."""

from __future__ import annotations

import numpy as np
import pytest

from app.document import encodable_part, structure_key
from nsm_core.drape import build_box_mesh
from nsm_core.drape.transfer import init_from_readout, readout_from_box
from nsm_core.panels import load_registry, slots_of
from nsm_core.pattern import load_pattern
from nsm_core.pattern.edit import (
    HandleKey,
    handle_position,
    mirror_partner,
    move_handle,
    vertex_correspondence,
)
from nsm_core.pattern.model import Edge, Panel

from .conftest import TEE

pytestmark = pytest.mark.gui


@pytest.fixture(scope="module")
def tee():
    return load_pattern(TEE)


def test_move_vertex_copies_and_keeps_original(tee):
    key = HandleKey("front", 4)
    out = move_handle(tee, key, handle_position(tee, key) + [1.0, -2.0])
    assert np.allclose(out.panels["front"].vertices[4] - tee.panels["front"].vertices[4],
                       [1, -2])
    assert out is not tee and not np.shares_memory(out.panels["front"].vertices,
                                                   tee.panels["front"].vertices)


def test_move_control_point_lands_where_asked(tee):
    key = HandleKey("front", 0, edge=2)
    target = handle_position(tee, key) + [2.0, 1.0]
    out = move_handle(tee, key, target)
    assert np.allclose(handle_position(out, key), target)


def test_mirror_partners_follow_the_registry(tee):
    slots, reg = slots_of(tee), load_registry()
    assert mirror_partner(tee, slots, reg, "lfsleeve") == "rfsleeve"
    assert mirror_partner(tee, slots, reg, "rbsleeve") == "lbsleeve"
    assert mirror_partner(tee, slots, reg, "front") is None
    # The front mirrors onto itself: centre-line vertex 0 stays, armholes swap.
    match = vertex_correspondence(tee, "front", "front")
    assert match[0] == 0 and sorted(match.tolist()) == list(range(9))


def test_symmetric_edit_of_a_panel_onto_itself(tee):
    match = vertex_correspondence(tee, "front", "front")
    key = HandleKey("front", 3)
    out = move_handle(tee, key, handle_position(tee, key) + [-2.0, 1.0], ("front", match))
    d = out.panels["front"].vertices - tee.panels["front"].vertices
    assert np.allclose(d[3], [-2, 1]) and np.allclose(d[match[3]], [2, 1])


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
    import trimesh

    faces = r.mesh.faces[np.all(sel[r.mesh.faces], axis=1)]
    remap = -np.ones(len(sel), dtype=int)
    remap[sel] = np.arange(sel.sum())
    r.mesh = trimesh.Trimesh((r.mesh.vertices + [0, 0, 3.0])[sel], remap[faces], process=False)
    r.panel_id, r.uv = r.panel_id[sel], r.uv[sel]
    init = init_from_readout(box, r)
    front = box.panel_id == box.panel_names.index("front")
    assert np.allclose(init[front], box.vertices[front])
    assert np.allclose(init[~front], box.vertices[~front] + [0, 0, 3.0], atol=1e-6)


def test_encodable_part_drops_unknown_panels_and_their_stitches(tee):
    p = tee.copy()
    p.panels["pocket"] = Panel("pocket", np.array([[0, 0], [5, 0], [5, 5]]),
                               [Edge(0, 1), Edge(1, 2), Edge(2, 0)])
    sub, dropped = encodable_part(p)
    assert dropped == ["pocket"] and set(sub.panels) == set(tee.panels)
    assert structure_key(sub) == structure_key(tee)
