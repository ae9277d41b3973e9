"""What each panel of a garment is (torso, sleeve, skirt…), where it sits (front/back,
left/right, its height span), from the registry, the stitch graph, its 3D placement and,
as a hint only, its name.

Works in the file's own frame: nothing here assumes our body, only y up (see
`pattern.placement` for bringing a pattern onto the body).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from ..pattern.geometry import panel_normal, place_points
from ..pattern.model import SewingPattern

ROLES = ("torso", "sleeve", "hood", "collar", "cuff", "insert", "waistband", "skirt", "pants")
UPPER_ROLES = ("torso", "sleeve", "hood", "collar", "cuff")
LOWER_ROLES = ("waistband", "skirt", "pants", "insert")

# Registry group → role (for patterns whose type the registry knows exactly).
GROUP_ROLES = {"shirt": "torso", "jacket": "torso", "bodice": "torso", "sleeves": "sleeve",
               "hood": "hood", "skirt_2": "skirt", "skirt_4": "skirt", "skirt_8": "skirt",
               "waistband": "waistband", "pants": "pants"}

# Name hints, strongest first; searched in the lower-cased name.
_NAME_HINTS = (
    (r"hood", "hood"), (r"cuff", "cuff"), (r"collar|lapel|turtle", "collar"),
    (r"godet|insert|gusset|(^|_)ins(_|$)", "insert"), (r"sleeve|slv", "sleeve"),
    (r"waistband|(^|_)wb(_|$)|belt", "waistband"), (r"skirt", "skirt"),
    (r"pant|trouser|(^|_)leg", "pants"), (r"torso|bodice|shirt|(^|_)(top|up)(_|$)", "torso"),
)


@dataclass(frozen=True)
class PanelRole:
    """One panel's part of the garment: `role` (one of ROLES, or "" when unknown), `side`
    ("front", "back" or "side"), `lr` ("left", "right", "centre": the wearer's left is
    +x), its height span `top`/`bottom` (cm, file frame) and where the role came from
    ("registry", "name", "stitches")."""

    panel: str
    role: str
    side: str
    lr: str
    top: float
    bottom: float
    centre: tuple[float, float, float]
    source: str

    @property
    def upper(self) -> bool:
        """Worn above the waist."""
        return self.role in UPPER_ROLES


def name_hint(name: str) -> str:
    """The role a panel name suggests, or ""."""
    low = name.lower()
    for pattern, role in _NAME_HINTS:
        if re.search(pattern, low):
            return role
    return ""


def placed_vertices(pattern: SewingPattern) -> dict[str, np.ndarray]:
    """3D positions (V, 3) cm of every panel's corner vertices, file frame."""
    return {n: place_points(p, p.vertices) for n, p in pattern.panels.items()}


def panel_roles(pattern: SewingPattern, registry_roles: bool = True) -> dict[str, PanelRole]:
    """The role of every panel (see PanelRole), deterministic, O(panels + stitches)."""
    placed = placed_vertices(pattern)
    roles: dict[str, str] = {}
    source: dict[str, str] = {}
    if registry_roles:
        from ..panels import load_registry, match_type

        reg = load_registry()
        t = match_type(pattern, reg)
        if t is not None:
            for name, d in reg.types[t].items():
                roles[name] = GROUP_ROLES.get(reg.slots[d["slot"]].group, "")
                source[name] = "registry"
    for name, p in pattern.panels.items():
        if name not in roles:
            hint = name_hint(name) or _label_hint(p.label)
            if hint:
                roles[name], source[name] = hint, "name"
    _roles_from_stitches(pattern, placed, roles, source)
    allv = np.concatenate(list(placed.values())) if placed else np.zeros((1, 3))
    body = [n for n in pattern.panels if roles.get(n) in ("torso", "skirt", "pants", "waistband")]
    core = np.concatenate([placed[n] for n in body]) if body else allv
    cx = float((core[:, 0].min() + core[:, 0].max()) / 2)
    cz = float((core[:, 2].min() + core[:, 2].max()) / 2)
    out = {}
    for name, p in pattern.panels.items():
        v = placed[name]
        c = v.mean(axis=0)
        n = np.abs(panel_normal(p))
        width = float(np.ptp(v[:, 0]))
        facing_x = n[0] > n[2] and n[0] > n[1]  # a skirt's side panel, a hood half
        side = "side" if facing_x else ("front" if c[2] >= cz else "back")
        off = c[0] - cx
        lr = "centre" if abs(off) < max(1.0, 0.1 * width) else ("left" if off > 0 else "right")
        out[name] = PanelRole(name, roles.get(name, ""), side, lr, float(v[:, 1].max()),
                              float(v[:, 1].min()), (float(c[0]), float(c[1]), float(c[2])),
                              source.get(name, "stitches" if roles.get(name) else ""))
    return out


def _label_hint(label: str) -> str:
    # GarmentCode labels panels by body region ("body", "leg"); only the region is known.
    return {"leg": "skirt"}.get(label.lower(), "") if label else ""


def _roles_from_stitches(pattern: SewingPattern, placed: dict[str, np.ndarray],
                         roles: dict[str, str], source: dict[str, str]) -> None:
    """Fill unknown roles from neighbours: a panel sewn to a sleeve, hood or collar is a
    torso panel; one sewn only below a torso is a skirt; a panel sewn to skirt panels at
    the same height is a skirt panel too (numbered skirt panels)."""
    nbrs: dict[str, set[str]] = {n: set() for n in pattern.panels}
    for s in pattern.stitches:
        if s.a.panel in nbrs and s.b.panel in nbrs and s.a.panel != s.b.panel:
            nbrs[s.a.panel].add(s.b.panel)
            nbrs[s.b.panel].add(s.a.panel)
    for _ in range(len(pattern.panels)):
        changed = False
        for name in pattern.panels:
            if roles.get(name):
                continue
            near = {roles.get(m, "") for m in nbrs[name]}
            top = placed[name][:, 1].max()
            if near & {"sleeve", "hood", "collar"}:
                roles[name] = "torso"
            elif "torso" in near and all(top <= placed[m][:, 1].min() + 5.0
                                         for m in nbrs[name] if roles.get(m) == "torso"):
                roles[name] = "skirt"
            elif near & {"skirt", "pants"}:
                roles[name] = next(r for r in ("pants", "skirt") if r in near)
            elif "torso" in near:
                roles[name] = "torso"
            else:
                continue
            source[name] = "stitches"
            changed = True
        if not changed:
            break
