"""Tape-measure style landmarks of a T-pose body mesh (cm, y up, facing +z, left arm along +x)."""

from __future__ import annotations

import numpy as np
import trimesh


def hull_2d(points: np.ndarray) -> np.ndarray:
    """Convex hull (M, 2) in counter-clockwise order of `points` (N, 2) (monotone chain)."""
    p = np.unique(np.asarray(points, dtype=np.float64), axis=0)
    if len(p) < 3:
        return p

    def half(pts: np.ndarray) -> list[np.ndarray]:
        out: list[np.ndarray] = []
        for q in pts:
            while len(out) >= 2:
                a, b = out[-2], out[-1]
                if (b[0] - a[0]) * (q[1] - a[1]) - (b[1] - a[1]) * (q[0] - a[0]) > 0:
                    break
                out.pop()
            out.append(q)
        return out

    lower = half(p)
    upper = half(p[::-1])
    return np.array(lower[:-1] + upper[:-1])


def hull_perimeter(points: np.ndarray) -> float:
    """Perimeter (cm) of the convex hull of `points` (N, 2) cm: what a tape around them reads."""
    h = hull_2d(points)
    if len(h) < 2:
        return 0.0
    return float(np.linalg.norm(h - np.roll(h, -1, axis=0), axis=1).sum())


def section_loops(mesh: trimesh.Trimesh, origin, normal) -> list[np.ndarray]:
    """Points (K, 3) of each connected loop where the plane (origin, normal) cuts `mesh`."""
    segments = trimesh.intersections.mesh_plane(mesh, plane_normal=normal, plane_origin=origin)
    if len(segments) == 0:
        return []
    ends = segments.reshape(-1, 3)
    # The two faces beside an edge compute its crossing point separately, so the copies
    # agree only to round-off: merge them on a 1e-4 cm lattice.
    _, node = np.unique(np.round(ends / 1e-4).astype(np.int64), axis=0, return_inverse=True)
    node = node.reshape(-1, 2)
    label = np.arange(node.max() + 1)
    while True:
        low = np.minimum(label[node[:, 0]], label[node[:, 1]])
        new = label.copy()
        np.minimum.at(new, node[:, 0], low)
        np.minimum.at(new, node[:, 1], low)
        new = new[new]
        if np.array_equal(new, label):
            break
        label = new
    seg_label = label[node[:, 0]]
    return [segments[seg_label == k].reshape(-1, 3) for k in np.unique(seg_label)]


def torso_loop(mesh: trimesh.Trimesh, y: float) -> np.ndarray | None:
    """Points (K, 3) of the horizontal section at height `y` that crosses x = 0 (largest such)."""
    best, best_area = None, -1.0
    for loop in section_loops(mesh, [0.0, y, 0.0], [0.0, 1.0, 0.0]):
        if loop[:, 0].min() <= 0.0 <= loop[:, 0].max():
            h = hull_2d(loop[:, [0, 2]])
            area = 0.5 * abs(
                np.dot(h[:, 0], np.roll(h[:, 1], -1)) - np.dot(h[:, 1], np.roll(h[:, 0], -1))
            )
            if area > best_area:
                best, best_area = loop, area
    return best


def _girth(loop: np.ndarray | None) -> float:
    return hull_perimeter(_section(loop)[:, [0, 2]])


def _section(loop: np.ndarray | None) -> np.ndarray:
    """A torso loop that must exist (heights between crotch and armpits always cut one)."""
    if loop is None:
        raise ValueError("the body mesh has no torso section at this height")
    return loop


def _round(x: float) -> float:
    return round(float(x), 2)


def _section_summary(mesh: trimesh.Trimesh, y: float) -> dict[str, float]:
    loop = torso_loop(mesh, y)
    assert loop is not None
    return {
        "height": _round(y),
        "girth": _round(_girth(loop)),
        "width": _round(np.ptp(loop[:, 0])),
        "front_z": _round(loop[:, 2].max()),
        "back_z": _round(loop[:, 2].min()),
    }


def limb_girth(mesh: trimesh.Trimesh, origin: np.ndarray,
               axis: np.ndarray | list[float]) -> float:
    """Girth (cm) of the limb loop nearest `origin` (3,) cm in the plane normal to `axis` (3,)."""
    axis = np.asarray(axis, dtype=np.float64) / np.linalg.norm(axis)
    loops = section_loops(mesh, origin, axis)
    loop = min(loops, key=lambda lp: np.linalg.norm(lp.mean(axis=0) - origin))
    # Two in-plane axes to flatten the loop before taking its hull.
    u = np.cross(axis, [0.0, 0.0, 1.0] if abs(axis[2]) < 0.9 else [1.0, 0.0, 0.0])
    u /= np.linalg.norm(u)
    w = np.cross(axis, u)
    return hull_perimeter(np.stack([loop @ u, loop @ w], axis=1))


def measure_body(mesh: trimesh.Trimesh, joints: dict[str, np.ndarray], step: float = 0.25) -> dict:
    """Landmarks (cm) of a T-pose `mesh` in our frame, given skeleton `joints` (name -> (3,) cm).

    Heights are y values, girths are convex-hull perimeters of horizontal sections (a
    tape bridges concave gaps), front/back are the z extents of those sections.
    """
    v = mesh.vertices
    height = float(v[:, 1].max())
    sh_l, sh_r = joints["shoulder_l"], joints["shoulder_r"]

    # Crotch: the lowest point of the mid-sagittal section, which misses the parted legs.
    sag = np.concatenate(section_loops(mesh, [0.0, 0.0, 0.0], [1.0, 0.0, 0.0]))
    crotch = float(sag[:, 1].min())

    # Armpit: the highest horizontal section whose torso loop has not yet joined the arms.
    ys = np.arange(crotch + step, sh_l[1], step)
    armpit = crotch
    for y in ys:
        loop = torso_loop(mesh, y)
        if loop is None or np.ptp(loop[:, 0]) > 0.5 * (sh_l[0] - sh_r[0]) + 40.0:
            break
        armpit = float(y)

    girth = {
        float(y): _girth(torso_loop(mesh, y)) for y in np.arange(crotch + step, armpit - step, step)
    }
    gy = np.array(list(girth))
    gv = np.array(list(girth.values()))

    # Hip: the seat, where the buttocks reach furthest back in the 25 cm above the crotch
    # (the widest girth sits lower, across the upper thighs, and is reported apart).
    m = gy < crotch + 25.0
    back = np.array([_section(torso_loop(mesh, y))[:, 2].min() for y in gy[m]])
    hip_y = float(gy[m][np.argmin(back)])
    widest_y = float(gy[m][np.argmax(gv[m])])
    # Chest: bust point, the most forward point of the torso between hips and armpits.
    m = (gy > hip_y + 20.0) & (gy < armpit - 1.0)
    front = np.array([_section(torso_loop(mesh, y))[:, 2].max() for y in gy[m]])
    chest_y = float(gy[m][np.argmax(front)])
    # Waist: narrowest girth between hip and chest.
    m = (gy > hip_y + 5.0) & (gy < chest_y - 5.0)
    waist_y = float(gy[m][np.argmin(gv[m])])

    # Shoulder: the top of the skin above each shoulder joint.
    near = np.abs(np.abs(v[:, 0]) - sh_l[0]) < 1.0
    shoulder_top = float(v[near & (v[:, 1] > sh_l[1]), 1].max())

    neck_y = float(joints["neck"][1])
    neck_loop = torso_loop(mesh, neck_y + 2.0)

    fingertip = float(np.abs(v[:, 0]).max())
    wrist_x = float((joints["wrist_l"][0] - joints["wrist_r"][0]) / 2)
    elbow_x = float((joints["elbow_l"][0] - joints["elbow_r"][0]) / 2)
    upperarm_mid = 0.5 * (joints["shoulder_l"] + joints["elbow_l"])

    return {
        "height": _round(height),
        "crotch_height": _round(crotch),
        "armpit_height": _round(armpit),
        "shoulder_height": _round(shoulder_top),
        "shoulder_width": _round(sh_l[0] - sh_r[0]),
        "neck_height": _round(neck_y),
        "neck_girth": _round(_girth(neck_loop)),
        "chest": _section_summary(mesh, chest_y),
        "waist": _section_summary(mesh, waist_y),
        "hip": _section_summary(mesh, hip_y),
        "lower_torso_max": _section_summary(mesh, widest_y),
        "wrist_x": _round(wrist_x),
        "elbow_x": _round(elbow_x),
        "fingertip_x": _round(fingertip),
        "upperarm_girth": _round(limb_girth(mesh, upperarm_mid, [1.0, 0.0, 0.0])),
        "wrist_girth": _round(
            limb_girth(mesh, joints["wrist_l"] - [1.0, 0.0, 0.0], [1.0, 0.0, 0.0])
        ),
        "thigh_girth": _round(
            limb_girth(
                mesh,
                np.array([joints["hip_l"][0], crotch - 3.0, joints["hip_l"][2]]),
                [0.0, 1.0, 0.0],
            )
        ),
        "knee_height": _round(0.5 * (joints["knee_l"][1] + joints["knee_r"][1])),
        "ankle_height": _round(0.5 * (joints["ankle_l"][1] + joints["ankle_r"][1])),
        "joints": {k: [_round(c) for c in p] for k, p in joints.items()},
    }
