"""Parametric garment templates: structure vs the reference, validity, placement, variety."""

from __future__ import annotations

import json

import numpy as np
import pytest

from nsm_core import templates as T
from nsm_core.panels import match_type
from nsm_core.pattern import load_pattern, pattern_to_dict, save_pattern, validate
from nsm_core.pattern.geometry import (
    edge_length,
    panel_outline,
    place_points,
    rotation_matrix,
    signed_area,
)
from nsm_core.templates import body_frame as B
from nsm_core.templates.garments import GARMENT_TYPES

N_SAMPLES_FAST = 95  # sampled patterns in the default run (5 per type)
N_SAMPLES_FULL = 1000  # sampled patterns in the slow run
STITCH_MAX_GAP_CM = 45.0  # 3D distance allowed between stitched edges' midpoints
SEAM_LENGTH_RTOL = 0.01  # our seams match far tighter than validate's 10 %
MIN_BODY_GAP_CM = 1.5  # laid-flat panels keep at least this far off the body


def _reference_path(reference_dir, garment_type):
    hits = list(reference_dir.glob(f"templates/*/{garment_type}.json"))
    assert len(hits) == 1, f"no single reference template for {garment_type}"
    return hits[0]


def _stitch_set(pattern):
    return {frozenset([(s.a.panel, s.a.edge), (s.b.panel, s.b.edge)]) for s in pattern.stitches}


def _samples(n, seed=0):
    rng = np.random.default_rng(seed)
    return [T.sample(T.TEMPLATE_TYPES[k % len(T.TEMPLATE_TYPES)], rng) for k in range(n)]


def _edge_ends_3d(pattern, ref):
    panel = pattern.panels[ref.panel]
    e = panel.edges[ref.edge]
    return place_points(panel, panel.vertices[[e.start, e.end]])


def _check_pattern(p):
    """Everything a sampled or default pattern must satisfy."""
    assert validate(p) == [], f"{p.name}: {[str(w) for w in validate(p)]}"
    assert T.rejection_reason(p) is None
    for s in p.stitches:
        a, b = _edge_ends_3d(p, s.a), _edge_ends_3d(p, s.b)
        gap = np.linalg.norm(a.mean(0) - b.mean(0))
        assert gap < STITCH_MAX_GAP_CM, f"{p.name}: {s} midpoints {gap:.1f} cm apart"
        da, db = a[1] - a[0], b[1] - b[0]
        # As in the reference: both loops run CCW seen from outside, so sewn edges are
        # traversed in opposite directions.
        assert da @ db < 0, f"{p.name}: {s} edges run the same way"
        la = edge_length(p.panels[s.a.panel], p.panels[s.a.panel].edges[s.a.edge])
        lb = edge_length(p.panels[s.b.panel], p.panels[s.b.panel].edges[s.b.edge])
        assert abs(la - lb) <= SEAM_LENGTH_RTOL * max(la, lb), f"{p.name}: {s} {la} vs {lb}"


# ---- the type lists ----------------------------------------------------------------


def test_type_lists():
    assert len(T.BASE_TYPES) == 12 and len(T.UNSEEN_TYPES) == 7
    assert T.TEMPLATE_TYPES == T.BASE_TYPES + T.UNSEEN_TYPES
    assert len(set(T.TEMPLATE_TYPES)) == 19


# ---- structure vs the reference templates --------------------------------------------


@pytest.mark.parametrize("garment_type", T.TEMPLATE_TYPES)
def test_structure_matches_reference(reference_dir, garment_type):
    ref = load_pattern(_reference_path(reference_dir, garment_type), validate=False)
    ours_all = [T.default_pattern(garment_type)] + [
        T.sample(garment_type, np.random.default_rng(s)) for s in range(3)]
    for ours in ours_all:
        assert list(ours.panels) == list(ref.panels)
        for name, rp in ref.panels.items():
            op = ours.panels[name]
            assert len(op.vertices) == len(rp.vertices), name
            ends = [(e.start, e.end) for e in op.edges]
            assert ends == [(e.start, e.end) for e in rp.edges], name
            for i, (oe, re) in enumerate(zip(op.edges, rp.edges, strict=True)):
                if re.kind != "straight":
                    assert oe.kind != "straight", f"{name} edge {i} is curved in the reference"
        assert _stitch_set(ours) == _stitch_set(ref)


@pytest.mark.parametrize("garment_type", T.TEMPLATE_TYPES)
def test_slot_registry_recognises_type(garment_type):
    assert match_type(T.default_pattern(garment_type)) == garment_type


# ---- validity ----------------------------------------------------------------------


@pytest.mark.parametrize("garment_type", T.TEMPLATE_TYPES)
def test_defaults_valid(garment_type):
    p = T.default_pattern(garment_type)
    assert p.garment_type == garment_type and p.name == f"{garment_type}_default"
    _check_pattern(p)


def test_sampled_patterns_valid():
    for p in _samples(N_SAMPLES_FAST):
        _check_pattern(p)


@pytest.mark.slow
def test_sampled_patterns_valid_full():
    for p in _samples(N_SAMPLES_FULL):
        _check_pattern(p)


def test_first_draws_mostly_valid():
    """The ranges themselves make valid garments: rejection is a safety net, not the sampler."""
    rng = np.random.default_rng(1)
    bad = 0
    n = 0
    for t in T.TEMPLATE_TYPES:
        space = T.param_space(t)
        for _ in range(8):
            values = {k: rng.uniform(lo, hi) for k, (lo, hi, _) in space.items()}
            bad += T.rejection_reason(T.build(t, values)) is not None
            n += 1
    assert bad <= 0.05 * n


@pytest.mark.parametrize("space_name", ["v1", "own"])
def test_extreme_corners_valid(space_name):
    """All-low and all-high parameter corners still build valid garments."""
    for t in T.TEMPLATE_TYPES:
        space = T.param_space(t, space_name)
        for pick in (0, 1):
            p = T.build(t, {k: v[pick] for k, v in space.items()})
            assert T.rejection_reason(p) is None, (t, pick, T.rejection_reason(p))


def test_loops_ccw_seen_from_outside():
    """Each panel's loop is CCW seen from outside: its outward side faces away from the body."""
    for p in [T.default_pattern(t) for t in T.TEMPLATE_TYPES] + _samples(19, seed=3):
        for panel in p.panels.values():
            area = signed_area(panel_outline(panel, 8))
            outward = np.sign(area) * rotation_matrix(panel.rotation)[:, 2]
            c = place_points(panel, panel_outline(panel, 8)).mean(0)
            if "sleeve" in panel.name:
                axis = np.array([c[0], B.ARM_Y, B.ARM_Z])
            else:
                axis = np.array([0.0, c[1], 0.0])
            assert (c - axis) @ outward > 0, f"{p.name}/{panel.name} faces the body"


def test_placement_around_body():
    for t in T.TEMPLATE_TYPES:
        p = T.default_pattern(t)
        for panel in p.panels.values():
            pts = place_points(panel, panel_outline(panel, 8))
            assert pts[:, 1].min() > 0 and pts[:, 1].max() < B.HEIGHT + 15, (t, panel.name)
            assert np.abs(pts[:, 0]).max() < B.WRIST_X + 20, (t, panel.name)
            name = panel.name.lower()
            if "front" in name and "wb" not in name:
                assert pts[:, 2].min() > 0, (t, panel.name)
            if "back" in name and "wb" not in name:
                assert pts[:, 2].max() < 0, (t, panel.name)


@pytest.mark.parametrize("garment_type", ["pants_straight_sides", "jumpsuit"])
def test_wide_legs_are_laid_apart(garment_type, monkeypatch):
    """Legs that widen below the crotch reach past the centre line; laid as narrow legs are,
    the two legs' panels start crossing (the drape never untangles them): they are laid
    further apart (by at most LEG_SPREAD_CM, so the centre seams stay closable and the
    seam-gap rule of `_check_pattern` holds), and legs that do not widen stay put."""
    from nsm_core.drape.boxmesh import build_box_mesh
    from nsm_core.drape.selfcheck import self_intersections
    from nsm_core.templates import components

    legs = ("Lfront", "Rfront", "Lback", "Rback")

    def crossings(p) -> int:
        box = build_box_mesh(p, edge_length=4.0)
        on = np.isin(box.face_panel, [box.panel_names.index(n) for n in legs])
        return self_intersections(box.vertices, box.faces[on])

    def gap(p) -> float:
        return p.panels["Lfront"].translation[0] - p.panels["Rfront"].translation[0]

    wide = {"leg_width": 33.0, "front_crotch": 4.0, "back_crotch": 8.0}  # hem > crotch
    narrow = {"leg_width": T.param_space(garment_type, "own")["leg_width"][0]}
    laid = {k: T.build(garment_type, v) for k, v in (("wide", wide), ("narrow", narrow))}
    monkeypatch.setattr(components, "LEG_SPREAD_CM", 0.0)  # as they were laid before
    before = {k: T.build(garment_type, v) for k, v in (("wide", wide), ("narrow", narrow))}
    assert crossings(before["wide"]) > 20
    assert crossings(laid["wide"]) <= crossings(before["wide"]) / 20  # jumpsuits: 119 -> 2
    assert gap(laid["wide"]) > gap(before["wide"]) + 10.0
    _check_pattern(laid["wide"])
    assert gap(laid["narrow"]) == gap(before["narrow"])


def _panel_cloud(panel):
    """Outline and interior grid points of a panel, placed in 3D (N, 3) cm."""
    from matplotlib.path import Path as MPath

    o = panel_outline(panel, 12)
    lo, hi = o.min(0), o.max(0)
    g = np.stack(np.meshgrid(np.linspace(lo[0], hi[0], 24), np.linspace(lo[1], hi[1], 24)),
                 -1).reshape(-1, 2)
    return place_points(panel, np.vstack([o, g[MPath(o).contains_points(g)]]))


def test_panels_clear_of_the_body():
    """Laid flat, no panel touches the T-pose body (draping starts from a clean state)."""
    from nsm_core.body import body_signed_distance
    from nsm_core.errors import ModelFileError

    try:
        body_signed_distance(np.zeros((1, 3)))
    except ModelFileError:
        pytest.skip("no body asset")
    pats = [T.default_pattern(t) for t in T.TEMPLATE_TYPES] + _samples(38, seed=11)
    for p in pats:
        for panel in p.panels.values():
            d = body_signed_distance(_panel_cloud(panel))
            assert d.min() > MIN_BODY_GAP_CM, f"{p.name}/{panel.name}: {d.min():.2f} cm"


def test_body_frame_matches_body_asset():
    """The constants follow the committed body; a rebuilt body must update them."""
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "assets" / "body" / "body.json"
    if not path.is_file():
        pytest.skip("no body asset")
    body = json.loads(path.read_text())
    pairs = [(B.HEIGHT, body["height"]), (B.NECK_Y, body["neck_height"]),
             (B.ARMPIT_Y, body["armpit_height"]), (B.CROTCH_Y, body["crotch_height"]),
             (B.WAIST_Y, body["waist"]["height"]), (B.HIP_Y, body["hip"]["height"]),
             (B.CHEST_FRONT_Z, body["chest"]["front_z"]), (B.CHEST_BACK_Z, body["chest"]["back_z"]),
             (B.HIP_FRONT_Z, body["hip"]["front_z"]), (B.HIP_BACK_Z, body["hip"]["back_z"]),
             (B.WAIST_FRONT_Z, body["waist"]["front_z"]), (B.WAIST_BACK_Z, body["waist"]["back_z"]),
             (B.HIP_HALF_WIDTH, body["hip"]["width"] / 2), (B.WRIST_X, body["wrist_x"]),
             (B.ARM_Y, body["joints"]["wrist_l"][1]),
             (B.SHOULDER_X, body["joints"]["shoulder_l"][0])]
    for ours, theirs in pairs:
        assert abs(ours - theirs) < 1.0, (ours, theirs)


# ---- parameters, determinism -------------------------------------------------------


def test_param_spaces_well_formed():
    for t in T.TEMPLATE_TYPES:
        space = T.param_space(t)
        assert space
        for name, (lo, hi, default) in space.items():
            assert lo < hi and lo <= default <= hi, (t, name)
            assert T.param_doc(name), name


def test_param_ranges_honoured_and_recorded():
    for p in _samples(38, seed=5):
        space = T.param_space(p.garment_type)
        valid = GARMENT_TYPES[p.garment_type].valid
        assert set(p.parameters) == set(space) and p.parameter_order == list(space)
        for name, rec in p.parameters.items():
            lo, hi, _ = space[name]
            # The pattern records every value the type accepts (v1 ∪ v2); v1 draws stay in v1's.
            assert rec["range"] == list(valid[name])
            assert lo <= rec["value"] <= hi


def test_build_fills_defaults_and_checks_input():
    space = T.param_space("tee")
    p = T.build("tee", {"sleeve_length": 50.0})
    assert p.parameters["sleeve_length"]["value"] == 50.0
    assert p.parameters["length"]["value"] == space["length"][2]
    with pytest.raises(T.TemplateError):
        T.build("tee", {"no_such_param": 1.0})
    wide = T.param_space("tee", "own")
    assert T.build("tee", {"sleeve_length": wide["sleeve_length"][1]})  # v2 reaches further
    with pytest.raises(T.TemplateError):
        T.build("tee", {"sleeve_length": wide["sleeve_length"][1] + 10})
    with pytest.raises(T.TemplateError):
        T.build("kimono")
    with pytest.raises(T.TemplateError):
        T.param_space("kimono")


def test_sampling_deterministic():
    for t in ("tee", "jumpsuit", "skirt_8_panels"):
        a = T.sample(t, np.random.default_rng(42))
        b = T.sample(t, np.random.default_rng(42))
        assert json.dumps(pattern_to_dict(a)) == json.dumps(pattern_to_dict(b))
    rng = np.random.default_rng(7)
    assert T.sample("tee", rng).name != T.sample("tee", rng).name


def test_save_load_round_trip(tmp_path):
    p = T.sample("jacket_hood", np.random.default_rng(3))
    path = tmp_path / "g.json"
    save_pattern(p, path)
    q = load_pattern(path)
    assert q.garment_type == "jacket_hood"
    assert q.parameters == json.loads(json.dumps(p.parameters))
    assert _stitch_set(q) == _stitch_set(p)
    for name, panel in p.panels.items():
        assert np.allclose(q.panels[name].vertices, panel.vertices)


# ---- visible variety ---------------------------------------------------------------


def _height(panel):
    o = panel_outline(panel, 16)
    return float(np.ptp(o[:, 1]))


def test_designs_differ_visibly():
    rng = np.random.default_rng(0)
    skirts = [T.sample("skirt_2_panels", rng) for _ in range(20)]
    lengths = [_height(s.panels["front"]) for s in skirts]
    assert max(lengths) - min(lengths) > 30  # mini to maxi

    tees = [T.sample("tee", rng) for _ in range(20)]
    sl = []
    for p in tees:
        panel = p.panels["rfsleeve"]
        sl.append(edge_length(panel, panel.edges[3]))  # the top seam
    assert min(sl) < 15 and max(sl) > 40  # short to long sleeves

    pants = [T.sample("pants_straight_sides", rng) for _ in range(20)]
    hems = [edge_length(p.panels["Rfront"], p.panels["Rfront"].edges[2]) for p in pants]
    inseams = [edge_length(p.panels["Rfront"], p.panels["Rfront"].edges[3]) for p in pants]
    assert max(hems) - min(hems) > 10  # slim to wide legs
    assert max(inseams) - min(inseams) > 30  # shorts to full length

    flares = []
    for p in [T.sample("skirt_8_panels", rng) for _ in range(20)]:
        panel = p.panels["front"]
        flares.append(float(np.ptp(panel_outline(panel, 16)[:, 0])))
    assert max(flares) / min(flares) > 1.4


# ---- contact sheet -----------------------------------------------------------------


def test_contact_sheet_draws(tmp_path):
    from nsm_core.templates.contact_sheet import draw_contact_sheet

    out = draw_contact_sheet(tmp_path / "sheet.png", types=("tee", "skirt_4_panels"),
                             per_type=1, dpi=30)
    assert out.exists() and out.stat().st_size > 1000
