"""Edge sampling, lengths, curve kinds and 3D placement."""

from __future__ import annotations

import numpy as np
import pytest

from nsm_core.pattern import Edge, Panel, edge_length, place_points, rotation_matrix, sample_edge
from nsm_core.pattern.geometry import (
    abs_to_rel,
    arc_geometry,
    euler_from_matrix,
    evaluate_edge,
    panel_outline,
    rel_to_abs,
    signed_area,
)

from .patterns import curvy_panel


@pytest.mark.parametrize("kind_index", [0, 1, 2, 3])
def test_sampling_is_uniform_in_arc_length(kind_index):
    p = curvy_panel()
    e = p.edges[kind_index]
    pts = sample_edge(p, e, 40)
    assert pts.shape == (40, 2)
    np.testing.assert_allclose(pts[0], p.vertices[e.start], atol=1e-9)
    np.testing.assert_allclose(pts[-1], p.vertices[e.end], atol=1e-9)
    steps = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    # Chords of an arc-uniform sampling are all equal up to curvature effects.
    assert steps.std() / steps.mean() < 0.01
    assert abs(steps.sum() - edge_length(p, e)) / edge_length(p, e) < 1e-3


def test_straight_edge_length_and_midpoint():
    p = Panel("s", np.array([[0, 0], [3, 4]]), [Edge(0, 1), Edge(1, 0)])
    assert edge_length(p, p.edges[0]) == pytest.approx(5.0)
    np.testing.assert_allclose(sample_edge(p, p.edges[0], 3)[1], [1.5, 2.0])


def test_quadratic_relative_control_point_convention():
    # start + cx·e + cy·perp(e), perp(e) = (−e_y, e_x): (0.5, 0.5) on (0,0)→(10,0) is (5, 5).
    p0, p1 = np.array([0.0, 0.0]), np.array([10.0, 0.0])
    np.testing.assert_allclose(rel_to_abs(p0, p1, (0.5, 0.5)), [5.0, 5.0])
    assert abs_to_rel(p0, p1, np.array([5.0, 5.0])) == pytest.approx((0.5, 0.5))
    p = Panel("q", np.array([[0, 0], [10, 0]]), [Edge(0, 1, "quadratic", ((0.5, 0.5),)),
                                                 Edge(1, 0)])
    mid = evaluate_edge(p, p.edges[0], np.array([0.5]))[0]
    np.testing.assert_allclose(mid, [5.0, 2.5])  # a quadratic's apex is half way to its control


def test_circle_arc_radius_and_side():
    p0, p1 = np.array([0.0, 0.0]), np.array([10.0, 0.0])
    c, r, _, sweep = arc_geometry(p0, p1, 5.0, False, True)
    np.testing.assert_allclose(c, [5.0, 0.0], atol=1e-9)
    assert r == 5.0 and sweep == pytest.approx(np.pi)
    # GarmentCode: `right` bulges the arc to the right of start→end (−y here), its small
    # arc turning counter-clockwise about a centre on the left (+y).
    c, r, _, sweep = arc_geometry(p0, p1, 10.0, False, True)
    assert c[1] > 0 and sweep > 0
    p = Panel("c", np.array([[0, 0], [10, 0]]), [Edge(0, 1, "circle", (10.0, False, True)),
                                                 Edge(1, 0)])
    pts = sample_edge(p, p.edges[0], 21)
    assert pts[10, 1] < 0
    np.testing.assert_allclose(np.linalg.norm(pts - c, axis=1), 10.0, atol=1e-9)
    large = Panel("c", p.vertices, [Edge(0, 1, "circle", (10.0, True, True)), Edge(1, 0)])
    assert edge_length(large, large.edges[0]) > 2 * edge_length(p, p.edges[0])
    assert sample_edge(large, large.edges[0], 21)[10, 1] < -10  # the large arc too


@pytest.mark.parametrize("large", [False, True])
@pytest.mark.parametrize("right", [False, True])
def test_circle_arc_side_matches_garmentcode_control_point(large, right):
    # GarmentCode stores an arc by its mid-point (0.5, cy) relative to the edge and writes
    # right = cy < 0, large = |cy| > relative radius: rebuild both from the sampled arc.
    p0, p1 = np.array([3.0, 1.0]), np.array([-5.0, 7.0])  # not axis-aligned on purpose
    p = Panel("c", np.array([p0, p1]), [Edge(0, 1, "circle", (9.0, large, right)), Edge(1, 0)])
    mid = sample_edge(p, p.edges[0], 41)[20]
    cx, cy = abs_to_rel(p0, p1, mid)
    assert cx == pytest.approx(0.5, abs=1e-6)
    assert (cy < 0) == right
    assert (abs(cy) > 9.0 / np.linalg.norm(p1 - p0)) == large


def test_outline_is_closed_without_duplicates():
    p = curvy_panel()
    out = panel_outline(p, 8)
    assert out.shape == (4 * 7, 2)
    assert not np.any(np.all(np.isclose(out, np.roll(out, -1, 0)), axis=1))
    assert signed_area(out) > 0  # the loop is counter-clockwise


def test_rotation_is_rz_ry_rx_in_degrees():
    r = rotation_matrix([90, 0, 0])
    np.testing.assert_allclose(r @ [0, 1, 0], [0, 0, 1], atol=1e-12)
    r = rotation_matrix([0, 90, 0])
    np.testing.assert_allclose(r @ [1, 0, 0], [0, 0, -1], atol=1e-12)
    r = rotation_matrix([90, 90, 0])
    # Rx first, then Ry: y → z → x.
    np.testing.assert_allclose(r @ [0, 1, 0], [1, 0, 0], atol=1e-12)
    angles = np.array([10.0, -35.0, 120.0])
    np.testing.assert_allclose(euler_from_matrix(rotation_matrix(angles)), angles, atol=1e-9)


def test_place_points_applies_rotation_then_translation():
    p = curvy_panel()
    p.rotation = np.array([0.0, 180.0, 0.0])
    p.translation = np.array([1.0, 2.0, 3.0])
    out = place_points(p, np.array([[1.0, 1.0]]))
    np.testing.assert_allclose(out, [[0.0, 3.0, 3.0]], atol=1e-12)


def test_curve_points_are_the_same_on_every_cpu():
    """Box meshes are rebuilt face for face from edge points (dataset records check it), so
    curves use IEEE-exact products and scalar libm trigonometry, never numpy's SIMD
    power/trigonometric loops (SVML on AVX-512 gave other points: 494 v1 pants rebuilt as
    other meshes on an AVX2 machine). Pure-Python floats here are the CPU-independent
    reference; the points must equal them bit for bit."""
    import math

    p = curvy_panel()
    t = np.linspace(0.0, 1.0, 257)
    cubic = p.edges[1]
    p0, p1 = (p.vertices[i] for i in (cubic.start, cubic.end))
    c1, c2 = (rel_to_abs(p0, p1, c) for c in cubic.control)
    got = evaluate_edge(p, cubic, t)
    for k, tk in enumerate(t.tolist()):
        u = 1.0 - tk
        for d in range(2):
            want = (u * u * u * p0[d] + 3 * tk * (u * u) * c1[d]
                    + 3 * (tk * tk) * u * c2[d] + tk * tk * tk * p1[d])
            assert got[k, d] == want
    arc = p.edges[2]
    q0, q1 = (p.vertices[i] for i in (arc.start, arc.end))
    c, r, a0, sweep = arc_geometry(q0, q1, *arc.control)
    assert a0 == math.atan2(q0[1] - c[1], q0[0] - c[0])
    got = evaluate_edge(p, arc, t)
    for k, tk in enumerate(t[1:-1].tolist(), start=1):
        a = a0 + sweep * tk
        assert got[k, 0] == c[0] + r * math.cos(a) and got[k, 1] == c[1] + r * math.sin(a)
