"""Readout of ground-truth UV-position maps reproduces the draped garment (cm)."""

from __future__ import annotations

import numpy as np
import pytest

from nsm_core import metrics
from nsm_core.panels import slots_of
from nsm_core.readout import extend_first_order, readout
from nsm_core.uv import bake_garment, load_frames
from nsm_core.uv.frames import PanelFrames
from nsm_core.uv.garment import pattern_frames

# One type per body region and seam layout; skirt_2_panels has the coarsest frame.
TYPES = ("tee", "jacket_hood", "jumpsuit_sleeveless", "skirt_4_panels", "wb_pants_straight",
         "skirt_2_panels")
PAPER_CM_PER_TEXEL = 1.5  # the paper's s at 128²


@pytest.fixture(scope="module")
def dataset(committed_dataset):
    """The committed dataset (skips when it is absent or still empty)."""
    return committed_dataset


def _garment(dataset, garment_type: str):
    recs = dataset.records(types=[garment_type])
    if not recs:
        pytest.skip(f"no {garment_type} garment in data/garments yet")
    return dataset.load(recs[0])


def _gt_readout(g, res: int, frames=None):
    frames = frames if frames is not None else load_frames()
    baked = bake_garment(g.pattern, g.box, g.positions, res, frames, normals=False)
    ro = readout(g.pattern, {s: m.position for s, m in baked.items()},
                 {s: m.mask for s, m in baked.items()}, frames)
    own = pattern_frames(g.pattern, frames)
    coarsest = max(own[a.slot].cm_per_texel(res) for a in slots_of(g.pattern).values())
    return ro, coarsest


def _seam_gaps(ro) -> np.ndarray:
    v = ro.mesh.vertices
    return np.linalg.norm(v[ro.seam_pairs[:, 0]] - v[ro.seam_pairs[:, 1]], axis=1)


@pytest.mark.parametrize("garment_type", TYPES)
def test_readout_of_ground_truth_maps_reproduces_the_drape(dataset, garment_type):
    g = _garment(dataset, garment_type)
    ro, coarsest = _gt_readout(g, 128)
    gt = g.box.to_trimesh(g.positions)
    mesh = ro.mesh
    assert np.isfinite(mesh.vertices).all()
    assert ro.uv.shape == (len(mesh.vertices), 2) and np.isfinite(ro.uv).all()
    assert np.ptp(ro.uv) > 10  # real pattern cm, not a placeholder
    # Both ways to the surface (the point-cloud Chamfer has a ~0.3–0.45 cm sampling floor).
    p2s = metrics.point_to_surface(mesh, gt)
    back = metrics.point_to_surface(gt, mesh)
    assert p2s < 1.0 and back < 1.0, (p2s, back)
    assert metrics.chamfer(mesh, gt) < 1.0
    # Stitched vertex pairs close up. A frame coarser than the paper's s (skirt_2's wide
    # flared panels: 2 cm per texel at 128²) cannot follow the folds at the side seams
    # within 0.5 cm (0.4–0.7 cm measured; 0.05 at 256²): allow half a texel there.
    gaps = ro.raw_seam_gaps  # before closing: how well the maps themselves meet
    assert len(gaps) > 0 and len(gaps) == len(ro.seam_pairs)
    assert _seam_gaps(ro).max() < 1e-6  # closed
    bound = 0.5 if coarsest <= PAPER_CM_PER_TEXEL else 0.5 * coarsest
    assert np.median(gaps) <= bound, (np.median(gaps), coarsest)
    # One consistently wound surface, manifold apart from its open boundaries.
    assert mesh.is_winding_consistent
    edges = np.sort(mesh.faces[:, [[0, 1], [1, 2], [2, 0]]].reshape(-1, 2), axis=1)
    _, uses = np.unique(edges, axis=0, return_counts=True)
    assert uses.max() <= 2
    assert len(mesh.split(only_watertight=False)) == 1  # the seam strips join every panel


@pytest.mark.parametrize("garment_type", ("tee", "skirt_2_panels"))
def test_panel_frames_read_the_drape_back_closer_than_slot_frames(dataset, garment_type):
    # Each panel baked into a window around its own outline uses its whole map: at 64²
    # the drape read back from its own maps comes out closer than through the slot's
    # fixed window (the 2-panel skirt's holds full-circle hems: 4 cm texels at 64²).
    g = _garment(dataset, garment_type)
    gt = g.box.to_trimesh(g.positions)
    slot_ro, slot_s = _gt_readout(g, 64)
    panel_ro, panel_s = _gt_readout(g, 64, PanelFrames(load_frames()))
    assert panel_s < slot_s
    assert metrics.point_to_surface(panel_ro.mesh, gt) < metrics.point_to_surface(slot_ro.mesh, gt)
    assert np.median(panel_ro.raw_seam_gaps) <= np.median(slot_ro.raw_seam_gaps)
    assert np.isfinite(panel_ro.mesh.vertices).all()
    assert len(panel_ro.mesh.split(only_watertight=False)) == 1


def test_seams_close_at_64_too(dataset):
    g = _garment(dataset, "tee")
    ro, _ = _gt_readout(g, 64)
    # Was 1.3 cm when the maps were extended past their masks by the nearest value only.
    assert np.median(ro.raw_seam_gaps) < 0.5


def test_seam_closure_meets_in_the_middle_without_folding(dataset):
    """A panel's map shifted 2 cm (a decoder that disagrees across seams): the open readout
    gapes, the closed one meets, keeps the far interior where the map put it, and flips
    no triangle."""
    g = _garment(dataset, "tee")
    frames = load_frames()
    baked = bake_garment(g.pattern, g.box, g.positions, 64, frames, normals=False)
    maps = {s: m.position.copy() for s, m in baked.items()}
    masks = {s: m.mask for s, m in baked.items()}
    slot = slots_of(g.pattern)["front"].slot
    maps[slot] = maps[slot] + np.array([0.0, 0.0, 2.0], np.float32)
    # The safety net (body push, spike repair) would move vertices too: this is seam
    # closure alone.
    open_ = readout(g.pattern, maps, masks, frames, close=False, safety=False)
    closed = readout(g.pattern, maps, masks, frames, safety=False)
    assert open_.raw_seam_gaps is None
    assert np.median(_seam_gaps(open_)) > 1.5
    assert _seam_gaps(closed).max() < 1e-6
    np.testing.assert_allclose(closed.raw_seam_gaps, _seam_gaps(open_), atol=1e-9)
    # A pair of its own (not a corner where three panels meet) meets in the middle: each
    # side moved by half the gap.
    uses = np.bincount(closed.seam_pairs.ravel(), minlength=len(closed.mesh.vertices))
    own = (uses[closed.seam_pairs] == 1).all(axis=1)
    assert own.mean() > 0.8
    a, b = closed.seam_pairs[own, 0], closed.seam_pairs[own, 1]
    half = 0.5 * np.linalg.norm(open_.mesh.vertices[a] - open_.mesh.vertices[b], axis=1)
    moved = np.linalg.norm(closed.mesh.vertices[a] - open_.mesh.vertices[a], axis=1)
    np.testing.assert_allclose(moved, half, atol=1e-6)
    # Far from every seam (> 3σ in the pattern) nothing moves; no face turns over.
    front = closed.panel_names.index("front")
    still = np.linalg.norm(closed.mesh.vertices - open_.mesh.vertices, axis=1) < 1e-9
    assert still[closed.panel_id == front].any()
    n0, n1 = open_.mesh.face_normals, closed.mesh.face_normals
    area = closed.mesh.area_faces > 1e-9  # the closed seam strips have no area
    assert (np.einsum("ij,ij->i", n0[area], n1[area]) > 0.5).mean() > 0.999


def test_first_order_extension_continues_a_linear_map_exactly():
    res = 16
    r, c = np.mgrid[0:res, 0:res].astype(np.float64)
    linear = np.stack([2.0 * c + 1.0, -0.5 * r, 0.3 * c + 0.7 * r], axis=2)
    mask = np.zeros((res, res), bool)
    mask[4:12, 5:11] = True
    ext = extend_first_order(np.where(mask[..., None], linear, 0.0), mask)
    near = np.zeros_like(mask)
    near[2:14, 3:13] = True  # within two texels of the mask
    np.testing.assert_allclose(ext[near], linear[near], atol=1e-9)
    np.testing.assert_array_equal(ext[mask], linear[mask])
    assert np.isfinite(ext).all()


def test_first_order_extension_of_a_one_texel_mask_is_the_nearest_value():
    mask = np.zeros((8, 8), bool)
    mask[3, 4] = True
    m = np.zeros((8, 8, 3))
    m[3, 4] = (1.0, 2.0, 3.0)
    ext = extend_first_order(m, mask)
    np.testing.assert_array_equal(ext.reshape(-1, 3), np.tile([1.0, 2.0, 3.0], (64, 1)))


def test_lookup_operator_equals_extension_then_bilinear_lookup():
    from nsm_core.readout import lookup_operator
    from nsm_core.uv.maps import lookup_positions

    rng = np.random.default_rng(0)
    res = 24
    mask = np.zeros((res, res), bool)
    mask[5:19, 4:15] = True
    mask[8:12, 15:20] = True  # a notch, so slopes are one-sided in places
    pmap = rng.normal(size=(res, res, 3))
    tex = rng.uniform(0, res, size=(500, 2))
    want = lookup_positions(extend_first_order(pmap, mask), tex)
    got = lookup_operator(tex, mask) @ pmap.reshape(-1, 3)
    np.testing.assert_allclose(got, want, atol=1e-12)
