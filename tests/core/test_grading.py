"""Korosteleva's templates graded to our body at the waist: loose skirt waists taken in,
tight waistbands let out, lengths and proportions kept; the gpg sampler records it."""

from __future__ import annotations

import numpy as np
import pytest

from nsm_core.pattern.geometry import place_points
from nsm_core.pattern.model import Edge, Panel
from nsm_core.templates.grading import SKIRT_WAIST_EASE, body_girth_at, grade_to_body, waist_opening

from .test_drape import skirt_pattern
from .test_gpg import reference  # noqa: F401 - the fixture

# A body whose torso girth is 68 cm at the waist (y = 106), 90 at the hip, 86 at the chest.
LANDMARKS = {"hip": {"height": 86.0, "girth": 90.0},
             "waist": {"height": 106.0, "girth": 68.0, "front_z": 10.0, "back_z": -10.0},
             "chest": {"height": 125.0, "girth": 86.0}}


def _extent(p, name):
    v = place_points(p.panels[name], p.panels[name].vertices)
    return v.min(axis=0), v.max(axis=0)


def test_body_girth_is_interpolated_between_landmarks():
    assert body_girth_at(106.0, LANDMARKS) == pytest.approx(68.0)
    assert body_girth_at(96.0, LANDMARKS) == pytest.approx(79.0)
    assert body_girth_at(200.0, LANDMARKS) == pytest.approx(86.0)


def test_a_loose_skirt_waist_is_taken_in_keeping_length_and_flare():
    skirt = skirt_pattern(waist=20.0, hem=34.0)  # 4 half-widths: an 80 cm waist
    assert waist_opening(skirt)[0] == pytest.approx(80.0)
    graded, info = grade_to_body(skirt, "skirt_2_panels", LANDMARKS)
    want = 68.0 + SKIRT_WAIST_EASE[1]
    assert info["to_cm"] == pytest.approx(want) and info["scale"] == pytest.approx(want / 80.0,
                                                                                  abs=1e-4)
    assert waist_opening(graded)[0] == pytest.approx(want)
    lo0, hi0 = _extent(skirt, "front")
    lo1, hi1 = _extent(graded, "front")
    s = want / 80.0
    assert (hi1[0] - lo1[0]) == pytest.approx(s * (hi0[0] - lo0[0]))  # hem taken in alike
    assert lo1[1] == pytest.approx(lo0[1]) and hi1[1] == pytest.approx(hi0[1])  # same length
    # the panels move in towards the body axis (z = 0 here) with the scale
    assert graded.panels["front"].translation[2] == pytest.approx(15.0 * s)
    assert skirt.panels["front"].vertices[0, 0] == -34.0  # the input is left as it was


def test_a_fitting_skirt_and_a_top_are_left_alone():
    fits = skirt_pattern(waist=18.0)  # 72 cm: 4 cm of ease
    out, info = grade_to_body(fits, "skirt_2_panels", LANDMARKS)
    assert info == {} and np.array_equal(out.panels["front"].vertices,
                                         fits.panels["front"].vertices)
    assert grade_to_body(skirt_pattern(waist=22.0), "tee", LANDMARKS)[1] == {}


def test_a_tight_waistband_is_let_out_and_nothing_else_moves():
    p = skirt_pattern(waist=18.0, waist_y=100.0)
    band = Panel("wb_front", np.array([(-13.0, 0.0), (13.0, 0.0), (13.0, 4.0), (-13.0, 4.0)]),
                 [Edge(0, 1), Edge(1, 2), Edge(2, 3), Edge(3, 0)],
                 translation=np.array([0.0, 102.0, 12.0]))
    p.panels["wb_front"] = band
    back = band.copy()
    back.name, back.translation = "wb_back", np.array([0.0, 102.0, -12.0])
    back.rotation = np.array([0.0, 180.0, 0.0])
    p.panels["wb_back"] = back
    graded, info = grade_to_body(p, "skirt_waistband", LANDMARKS)
    assert info["panels"] == ["wb_front", "wb_back"] and info["from_cm"] == pytest.approx(52.0)
    assert waist_opening(graded, ["wb_front", "wb_back"])[0] == pytest.approx(
        body_girth_at(106.0, LANDMARKS) + 2.0)
    np.testing.assert_array_equal(graded.panels["front"].vertices, p.panels["front"].vertices)


def test_the_gpg_sampler_grades_the_8_panel_skirt_and_records_it(reference):  # noqa: F811
    from nsm_core.body import body_landmarks
    from nsm_core.templates.space import sample_design

    d = sample_design("gpg", "skirt_8_panels", np.random.default_rng(3),
                      gpg_root=reference / "templates")
    lm = body_landmarks()
    graded = d.source["graded"]
    assert graded["from_cm"] == pytest.approx(80.0, abs=0.5)
    # its waist sits at the body's waist: the loosest ease the skirts of our own space have
    assert graded["to_cm"] == pytest.approx(lm["waist"]["girth"] + SKIRT_WAIST_EASE[1], abs=0.1)
    # (the 8 panels stand tilted: the in-plane scale brings the opening close, not exact)
    assert waist_opening(d.pattern)[0] == pytest.approx(graded["to_cm"], abs=0.5)
