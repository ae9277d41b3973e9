"""Bring a pattern's 3D placement onto our body before draping: units, up axis, height.

Files place their panels for the body they were made on: the Korosteleva & Lee templates
around an SMPL body with its pelvis at the origin (a skirt's waist at y ≈ −5 cm, in cm
or Maya ×300 units), GarmentCode around its own mean body (feet at 0), early generator
files in Maya's frame. NSM's decoder ignores placement, but a drape starts from it, so
a template-frame skirt would fall from wherever the file put it. The correction is one
rigid move per pattern, from the panels' roles (`slots.roles`) and the body's landmarks:
the torso's top (the side-neck point) goes where our templates put it, or, for a garment
worn below the waist, its waistline to the body's waist; x is centred on the body and z
half way between the body's front-most and back-most sections over the garment's height.
Deterministic and O(vertices): the dataset sampler calls it per sample.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .geometry import euler_from_matrix, panel_normal, place_points, rotation_matrix
from .model import SewingPattern

# Our templates lay the side-neck point (shoulder seam meets neckline) this far above the
# body's neck base (templates.body_frame: SIDE_NECK_Y − NECK_Y).
SIDE_NECK_ABOVE_NECK_CM = 0.8
# Below this, a move is left out: the pattern already sits on our body.
TOLERANCE_CM = 1.0

# z up → y up: (x, y, z) → (x, z, −y).
_Z_UP_TO_Y_UP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])


@dataclass(frozen=True)
class PlacementCorrection:
    """What `normalise_placement` did: the file's `units_in_meter` (as read, or inferred
    when `units_inferred`), the `up_axis` it found ("y" or "z"), the `translation` (3,) cm
    added after any up-axis turn, and the `anchor` used ("side_neck", "waist" or "none")
    with its height in the file (`anchor_from_cm`, after units) and on our body
    (`anchor_to_cm`). `notes`: one line each, for the user."""

    units_in_meter: float | None
    units_inferred: bool
    up_axis: str
    translation: tuple[float, float, float]
    anchor: str
    anchor_from_cm: float | None
    anchor_to_cm: float | None
    notes: tuple[str, ...] = field(default_factory=tuple)
    sleeve_turn_deg: tuple[tuple[str, float], ...] = ()

    @property
    def moved(self) -> bool:
        """True when the pattern was turned or shifted (sleeves included)."""
        return (self.up_axis != "y" or float(np.linalg.norm(self.translation)) > 0.0
                or bool(self.sleeve_turn_deg))

    def to_json(self) -> dict:
        """A JSON-ready dict (cm)."""
        def cm(v: float | None) -> float | None:
            return None if v is None else round(v, 3)

        return {"units_in_meter": self.units_in_meter, "units_inferred": self.units_inferred,
                "up_axis": self.up_axis,
                "translation_cm": [round(v, 3) for v in self.translation],
                "anchor": self.anchor, "anchor_from_cm": cm(self.anchor_from_cm),
                "anchor_to_cm": cm(self.anchor_to_cm),
                "sleeve_turn_deg": {k: round(v, 2) for k, v in self.sleeve_turn_deg},
                "moved": self.moved, "notes": list(self.notes)}


def _up_axis(pattern: SewingPattern, placed: dict[str, np.ndarray], roles) -> str:
    """'z' when the torso/lower panels lie flat in y and the garment is tallest along z
    (a z-up file), else 'y'. Flared skirt panels lean (|n_y| ≈ 0.7), never lie flat."""
    core = [n for n, r in roles.items() if r.role in ("torso", "skirt", "pants")] or list(placed)
    flat = np.mean([abs(panel_normal(pattern.panels[n])[1]) for n in core])
    span = np.ptp(np.concatenate([placed[n] for n in core]), axis=0)
    return "z" if flat > 0.9 and span[2] > span[1] else "y"


_SECTIONS = ("chest", "waist", "hip", "lower_torso_max")


def _depth_centre(landmarks: dict, y_lo: float, y_hi: float) -> float:
    """z (cm) half way between the body's front-most and back-most sections over heights
    [y_lo, y_hi]: where our templates' front and back panels, each laid a clearance off
    those extremes, have their middle (the torso is not centred on z = 0)."""
    rows = [landmarks[s] for s in _SECTIONS if s in landmarks]
    inside = [r for r in rows if y_lo - 1.0 <= float(r["height"]) <= y_hi + 1.0]
    rows = inside or sorted(rows, key=lambda r: abs(float(r["height"]) - y_hi))[:1]
    if not rows:
        return 0.0
    return (max(float(r["front_z"]) for r in rows) + min(float(r["back_z"]) for r in rows)) / 2


def normalise_placement(pattern: SewingPattern, landmarks: dict | None = None
                        ) -> tuple[SewingPattern, PlacementCorrection]:
    """(a copy of `pattern` placed on our body, what was done). Units were already made cm
    by the reader; this fixes the up axis and moves the garment rigidly so its torso top
    (or waistline) meets the body's landmark (`body_landmarks()` unless given)."""
    from ..slots.roles import panel_roles, placed_vertices

    if landmarks is None:
        from ..body import body_landmarks

        landmarks = body_landmarks()
    out = pattern.copy()
    src = pattern.properties.get("nsm_source", {})
    src = src if isinstance(src, dict) else {}
    notes: list[str] = []
    if not out.panels:
        return out, PlacementCorrection(src.get("units_in_meter"), bool(src.get("units_inferred")),
                                        "y", (0.0, 0.0, 0.0), "none", None, None, ())
    roles = panel_roles(out)
    up = _up_axis(out, placed_vertices(out), roles)
    if up == "z":
        for p in out.panels.values():
            p.rotation = euler_from_matrix(_Z_UP_TO_Y_UP @ rotation_matrix(p.rotation))
            p.translation = _Z_UP_TO_Y_UP @ p.translation
        roles = panel_roles(out)
        notes.append("the file is z-up: turned to y-up")
    placed = placed_vertices(out)
    torso = [n for n, r in roles.items() if r.role == "torso"]
    lower = [n for n, r in roles.items() if r.role in ("skirt", "pants", "waistband")]
    if torso:
        anchor, names = "side_neck", torso
        frm = max(float(placed[n][:, 1].max()) for n in torso)
        to = float(landmarks["neck_height"]) + SIDE_NECK_ABOVE_NECK_CM
    elif lower:
        anchor, names = "waist", lower
        frm = max(float(placed[n][:, 1].max()) for n in lower)
        to = float(landmarks["waist"]["height"])
    else:
        notes.append("no torso, skirt or pants panel to anchor on: placement kept")
        return out, PlacementCorrection(src.get("units_in_meter"), bool(src.get("units_inferred")),
                                        up, (0.0, 0.0, 0.0), "none", None, None, tuple(notes))
    core = np.concatenate([placed[n] for n in names])
    body_x = float(landmarks.get("joints", {}).get("root", [0.0])[0])
    body_z = _depth_centre(landmarks, float(core[:, 1].min()) + to - frm, to)
    shift = np.array([body_x - (core[:, 0].min() + core[:, 0].max()) / 2, to - frm,
                      body_z - (core[:, 2].min() + core[:, 2].max()) / 2])
    shift[np.abs(shift) < TOLERANCE_CM] = 0.0
    if np.any(shift):
        for p in out.panels.values():
            p.translation = p.translation + shift
        notes.append(f"moved by ({shift[0]:.1f}, {shift[1]:.1f}, {shift[2]:.1f}) cm: "
                     f"{'side-neck point' if anchor == 'side_neck' else 'waistline'} "
                     f"{frm:.1f} → {to:.1f} cm")
    turns = _level_sleeves(out, roles)
    for side, deg in turns:
        notes.append(f"{side} sleeve turned {deg:+.0f}° about its armhole onto the T-pose arm")
    return out, PlacementCorrection(src.get("units_in_meter"), bool(src.get("units_inferred")),
                                    up, (float(shift[0]), float(shift[1]), float(shift[2])),
                                    anchor, frm, to, tuple(notes), turns)


# Sleeves cut for an arm this far off our T-pose arm (GarmentCode's A-pose: 40–50°) are
# turned onto it; closer ones drape onto it as they are.
SLEEVE_TURN_MIN_DEG = 10.0
SLEEVE_TURN_MAX_DEG = 80.0


def _level_sleeves(pattern: SewingPattern, roles) -> tuple[tuple[str, float], ...]:
    """Turn each arm's sleeve panels about the z axis through their armhole so that the
    sleeve runs along our T-pose arm (+x for the wearer's left, −x for the right);
    in place. Returns (side, degrees) for each sleeve turned."""
    torso = {n for n, r in roles.items() if r.role == "torso"}
    done = []
    for side, target in (("left", 0.0), ("right", np.pi)):
        arm = [n for n, r in roles.items() if r.role == "sleeve" and r.lr == side]
        hole = []
        for s in pattern.stitches:
            for a, b in ((s.a, s.b), (s.b, s.a)):
                if a.panel in arm and b.panel in torso:
                    p = pattern.panels[a.panel]
                    e = p.edges[a.edge]
                    hole.append(place_points(p, p.vertices[[e.start, e.end]]))
        if not arm or not hole:
            continue
        pivot = np.concatenate(hole).mean(0)
        # Corners, not curves: the axis only needs to be good to a few degrees, and the
        # dataset sampler calls this per sample.
        centre = np.concatenate([place_points(q, q.vertices)
                                 for q in (pattern.panels[n] for n in arm)]).mean(0)
        d = centre - pivot
        turn = float((target - np.arctan2(d[1], d[0]) + np.pi) % (2 * np.pi) - np.pi)
        if not SLEEVE_TURN_MIN_DEG <= abs(np.degrees(turn)) <= SLEEVE_TURN_MAX_DEG:
            continue
        c, s_ = np.cos(turn), np.sin(turn)
        rz = np.array([[c, -s_, 0.0], [s_, c, 0.0], [0.0, 0.0, 1.0]])
        for n in arm:
            p = pattern.panels[n]
            p.rotation = euler_from_matrix(rz @ rotation_matrix(p.rotation))
            p.translation = pivot + rz @ (p.translation - pivot)
        done.append((side, float(np.degrees(turn))))
    return tuple(done)
