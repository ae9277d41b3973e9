"""Korosteleva's parametrised templates graded to our body at the waist.

Why: her templates are cut for SMPL's average female, not for our body (waist 68.2 cm).
In dataset v2's gpg space the 8-panel skirt's fixed 80 cm waist slid to the hips in all
40 drapes (the cell starved), and the 52 cm waistbands of `wb_pants_straight` and
`wb_jumpsuit_sleeveless` over-stretched (17 of 30 and 5 of 10 rejected). Grading is
horizontal: lengths, and a design's own proportions (flare = hem ÷ waist), stay.

- A skirt's waist opening is brought into `SKIRT_WAIST_EASE` over the body's girth at
  its top, the whole pattern scaled (own space: 69-76 cm on 68.2 cm, "a waist more than
  ~8 cm looser slides").
- Waistband panels (Korosteleva's `wb_` panels) narrower than the body where they sit
  plus `BAND_EASE_CM` are widened to it; the band's seams to the garment keep their
  gathering, less of it.
"""

from __future__ import annotations

import numpy as np

from ..pattern.geometry import place_points, rotation_matrix
from ..pattern.model import SewingPattern

SKIRT_WAIST_EASE = (2.0, 6.0)  # cm over the body's girth at the skirt's top
BAND_EASE_CM = 2.0
TOP_BAND_CM = 4.0  # panels whose top is this close to the garment's top make its opening
TOP_EDGE_CM = 1.0  # an edge is a top edge when both ends are this close to its panel's top


def body_girth_at(height: float, landmarks: dict) -> float:
    """The body's torso girth (cm) at `height` cm: linear between hip, waist and chest."""
    lv = [landmarks[k] for k in ("hip", "waist", "chest")]
    return float(np.interp(height, [x["height"] for x in lv], [x["girth"] for x in lv]))


def waist_opening(pattern: SewingPattern, names: list[str] | None = None
                  ) -> tuple[float, float]:
    """(girth cm, height cm) of the opening at the top of the placed panels `names`
    (default all): the 3D length of their top edges, for the panels whose top lies
    within TOP_BAND_CM of the highest."""
    names = list(pattern.panels) if names is None else names
    v3 = {n: place_points(pattern.panels[n], pattern.panels[n].vertices) for n in names}
    top = max(float(v[:, 1].max()) for v in v3.values())
    girth = 0.0
    for n in names:
        v = v3[n]
        hi = float(v[:, 1].max())
        if hi < top - TOP_BAND_CM:
            continue
        for e in pattern.panels[n].edges:
            a, b = v[e.start], v[e.end]
            if min(a[1], b[1]) > hi - TOP_EDGE_CM:
                girth += float(np.linalg.norm(a - b))
    return girth, top


def scale_horizontally(pattern: SewingPattern, names: list[str], s: float,
                       axis_z: float) -> None:
    """Scale panels `names` in place by `s` across the body (3D x and z about the vertical
    axis x = 0, z = `axis_z` cm), heights unchanged; exact for panels standing upright,
    the in-plane part of the scale for tilted ones. Curve controls are edge-relative."""
    h = np.diag([s, 1.0, s])
    c = np.array([0.0, 0.0, axis_z])
    for n in names:
        p = pattern.panels[n]
        r2 = rotation_matrix(p.rotation)[:, :2]
        m = r2.T @ h @ r2  # (2, 2): the horizontal scale seen in the panel's plane
        p.vertices = p.vertices @ m.T
        p.translation = c + h @ (p.translation - c)


def grade_to_body(pattern: SewingPattern, garment_type: str, landmarks: dict | None = None
                  ) -> tuple[SewingPattern, dict]:
    """A copy of the placed `pattern` graded to the body's waist (module doc) and what was
    done: {"panels": [...], "scale": s, "from_cm": girth, "to_cm": girth}, or {} when it
    already fits."""
    if landmarks is None:
        from ..body import body_landmarks

        landmarks = body_landmarks()
    axis_z = 0.5 * (landmarks["waist"]["front_z"] + landmarks["waist"]["back_z"])
    out = pattern.copy()
    bands = [n for n in out.panels if n.startswith("wb_")]
    if not bands and not garment_type.startswith("skirt"):
        return out, {}
    names = bands or list(out.panels)
    girth, top = waist_opening(out, names)
    body = body_girth_at(top, landmarks)
    if bands:
        target = max(girth, body + BAND_EASE_CM)
    else:
        target = float(np.clip(girth, body + SKIRT_WAIST_EASE[0], body + SKIRT_WAIST_EASE[1]))
    if not girth > 0.0 or abs(target - girth) < 0.05:
        return out, {}
    s = target / girth
    scale_horizontally(out, names, s, axis_z)
    return out, {"panels": names, "scale": round(s, 4), "from_cm": round(girth, 2),
                 "to_cm": round(target, 2)}


__all__ = ["BAND_EASE_CM", "SKIRT_WAIST_EASE", "body_girth_at", "grade_to_body",
           "scale_horizontally", "waist_opening"]
