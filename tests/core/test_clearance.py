"""The readout's safety net: body clearance, spike repair, smooth normals (nsm_core.clearance)."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from nsm_core import clearance, metrics, templates
from nsm_core.body import body_sdf_grid, body_signed_distance
from nsm_core.body.sdf import SDFGrid
from nsm_core.clearance import CLEARANCE_CM, GridField, push_clear, remap_distance
from nsm_core.panels import slots_of
from nsm_core.readout import readout
from nsm_core.uv import bake_garment, load_frames

SPHERE_C = np.array([0.0, 0.0, -8.0])
SPHERE_R = 10.0


def _sphere_grid(spacing: float = 0.5) -> SDFGrid:
    """The signed distance of a sphere sampled like the body's grid."""
    ax = [np.arange(SPHERE_C[k] - 16, SPHERE_C[k] + 16 + 1e-9, spacing) for k in range(3)]
    x, y, z = np.meshgrid(*ax, indexing="ij")
    d = np.sqrt((x - SPHERE_C[0]) ** 2 + (y - SPHERE_C[1]) ** 2 + (z - SPHERE_C[2]) ** 2) - SPHERE_R
    return SDFGrid(np.array([a[0] for a in ax]), spacing, d.astype(np.float32))


def _sphere_distance(p: np.ndarray) -> np.ndarray:
    return np.linalg.norm(np.asarray(p) - SPHERE_C, axis=1) - SPHERE_R


def _plane(size: float = 30.0, step: float = 0.5) -> trimesh.Trimesh:
    """A square grid in z = 0, faces wound so normals point +z."""
    n = round(size / step) + 1
    u = np.linspace(-size / 2, size / 2, n)
    x, y = np.meshgrid(u, u, indexing="ij")
    v = np.stack([x.ravel(), y.ravel(), np.zeros(n * n)], axis=1)
    i = np.arange(n - 1)[:, None] * n + np.arange(n - 1)[None, :]
    i = i.ravel()
    f = np.concatenate([np.stack([i, i + n, i + 1], 1), np.stack([i + 1, i + n, i + n + 1], 1)])
    return trimesh.Trimesh(v, f, process=False)


def _max_dihedral_deg(mesh: trimesh.Trimesh) -> float:
    return float(np.degrees(mesh.face_adjacency_angles.max()))


@pytest.mark.parametrize("sdf_kind", ["grid", "callable"])
def test_a_plane_through_a_sphere_comes_out_outside_it_smoothly(sdf_kind):
    plane = _plane()
    sdf = GridField(_sphere_grid()) if sdf_kind == "grid" else _sphere_distance
    before = plane.vertices.copy()
    assert (_sphere_distance(before) < 0).sum() > 100  # the cap pokes through the plane
    out = push_clear(before, sdf=sdf)
    d = _sphere_distance(out)
    # Exact on the field it was given; the grid's trilinear read-back is within 2 mm.
    assert sdf(out).min() >= CLEARANCE_CM - 1e-9
    assert d.min() >= CLEARANCE_CM - (0.2 if sdf_kind == "grid" else 1e-9)
    pushed = trimesh.Trimesh(out, plane.faces, process=False)
    # Smooth: a vertex-by-vertex projection onto the offset sphere leaves a crease at the
    # rim (the plane meets the sphere at ~37°); the push spreads the bend over neighbours.
    naive = before.copy()
    inside = _sphere_distance(naive) < CLEARANCE_CM
    r = naive[inside] - SPHERE_C
    naive[inside] = SPHERE_C + r / np.linalg.norm(r, axis=1, keepdims=True) * (
        SPHERE_R + CLEARANCE_CM)
    crease = _max_dihedral_deg(trimesh.Trimesh(naive, plane.faces, process=False))
    smooth = _max_dihedral_deg(pushed)
    assert crease > 25.0
    assert smooth < 0.6 * crease, (smooth, crease)
    assert (pushed.face_normals[:, 2] > 0.3).all()  # no face turned over
    # Far from the sphere nothing moves (on a grid the moves are shared through its nodes:
    # up to a cell diagonal beyond the band); and what moved, moved outwards.
    reach = CLEARANCE_CM + clearance.BAND_CM + (np.sqrt(3) * sdf.spacing if sdf_kind == "grid"
                                                 else 0.0)
    far = _sphere_distance(before) > reach + 0.1
    assert far.sum() > 1000
    np.testing.assert_array_equal(out[far], before[far])
    assert (d >= _sphere_distance(before) - 1e-9).all()


def test_grid_field_reads_the_same_distances_as_the_body_grid_and_its_gradient():
    grid = body_sdf_grid()
    field = GridField(grid)
    rng = np.random.default_rng(0)
    lo, hi = grid.origin, grid.upper
    p = rng.uniform(lo - 10, hi + 10, size=(4000, 3))  # some outside the grid box
    np.testing.assert_allclose(field(p), grid(p), atol=1e-5)
    inside = rng.uniform(lo + 2, hi - 2, size=(500, 3))
    _, g = field.query(inside, gradient=True)
    h = 1e-4
    for k in range(3):
        off = np.zeros(3)
        off[k] = h
        num = (grid(inside + off) - grid(inside - off)) / (2 * h)
        # equal away from the cell faces (where the trilinear field has a kink)
        assert np.median(np.abs(num - g[:, k])) < 1e-6


def test_near_finds_every_point_in_the_band_with_the_grids_distance_and_a_smooth_direction():
    grid = body_sdf_grid()
    field = GridField(grid)
    rng = np.random.default_rng(1)
    p = rng.uniform(grid.origin - 5, grid.upper + 5, size=(20000, 3))
    p[:3] = np.nan  # a broken prediction is skipped
    idx, d, g = field.near(p, 1.0)
    exact = grid(np.nan_to_num(p))
    close = np.nonzero(np.isfinite(p).all(axis=1) & (exact < 1.0))[0]
    assert len(close) > 100
    assert np.isin(close, idx).all()  # nothing in the band is missed
    assert not np.isin(np.arange(3), idx).any()
    np.testing.assert_allclose(d, exact[idx], atol=1e-5)
    np.testing.assert_allclose(np.linalg.norm(g, axis=1), 1.0, atol=1e-9)
    # the direction is continuous: across a cell face it changes by what the step does,
    # while the trilinear field's own gradient jumps there
    a = p[close[:200]]
    a[:, 0] = grid.origin[0] + grid.spacing * (np.floor((a[:, 0] - grid.origin[0])
                                                        / grid.spacing) + 1)  # on x faces
    eps = np.array([1e-6, 0.0, 0.0])
    _, _, g0 = field.near(a - eps, 5.0)
    _, _, g1 = field.near(a + eps, 5.0)
    assert np.abs(g0 - g1).max() < 1e-4
    _, j0 = field.query(a - eps, gradient=True)
    _, j1 = field.query(a + eps, gradient=True)
    assert np.abs(j0 - j1).max() > 0.05


def test_remap_keeps_order_meets_the_identity_and_never_lands_short():
    d = np.linspace(-5, 5, 20001)
    m = remap_distance(d)
    assert (np.diff(m) > 0).all()  # monotone: layers along the normal keep their order
    assert m.min() >= CLEARANCE_CM
    assert remap_distance(np.array([-50.0]))[0] >= CLEARANCE_CM
    top = CLEARANCE_CM + clearance.BAND_CM
    np.testing.assert_array_equal(m[d >= top], d[d >= top])
    slope = np.gradient(m, d)
    assert abs(slope[np.searchsorted(d, top) - 2] - 1.0) < 1e-2  # C¹ where it meets


@pytest.fixture(scope="module")
def shipped():
    from nsm_core.errors import ModelFileError
    from nsm_core.pipeline import GarmentModel

    try:
        return GarmentModel.from_assets(threads=1)
    except ModelFileError:
        pytest.skip("no shipped model in assets/model")


def test_the_pipeline_never_returns_a_mesh_with_vertices_inside_the_body(shipped):
    rng = np.random.default_rng(20261215)  # fresh seeds, not the dataset's
    inside_before = 0
    for t in templates.TEMPLATE_TYPES:
        r = shipped.mesh(templates.sample(t, rng))
        d = body_signed_distance(r.readout.mesh.vertices)
        assert d.min() >= CLEARANCE_CM - 1e-6, (t, d.min())
        inside_before += r.readout.safety.inside_before
        # seams stay closed through the push
        v = r.readout.mesh.vertices
        gap = np.linalg.norm(v[r.readout.seam_pairs[:, 0]] - v[r.readout.seam_pairs[:, 1]], axis=1)
        assert gap.max() < 1e-9, t
    assert inside_before > 0  # the shipped decoder does poke through: the net did work


def _tee(dataset):
    recs = dataset.records(types=["tee"])
    if not recs:
        pytest.skip("no tee in data/garments yet")
    return dataset.load(recs[0])


def _baked_tee(dataset):
    """A dataset tee's ground-truth maps at 64²: (garment, frames, maps (copies), masks, the
    front panel's slot)."""
    g = _tee(dataset)
    frames = load_frames()
    baked = bake_garment(g.pattern, g.box, g.positions, 64, frames, normals=False)
    maps = {s: m.position.copy() for s, m in baked.items()}
    masks = {s: m.mask for s, m in baked.items()}
    return g, frames, maps, masks, slots_of(g.pattern)["front"].slot


def test_a_decoder_that_puts_a_panel_inside_the_body_still_gives_a_clear_mesh(
        committed_dataset):
    g, frames, maps, masks, front = _baked_tee(committed_dataset)
    maps[front] -= np.array([0.0, 0.0, 3.0], np.float32)  # 3 cm into the chest
    raw = readout(g.pattern, maps, masks, frames, safety=False)
    safe = readout(g.pattern, maps, masks, frames)
    assert metrics.inside_share(raw.mesh) > 0.1
    assert body_signed_distance(safe.mesh.vertices).min() >= CLEARANCE_CM - 1e-6
    assert safe.safety.inside_before == int((body_signed_distance(raw.mesh.vertices) < 0).sum())
    # the push makes no self-crossing of its own
    assert metrics.self_crossing_edges(safe.mesh) <= metrics.self_crossing_edges(raw.mesh)


def test_a_spike_at_the_hem_is_repaired_to_the_max_edge_rule(committed_dataset):
    g, frames, maps, masks, front = _baked_tee(committed_dataset)
    # The lowest masked texels of the front (its hem): one of them 15 cm out of place.
    rows, cols = np.nonzero(masks[front])
    low = np.argsort(maps[front][rows, cols, 1])[:3]
    for i in low[:1]:
        maps[front][rows[i], cols[i]] += np.array([0.0, -15.0, 6.0], np.float32)
    raw = readout(g.pattern, maps, masks, frames, safety=False)
    safe = readout(g.pattern, maps, masks, frames)
    assert metrics.max_edge_ratio(raw.mesh) > 4.0
    assert metrics.max_edge_ratio(safe.mesh) <= 4.0
    assert safe.safety.repaired > 0
    assert metrics.self_crossing_edges(safe.mesh) <= metrics.self_crossing_edges(raw.mesh)


def test_repair_puts_an_outlier_back_on_its_neighbours_plane():
    plane = _plane(size=10.0, step=1.0)
    v = plane.vertices.copy()
    uv = v[:, :2].copy()
    e = plane.edges_unique
    k = int(np.argmin(np.linalg.norm(uv - [0.0, 0.0], axis=1)))
    v[k, 2] = 10.0
    out = clearance.repair_spikes(v, uv, e)
    assert abs(out[k, 2]) < 1e-6
    np.testing.assert_allclose(out[k, :2], uv[k], atol=1e-6)
    others = np.arange(len(v)) != k
    np.testing.assert_array_equal(out[others], v[others])
    # a clean mesh is left alone
    np.testing.assert_array_equal(clearance.repair_spikes(plane.vertices, uv, e), plane.vertices)


def test_a_hem_flap_with_no_sound_neighbours_is_strain_limited_to_the_max_edge_rule():
    # The two last rows of a panel thrown 6.7 cm off as a whole (the decoder's stretched
    # hem run): their own edges look sound, so a rebuild from them keeps the flap (8.7×
    # the median edge without strain limiting); strain limiting pulls it back.
    plane = _plane(size=10.0, step=1.0)
    uv = plane.vertices[:, :2].copy()
    v = plane.vertices.copy()
    flap = uv[:, 1] > 3.5
    v[flap] += (0.0, 3.0, 6.0)
    before = trimesh.Trimesh(v, plane.faces, process=False)
    assert metrics.max_edge_ratio(before) > 7.0
    rep = clearance.SafetyReport()
    out = trimesh.Trimesh(clearance.repair_spikes(v, uv, plane.edges_unique, report=rep),
                          plane.faces, process=False)
    assert metrics.max_edge_ratio(out) <= 4.0
    assert rep.repaired > 0
    assert metrics.self_crossing_edges(out) == 0
    far = uv[:, 1] < 0.5  # the panel away from the flap stays where it was
    np.testing.assert_array_equal(out.vertices[far], v[far])


def test_normals_are_unit_shared_across_closed_seams_and_face_the_faces(committed_dataset):
    g = _tee(committed_dataset)
    frames = load_frames()
    baked = bake_garment(g.pattern, g.box, g.positions, 64, frames, normals=False)
    ro = readout(g.pattern, {s: m.position for s, m in baked.items()},
                 {s: m.mask for s, m in baked.items()}, frames)
    n = ro.normals
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-9)
    np.testing.assert_allclose(n[ro.seam_pairs[:, 0]], n[ro.seam_pairs[:, 1]], atol=1e-9)
    np.testing.assert_array_equal(ro.mesh.vertex_normals, n)  # what viewers and exports use
    mesh = ro.mesh
    area = mesh.area_faces > 1e-9
    agree = np.einsum("ij,ij->i", mesh.face_normals[area], n[mesh.faces[area, 0]])
    assert (agree > 0).mean() > 0.99
