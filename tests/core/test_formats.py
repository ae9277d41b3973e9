"""Reading each format as its tool means it: GarmentCode arcs, curvature dicts, labels and
`right_wrong`; Korosteleva early files without `units_in_meter`."""

from __future__ import annotations

import json

import numpy as np
import pytest

from nsm_core.errors import PatternFormatError
from nsm_core.pattern.geometry import abs_to_rel, place_points, sample_edge
from nsm_core.pattern.io import infer_units, load_notes, load_pattern, pattern_from_dict
from nsm_core.pattern.validate import find_problems

from ..plugins.reference import REFERENCE, require_reference

GARMENTCODE = sorted((REFERENCE / "garmentcode").glob("*.json"))
EARLY = REFERENCE / "korosteleva" / "early_format" / "tee_80361bf.json"


def _spec(panels: dict, stitches: list | None = None, units: float | None = 100) -> dict:
    props = {"curvature_coords": "relative"}
    if units is not None:
        props["units_in_meter"] = units
    return {"pattern": {"panels": panels, "stitches": stitches or []}, "properties": props}


def _square(curvature: dict | None = None, t=(0, 0, 0)) -> dict:
    e0 = {"endpoints": [0, 1], "label": "hem"}
    if curvature is not None:
        e0["curvature"] = curvature
    return {"vertices": [[0, 0], [20, 0], [20, 20], [0, 20]],
            "edges": [e0, {"endpoints": [1, 2]}, {"endpoints": [2, 3]}, {"endpoints": [3, 0]}],
            "translation": list(t), "rotation": [0, 0, 0], "label": "body"}


@pytest.mark.parametrize("right, bulge_down", [(True, True), (False, False)])
def test_garmentcode_circle_side_flag(right, bulge_down):
    # GarmentCode writes right = (mid-point's relative y < 0): on a left-to-right hem the
    # arc bulges below it (−y) exactly when `right` is set.
    arc = {"type": "circle", "params": [15.0, 0, int(right)]}
    p = pattern_from_dict(_spec({"a": _square(arc)}))
    a = p.panels["a"]
    mid = sample_edge(a, a.edges[0], 21)[10]
    assert (mid[1] < -1.0) == bulge_down and (mid[1] > 1.0) == (not bulge_down)
    assert abs_to_rel(a.vertices[0], a.vertices[1], mid)[0] == pytest.approx(0.5, abs=1e-6)


def test_curvature_dicts_labels_and_right_wrong_are_read():
    panels = {"a": _square({"type": "quadratic", "params": [[0.5, -0.25]]}),
              "b": _square({"type": "cubic", "params": [[0.3, 0.2], [0.7, 0.2]]}, t=(30, 0, 0))}
    st = [[{"panel": "a", "edge": 1}, {"panel": "b", "edge": 3}, "right_wrong"],
          [{"panel": "a", "edge": 2}, {"panel": "b", "edge": 2}]]
    p = pattern_from_dict(_spec(panels, st))
    qa, qb = p.panels["a"], p.panels["b"]
    assert qa.edges[0].kind == "quadratic" and qb.edges[0].kind == "cubic"
    assert sample_edge(qa, qa.edges[0], 3)[1][1] == pytest.approx(-2.5, abs=1e-3)  # half way to −5
    assert sample_edge(qb, qb.edges[0], 3)[1][1] > 0  # both cubic controls above the edge
    assert qa.edges[0].label == "hem" and qa.label == "body"
    assert [s.right_wrong for s in p.stitches] == [True, False]


@pytest.fixture
def shared():
    return require_reference("garmentcode")


def test_every_garmentcode_file_validates(shared):
    assert len(GARMENTCODE) == 4
    for f in GARMENTCODE:
        errors, _ = find_problems(load_pattern(f, validate=False))
        assert errors == [], f.name


def test_garmentcode_necklines_dip_into_the_torso(shared):
    # Every circle arc of the shared files is a neckline: its mid-point lies below the
    # chord on the body (towards the torso), as a neck cut does, never above the shoulders.
    seen = 0
    for f in GARMENTCODE:
        p = load_pattern(f)
        for name, panel in p.panels.items():
            for e in panel.edges:
                if e.kind != "circle":
                    continue
                pts = place_points(panel, sample_edge(panel, e, 21))
                chord_mid = (pts[0] + pts[-1]) / 2
                assert pts[10][1] < chord_mid[1], (f.name, name)
                seen += 1
    assert seen >= 4


def test_early_format_units_are_inferred_and_said(shared):
    p = load_pattern(EARLY)
    notes = load_notes(p)
    assert len(notes) == 1 and "units_in_meter" in notes[0] and "300" in notes[0]
    front = p.panels["front"]
    width = np.ptp(front.vertices[:, 0])
    assert 30 < width < 60  # a tee front in cm, not 130 "cm" of Maya units
    data = json.loads(EARLY.read_text())
    assert infer_units(data)[0] == 300.0


def test_unitless_file_that_fits_no_unit_is_refused_naming_the_field():
    huge = _square()
    huge["vertices"] = [[0, 0], [9e5, 0], [9e5, 9e5], [0, 9e5]]
    with pytest.raises(PatternFormatError, match="units_in_meter"):
        pattern_from_dict(_spec({"a": huge}, units=None))


def test_unitless_cm_file_reads_as_cm_with_a_note():
    p = pattern_from_dict(_spec({"a": _square(), "b": _square(t=(25, 0, 0))}, units=None))
    assert np.ptp(p.panels["a"].vertices[:, 0]) == pytest.approx(20.0)
    assert "cm" in load_notes(p)[0]


def test_source_notes_are_not_saved():
    from nsm_core.pattern.io import pattern_to_dict

    p = pattern_from_dict(_spec({"a": _square(), "b": _square(t=(25, 0, 0))}, units=None))
    d = pattern_to_dict(p)
    assert "nsm_source" not in d["properties"] and d["properties"]["units_in_meter"] == 100
