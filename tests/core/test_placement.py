"""Placement normalisation: files placed for another body land on ours."""

from __future__ import annotations

import json

import numpy as np
import pytest

from nsm_core import templates
from nsm_core.body import body_landmarks
from nsm_core.pattern.cli import pattern_info
from nsm_core.pattern.geometry import euler_from_matrix, place_points, rotation_matrix
from nsm_core.pattern.io import load_pattern
from nsm_core.pattern.placement import normalise_placement
from nsm_core.slots.roles import placed_vertices

from ..plugins.reference import require_reference


def _top(pattern, names) -> float:
    placed = placed_vertices(pattern)
    return max(float(placed[n][:, 1].max()) for n in names)


def _shifted(pattern, shift):
    p = pattern.copy()
    for q in p.panels.values():
        q.translation = q.translation + np.asarray(shift, dtype=float)
    return p


def test_our_templates_need_no_correction():
    for t in ("tee", "skirt_2_panels", "wb_pants_straight", "jumpsuit"):
        p = templates.default_pattern(t)
        out, c = normalise_placement(p)
        assert not c.moved, (t, c)
        for n in p.panels:
            np.testing.assert_array_equal(out.panels[n].translation, p.panels[n].translation)


def test_a_shifted_skirt_comes_back_to_the_waist():
    p = templates.default_pattern("skirt_2_panels")
    lm = body_landmarks()
    out, c = normalise_placement(_shifted(p, (7.0, -116.0, 3.0)))
    assert c.anchor == "waist" and c.anchor_to_cm == pytest.approx(lm["waist"]["height"])
    assert _top(out, out.panels) == pytest.approx(lm["waist"]["height"], abs=1e-6)
    assert c.translation[0] == pytest.approx(-7.0, abs=1.1)
    assert c.notes and "waistline" in c.notes[0]


def test_a_top_goes_to_the_side_neck_point_and_z_up_files_are_turned():
    p = templates.default_pattern("tee")
    turn = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])  # y up → z up
    zup = p.copy()
    for q in zup.panels.values():
        q.rotation = euler_from_matrix(turn @ rotation_matrix(q.rotation))
        q.translation = turn @ q.translation + np.array([0.0, 0.0, -90.0])
    out, c = normalise_placement(zup)
    assert c.up_axis == "z" and c.anchor == "side_neck"
    a, b = placed_vertices(out), placed_vertices(p)
    for n in p.panels:
        np.testing.assert_allclose(a[n], b[n], atol=1.1)  # within the tolerance left alone


def test_placement_is_deterministic_and_does_not_touch_its_input():
    p = _shifted(templates.default_pattern("pants_straight_sides"), (0, -100.0, 0))
    before = {n: q.translation.copy() for n, q in p.panels.items()}
    a, ca = normalise_placement(p)
    b, cb = normalise_placement(p)
    assert ca == cb
    for n in p.panels:
        np.testing.assert_array_equal(a.panels[n].translation, b.panels[n].translation)
        np.testing.assert_array_equal(p.panels[n].translation, before[n])
    json.dumps(ca.to_json())


@pytest.fixture
def korosteleva():
    return require_reference("korosteleva")


@pytest.mark.parametrize("name", ["skirts/skirt_8_panels", "skirts/skirt_4_panels",
                                  "pants/pants_flare", "basic_tee/jacket_hood"])
def test_template_frame_files_land_on_the_body(korosteleva, name):
    # These sit around an SMPL pelvis at the origin (a skirt's waist near y = −1 cm).
    p = load_pattern(korosteleva / "templates" / f"{name}.json")
    out, c = normalise_placement(p)
    lm = body_landmarks()
    assert c.moved and c.translation[1] > 50
    pts = np.concatenate(list(placed_vertices(out).values()))
    assert pts[:, 1].max() < lm["height"] + 40 and pts[:, 1].min() > -1.0
    assert abs((pts[:, 0].min() + pts[:, 0].max()) / 2) < 2.0


def test_info_json_reports_slots_reasons_and_placement(korosteleva):
    p = load_pattern(korosteleva / "templates" / "skirts" / "skirt_8_panels.json")
    info = pattern_info(p)
    assert info["placement"]["anchor"] == "waist" and info["placement"]["moved"]
    assert all(q["slot"] and q["slot_reason"] is None for q in info["panels"])
    early = pattern_info(load_pattern(korosteleva / "early_format" / "tee_80361bf.json"))
    assert early["placement"]["units_inferred"] and early["placement"]["units_in_meter"] == 300
    assert any("units_in_meter" in w for w in early["warnings"])


def test_a_poses_sleeves_are_turned_onto_the_t_pose_arms():
    # Our tee with both sleeves swung 45° down about their armholes (an A-pose cut, as
    # GarmentCode's are) comes back with its sleeves along the arms.
    from nsm_core.pattern.geometry import sample_edge
    from nsm_core.slots.roles import panel_roles

    p = templates.default_pattern("tee")
    roles = panel_roles(p)
    down = p.copy()
    for side, sign in (("left", -1.0), ("right", 1.0)):
        arm = [n for n, r in roles.items() if r.role == "sleeve" and r.lr == side]
        hole = [place_points(p.panels[a.panel],
                             sample_edge(p.panels[a.panel], p.panels[a.panel].edges[a.edge], 9))
                for s in p.stitches for a, b in ((s.a, s.b), (s.b, s.a))
                if a.panel in arm and roles[b.panel].role == "torso"]
        pivot = np.concatenate(hole).mean(0)
        a = np.radians(45.0 * sign)
        rz = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1.0]])
        for n in arm:
            q = down.panels[n]
            q.rotation = euler_from_matrix(rz @ rotation_matrix(q.rotation))
            q.translation = pivot + rz @ (q.translation - pivot)
    out, c = normalise_placement(down)
    # Our sleeves sit 1.5° off horizontal about their armhole centre: that stays.
    assert dict(c.sleeve_turn_deg) == pytest.approx({"left": 45.0, "right": -45.0}, abs=2.5)
    a, b = placed_vertices(out), placed_vertices(p)
    for n in p.panels:
        np.testing.assert_allclose(a[n], b[n], atol=1.5)
