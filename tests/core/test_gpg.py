"""GPG template semantics: hand-made templates with known results, the reference templates'
round trip and constraints, the two real generator samples reproduced, seeded sampling."""

from __future__ import annotations

import json
import os
import warnings
from pathlib import Path

import numpy as np
import pytest

from nsm_core.errors import NoValidDesignError, TemplateError
from nsm_core.pattern import edge_length, pattern_to_dict, validate
from nsm_core.templates import gpg

REFERENCE = Path(__file__).resolve().parents[3] / "shared" / "reference" / "korosteleva"
TOL = 1e-6  # cm


@pytest.fixture(scope="module")
def reference() -> Path:
    """../shared/reference/korosteleva: a failure on CI when it is missing, a skip locally."""
    if not (REFERENCE / "templates").is_dir():
        msg = (f"GPG reference templates missing at {REFERENCE}: the round-trip, constraint "
               "and real-sample tests of nsm_core.templates.gpg did NOT run")
        if os.environ.get("CI") == "true":
            pytest.fail(msg)
        warnings.warn(msg, stacklevel=1)
        pytest.skip(msg)
    return REFERENCE


# ---------------------------------------------------------------- hand-made templates


def _square(name: str) -> dict:
    """A 10 cm square, CCW from (0, 0); edge 2 (top, right to left) bulges upwards."""
    return {"vertices": [[0, 0], [10, 0], [10, 10], [0, 10]],
            "edges": [{"endpoints": [0, 1]}, {"endpoints": [1, 2]},
                      {"endpoints": [2, 3], "curvature": [0.5, 0.2]}, {"endpoints": [3, 0]}],
            "translation": [0, 0, 0], "rotation": [0, 0, 0]}


def _spec(parameters: dict, order: list[str] | None = None, constraints: dict | None = None,
          units: float = 100) -> dict:
    """Two squares 'a' and 'b', a's right edge sewn to b's left edge, with `parameters`."""
    k = units / 100
    panels = {n: _square(n) for n in ("a", "b")}
    for p in panels.values():
        p["vertices"] = [[x * k, y * k] for x, y in p["vertices"]]
    panels["b"]["translation"] = [20 * k, 0, 0]
    d = {"pattern": {"panels": panels,
                     "stitches": [[{"panel": "a", "edge": 1}, {"panel": "b", "edge": 3}]]},
         "properties": {"curvature_coords": "relative", "units_in_meter": units},
         "parameters": parameters,
         "parameter_order": order if order is not None else list(parameters)}
    if constraints:
        d["constraints"] = constraints
        d["constraint_order"] = list(constraints)
    return d


def _length(edges: list, rng=(0.3, 3.0), panel: str = "a") -> dict:
    return {"value": 1, "range": list(rng), "type": "length",
            "influence": [{"panel": panel, "edge_list": edges}]}


def _additive(edges: list, rng=(-5.0, 5.0), panel: str = "a") -> dict:
    return {"value": 0, "range": list(rng), "type": "additive_length",
            "influence": [{"panel": panel, "edge_list": edges}]}


def _apply(parameters: dict, values: dict, **kw):
    return gpg.apply(gpg.template_from_dict(_spec(parameters, **kw), "square"), values)


SQUARE = np.array([[0, 0], [10, 0], [10, 10], [0, 10]], dtype=float)


@pytest.mark.parametrize("direction, moved", [
    ("end", {2: (10, 15)}),
    ("start", {1: (10, -5)}),
    ("both", {1: (10, -2.5), 2: (10, 12.5)}),
])
def test_length_scales_edge_from_its_fixed_point(direction, moved):
    p = _apply({"h": _length([{"id": 1, "direction": direction}])}, {"h": 1.5})
    want = SQUARE.copy()
    for i, xy in moved.items():
        want[i] = xy
    np.testing.assert_allclose(p.panels["a"].vertices, want, atol=TOL)
    assert edge_length(p.panels["a"], p.panels["a"].edges[1]) == pytest.approx(15.0)
    np.testing.assert_array_equal(p.panels["b"].vertices, SQUARE)  # not influenced


def test_meta_edge_scales_along_its_chord():
    """Edges 0+1 as one edge (0,0)→(10,10): both of their later vertices move on the diagonal."""
    p = _apply({"m": _length([{"id": [0, 1], "direction": "end"}])}, {"m": 1.5})
    np.testing.assert_allclose(p.panels["a"].vertices,
                               [[0, 0], [12.5, 2.5], [15, 15], [0, 10]], atol=TOL)


def test_along_scales_only_the_projection():
    """Edges 1+2 stretched ×2 along y from vertex 1: the top rises, x stays."""
    p = _apply({"m": _length([{"id": [1, 2], "direction": "end", "along": [0, -1]}])},
               {"m": 2.0})
    np.testing.assert_allclose(p.panels["a"].vertices,
                               [[0, 0], [10, 0], [10, 20], [0, 20]], atol=TOL)
    # An edge perpendicular to `along` has nothing to scale.
    q = _apply({"m": _length([{"id": 0, "direction": "both", "along": [0, 1]}])}, {"m": 2.0})
    np.testing.assert_allclose(q.panels["a"].vertices, SQUARE, atol=TOL)


@pytest.mark.parametrize("direction, moved, length", [
    ("end", {2: (10, 13)}, 13.0),
    ("start", {1: (10, -3)}, 13.0),
    ("both", {1: (10, -3), 2: (10, 13)}, 16.0),  # each end moves by the value
])
def test_additive_length_moves_vertices_by_the_value(direction, moved, length):
    p = _apply({"h": _additive([{"id": 1, "direction": direction}])}, {"h": 3.0})
    want = SQUARE.copy()
    for i, xy in moved.items():
        want[i] = xy
    np.testing.assert_allclose(p.panels["a"].vertices, want, atol=TOL)
    assert edge_length(p.panels["a"], p.panels["a"].edges[1]) == pytest.approx(length)


def test_additive_length_is_in_cm_whatever_the_file_units():
    """A 300-units file: vertices, ranges and additive values all come out in cm."""
    params = {"h": _additive([{"id": 1, "direction": "end"}], rng=(-15, 30))}
    t = gpg.template_from_dict(_spec(params, units=300), "square")
    assert t.ranges() == {"h": (-5.0, 10.0)}
    np.testing.assert_allclose(t.pattern.panels["a"].vertices, SQUARE, atol=TOL)
    np.testing.assert_allclose(t.pattern.panels["b"].translation, [20, 0, 0], atol=TOL)
    p = gpg.apply(t, {"h": 3.0})
    np.testing.assert_allclose(p.panels["a"].vertices[2], [10, 13], atol=TOL)
    assert p.parameters["h"]["range"] == [-5.0, 10.0]


def test_parameter_order_is_the_application_order():
    params = {"add": _additive([{"id": 1, "direction": "end"}]),
              "mul": _length([{"id": 1, "direction": "end"}])}
    vals = {"add": 3.0, "mul": 2.0}
    first_add = _apply(params, vals, order=["add", "mul"])
    first_mul = _apply(params, vals, order=["mul", "add"])
    assert first_add.panels["a"].vertices[2, 1] == pytest.approx((10 + 3) * 2)
    assert first_mul.panels["a"].vertices[2, 1] == pytest.approx(10 * 2 + 3)


def test_curve_scales_the_relative_control_point():
    curve = {"value": 1, "range": [-3, 3], "type": "curve",
             "influence": [{"panel": "a", "edge_list": [2]}]}
    p = _apply({"c": curve}, {"c": 2.0})
    assert p.panels["a"].edges[2].control == ((0.5, 0.4),)  # scalar: only the bulge
    np.testing.assert_array_equal(p.panels["a"].vertices, SQUARE)
    pair = {"value": [1, 1], "range": [[0, 2], [-3, 3]], "type": "curve",
            "influence": [{"panel": "a", "edge_list": [2]}]}
    q = _apply({"c": pair}, {"c": [2.0, -3.0]})
    (cx, cy), = q.panels["a"].edges[2].control
    assert (cx, cy) == pytest.approx((1.0, -0.6))


def test_curve_keeps_its_shape_when_the_edge_scales():
    """Relative control points ride along when an edge is lengthened."""
    p = _apply({"w": _length([{"id": 2, "direction": "both"}])}, {"w": 2.0})
    assert p.panels["a"].edges[2].control == ((0.5, 0.2),)
    np.testing.assert_allclose(p.panels["a"].vertices[[2, 3]], [[15, 10], [-5, 10]], atol=TOL)


def _equal_seams() -> dict:
    return {"seam": {"type": "length_equality", "influence": [
        {"panel": "a", "edge_list": [{"id": 1, "direction": "end", "value": 1}]},
        {"panel": "b", "edge_list": [{"id": 3, "direction": "start", "value": 1}]}]}}


def test_length_equality_restores_equal_stitched_lengths():
    params = {"h": _length([{"id": 1, "direction": "end"}])}
    spec = _spec(params, constraints=_equal_seams())
    t = gpg.template_from_dict(spec, "square")
    free = gpg.apply(t, {"h": 1.5}, constraints=False)
    a, b = free.panels["a"], free.panels["b"]
    assert (edge_length(a, a.edges[1]), edge_length(b, b.edges[3])) == pytest.approx((15, 10))
    p = gpg.apply(t, {"h": 1.5})
    a, b = p.panels["a"], p.panels["b"]
    # Both end at the mean, 12.5 cm, each scaled about its own fixed vertex.
    assert edge_length(a, a.edges[1]) == pytest.approx(12.5)
    assert edge_length(b, b.edges[3]) == pytest.approx(12.5)
    np.testing.assert_allclose(a.vertices[2], [10, 12.5], atol=TOL)
    np.testing.assert_allclose(b.vertices[3], [0, 12.5], atol=TOL)
    np.testing.assert_allclose(b.vertices[[0, 1, 2]], SQUARE[[0, 1, 2]], atol=TOL)
    assert validate(p) == []
    factors = [e["value"] for i in p.constraints["seam"]["influence"] for e in i["edge_list"]]
    assert factors == pytest.approx([12.5 / 15, 1.25])


def test_a_sample_file_restores_its_template():
    """A design saved with its values and constraint factors loads back as the template."""
    params = {"h": _length([{"id": 1, "direction": "end"}]),
              "add": _additive([{"id": [2, 3], "direction": "start"}]),
              "c": {"value": [1, 1], "range": [[0.5, 2], [-3, 3]], "type": "curve",
                    "influence": [{"panel": "a", "edge_list": [2]}]}}
    t = gpg.template_from_dict(_spec(params, constraints=_equal_seams()), "square")
    vals = {"h": 1.7, "add": -2.5, "c": [1.5, -2.0]}
    design = gpg.apply(t, vals)
    back = gpg.template_from_dict(json.loads(json.dumps(pattern_to_dict(design))), "design")
    assert back.source_values == vals
    for n, panel in t.pattern.panels.items():
        np.testing.assert_allclose(back.pattern.panels[n].vertices, panel.vertices, atol=TOL)
        (cx, cy), = back.pattern.panels[n].edges[2].control
        assert (cx, cy) == pytest.approx(panel.edges[2].control[0])
    again = gpg.apply(back, vals)
    for n, panel in design.panels.items():
        np.testing.assert_allclose(again.panels[n].vertices, panel.vertices, atol=TOL)


def test_defaults_and_ranges():
    params = {"h": _length([{"id": 1, "direction": "end"}], rng=(0.5, 2)),
              "c": {"value": [1, 1], "range": [[0, 2], [-3, 3]], "type": "curve",
                    "influence": [{"panel": "a", "edge_list": [2]}]},
              "add": _additive([{"id": 0, "direction": "both"}])}
    t = gpg.template_from_dict(_spec(params, order=["add", "h", "c"]), "square")
    assert t.defaults() == {"add": 0.0, "h": 1.0, "c": [1.0, 1.0]}
    assert list(t.defaults()) == t.parameter_order == ["add", "h", "c"]
    assert t.ranges() == {"add": (-5.0, 5.0), "h": (0.5, 2.0), "c": [(0.0, 2.0), (-3.0, 3.0)]}
    p = gpg.apply(t, t.defaults())
    np.testing.assert_array_equal(p.panels["a"].vertices, SQUARE)
    assert p.name == "square"


@pytest.mark.parametrize("values, match", [
    ({"nope": 1.0}, "unknown parameter"),
    ({"h": 9.0}, "outside"),
    ({"h": [1.0, 1.0]}, "takes 1"),
    ({"h": float("nan")}, "finite"),
    ({"h": "wide"}, "finite"),
])
def test_bad_values_raise_template_error(values, match):
    t = gpg.template_from_dict(_spec({"h": _length([{"id": 1, "direction": "end"}])}), "sq")
    with pytest.raises(TemplateError, match=match):
        gpg.apply(t, values)


@pytest.mark.parametrize("mutate, match", [
    (lambda d: d["parameters"]["h"].update(type="shear"), "type must be"),
    (lambda d: d["parameters"]["h"]["influence"][0].update(panel="zz"), "missing panel"),
    (lambda d: d["parameters"]["h"]["influence"][0]["edge_list"][0].update(id=7), "no edge 7"),
    (lambda d: d["parameters"]["h"]["influence"][0]["edge_list"][0].update(direction="up"),
     "direction"),
    (lambda d: d["parameters"]["h"].update(range=[2, 1]), "empty"),
    (lambda d: d.update(parameter_order=["h", "ghost"]), "undefined ghost"),
    (lambda d: d["parameters"].update(c={"value": 1, "range": [0, 2], "type": "curve",
                                         "influence": [{"panel": "a", "edge_list": [0]}]}),
     "not a quadratic"),
])
def test_malformed_templates_raise_template_error(mutate, match):
    d = _spec({"h": _length([{"id": 1, "direction": "end"}])})
    mutate(d)
    with pytest.raises(TemplateError, match=match):
        gpg.template_from_dict(d, "sq")


def test_normalize_panel_translation_recentres_panels():
    spec = _spec({"h": _length([{"id": 1, "direction": "end"}])})
    spec["properties"]["normalize_panel_translation"] = True
    t = gpg.template_from_dict(spec, "sq")
    a, b = t.pattern.panels["a"], t.pattern.panels["b"]
    np.testing.assert_allclose(a.vertices, SQUARE - 5, atol=TOL)
    np.testing.assert_allclose(a.translation, [5, 5, 0], atol=TOL)
    np.testing.assert_allclose(b.translation, [25, 5, 0], atol=TOL)
    p = gpg.apply(t, {"h": 2.0})  # the fixed vertex is still the edge's start
    np.testing.assert_allclose(p.panels["a"].vertices[2], [5, 15], atol=TOL)


def test_load_template_errors_are_typed(tmp_path):
    with pytest.raises(TemplateError, match="cannot read"):
        gpg.load_template(tmp_path / "missing.json")
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(TemplateError, match="not valid JSON"):
        gpg.load_template(bad)
    with pytest.raises(TemplateError, match="no template folder"):
        gpg.reference_templates(tmp_path / "nowhere")


def test_sample_rejects_invalid_designs_and_says_why():
    # Shortening the right edge by up to 20 cm always folds the square through itself.
    t = gpg.template_from_dict(_spec({"h": _additive([{"id": 1, "direction": "end"}],
                                                     rng=(-30, -21))}), "sq")
    with pytest.raises(NoValidDesignError, match="no valid design in 5 tries"):
        gpg.sample(t, np.random.default_rng(0), max_tries=5)


def test_sample_is_uniform_in_range_and_avoids_zero():
    t = gpg.template_from_dict(_spec({"h": _additive([{"id": 0, "direction": "both"}],
                                                     rng=(-0.01, 0.01))}), "sq")
    vals = [gpg.draw_values(t, np.random.default_rng(s))["h"] for s in range(50)]
    assert all(abs(v) == pytest.approx(gpg.MIN_ABS_VALUE) for v in vals)
    t = gpg.template_from_dict(_spec({"h": _length([{"id": 1, "direction": "end"}],
                                                   rng=(0.5, 2.0))}), "sq")
    vals = np.array([gpg.sample(t, np.random.default_rng(s))[1]["h"] for s in range(200)])
    assert vals.min() >= 0.5 and vals.max() <= 2.0
    assert vals.min() < 0.6 and vals.max() > 1.9  # spans the range


# ---------------------------------------------------------------- reference templates


def _templates(reference: Path) -> list[gpg.GPGTemplate]:
    files = gpg.reference_templates(reference / "templates")
    assert len(files) == 23
    return [gpg.load_template(f) for f in files]


@pytest.fixture(scope="module")
def templates(reference) -> list[gpg.GPGTemplate]:
    return _templates(reference)


def _vertex_gap(p, q) -> float:
    return max(float(np.abs(p.panels[n].vertices - q.panels[n].vertices).max())
               for n in p.panels)


def _constraints_hold(t: gpg.GPGTemplate, pattern) -> bool:
    for c in t.constraints.values():
        lengths = gpg.constrained_lengths(pattern, c)
        if max(lengths) - min(lengths) > 1e-9 * max(lengths):
            return False
    return True


def test_reference_defaults_reproduce_the_template(reference, templates):
    for t in templates:
        raw = json.loads(t.path.read_text())
        scale = 100 / raw["properties"]["units_in_meter"]
        free = gpg.apply(t, t.defaults(), constraints=False)
        for n, panel in free.panels.items():
            src = raw["pattern"]["panels"][n]
            np.testing.assert_allclose(panel.vertices, np.array(src["vertices"]) * scale,
                                       atol=TOL, rtol=0, err_msg=f"{t.name}/{n}")
            np.testing.assert_allclose(panel.translation, np.array(src["translation"]) * scale,
                                       atol=TOL, rtol=0)
            for e, se in zip(panel.edges, src["edges"], strict=True):
                if "curvature" in se:
                    assert e.control[0] == pytest.approx(tuple(se["curvature"]))
        p = gpg.apply(t, t.defaults())
        if _constraints_hold(t, t.pattern):
            assert _vertex_gap(p, t.pattern) < TOL, t.name
        else:
            # skirt_4_panels' side seams differ by 1.8 % in the file: the constraint evens
            # them at the defaults too, moving only the vertices of constrained edges.
            assert t.name == "skirt_4_panels"
            assert _constraints_hold(t, p)
            for n, panel in p.panels.items():
                moved = set(np.flatnonzero(
                    np.abs(panel.vertices - t.pattern.panels[n].vertices).max(1) > TOL))
                ends = {v for c in t.constraints.values() for ei in c.influence
                        if ei.panel == n for i in ei.ids
                        for v in (panel.edges[i].start, panel.edges[i].end)}
                assert moved <= ends, f"{t.name}/{n}: {moved - ends} moved"
        assert p.parameters.keys() == set(t.parameter_order)


def test_reference_constraints_hold_under_random_values(templates):
    constrained = [t for t in templates if t.constraints]
    assert {t.name for t in constrained} == {"skirt_4_panels", "skirt_2_panels_smaller_front"}
    rng = np.random.default_rng(7)
    for t in constrained:
        for _ in range(20):
            p = gpg.apply(t, gpg.draw_values(t, rng))
            assert _constraints_hold(t, p), t.name
            for s in p.stitches:
                sides = {(ei.panel, ei.ids) for c in t.constraints.values()
                         for ei in c.influence}
                if {(s.a.panel, (s.a.edge,)), (s.b.panel, (s.b.edge,))} <= sides:
                    pa, pb = p.panels[s.a.panel], p.panels[s.b.panel]
                    la = edge_length(pa, pa.edges[s.a.edge])
                    lb = edge_length(pb, pb.edges[s.b.edge])
                    assert la == pytest.approx(lb, rel=1e-9), (t.name, s)


def test_real_generator_samples_are_reproduced(reference):
    """tee.json with a dataset sample's own values gives that sample's panels exactly.

    The generator also normalised edge loops when it drew them, mirroring some panels in
    x (their curvature y flips with them); vertex ids are kept, so we compare per panel
    with the mirror where it applies.
    """
    tee = gpg.load_template(reference / "templates" / "basic_tee" / "tee.json")
    for spec in sorted(reference.glob("samples/*/specification.json")):
        sample_t = gpg.load_template(spec)
        real = json.loads(spec.read_text())["pattern"]["panels"]
        ours = gpg.apply(tee, sample_t.source_values)
        restored = sample_t.pattern
        for n, panel in ours.panels.items():
            want = np.array(real[n]["vertices"])
            flip = not np.allclose(panel.vertices, want, atol=TOL)
            sign = np.array([-1.0, 1.0]) if flip else np.ones(2)
            np.testing.assert_allclose(panel.vertices * sign, want, atol=TOL, rtol=0,
                                       err_msg=f"{spec.parent.name}/{n}")
            # Loading the sample undoes its values: the template again (same mirror).
            np.testing.assert_allclose(restored.panels[n].vertices,
                                       tee.pattern.panels[n].vertices * sign, atol=TOL)
            real_curved = {tuple(e["endpoints"]): e["curvature"] for e in real[n]["edges"]
                           if "curvature" in e}
            for e in panel.edges:
                if e.kind == "quadratic":
                    (cx, cy), = e.control
                    assert real_curved[(e.start, e.end)] == pytest.approx(
                        [cx, -cy if flip else cy], abs=1e-9)


def test_sampling_is_deterministic_per_seed(templates):
    for t in templates:
        p1, v1 = gpg.sample(t, np.random.default_rng(3))
        p2, v2 = gpg.sample(t, np.random.default_rng(3))
        p3, v3 = gpg.sample(t, np.random.default_rng(4))
        assert v1 == v2 and v1 != v3, t.name
        assert _vertex_gap(p1, p2) == 0.0 and p1.name == p2.name != p3.name


def test_every_reference_template_samples_valid_patterns(templates):
    rng = np.random.default_rng(11)
    for t in templates:
        ranges = t.ranges()
        for _ in range(3):
            p, values = gpg.sample(t, rng)
            validate(p)  # raises on any error
            for k, v in values.items():
                for x, (lo, hi) in zip(np.atleast_1d(v), np.reshape(ranges[k], (-1, 2)),
                                       strict=True):
                    assert lo <= x <= hi or abs(x) == gpg.MIN_ABS_VALUE, (t.name, k, x)
            assert p.parameters[next(iter(values))]["value"] == values[next(iter(values))]
            # cm: garment panels are tens of cm, not the 300-units file's hundreds
            size = max(np.ptp(q.vertices, axis=0).max() for q in p.panels.values())
            assert 10 < size < 400, (t.name, size)


def test_template_error_is_shared_with_our_templates():
    from nsm_core import templates as T

    assert T.TemplateError is TemplateError
    assert issubclass(NoValidDesignError, TemplateError)
