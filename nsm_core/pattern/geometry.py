"""Edge curves, arc-length sampling, outlines, lengths and the 3D placement of panels."""

from __future__ import annotations

import math

import numpy as np

from .model import Edge, Panel

_DENSE = 512  # evaluation points per curved edge before arc-length resampling
# Edge points feed the box mesh's triangulation, and a dataset record is checked against
# its rebuilt mesh face for face: one ulp moved can change the mesh. So curves use only
# IEEE-exact arithmetic (products, not `** 3`) and scalar libm trigonometry: numpy's
# power and trigonometric loops are SIMD-dispatched (SVML on AVX-512 CPUs), and gave
# other points — other meshes — on another CPU (docs/dataset.md, "Box meshes").


def rel_to_abs(p0: np.ndarray, p1: np.ndarray, rel: tuple[float, float]) -> np.ndarray:
    """Relative control point (cx, cy) → absolute (2,) cm: p0 + cx·e + cy·perp(e)."""
    e = p1 - p0
    perp = np.array([-e[1], e[0]])
    return p0 + rel[0] * e + rel[1] * perp


def abs_to_rel(p0: np.ndarray, p1: np.ndarray, q: np.ndarray) -> tuple[float, float]:
    """Absolute point (2,) cm → relative control coordinates (cx, cy) of edge p0→p1."""
    e = p1 - p0
    n2 = float(e @ e)
    if n2 == 0.0:
        return (0.5, 0.0)
    d = np.asarray(q, dtype=np.float64) - p0
    perp = np.array([-e[1], e[0]])
    return (float(d @ e) / n2, float(d @ perp) / n2)


def edge_endpoints(panel: Panel, edge: Edge) -> tuple[np.ndarray, np.ndarray]:
    """Start and end (2,) cm of an edge."""
    return panel.vertices[edge.start], panel.vertices[edge.end]


def control_points(panel: Panel, edge: Edge) -> np.ndarray:
    """Absolute Bézier control points (K, 2) cm of a quadratic/cubic edge; (0, 2) otherwise."""
    p0, p1 = edge_endpoints(panel, edge)
    if edge.kind in ("quadratic", "cubic"):
        return np.array([rel_to_abs(p0, p1, c) for c in edge.control])
    return np.zeros((0, 2))


def arc_geometry(p0: np.ndarray, p1: np.ndarray, radius: float, large_arc: bool,
                 right: bool) -> tuple[np.ndarray, float, float, float]:
    """Centre (2,), radius, start angle and signed sweep (rad) of a circular-arc edge.

    GarmentCode's convention (its `CircleEdge.as_radius_flag`): `right` says the arc
    bulges to the right of start→end, i.e. its mid-point lies at a negative relative
    y; it is SVG's sweep flag in y-up coordinates (counter-clockwise when set). The
    small arc's centre is then on the left, the large arc's on the right.
    A radius shorter than half the chord is raised to it (a half circle), as SVG does.
    """
    chord = p1 - p0
    d = float(np.hypot(*chord))
    r = max(float(radius), d / 2)
    h = np.sqrt(max(r * r - d * d / 4, 0.0))
    right_normal = np.array([chord[1], -chord[0]]) / d if d > 0 else np.zeros(2)
    centre_on_right = right == large_arc
    c = (p0 + p1) / 2 + (h if centre_on_right else -h) * right_normal
    a0 = math.atan2(float(p0[1] - c[1]), float(p0[0] - c[0]))
    a1 = math.atan2(float(p1[1] - c[1]), float(p1[0] - c[0]))
    sweep = (a1 - a0) % (2 * math.pi) if right else -((a0 - a1) % (2 * math.pi))
    return c, r, a0, float(sweep)


def evaluate_edge(panel: Panel, edge: Edge, t: np.ndarray) -> np.ndarray:
    """Points (len(t), 2) cm on the edge at curve parameters t ∈ [0, 1] (not arc length)."""
    t = np.asarray(t, dtype=np.float64)[:, None]
    p0, p1 = edge_endpoints(panel, edge)
    if edge.kind == "quadratic":
        (c,) = control_points(panel, edge)
        return (1 - t) ** 2 * p0 + 2 * t * (1 - t) * c + t**2 * p1
    if edge.kind == "cubic":
        c1, c2 = control_points(panel, edge)
        u = 1 - t
        return (u * u * u * p0 + 3 * t * u**2 * c1
                + 3 * t**2 * u * c2 + t * t * t * p1)  # `**2` is numpy's exact square
    if edge.kind == "circle":
        c, r, a0, sweep = arc_geometry(p0, p1, *edge.control)
        a = a0 + sweep * t[:, 0]
        cs = np.array([[math.cos(x), math.sin(x)] for x in a.tolist()]).reshape(-1, 2)
        pts = c + r * cs
        pts[0], pts[-1] = (p0, p1) if len(pts) > 1 else (pts[0], pts[-1])
        return pts
    return (1 - t) * p0 + t * p1


def _dense(panel: Panel, edge: Edge) -> np.ndarray:
    n = 2 if edge.kind == "straight" else _DENSE
    return evaluate_edge(panel, edge, np.linspace(0.0, 1.0, n))


def edge_length(panel: Panel, edge: Edge) -> float:
    """Arc length of the edge, cm."""
    if edge.kind == "circle":
        p0, p1 = edge_endpoints(panel, edge)
        if np.allclose(p0, p1):
            return 0.0
        _, r, _, sweep = arc_geometry(p0, p1, *edge.control)
        return float(abs(sweep) * r)
    pts = _dense(panel, edge)
    return float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum())


def sample_edge(panel: Panel, edge: Edge, m: int) -> np.ndarray:
    """m ≥ 2 points (m, 2) cm along the edge, uniform in arc length, both endpoints included."""
    if m < 2:
        raise ValueError("an edge sample needs at least its two endpoints (m >= 2)")
    s = np.linspace(0.0, 1.0, m)
    if edge.kind in ("straight", "circle"):
        # Both are constant-speed in their parameter: t is already arc length.
        return evaluate_edge(panel, edge, s)
    pts = _dense(panel, edge)
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    if cum[-1] == 0.0:
        return np.repeat(pts[:1], m, axis=0)
    target = s * cum[-1]
    out = np.stack([np.interp(target, cum, pts[:, 0]), np.interp(target, cum, pts[:, 1])], 1)
    out[0], out[-1] = pts[0], pts[-1]
    return out


def edge_points_by_spacing(panel: Panel, edge: Edge, spacing: float, min_points: int = 2
                           ) -> np.ndarray:
    """Arc-length-uniform points (k, 2) cm along the edge, about `spacing` cm apart."""
    return sample_edge(panel, edge, edge_sample_count(edge_length(panel, edge), spacing,
                                                      min_points))


def edge_sample_count(length: float, spacing: float, minimum: int = 2) -> int:
    """Points (endpoints included) that put samples at most `spacing` cm apart along an
    edge `length` cm long, and at least `minimum`."""
    return max(minimum, int(np.ceil(length / max(spacing, 1e-9))) + 1)


def panel_outline(panel: Panel, points_per_edge: int = 16) -> np.ndarray:
    """Closed outline (E·(m−1), 2) cm: each edge's samples without its end (the next start)."""
    return np.concatenate([sample_edge(panel, e, points_per_edge)[:-1] for e in panel.edges])


def signed_area(polygon: np.ndarray) -> float:
    """Shoelace area, cm²; positive for a counter-clockwise (N, 2) polygon."""
    x, y = polygon[:, 0], polygon[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def wind_faces(points: np.ndarray, faces: np.ndarray, ccw: bool = True) -> np.ndarray:
    """Faces (F, 3) of 2D `points` (N, 2) with each triangle wound counter-clockwise
    (`ccw`) or clockwise: a wrongly wound one gets corners [0, 2, 1]; flat ones stay."""
    a = np.asarray(points)[faces]
    area2 = ((a[:, 1, 0] - a[:, 0, 0]) * (a[:, 2, 1] - a[:, 0, 1])
             - (a[:, 1, 1] - a[:, 0, 1]) * (a[:, 2, 0] - a[:, 0, 0]))
    flip = area2 < 0 if ccw else area2 > 0
    out = faces.copy()
    out[flip] = faces[flip][:, [0, 2, 1]]
    return out


def rotation_matrix(euler_xyz_deg: np.ndarray) -> np.ndarray:
    """(3, 3) R = Rz·Ry·Rx from XYZ Euler angles in degrees (the specification's convention)."""
    ax, ay, az = np.radians(np.asarray(euler_xyz_deg, dtype=np.float64))
    cx, sx, cy, sy, cz, sz = np.cos(ax), np.sin(ax), np.cos(ay), np.sin(ay), np.cos(az), np.sin(az)
    rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return rz @ ry @ rx


def euler_from_matrix(r: np.ndarray) -> np.ndarray:
    """XYZ Euler angles (3,) degrees with rotation_matrix(angles) == r."""
    sy = -r[2, 0]
    if abs(sy) < 1 - 1e-9:
        ay = np.arcsin(sy)
        ax = np.arctan2(r[2, 1], r[2, 2])
        az = np.arctan2(r[1, 0], r[0, 0])
    else:  # gimbal lock: fold x into z
        ay = np.pi / 2 * np.sign(sy)
        ax = 0.0
        az = np.arctan2(-r[0, 1], r[1, 1])
    return np.degrees([ax, ay, az])


def place_points(panel: Panel, points_2d: np.ndarray) -> np.ndarray:
    """3D positions (N, 3) cm of panel-local 2D points (N, 2) cm: R·[x, y, 0] + t."""
    p = np.asarray(points_2d, dtype=np.float64).reshape(-1, 2)
    r = rotation_matrix(panel.rotation)
    return p @ r[:, :2].T + panel.translation


def panel_normal(panel: Panel) -> np.ndarray:
    """Unit 3D normal (3,) of the panel plane (R·z); outward for a CCW loop on the body."""
    return rotation_matrix(panel.rotation)[:, 2]
