"""Box mesh, Newton drape and quality filter (nsm_core.drape).

The simulations here are small (a ~600-vertex skirt, ≤ 1.5 s simulated) on a stand-in
body of revolution built in the test, so the file needs neither the project body nor a GPU.
The first run in a fresh environment also compiles Warp kernels into ~/.cache/warp.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trimesh

from nsm_core.drape import (
    BoxMesh,
    DrapeCancelled,
    DrapeConfig,
    DrapeError,
    MeshSignedDistance,
    build_box_mesh,
    check_drape,
    drape_pattern,
    edge_stretch,
    seam_gap,
    simulate,
)
from nsm_core.pattern.geometry import place_points
from nsm_core.pattern.model import Edge, EdgeRef, Panel, SewingPattern, Stitch

REFERENCE_SKIRT = (Path(__file__).resolve().parents[3] / "shared" / "reference" / "korosteleva"
                   / "templates" / "skirts" / "skirt_2_panels.json")
SIM_EDGE = 4.0  # cm: coarse cloth keeps the simulations to about a second

# y cm, half-width x cm, depth/width ratio: legs as one column, hips wider than the waist
_PROFILE = np.array([
    [0.0, 5.0, 1.0], [8, 6, 1.0], [45, 9, 0.9], [75, 13.5, 0.8], [90, 17, 0.72],
    [105, 13, 0.73], [125, 16, 0.7], [140, 19, 0.5], [146, 8, 1.0], [150, 6, 1.0],
    [156, 8, 1.1], [162, 9, 1.1], [168, 7, 1.1], [172, 0.5, 1.0]])


def standin_body(n_around: int = 48, dy: float = 2.0) -> trimesh.Trimesh:
    """A closed body of revolution (cm, y up, feet at 0, ~172 cm): elliptic rings."""
    ys = np.arange(0.0, 172.0 + 1e-9, dy)
    rx = np.interp(ys, _PROFILE[:, 0], _PROFILE[:, 1])
    rz = rx * np.interp(ys, _PROFILE[:, 0], _PROFILE[:, 2])
    a = np.linspace(0, 2 * np.pi, n_around, endpoint=False)
    rings = np.stack([rx[:, None] * np.cos(a), np.repeat(ys[:, None], n_around, 1),
                      -rz[:, None] * np.sin(a)], axis=2).reshape(-1, 3)
    nr = len(ys)
    verts = np.vstack([rings, [[0.0, 0.0, 0.0], [0.0, ys[-1], 0.0]]])
    bot, top = nr * n_around, nr * n_around + 1
    j = np.arange(n_around)
    faces = []
    for i in range(nr - 1):
        a0, a1 = i * n_around + j, i * n_around + (j + 1) % n_around
        faces += [np.stack([a0, a1, a1 + n_around], 1),
                  np.stack([a0, a1 + n_around, a0 + n_around], 1)]
    last = (nr - 1) * n_around
    faces += [np.stack([np.full(n_around, bot), (j + 1) % n_around, j], 1),
              np.stack([np.full(n_around, top), last + j, last + (j + 1) % n_around], 1)]
    mesh = trimesh.Trimesh(verts, np.concatenate(faces), process=False)
    if mesh.volume < 0:
        mesh.invert()
    return mesh


def skirt_pattern(waist: float = 18.5, hem: float = 34.0, length: float = 50.0,
                  back_length: float | None = None, waist_y: float = 106.0,
                  gap_z: float = 15.0) -> SewingPattern:
    """A 2-panel A-line skirt (cm) placed around the stand-in body's waist.

    Each panel: edge 0 hem, 1 right side (hem→waist), 2 waist, 3 left side (waist→hem);
    the back is turned 180° about y, so front edge 1 meets back edge 3 and vice versa.
    """
    def panel(name: str, z: float, rot: list[float], ln: float) -> Panel:
        v = [(-hem, -ln), (hem, -ln), (waist, 0.0), (-waist, 0.0)]
        return Panel(name, np.array(v), [Edge(0, 1), Edge(1, 2), Edge(2, 3), Edge(3, 0)],
                     translation=np.array([0.0, waist_y, z]), rotation=np.array(rot))

    panels = {"front": panel("front", gap_z, [0, 0, 0], length),
              "back": panel("back", -gap_z, [0, 180, 0], back_length or length)}
    stitches = [Stitch(EdgeRef("front", 1), EdgeRef("back", 3)),
                Stitch(EdgeRef("front", 3), EdgeRef("back", 1))]
    return SewingPattern(name="test_skirt", panels=panels, stitches=stitches)


@pytest.fixture(scope="module")
def body() -> trimesh.Trimesh:
    return standin_body()


@pytest.fixture(scope="module")
def draped(body):
    """One short drape shared by the simulation tests."""
    fractions: list[float] = []
    res = drape_pattern(skirt_pattern(), body, edge_length=SIM_EDGE, sim_seconds=1.5,
                        progress=lambda f, msg: fractions.append(f))
    return res, fractions


# ---------------------------------------------------------------------------- box mesh


def _placed_panel_verts(box: BoxMesh, pattern: SewingPattern) -> np.ndarray:
    out = np.zeros((len(box.panel_verts), 3))
    for p, name in enumerate(box.panel_names):
        m = box.panel_vert_panel == p
        out[m] = place_points(pattern.panels[name], box.panel_verts[m])
    return out


@pytest.mark.parametrize("back_length", [None, 55.0])
def test_box_mesh_welds_every_stitched_pair(back_length):
    pattern = skirt_pattern(back_length=back_length)
    box = build_box_mesh(pattern, edge_length=3.0)
    assert box.stitch_reversed == [True, True]
    for s in range(len(pattern.stitches)):
        pairs = box.stitch_pairs[box.stitch_of_pair == s]
        assert len(pairs) >= 2
        a, b = pairs[:, 0], pairs[:, 1]
        assert len(np.unique(a)) == len(np.unique(b)) == len(pairs)  # same count both sides
        assert np.array_equal(box.panel_vert_to_vertex[a], box.panel_vert_to_vertex[b])
        # a-side start meets b-side end: paired points run the same way along the seam
        placed = _placed_panel_verts(box, pattern)
        ya, yb = placed[a, 1], placed[b, 1]
        assert np.all(np.sign(np.diff(ya)) == np.sign(np.diff(yb)))
        assert ya.max() == pytest.approx(yb.max(), abs=1e-6)  # both reach the waist together
        assert np.argmax(ya) == np.argmax(yb)
        if back_length is None:
            assert np.allclose(placed[a, 1], placed[b, 1], atol=1e-6)
    # each pair removes one vertex; the welded skirt is one tube (V − E + F = 0)
    assert box.n_vertices == len(box.panel_verts) - len(box.stitch_pairs)
    edges, rest = box.edges()
    assert box.n_vertices - len(edges) + len(box.faces) == 0
    assert np.all(rest > 0)
    mesh = box.to_trimesh()
    assert mesh.is_winding_consistent
    assert len(mesh.split(only_watertight=False)) == 1
    # rest shapes are positive-area triangles; a welded vertex starts mid-seam
    r = box.rest_uv()[box.panel_faces]
    cross = ((r[:, 1, 0] - r[:, 0, 0]) * (r[:, 2, 1] - r[:, 0, 1])
             - (r[:, 1, 1] - r[:, 0, 1]) * (r[:, 2, 0] - r[:, 0, 0]))
    assert np.all(cross > 0)
    seam = box.seam_vertices
    assert np.allclose(box.vertices[seam, 2], 0.0, atol=1e-9)  # front z=15, back z=−15


def test_box_mesh_shapes_and_panel_meshes():
    pattern = skirt_pattern()
    box = build_box_mesh(pattern, edge_length=3.0)
    n, f = box.n_vertices, len(box.faces)
    assert box.vertices.shape == (n, 3) and box.uv.shape == (n, 2)
    assert box.panel_id.shape == (n,) and box.faces.shape == (f, 3)
    assert box.panel_faces.shape == (f, 3) and box.face_panel.shape == (f,)
    assert sum(len(ids) for ids in box.panel_face_ids) == f
    # the triangle size follows the target edge length
    _, rest = box.edges()
    assert 0.5 * 3.0 < np.median(rest) < 1.5 * 3.0
    for p, name in enumerate(box.panel_names):
        pts3, pts2, faces = box.panel_mesh(name)
        assert faces.min() == 0 and faces.max() == len(pts2) - 1
        assert np.allclose(place_points(pattern.panels[name], pts2)[:, 1], pts3[:, 1])
        assert len(faces) == len(box.panel_face_ids[p])
    # a welded vertex keeps the 2D position and panel of its first panel point
    _, first = np.unique(box.panel_vert_to_vertex, return_index=True)
    assert np.array_equal(box.uv, box.panel_verts[first])
    assert np.array_equal(box.panel_id, box.panel_vert_panel[first])


def test_box_mesh_is_deterministic():
    a = build_box_mesh(skirt_pattern(), edge_length=2.0)
    b = build_box_mesh(skirt_pattern(), edge_length=2.0)
    for name in ("vertices", "faces", "uv", "panel_id", "panel_verts", "panel_faces",
                 "stitch_pairs", "panel_vert_to_vertex"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name


@pytest.mark.reference
def test_reference_skirt_pairs_start_with_end():
    from nsm_core.pattern.io import load_pattern

    pattern = load_pattern(REFERENCE_SKIRT)
    box = build_box_mesh(pattern)
    assert box.stitch_reversed == [True] * len(pattern.stitches)
    placed = _placed_panel_verts(box, pattern)
    for s in range(len(pattern.stitches)):
        a, b = box.stitch_pairs[box.stitch_of_pair == s].T
        # the paired points are the same 3D height on both panels (side seams run in y)
        assert np.allclose(placed[a, 1], placed[b, 1], atol=1e-6)


# ---------------------------------------------------------------------------- quality


def test_quality_rejects_with_reasons(body):
    box = build_box_mesh(skirt_pattern(), edge_length=SIM_EDGE)
    sdf = MeshSignedDistance.from_trimesh(body)
    d = sdf(np.array([[0.0, 100.0, 0.0], [0.0, 100.0, 60.0]]))
    assert d[0] < 0 < d[1]
    pos = box.vertices

    nan = pos.copy()
    nan[3] = np.nan
    q = check_drape(box, nan, signed_distance=sdf)
    assert not q.accepted and q.reason.startswith("non-finite")

    q = check_drape(box, pos - [0, 25, 0], reference=pos, signed_distance=sdf)
    assert not q.accepted and "slid down" in q.reason
    assert q.figures["top_drop_cm"] == pytest.approx(25)

    q = check_drape(box, pos * [1.6, 1.0, 1.6], reference=pos)
    assert not q.accepted and "over-stretched" in q.reason

    inside = pos * [0.2, 1.0, 0.2]  # squeezed into the body
    q = check_drape(box, inside, reference=pos, signed_distance=lambda p: sdf(p))
    assert not q.accepted and "body penetration" in q.reason
    assert q.figures["penetrating_share"] > 0.5

    assert seam_gap(box, box.vertices) > 5.0  # panels 30 cm apart: seams wide open


@pytest.mark.parametrize("part", ["hood", "sleeve"])
def test_slide_rule_measures_the_garment_not_its_hood_or_sleeves(part):
    from nsm_core import templates

    box = build_box_mesh(templates.default_pattern("tee_hood"), edge_length=4.0)
    moved = np.isin(box.panel_id, [i for i, n in enumerate(box.panel_names) if part in n])
    assert moved.any() and not moved.all()
    pos = box.vertices
    raised = pos + np.where(moved[:, None], [0.0, 30.0, 0.0], 0.0)  # placed high up
    q = check_drape(box, pos, reference=raised)  # ... and settled 30 cm lower
    assert q.figures["top_drop_cm"] < 1.0 and "slid down" not in q.reason
    q = check_drape(box, pos - [0.0, 15.0, 0.0], reference=pos)  # the whole top slid
    assert "slid down" in q.reason and q.figures["top_drop_cm"] == pytest.approx(15.0)


# ---------------------------------------------------------------------------- simulation


def test_drape_closes_seams_and_stays_on_body(draped, body):
    res, fractions = draped
    q = res.quality
    assert q is not None and q.accepted, q.reason
    assert np.isfinite(res.positions).all() and not res.exploded
    assert res.positions.shape == (res.box.n_vertices, 3)
    # seams are shut: edges at the seams are no longer than their rest length + 0.5 cm
    assert seam_gap(res.box, res.positions) < 0.5
    assert seam_gap(res.box, res.initial) > 5.0
    # it hangs from the hips: the waist sank little and nothing is inside the body
    assert q.figures["top_drop_cm"] < 3.0
    assert q.figures["penetrating_share"] == 0.0
    stretch, _ = edge_stretch(res.box, res.positions)
    assert np.percentile(stretch, 99) < 1.2
    assert res.positions[:, 1].min() > 40.0  # the hem did not fall to the floor
    assert fractions and fractions[-1] == 1.0 and fractions == sorted(fractions)


def test_drape_is_reproducible_and_refines(draped, body):
    res, _ = draped
    cfg = DrapeConfig(sim_seconds=0.25, min_seconds=1.0)
    a = simulate(res.box, body, start=res.positions, config=cfg)
    b = simulate(res.box, body, start=res.positions, config=cfg)
    assert a.positions.tobytes() == b.positions.tobytes()
    assert a.frames == b.frames == 15
    # a refine from the settled drape barely moves it
    assert np.abs(a.positions - res.positions).max() < 2.0


@pytest.mark.parametrize("substeps", [1, 2])  # odd: one graph per start state; even: one
def test_replayed_style3d_frames_give_the_plain_drape_bit_for_bit(body, substeps):
    cfg = DrapeConfig(sim_seconds=0.2, min_seconds=1.0, substeps=substeps,
                      self_collision=True, iterations=1, linear_iterations=20)
    box = build_box_mesh(skirt_pattern(), edge_length=SIM_EDGE)
    plain = simulate(box, body, config=cfg, replay=False)
    replayed = simulate(box, body, config=cfg, replay=True)
    assert replayed.frames == plain.frames == 12
    assert not np.allclose(plain.positions, plain.initial, atol=0.5)  # frames did run
    np.testing.assert_array_equal(replayed.positions, plain.positions)


def test_init_mesh_round_trip_and_checks(draped, body, tmp_path):
    res, _ = draped
    path = tmp_path / "drape.obj"
    res.save(path)
    loaded = trimesh.load(path, process=False, force="mesh")
    assert np.allclose(loaded.vertices, res.positions, atol=1e-4)
    refined = drape_pattern(skirt_pattern(), body, edge_length=SIM_EDGE, init_mesh=path,
                            config=DrapeConfig(sim_seconds=0.2, min_seconds=1.0))
    assert refined.frames == 12 and refined.quality.accepted
    with pytest.raises(DrapeError):
        drape_pattern(skirt_pattern(), body, edge_length=SIM_EDGE,
                      init_mesh=res.positions[:-1], sim_seconds=0.1)


def test_cancel_stops_the_drape(body):
    with pytest.raises(DrapeCancelled):
        drape_pattern(skirt_pattern(), body, edge_length=SIM_EDGE, sim_seconds=1.0,
                      cancel=lambda: True)


def test_exploding_sim_is_rejected(body):
    # float32 overflow in the stretch forces: the first step turns the cloth into NaN
    cfg = DrapeConfig(stretch_ke=(1e38, 1e38, 1e38), sim_seconds=0.5)
    res = drape_pattern(skirt_pattern(), body, edge_length=SIM_EDGE, config=cfg)
    assert res.exploded and res.frames == 1
    assert not res.quality.accepted
    assert res.quality.reason.startswith("non-finite")
