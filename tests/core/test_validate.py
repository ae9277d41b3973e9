"""Each validation error is typed and names its panel and edge."""

from __future__ import annotations

import numpy as np
import pytest

from nsm_core.errors import EmptyPatternError, GeometryError, LoopError, PatternError, StitchError
from nsm_core.pattern import Edge, EdgeRef, SewingPattern, Stitch, find_problems, validate

from .patterns import two_squares


def test_valid_pattern_passes():
    assert validate(two_squares()) == []


def test_empty_pattern():
    with pytest.raises(EmptyPatternError):
        validate(SewingPattern("empty"))


def test_open_loop_names_panel_and_edge():
    p = two_squares()
    p.panels["a"].edges[2] = Edge(2, 0)
    with pytest.raises(LoopError) as info:
        validate(p)
    assert info.value.panel == "a" and info.value.edge in (1, 2)
    assert "closed loop" in str(info.value)


def test_vertex_index_out_of_range():
    p = two_squares()
    p.panels["b"].edges[1] = Edge(1, 7)
    with pytest.raises(LoopError) as info:
        validate(p)
    assert info.value.panel == "b" and info.value.edge == 1 and "out of range" in str(info.value)


def test_stitch_to_missing_panel_and_edge():
    p = two_squares()
    p.stitches.append(Stitch(EdgeRef("zz", 0), EdgeRef("a", 0)))
    with pytest.raises(StitchError) as info:
        validate(p)
    assert info.value.panel == "zz"
    p = two_squares()
    p.stitches.append(Stitch(EdgeRef("a", 9), EdgeRef("b", 0)))
    with pytest.raises(StitchError) as info:
        validate(p)
    assert (info.value.panel, info.value.edge) == ("a", 9)


def test_edge_stitched_twice():
    p = two_squares()
    p.stitches.append(Stitch(EdgeRef("a", 1), EdgeRef("b", 0)))
    with pytest.raises(StitchError) as info:
        validate(p)
    assert (info.value.panel, info.value.edge) == ("a", 1) and "twice" in str(info.value)


def test_self_intersecting_outline():
    p = two_squares()
    v = p.panels["a"].vertices
    v[[1, 2]] = v[[2, 1]]  # a bow-tie
    with pytest.raises(GeometryError) as info:
        validate(p)
    assert info.value.panel == "a" and "self-intersecting" in str(info.value)


def test_zero_length_edge():
    p = two_squares()
    p.panels["a"].vertices[2] = p.panels["a"].vertices[1]
    with pytest.raises(GeometryError) as info:
        validate(p)
    assert info.value.panel == "a" and info.value.edge == 1 and "zero-length" in str(info.value)


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_non_finite_coordinates(bad):
    p = two_squares()
    p.panels["b"].vertices[0, 1] = bad
    with pytest.raises(GeometryError) as info:
        validate(p)
    assert info.value.panel == "b"
    p = two_squares()
    p.panels["a"].translation[2] = bad
    with pytest.raises(GeometryError):
        validate(p)


def test_length_mismatch_is_a_warning_not_an_error():
    p = two_squares()
    p.panels["b"].vertices[2:, 1] = 30.0  # b's sides grow from 20 to 30 cm
    warnings = validate(p)
    assert len(warnings) == 2 and all("differ" in str(w) for w in warnings)
    assert warnings[0].panel == "a"


def test_find_problems_lists_every_error():
    p = two_squares()
    p.panels["a"].vertices[0, 0] = np.nan
    p.stitches.append(Stitch(EdgeRef("q", 0), EdgeRef("b", 0)))
    errors, _ = find_problems(p)
    assert len(errors) >= 2 and all(isinstance(e, PatternError) for e in errors)
