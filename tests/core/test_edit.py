"""Pattern edits (nsm_core.pattern.edit): handle moves, mirror partners, symmetric edits."""

from __future__ import annotations

import numpy as np
import pytest

from nsm_core.assets import EXAMPLES_DIR
from nsm_core.panels import load_registry, slots_of
from nsm_core.pattern import load_pattern
from nsm_core.pattern.edit import (
    HandleKey,
    handle_position,
    mirror_partner,
    move_handle,
    vertex_correspondence,
)


@pytest.fixture(scope="module")
def tee():
    return load_pattern(EXAMPLES_DIR / "tee.json")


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
