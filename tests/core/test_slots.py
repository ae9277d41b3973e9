"""Slot matching by structure: split torso halves merged, numbered skirt panels, parts
without a slot named, predictions split back; the shared GarmentCode files."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import trimesh

from nsm_core import templates
from nsm_core.panels import load_registry, slots_of
from nsm_core.pattern.io import load_pattern
from nsm_core.pattern.model import Edge, EdgeRef, Panel, SewingPattern, Stitch
from nsm_core.pattern.validate import validate
from nsm_core.readout import ReadoutMesh
from nsm_core.slots import match_slots, panel_roles

from ..plugins.reference import require_reference


def split_front_tee() -> SewingPattern:
    """tee_sleeveless with its front cut into left/right halves along x = 0, sewn together
    along that centre line, named GarmentCode-style."""
    tee = templates.default_pattern("tee_sleeveless")
    f = tee.panels["front"]
    v = f.vertices  # 0 centre neck, 1–4 the wearer's right (x < 0), 4→5 the hem, 5–8 left
    hem_mid = np.array([0.0, v[4][1]])
    right = Panel("right_ftorso", np.vstack([v[0:5], hem_mid]),
                  [f.edges[0].copy(), f.edges[1].copy(), f.edges[2].copy(), f.edges[3].copy(),
                   Edge(4, 5), Edge(5, 0)], f.translation, f.rotation)
    lv = np.vstack([hem_mid, v[5:9], v[0]])
    left_edges = [Edge(0, 1)]
    for k, e in enumerate(f.edges[5:9]):
        c = e.copy()
        c.start, c.end = k + 1, k + 2
        left_edges.append(c)
    left_edges.append(Edge(5, 0))
    left = Panel("left_ftorso", lv, left_edges, f.translation, f.rotation)
    back = tee.panels["back"].copy()
    back.name = "btorso"
    # front edges 1, 3 (right shoulder, side) are right's 1, 3; 5, 7 are left's 2, 4.
    st = [Stitch(EdgeRef("btorso", 7), EdgeRef("right_ftorso", 1)),
          Stitch(EdgeRef("btorso", 5), EdgeRef("right_ftorso", 3)),
          Stitch(EdgeRef("btorso", 3), EdgeRef("left_ftorso", 2)),
          Stitch(EdgeRef("btorso", 1), EdgeRef("left_ftorso", 4)),
          Stitch(EdgeRef("right_ftorso", 5), EdgeRef("left_ftorso", 5))]
    return SewingPattern("split_tee", {"left_ftorso": left, "right_ftorso": right,
                                       "btorso": back}, st)


def test_split_torso_halves_merge_into_the_slot_panel():
    p = split_front_tee()
    validate(p)
    m = match_slots(p)
    assert m.encodable and not m.direct and m.registry_type == "tee_sleeveless"
    assert m.slots == {"left_ftorso": "shirt_front", "right_ftorso": "shirt_front",
                       "btorso": "shirt_back"}
    assert m.merged["front"] == ["left_ftorso", "right_ftorso"]
    sp = m.slot_pattern
    validate(sp)
    assert {a.slot for a in slots_of(sp).values()} == {"shirt_front", "shirt_back"}
    # The merged front's slot corners are the original front's, wherever its ids went.
    reg = load_registry()
    orig = templates.default_pattern("tee_sleeveless").panels["front"]
    starts = reg.types["tee_sleeveless"]["front"]["starts"]
    got = sp.panels["front"]
    got_pts = got.vertices[starts] * (1 if _same_sense(got, orig) else np.array([-1.0, 1.0]))
    np.testing.assert_allclose(got_pts, orig.vertices[starts], atol=1e-6)
    # The centre seam is gone; the four torso stitches remain.
    assert len(sp.stitches) == 4


def _same_sense(a: Panel, b: Panel) -> bool:
    from nsm_core.pattern.geometry import panel_outline, signed_area

    return np.sign(signed_area(panel_outline(a, 4))) == np.sign(signed_area(panel_outline(b, 4)))


def test_split_back_returns_each_vertex_to_its_half():
    m = match_slots(split_front_tee())
    sp = m.slot_pattern
    names = list(sp.panels)
    front = sp.panels["front"]
    # Fake read-out: a few points of the merged front on either side of its centre line.
    xs = np.array([-10.0, -2.0, 3.0, 12.0])
    y = front.vertices[:, 1].mean()
    uv = np.stack([xs, np.full(4, y)], 1)
    mirrored = not _same_sense(front, templates.default_pattern("tee_sleeveless").panels["front"])
    world_x = -xs if mirrored else xs  # the wearer's left is +x in the original frame
    ro = ReadoutMesh(trimesh.Trimesh(np.c_[uv, np.zeros(4)], [[0, 1, 2], [1, 2, 3]],
                                     process=False),
                     panel_id=np.full(4, names.index("front")), slot_id=np.zeros(4, int),
                     uv=uv, seam_pairs=np.zeros((0, 2), int), panel_names=names)
    back = m.split_back(ro)
    got = [back.panel_names[i] for i in back.panel_id]
    assert got == ["left_ftorso" if x > 0 else "right_ftorso" for x in world_x]
    # uv are back in the halves' own frames, which here are the original front's.
    np.testing.assert_allclose(np.abs(back.uv[:, 0]), np.abs(xs), atol=1e-9)


def _moved_frame(p: Panel, degrees: float, shift: tuple[float, float], mirror: bool = False
                 ) -> Panel:
    """The same cloth in 3D with its own 2D frame turned, shifted (and mirrored in x), as
    another tool may draw it (GarmentCode: origin at a bottom corner, back panels
    clockwise, two sleeve panels cut cuff-first)."""
    from nsm_core.pattern.geometry import euler_from_matrix, rotation_matrix

    a = np.radians(degrees)
    m = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    if mirror:
        m = m @ np.diag([-1.0, 1.0])
    q = p.copy()
    q.vertices = p.vertices @ m.T + np.asarray(shift)
    if mirror:
        for e in q.edges:
            if e.kind in ("quadratic", "cubic"):
                e.control = tuple((c[0], -c[1]) for c in e.control)
    r3 = rotation_matrix(p.rotation)
    inv = np.eye(3)
    inv[:2, :2] = np.linalg.inv(m)
    if mirror:
        inv[2, 2] = -1.0  # the flipped loop's normal points the other way
    r3 = r3 @ inv
    q.rotation = euler_from_matrix(r3)
    q.translation = p.translation - r3[:, :2] @ np.asarray(shift)
    return q


def _garmentcode_frames(p: SewingPattern) -> SewingPattern:
    moves = {"left_ftorso": (0.0, (28.0, 40.0), False), "right_ftorso": (180.0, (-5.0, 3.0), False),
             "btorso": (90.0, (12.0, -60.0), True)}
    panels = {n: _moved_frame(q, *moves[n]) for n, q in p.panels.items()}
    return SewingPattern(p.name, panels, list(p.stitches))


def test_a_panels_own_2d_frame_does_not_change_its_encoding():
    """The encoder sees panel-local samples: a pattern drawn in other 2D frames (turned,
    shifted, mirrored, with the 3D placement making up for it) encodes as ours does."""
    from nsm_core.encoding import PCAEncoder
    from nsm_core.pattern.geometry import place_points

    p = split_front_tee()
    q = _garmentcode_frames(p)
    for n in p.panels:  # the same cloth in 3D
        np.testing.assert_allclose(place_points(q.panels[n], q.panels[n].vertices),
                                   place_points(p.panels[n], p.panels[n].vertices), atol=1e-9)
    validate(q)
    enc = PCAEncoder().fit([templates.sample("tee_sleeveless", np.random.default_rng(i))
                            for i in range(30)])
    want = enc.raw(templates.default_pattern("tee_sleeveless"))
    for pat in (p, q):
        m = match_slots(pat)
        assert m.encodable and m.registry_type == "tee_sleeveless", m.parts
        got = enc.raw(m.slot_pattern)
        for g in want:
            np.testing.assert_allclose(got[g], want[g], atol=1e-6, err_msg=g)


def test_split_back_lands_on_the_same_cloth_in_any_frame():
    """A read-out point of the slot pattern goes back to the original panel it lies on, at
    the 2D point of that panel that sits at the same place in 3D."""
    from nsm_core.pattern.geometry import place_points

    q = _garmentcode_frames(split_front_tee())
    m = match_slots(q)
    sp = m.slot_pattern
    names = list(sp.panels)
    rng = np.random.default_rng(3)
    uv, pid = [], []
    for k, n in enumerate(names):  # points inside each slot panel's corner box
        v = sp.panels[n].vertices
        lo, hi = v.min(0), v.max(0)
        pts = lo + (hi - lo) * rng.uniform(0.2, 0.8, (6, 2))
        uv.append(pts)
        pid += [k] * len(pts)
    uv = np.concatenate(uv)
    pid = np.array(pid)
    ro = ReadoutMesh(trimesh.Trimesh(np.zeros((len(uv), 3)), [[0, 1, 2]], process=False),
                     panel_id=pid, slot_id=np.zeros(len(uv), int), uv=uv,
                     seam_pairs=np.zeros((0, 2), int), panel_names=names)
    back = m.split_back(ro)
    for i in range(len(uv)):
        slot_panel = sp.panels[names[pid[i]]]
        orig = q.panels[back.panel_names[back.panel_id[i]]]
        np.testing.assert_allclose(place_points(orig, back.uv[i]),
                                   place_points(slot_panel, uv[i]), atol=1e-6)
    sides = {back.panel_names[back.panel_id[i]] for i in range(len(uv)) if names[pid[i]] == "front"}
    assert sides == {"left_ftorso", "right_ftorso"}


def _with_dart(p: SewingPattern, panel: str, depth: float = 8.0) -> SewingPattern:
    """`p` with a waist-style dart cut into `panel`'s lowest straight edge: mouth → tip →
    mouth, the two legs sewn to each other as GarmentCode writes them."""
    q = p.panels[panel]
    k = min((i for i, e in enumerate(q.edges) if e.kind == "straight"),
            key=lambda i: q.vertices[[q.edges[i].start, q.edges[i].end], 1].mean())
    e = q.edges[k]
    a, b = q.vertices[e.start], q.vertices[e.end]
    inward = q.vertices.mean(0) - (a + b) / 2
    tip = (a + b) / 2 + depth * inward / np.linalg.norm(inward)
    n = len(q.vertices)
    verts = np.vstack([q.vertices, a + 0.45 * (b - a), tip, a + 0.55 * (b - a)])
    edges = [x.copy() for x in q.edges[:k]] + [Edge(e.start, n), Edge(n, n + 1),
                                                Edge(n + 1, n + 2), Edge(n + 2, e.end)]
    edges += [x.copy() for x in q.edges[k + 1:]]
    shift = {i: i + (3 if i > k else 0) for i in range(len(q.edges))}
    panels = dict(p.panels)
    panels[panel] = Panel(panel, verts, edges, q.translation, q.rotation, q.label)
    st = [Stitch(EdgeRef(x.a.panel, shift[x.a.edge] if x.a.panel == panel else x.a.edge),
                 EdgeRef(x.b.panel, shift[x.b.edge] if x.b.panel == panel else x.b.edge))
          for x in p.stitches]
    st.append(Stitch(EdgeRef(panel, k + 1), EdgeRef(panel, k + 2)))
    return SewingPattern(p.name, panels, st)


def test_darts_are_bridged_and_said():
    """A dart (two consecutive edges of a panel sewn to each other) is no slot edge: the
    encoder sees the outline across its mouth, and the match says so."""
    from nsm_core.encoding import PCAEncoder

    plain = split_front_tee()
    darted = _with_dart(plain, "btorso")
    validate(darted)
    m0, m1 = match_slots(plain), match_slots(darted)
    assert m1.encodable and m1.registry_type == "tee_sleeveless", m1.parts
    assert m0.notes == [] and len(m1.notes) == 1 and m1.notes[0].startswith("darts: 1 bridged")
    assert len(m1.slot_pattern.stitches) == len(m0.slot_pattern.stitches)
    enc = PCAEncoder().fit([templates.sample("tee_sleeveless", np.random.default_rng(i))
                            for i in range(30)])
    got, want = enc.raw(m1.slot_pattern), enc.raw(m0.slot_pattern)
    np.testing.assert_allclose(got["shirt"], want["shirt"], atol=1e-6)


def test_numbered_skirt_panels_find_their_slots():
    sk = templates.default_pattern("skirt_4_panels")
    ren = {"front": "skirt_2", "right": "skirt_0", "back": "skirt_3", "left": "skirt_1"}
    p = SewingPattern("skirt", {ren[n]: Panel(ren[n], q.vertices, [e.copy() for e in q.edges],
                                              q.translation, q.rotation)
                                for n, q in sk.panels.items()},
                      [Stitch(EdgeRef(ren[s.a.panel], s.a.edge), EdgeRef(ren[s.b.panel], s.b.edge))
                       for s in sk.stitches])
    m = match_slots(p)
    assert m.encodable and m.registry_type == "skirt_4_panels", m.parts
    want = {ren[n]: d["slot"] for n, d in load_registry().types["skirt_4_panels"].items()}
    assert m.slots == want


def test_parts_without_a_slot_are_named():
    p = split_front_tee()
    cuff = Panel("left_cuff", np.array([[0, 0], [10, 0], [10, 4], [0, 4.0]]),
                 [Edge(0, 1), Edge(1, 2), Edge(2, 3), Edge(3, 0)], np.array([60.0, 130, 0]))
    p.panels["left_cuff"] = cuff
    m = match_slots(p)
    assert not m.encodable
    assert "cuffs: no slot" in m.parts
    assert m.reasons["left_cuff"] == "cuffs: no slot"
    err = m.error()
    assert "left_cuff" in err.panels and "cuffs: no slot" in str(err)


def test_registry_layouts_map_directly():
    for t in ("tee", "skirt_8_panels", "wb_pants_straight"):
        p = templates.default_pattern(t)
        m = match_slots(p)
        assert m.direct and m.slot_pattern is p
        assert m.slots == {n: a.slot for n, a in slots_of(p).items()}


def test_roles_from_placement_and_names():
    roles = panel_roles(templates.default_pattern("jumpsuit"))
    assert roles["Lfront"].role == "pants" and roles["Lfront"].lr == "left"
    assert roles["Lfront"].side == "front" and roles["Rback"].side == "back"
    assert roles["lfsleeve"].role == "sleeve" and roles["up_front"].role == "torso"


@pytest.fixture
def garmentcode():
    return require_reference("garmentcode")


@pytest.mark.parametrize("name, rtype", [("shirt_mean", "tee"), ("js_mean_all", "jumpsuit"),
                                         ("dress_pencil", "dress_sleeveless")])
def test_garmentcode_base_types_encode(garmentcode, name, rtype):
    p = load_pattern(garmentcode / f"{name}.json")
    m = match_slots(p)
    assert m.encodable and m.registry_type == rtype, m.parts
    assert set(m.slots) == set(p.panels)
    validate(m.slot_pattern)
    from nsm_core.encoding import PCAEncoder
    from nsm_core.pipeline import MODEL_DIR

    if (MODEL_DIR / "encoder.npz").exists():
        gamma = PCAEncoder.load(MODEL_DIR / "encoder.npz").encode(m.slot_pattern)
        assert np.isfinite(gamma).all()


def test_garmentcode_hooded_top_says_why(garmentcode):
    m = match_slots(load_pattern(garmentcode / "hoody_mean.json"))
    assert not m.encodable
    assert m.parts == ["no garment type combines the groups shirt, hood"]


def test_a_two_level_skirt_is_named_not_mistaken_for_four_panels():
    sk = templates.default_pattern("skirt_2_panels")
    panels = {}
    drop = 0.0
    for level in ("top", "low"):
        for n, q in sk.panels.items():
            height = float(np.ptp(q.vertices[:, 1]))
            name = f"skirt_{n}_{level}"
            panels[name] = Panel(name, q.vertices, [e.copy() for e in q.edges],
                                 q.translation + np.array([0.0, -drop, 0.0]), q.rotation)
        drop = height
    m = match_slots(SewingPattern("levels", panels, []))
    assert not m.encodable
    assert any("2 levels" in p for p in m.parts), m.parts


def test_garmentcode_part_names_are_hints():
    from nsm_core.slots import name_hint

    assert name_hint("left_cuff_skirt_f") == "cuff" and name_hint("Turtle_front") == "collar"
    assert name_hint("ins_skirt_front_0") == "insert" and name_hint("wb_back") == "waistband"
    assert name_hint("right_sleeve_b") == "sleeve" and name_hint("pant_f_l") == "pants"
    assert name_hint("skirt_back_1") == "skirt" and name_hint("Hood_right") == "hood"


# ---- the encoder input of our own and the Korosteleva patterns is what the model knows ----

FINGERPRINTS = Path(__file__).parent / "data" / "encoder_inputs.json"


def _fingerprint_cases() -> dict[str, SewingPattern]:
    """Every template default, and the Korosteleva reference files when present."""
    from ..plugins.reference import KOROSTELEVA

    cases = {f"template:{t}": templates.default_pattern(t) for t in templates.TEMPLATE_TYPES}
    if KOROSTELEVA.is_dir():
        for f in sorted(KOROSTELEVA.glob("*/*/*.json")) + sorted(KOROSTELEVA.glob("*/*.json")):
            if f.parent.name in ("panel_classes", "spec") or f.name.endswith("_sim_props.json"):
                continue
            cases[f"korosteleva:{f.relative_to(KOROSTELEVA)}"] = load_pattern(f, validate=False)
    return cases


def _fingerprint(pattern: SewingPattern) -> dict:
    """What the shipped encoder sees of a pattern taken through slot matching: γ, and per
    group the sum and sum of squares of its raw slot-edge samples (cm)."""
    from nsm_core.encoding import PCAEncoder
    from nsm_core.pipeline import MODEL_DIR

    m = match_slots(pattern)
    assert m.encodable, m.parts
    enc = PCAEncoder.load(MODEL_DIR / "encoder.npz")
    raw = enc.raw(m.slot_pattern)
    return {"direct": m.direct, "gamma": [float(f"{x:.7g}") for x in enc.encode_raw(raw)],
            "raw": {g: [float(f"{x.sum():.10g}"), float(f"{(x * x).sum():.10g}")]
                    for g, x in raw.items()}}


def write_fingerprints() -> None:
    """Record the current fingerprints (run when the encoder input is meant to change,
    i.e. with a retrained model: `python -m tests.core.test_slots`)."""
    data = {k: _fingerprint(p) for k, p in _fingerprint_cases().items()}
    FINGERPRINTS.parent.mkdir(exist_ok=True)
    lines = (f"{json.dumps(k)}: {json.dumps(v)}" for k, v in data.items())
    FINGERPRINTS.write_text("{\n" + ",\n".join(lines) + "\n}\n")


def test_own_and_korosteleva_encoder_input_is_unchanged():
    """Slot matching by structure must not change what the shipped model was trained on:
    our templates and the Korosteleva files map directly, with the recorded γ and samples."""
    from nsm_core.pipeline import MODEL_DIR

    if not (MODEL_DIR / "encoder.npz").exists():
        pytest.skip("no shipped encoder in assets/model")
    want = json.loads(FINGERPRINTS.read_text())
    cases = _fingerprint_cases()
    assert {k for k in want if k.startswith("template:")} == {k for k in cases
                                                              if k.startswith("template:")}
    if not any(k.startswith("korosteleva:") for k in cases):
        require_reference("korosteleva")
    assert set(cases) == set(want)
    for key, pattern in cases.items():
        got, ref = _fingerprint(pattern), want[key]
        assert got["direct"] and ref["direct"], key
        np.testing.assert_allclose(got["gamma"], ref["gamma"], rtol=1e-5, atol=1e-5,
                                   err_msg=key)
        assert set(got["raw"]) == set(ref["raw"]), key
        for g in ref["raw"]:
            np.testing.assert_allclose(got["raw"][g], ref["raw"][g], rtol=1e-8, err_msg=key)


if __name__ == "__main__":
    write_fingerprints()
