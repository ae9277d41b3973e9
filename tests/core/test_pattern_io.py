"""Reading and writing the specification formats; every reference file loads."""

from __future__ import annotations

import json

import numpy as np
import pytest

from nsm_core.errors import PatternFormatError
from nsm_core.pattern import (
    Edge,
    EdgeRef,
    Panel,
    SewingPattern,
    Stitch,
    load_pattern,
    pattern_from_dict,
    pattern_to_dict,
    save_pattern,
    validate,
)

from ..plugins.reference import reference_params
from .patterns import curvy_panel, two_squares


def _flat(control: tuple) -> list[float]:
    return [float(v) for c in control for v in (c if isinstance(c, tuple) else (c,))]


def assert_same_pattern(a: SewingPattern, b: SewingPattern, atol: float = 1e-6) -> None:
    """Same panels, order, vertices (cm), edges, placement and stitches."""
    assert list(a.panels) == list(b.panels)
    for name in a.panels:
        pa, pb = a.panels[name], b.panels[name]
        np.testing.assert_allclose(pa.vertices, pb.vertices, atol=atol)
        np.testing.assert_allclose(pa.translation, pb.translation, atol=atol)
        np.testing.assert_allclose(pa.rotation, pb.rotation, atol=atol)
        assert len(pa.edges) == len(pb.edges)
        for ea, eb in zip(pa.edges, pb.edges, strict=True):
            assert (ea.start, ea.end, ea.kind, ea.label) == (eb.start, eb.end, eb.kind, eb.label)
            np.testing.assert_allclose(_flat(ea.control), _flat(eb.control), atol=atol)
        assert pa.label == pb.label
    assert [(s.a, s.b, s.right_wrong) for s in a.stitches] == \
           [(s.a, s.b, s.right_wrong) for s in b.stitches]


@pytest.mark.parametrize("path", reference_params(), ids=lambda p: f"{p.parent.name}/{p.name}")
def test_reference_files_load_validate_and_round_trip(path, tmp_path):
    p = load_pattern(path)
    validate(p)
    out = tmp_path / "p.json"
    save_pattern(p, out)
    q = load_pattern(out)
    assert_same_pattern(p, q)
    assert json.loads(out.read_text())["properties"]["units_in_meter"] == 100


def test_units_300_are_converted_to_cm(reference_dir):
    raw = json.loads((reference_dir / "templates/basic_tee/tee.json").read_text())
    assert raw["properties"]["units_in_meter"] == 300
    p = load_pattern(reference_dir / "templates/basic_tee/tee.json")
    np.testing.assert_allclose(p.panels["back"].vertices,
                               np.array(raw["pattern"]["panels"]["back"]["vertices"]) / 3)
    np.testing.assert_allclose(p.panels["back"].translation,
                               np.array(raw["pattern"]["panels"]["back"]["translation"]) / 3)


def test_sample_specification_is_in_cm(reference_dir):
    p = load_pattern(reference_dir / "samples/tee_0ADQ2LDQJA/specification.json")
    assert p.name == "tee_0ADQ2LDQJA"
    h = np.ptp(p.panels["front"].vertices[:, 1])
    assert 40 < h < 120  # a tee front is tens of cm tall


def test_garmentcode_variant_round_trip(tmp_path):
    data = {
        "pattern": {
            "panels": {
                "p": {"vertices": [[0, 0], [30, 0], [30, 30], [0, 30]],
                      "edges": [{"endpoints": [0, 1], "curvature": {"type": "quadratic",
                                                                     "params": [[0.5, -0.2]]},
                                 "label": "hem"},
                                {"endpoints": [1, 2], "curvature": {"type": "cubic",
                                                                     "params": [[0.3, 0.1],
                                                                                [0.6, -0.1]]}},
                                {"endpoints": [2, 3], "curvature": {"type": "circle",
                                                                     "params": [25, False, True]}},
                                {"endpoints": [3, 0]}],
                      "translation": [0, 100, 10], "rotation": [0, 0, 0], "label": "front"},
                "q": {"vertices": [[0, 0], [30, 0], [30, 30], [0, 30]],
                      "edges": [{"endpoints": [0, 1]}, {"endpoints": [1, 2]},
                                {"endpoints": [2, 3]}, {"endpoints": [3, 0]}],
                      "translation": [0, 100, -10], "rotation": [0, 180, 0]},
            },
            "stitches": [[{"panel": "p", "edge": 3}, {"panel": "q", "edge": 1}, "right_wrong"]],
        },
        "properties": {"units_in_meter": 100, "curvature_coords": "relative"},
    }
    p = pattern_from_dict(data)
    assert [e.kind for e in p.panels["p"].edges] == ["quadratic", "cubic", "circle", "straight"]
    assert p.panels["p"].edges[0].label == "hem" and p.panels["p"].label == "front"
    assert p.stitches[0].right_wrong
    out = tmp_path / "gc.json"
    save_pattern(p, out)
    q = load_pattern(out)
    assert_same_pattern(p, q)
    assert json.loads(out.read_text())["pattern"]["stitches"][0][2] == "right_wrong"


def test_hand_built_patterns_round_trip(tmp_path):
    p = two_squares()
    p.panels["c"] = curvy_panel()
    p.panels["c"].name = "c"
    save_pattern(p, tmp_path / "x.json")
    assert_same_pattern(p, load_pattern(tmp_path / "x.json", validate=False))


def test_save_is_atomic_and_leaves_no_temp_files(tmp_path, monkeypatch):
    path = tmp_path / "keep.json"
    save_pattern(two_squares(), path)
    before = path.read_text()
    import nsm_core.fileio as io_mod

    def boom(*a, **k):
        raise RuntimeError("disk full")

    monkeypatch.setattr(io_mod.os, "replace", boom)
    bigger = two_squares()
    bigger.panels["c"] = curvy_panel()
    with pytest.raises(RuntimeError):
        save_pattern(bigger, path)
    assert path.read_text() == before
    assert [f.name for f in tmp_path.iterdir()] == ["keep.json"]


@pytest.mark.parametrize("text,fragment", [
    ("not json", "not valid JSON"),
    ("[1, 2]", "not a JSON object"),
    ('{"pattern": {}}', "panels"),
    ('{"pattern": {"panels": {"a": {"vertices": "x", "edges": []}}}}', "vertices"),
    ('{"pattern": {"panels": {"a": {"vertices": [[0, "y"]], "edges": []}}}}', "number"),
    ('{"pattern": {"panels": {"a": {"vertices": [[0, 0]], "edges": [{"endpoints": [0]}]}}}}',
     "endpoints"),
    (('{"pattern": {"panels": {"a": {"vertices": [[0, 0]], "edges": [{"endpoints": [0, 1], '
      '"curvature": {"type": "spline", "params": []}}]}}}}'), "unknown curvature"),
    ('{"pattern": {"panels": {}, "stitches": [[{"panel": 3}, {}]]}}', "stitch 0"),
    ('{"properties": {"units_in_meter": 0}, "pattern": {"panels": {}}}', "units_in_meter"),
])
def test_bad_files_raise_format_errors(tmp_path, text, fragment):
    f = tmp_path / "bad.json"
    f.write_text(text)
    with pytest.raises(PatternFormatError) as info:
        load_pattern(f)
    assert fragment in str(info.value)


def test_missing_file_is_a_format_error(tmp_path):
    with pytest.raises(PatternFormatError):
        load_pattern(tmp_path / "nope.json")


def test_writer_keeps_template_parameters(reference_dir, tmp_path):
    p = load_pattern(reference_dir / "templates/skirts/skirt_2_panels.json")
    assert p.parameters
    save_pattern(p, tmp_path / "s.json")
    assert load_pattern(tmp_path / "s.json").parameters == p.parameters


def test_pattern_to_dict_is_json_serialisable():
    p = two_squares()
    p.panels["e"] = Panel("e", np.array([[0, 0], [1, 0], [0, 1]]),
                          [Edge(0, 1), Edge(1, 2), Edge(2, 0)])
    p.stitches.append(Stitch(EdgeRef("e", 0), EdgeRef("e", 1)))
    back = pattern_from_dict(json.loads(json.dumps(pattern_to_dict(p))))
    assert list(back.panels) == list(p.panels)
    assert [(s.a, s.b) for s in back.stitches] == [(s.a, s.b) for s in p.stitches]
    np.testing.assert_allclose(back.panels["e"].vertices, p.panels["e"].vertices)
