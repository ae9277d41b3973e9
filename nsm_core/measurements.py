"""A designer's measurements of a 3D garment, read at the body's landmark heights.

Girths are what a tape around the garment reads (the convex hull of a thin horizontal
slab of its torso pieces); lengths are vertical extents along the centre front and back;
ease is the garment's girth minus the body's at the same height. All values in cm, the
body frame of `nsm_core.body` (y up, facing +z, T-pose).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from .panels import load_registry
from .readout import ReadoutMesh

SLAB_CM = 1.5  # half-height of the slab a girth is read from
CENTRE_CM = 2.5  # |x| below this counts as the centre line
LIMB_GROUPS = {"sleeves", "hood"}  # not part of a torso girth


@dataclass
class Measurement:
    """One line of the measurements table: a value (cm) and, for girths, the ease."""

    name: str
    value: float
    ease: float | None = None


def _girth(points_xz: np.ndarray) -> float | None:
    if len(points_xz) < 8:
        return None
    try:
        hull = ConvexHull(points_xz)
    except QhullError:
        return None
    ring = points_xz[hull.vertices]
    return float(np.linalg.norm(ring - np.roll(ring, -1, axis=0), axis=1).sum())


def vertex_groups(readout: ReadoutMesh, panel_groups: dict[str, str] | None = None
                  ) -> np.ndarray:
    """(V,) basic panel group name of each vertex ('' where unknown): from `panel_groups`
    {panel name: group} when given (a physics drape's mesh has no slot ids), else from
    the readout's slot ids."""
    if panel_groups is not None:
        names = np.array([panel_groups.get(n, "") for n in readout.panel_names] + [""],
                         dtype=object)
        pid = np.asarray(readout.panel_id, dtype=np.int64)
        return names[np.where((pid >= 0) & (pid < len(readout.panel_names)), pid, -1)]
    reg = load_registry()
    slots = reg.slot_names
    groups = np.array([reg.slots[s].group for s in slots] + [""], dtype=object)
    sid = np.asarray(readout.slot_id, dtype=np.int64)
    sid = np.where((sid >= 0) & (sid < len(slots)), sid, len(slots))
    return groups[sid]


def garment_measurements(readout: ReadoutMesh, landmarks: dict | None = None,
                         panel_groups: dict[str, str] | None = None) -> list[Measurement]:
    """Centre front / back length, chest / waist / hip girth with ease, sleeve length and
    inseam of the garment — whichever the garment covers. `panel_groups` {panel: basic
    panel group} tells sleeves and hoods apart where the mesh carries no slot ids."""
    if landmarks is None:
        from .body import body_landmarks

        landmarks = body_landmarks()
    v = np.asarray(readout.mesh.vertices, dtype=np.float64)
    if len(v) == 0:
        return []
    groups = vertex_groups(readout, panel_groups)
    torso = ~np.isin(groups, list(LIMB_GROUPS))
    out: list[Measurement] = []
    centre = torso & (np.abs(v[:, 0]) < CENTRE_CM)
    for name, side in (("Length, centre front", v[:, 2] > 0), ("Length, centre back",
                                                              v[:, 2] < 0)):
        sel = centre & side
        if sel.sum() >= 2:
            out.append(Measurement(name, float(np.ptp(v[sel, 1]))))
    for key, title in (("chest", "Chest"), ("waist", "Waist"), ("hip", "Hip")):
        lm = landmarks.get(key)
        if not isinstance(lm, dict):
            continue
        y = float(lm["height"])
        slab = torso & (np.abs(v[:, 1] - y) < SLAB_CM)
        # Only where the garment wraps the body there (not a hem just grazing it).
        if slab.sum() < 8 or v[torso, 1].max() < y + SLAB_CM or v[torso, 1].min() > y - SLAB_CM:
            continue
        g = _girth(v[slab][:, [0, 2]])
        if g is not None:
            out.append(Measurement(f"{title} girth", g, g - float(lm["girth"])))
    sleeves = groups == "sleeves"
    if sleeves.any():
        shoulder = float(landmarks.get("shoulder_width", 0.0)) / 2.0
        reach = float(np.abs(v[sleeves, 0]).max()) - shoulder
        out.append(Measurement("Sleeve length (from the shoulder)", max(reach, 0.0)))
    legs = groups == "pants"
    if legs.any():
        crotch = float(landmarks.get("crotch_height", 0.0))
        out.append(Measurement("Inseam", max(crotch - float(v[legs, 1].min()), 0.0)))
    return out
