"""The stitch rules (nsm_core.pattern.stitching) and the three places that sew with them."""

from __future__ import annotations

import numpy as np
import pytest

from nsm_core.drape import build_box_mesh
from nsm_core.errors import StitchError
from nsm_core.pattern.geometry import wind_faces
from nsm_core.pattern.model import EdgeRef, Stitch
from nsm_core.pattern.stitching import (
    check_stitches,
    pairing_reversed,
    sample_counts,
    stitch_reversed,
)

from .patterns import square_panel, two_squares


def test_pairing_follows_3d_placement():
    a = np.array([[0.0, 0, 0], [0, 10, 0]])
    assert pairing_reversed(a, a[::-1] + [1, 0, 0], right_wrong=False)
    assert not pairing_reversed(a, a + [1, 0, 0], right_wrong=False)
    # ambiguous (equal costs): the convention decides, and right_wrong flips it
    b = np.array([[5.0, 5, 0], [5, 5, 0]])
    assert pairing_reversed(a, b, right_wrong=False)
    assert not pairing_reversed(a, b, right_wrong=True)
    # the placement overrides the convention only when clearly closer
    near_fwd = a + [0, 0.5, 0]
    assert not pairing_reversed(a, near_fwd, right_wrong=False)
    assert pairing_reversed(a, near_fwd[::-1], right_wrong=True)


def _far_apart(right_wrong: bool):
    """Two squares sewn side to side, b a metre behind a: both pairings cost the same in
    3D, so the convention (and `right_wrong`) decides."""
    p = two_squares()
    p.panels["b"].translation = np.array([0.0, 0.0, -1000.0])
    p.stitches = [Stitch(s.a, s.b, right_wrong) for s in p.stitches]
    return p


def test_right_wrong_decides_an_ambiguous_seam_the_same_everywhere():
    from nsm_core.model.data import stitch_reversed as data_rule
    from nsm_core.readout import stitch_reversed as readout_rule

    assert data_rule is stitch_reversed and readout_rule is stitch_reversed
    for rw, want in ((False, [True, True]), (True, [False, False])):
        p = _far_apart(rw)
        assert stitch_reversed(p) == want
        assert build_box_mesh(p, edge_length=4.0).stitch_reversed == want


def test_placement_wins_over_right_wrong_when_clear():
    # a's right edge runs up, b's left edge (turned 180° about y) runs down, 10 cm apart.
    for rw in (False, True):
        p = two_squares()
        p.stitches = [Stitch(s.a, s.b, rw) for s in p.stitches]
        assert stitch_reversed(p) == [True, True]


def test_counts_equal_across_each_stitch_and_follow_spacing():
    p = two_squares()
    p.panels["b"] = square_panel("b", size=40.0, z=-5)  # b's edges twice as long
    counts = sample_counts(p, spacing=2.0)
    for s in p.stitches:
        assert counts[s.a] == counts[s.b] == 21  # 40 cm / 2 cm + 1, the larger need
    assert set(counts) == {r for s in p.stitches for r in s.sides()}
    every = sample_counts(p, spacing=2.0, minimum=3, every_edge=True)
    assert every[EdgeRef("a", 0)] == 11 and every[EdgeRef("b", 0)] == 21
    assert every[EdgeRef("a", 1)] == every[EdgeRef("b", 3)] == 21
    assert sample_counts(p, spacing=100.0, minimum=3, every_edge=True)[EdgeRef("a", 0)] == 3


def test_counts_use_a_given_length_memo():
    p = two_squares()
    seen = []

    def lengths(panel):
        seen.append(panel.name)
        return [8.0] * len(panel.edges)

    counts = sample_counts(p, spacing=2.0, every_edge=True, lengths=lengths)
    assert set(counts.values()) == {5}
    assert sorted(seen) == ["a", "b"]  # one call per panel


@pytest.mark.parametrize("stitch, message", [
    (Stitch(EdgeRef("a", 0), EdgeRef("zz", 0)), "missing panel"),
    (Stitch(EdgeRef("a", 0), EdgeRef("b", 9)), "missing edge"),
    (Stitch(EdgeRef("a", 0), EdgeRef("a", 0)), "stitched twice"),
    (Stitch(EdgeRef("a", 1), EdgeRef("b", 0)), "stitched twice"),
])
def test_bad_stitches_are_typed_errors(stitch, message):
    p = two_squares()
    p.stitches = [p.stitches[0], stitch]
    with pytest.raises(StitchError, match=message):
        check_stitches(p)
    with pytest.raises(StitchError, match=message):
        build_box_mesh(p)


def test_wind_faces_orients_every_triangle():
    pts = np.array([[0.0, 0], [1, 0], [1, 1], [0, 1]])
    faces = np.array([[0, 1, 2], [0, 3, 2], [0, 1, 1]])  # ccw, cw, flat
    ccw = wind_faces(pts, faces, ccw=True)
    assert ccw.tolist() == [[0, 1, 2], [0, 2, 3], [0, 1, 1]]
    cw = wind_faces(pts, faces, ccw=False)
    assert cw.tolist() == [[0, 2, 1], [0, 3, 2], [0, 1, 1]]
    assert faces.tolist()[1] == [0, 3, 2]  # input untouched


@pytest.mark.parametrize("folder", ["garments", "garments_v2"])
def test_committed_drapes_still_match_their_box_meshes(committed_dataset, folder):
    # The first garment of every shard (`python -m tools.check_face_digests` checks all;
    # `nsm dataset repair` drapes again what does not match). Each shard holds one type,
    # so every pants and jumpsuit shard puts a cubic-edged garment to the test: their
    # meshes once came out otherwise on another CPU (docs/dataset.md, "Box meshes").
    from tools.check_face_digests import check

    rep = check(committed_dataset.root.parent / folder, stride=1000)
    assert rep["garments"] == rep["shards"] > 0
    assert rep["mismatches"] == []
