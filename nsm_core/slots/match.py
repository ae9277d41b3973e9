"""Slot matching by structure: a pattern in any layout → a pattern in a registry layout.

GarmentCode (and hand-made) garments carry the same parts as our base types in another
layout: torsos cut in left/right halves, legs named `pant_f_l`, numbered skirt panels,
darts that split an edge in many. `match_slots` finds each panel's part and side from
`roles.panel_roles`, merges halves sewn along their centre seam into one panel, picks the
registry type with exactly those groups, and fits each panel's corners onto its slot's
corners (the slot-edge starts of our template panel for that slot, both seen in the
template panel's plane around the body); the rest of a panel's edges fall into runs. Darts
(two consecutive edges sewn to each other) are bridged first, and each slot panel's 2D
frame is then moved into the frame our template draws that slot in (`_anchors`), since
the encoder samples panel-local outlines. The answer is a *slot pattern*: the registry
type's panel names, corner vertex ids as the registry lists them, stitches carried over,
so the encoder, masks and readout take it as they take our templates.
`SlotMatch.split_back` gives a read-out mesh of the slot pattern back the original panels.
Parts no slot covers (cuffs, collars, inserts, a one-panel sleeve, a 6-panel skirt) are
named with the reason, and the pattern goes to physics.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from ..errors import UnsupportedPanelError
from ..lru import LRU
from ..panels import Registry, load_registry, match_type
from ..pattern.geometry import panel_outline, place_points, rotation_matrix, signed_area
from ..pattern.model import Edge, EdgeRef, Panel, SewingPattern, Stitch
from .roles import PanelRole, panel_roles

# Mean corner misfit (in units of the panel's bounding box) above which a panel is said
# not to have its slot's shape.
MAX_CORNER_MISFIT = 0.16
_PLURAL = {"cuff": "cuffs", "collar": "collars", "insert": "inserts (godets, gussets)",
           "sleeve": "sleeves", "hood": "hood", "skirt": "skirt", "pants": "pants",
           "waistband": "waistband", "torso": "torso", "": "unknown panels"}


@dataclass
class SlotMatch:
    """How a pattern maps onto NSM slots.

    `slot_pattern`: the pattern in registry layout (None when it cannot be encoded);
    `registry_type`: its type; `slots`: original panel → slot name; `reasons`: original
    panel → why it has no slot; `parts`: one line per uncovered part ("cuffs: no slot");
    `merged`: slot-pattern panel → the original panels it was made of (in order);
    `direct`: the pattern was already in a registry layout (nothing renamed); `notes`:
    what the slot pattern leaves out of an encodable garment ("darts: 4 bridged …")."""

    pattern: SewingPattern
    slot_pattern: SewingPattern | None
    registry_type: str | None
    slots: dict[str, str] = field(default_factory=dict)
    reasons: dict[str, str] = field(default_factory=dict)
    parts: list[str] = field(default_factory=list)
    merged: dict[str, list[str]] = field(default_factory=dict)
    direct: bool = False
    notes: list[str] = field(default_factory=list)
    _halves: dict[str, tuple] = field(default_factory=dict, repr=False)

    @property
    def encodable(self) -> bool:
        """True when every panel has a slot."""
        return self.slot_pattern is not None

    def error(self) -> UnsupportedPanelError:
        """The typed error for a pattern that cannot be encoded, naming parts and panels."""
        bad = [n for n in self.pattern.panels if n in self.reasons]
        return UnsupportedPanelError(bad or list(self.pattern.panels), "; ".join(self.parts))

    def split_back(self, ro):
        """A ReadoutMesh of the slot pattern → the same mesh with the original panel names:
        a merged panel's vertices go to the half whose side of the centre seam they lie on,
        their `uv` back into that half's own 2D frame."""
        if self.direct:
            return ro
        names = list(self.pattern.panels)
        index = {n: i for i, n in enumerate(names)}
        pid = np.asarray(ro.panel_id).copy()
        uv = np.asarray(ro.uv, dtype=np.float64).copy()
        for k, slot_name in enumerate(ro.panel_names):
            sel = np.flatnonzero(np.asarray(ro.panel_id) == k)
            origin = self.merged.get(slot_name, [slot_name])
            if len(origin) == 1:
                pid[sel] = index[origin[0]]
                if slot_name in self._halves:
                    uv[sel] = _unmap(uv[sel], self._halves[slot_name][0])
                continue
            a, b = origin
            (ma, mb, line_p, line_n) = self._halves[slot_name]
            side_b = (uv[sel] - line_p) @ line_n > 0
            pid[sel[~side_b]] = index[a]
            pid[sel[side_b]] = index[b]
            uv[sel[~side_b]] = _unmap(uv[sel[~side_b]], ma)
            uv[sel[side_b]] = _unmap(uv[sel[side_b]], mb)
        return dataclasses.replace(ro, panel_id=pid, uv=uv, panel_names=names)


def _then(halves: tuple, r: np.ndarray, t: np.ndarray) -> tuple:
    """Split-back maps (one (A, b) per original panel, then for two halves the seam point
    and normal) of a slot panel whose 2D frame then moves by x ↦ r·x + t."""
    if len(halves) == 4:
        (a0, b0), (a1, b1), p0, nrm = halves
        return (r @ a0, r @ b0 + t), (r @ a1, r @ b1 + t), r @ p0 + t, r @ nrm
    (a0, b0), = halves
    return ((r @ a0, r @ b0 + t),)


def _unmap(p: np.ndarray, m: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """Slot-panel 2D (N, 2) cm → the original panel's 2D, inverting x ↦ A·x + b."""
    a, b = m
    return (p - b) @ np.linalg.inv(a).T


# ---- reference slot corners ----------------------------------------------------------------

@lru_cache(maxsize=64)
def _reference(slot: str, panel_name: str) -> Panel:
    """Our template panel named `panel_name` that fills `slot`."""
    from .. import templates

    return templates.default_pattern(_source_type(slot, panel_name)).panels[panel_name]


def _frame_2d(ref: Panel, pts3: np.ndarray) -> np.ndarray:
    """3D points (N, 3) cm seen in the reference panel's own plane: (N, 2) cm."""
    r = rotation_matrix(ref.rotation)
    return (pts3 - ref.translation) @ r[:, :2]


def _normalise(p: np.ndarray, box: np.ndarray) -> np.ndarray:
    lo, hi = box.min(0), box.max(0)
    return (p - lo) / np.maximum(hi - lo, 1e-9)


# Cost (in bounding-box units) of taking a vertex where the outline runs straight on, or
# a dart's tip or mouth, as a slot corner: such vertices split an edge, they end none.
_SMOOTH_PENALTY = 0.25
_DART_PENALTY = 1.0
_SMOOTH_TURN = np.radians(25.0)


def _vertex_penalties(panel: Panel) -> np.ndarray:
    """(E,) penalty of each edge's start vertex as a corner: smooth run-through or dart."""
    from ..pattern.geometry import sample_edge

    n = len(panel.edges)
    pen = np.zeros(n)
    heads = [sample_edge(panel, e, 9) for e in panel.edges]
    for i in range(n):
        a, b = heads[i - 1], heads[i]
        t_in, t_out = a[-1] - a[-2], b[1] - b[0]
        norm = float(np.linalg.norm(t_in) * np.linalg.norm(t_out))
        cos = float(t_in @ t_out) / max(norm, 1e-12)
        if np.arccos(np.clip(cos, -1.0, 1.0)) < _SMOOTH_TURN:
            pen[i] += _SMOOTH_PENALTY
    v = [panel.vertices[e.start] for e in panel.edges]
    for i in range(n):  # a V whose two arms start and end close together: a dart
        p, q, r = v[i - 1], v[i], v[(i + 1) % n]
        if np.linalg.norm(p - r) < 0.35 * min(np.linalg.norm(q - p), np.linalg.norm(q - r)):
            for j in (i - 1, i, (i + 1) % n):
                pen[j] = max(pen[j], _DART_PENALTY)
    return pen


def _fit_corners(cand: np.ndarray, ref: np.ndarray, penalty: np.ndarray | None = None
                 ) -> tuple[list[int], float]:
    """Indices i_0 < … < i_{k−1} (cyclic) into loop points `cand` (n, 2) matching `ref`
    (k, 2) in order, and the mean cost (distance + the vertex's `penalty`); dynamic
    programming over every rotation."""
    n, k = len(cand), len(ref)
    d = np.linalg.norm(cand[:, None, :] - ref[None, :, :], axis=2)  # (n, k)
    if penalty is not None:
        d = d + penalty[:, None]
    best, best_idx = np.inf, None
    for r0 in range(n):
        order = [(r0 + i) % n for i in range(n)]
        dd = d[order]
        # cost[j][i]: ref j matched at position i (first ref pinned at position 0).
        cost = np.full((k, n), np.inf)
        back = np.zeros((k, n), dtype=int)
        cost[0, 0] = dd[0, 0]
        for j in range(1, k):
            prev = np.minimum.accumulate(cost[j - 1])
            arg = np.zeros(n, dtype=int)
            run = 0
            for i in range(n):
                if cost[j - 1, i] <= cost[j - 1, run]:
                    run = i
                arg[i] = run
            cost[j, 1:] = prev[:-1] + dd[1:, j]
            back[j, 1:] = arg[:-1]
        i = int(np.argmin(cost[k - 1]))
        if cost[k - 1, i] < best:
            best = float(cost[k - 1, i])
            idx = [i]
            for j in range(k - 1, 0, -1):
                i = int(back[j, i])
                idx.append(i)
            best_idx = [order[i] for i in reversed(idx)]
    return best_idx or [], best / max(k, 1)


# In-plane turns tried when fitting corners: a sleeve cut for GarmentCode's A-pose arm
# lies 40–50° off our T-pose one; torsos and skirts fit best unturned.
_TURNS = np.radians(np.arange(-60.0, 61.0, 10.0))


def _fit_turned(cand: np.ndarray, cand_box: np.ndarray, ref: np.ndarray, ref_box: np.ndarray,
                penalty: np.ndarray) -> tuple[list[int], float]:
    """`_fit_corners` of the candidate turned in its plane by each of `_TURNS`: the best."""
    best: tuple[list[int], float] = ([], np.inf)
    centre = cand_box.mean(0)
    target = _normalise(ref, ref_box)
    for a in _TURNS:
        r = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
        box = (cand_box - centre) @ r.T
        got = _fit_corners(_normalise((cand - centre) @ r.T, box), target, penalty)
        if got[1] < best[1] - 1e-9 or (abs(a) < 1e-9 and got[1] <= best[1] + 1e-9):
            best = got
    return best


# ---- panel surgery ------------------------------------------------------------------------

def _mirror_local(p: Panel) -> Panel:
    """The same cloth with its 2D frame mirrored in x: loop sense flips, 3D shape does not."""
    q = p.copy()
    q.vertices[:, 0] *= -1
    for e in q.edges:
        if e.kind in ("quadratic", "cubic"):
            e.control = tuple((c[0], -c[1]) for c in e.control)
        elif e.kind == "circle":
            e.control = (e.control[0], e.control[1], not e.control[2])
    from ..pattern.geometry import euler_from_matrix

    q.rotation = euler_from_matrix(rotation_matrix(p.rotation) @ np.diag([-1.0, 1.0, -1.0]))
    return q


def _centre_stitch(pattern: SewingPattern, a: str, b: str) -> Stitch | None:
    for s in pattern.stitches:
        if {s.a.panel, s.b.panel} == {a, b}:
            return s
    return None


def _merge(pattern: SewingPattern, a: str, b: str, seam: Stitch, name: str
           ) -> tuple[Panel, dict[EdgeRef, int], tuple] | None:
    """Panels a and b sewn along `seam`, as one panel in a's 2D frame: (panel, old edge →
    new edge index, (map_a, map_b, seam point, normal towards b)); None if not coplanar."""
    pa, pb = pattern.panels[a], pattern.panels[b]
    ra, rb = rotation_matrix(pa.rotation), rotation_matrix(pb.rotation)
    vb3 = place_points(pb, pb.vertices)
    local = (vb3 - pa.translation) @ ra
    if np.abs(local[:, 2]).max() > 0.5 or np.abs(ra[:, 2] @ rb[:, 2]) < 0.999:
        return None
    vb = local[:, :2]
    ea = seam.a.edge if seam.a.panel == a else seam.b.edge
    eb = seam.b.edge if seam.a.panel == a else seam.a.edge
    # Weld b's seam ends onto a's (they meet up to the file's rounding).
    sa, ta = pa.edges[ea].start, pa.edges[ea].end
    sb, tb = pb.edges[eb].start, pb.edges[eb].end
    if np.linalg.norm(vb[sb] - pa.vertices[ta]) > np.linalg.norm(vb[sb] - pa.vertices[sa]):
        return None  # sewn the wrong way round: not a centre seam of two halves
    gap = max(np.linalg.norm(vb[sb] - pa.vertices[ta]), np.linalg.norm(vb[tb] - pa.vertices[sa]))
    if gap > 1.0:
        return None
    verts = list(pa.vertices)
    vid_b = {sb: ta, tb: sa}
    for i in range(len(vb)):
        if i not in vid_b:
            vid_b[i] = len(verts)
            verts.append(vb[i])
    na, nb = len(pa.edges), len(pb.edges)
    edges: list[Edge] = []
    emap: dict[EdgeRef, int] = {}
    for k in range(1, na):  # a's loop after the seam edge, ending at the seam's start
        i = (ea + k) % na
        emap[EdgeRef(a, i)] = len(edges)
        edges.append(pa.edges[i].copy())
    for k in range(1, nb):  # then b's loop from the seam's start back to its end
        i = (eb + k) % nb
        e = pb.edges[i].copy()
        e.start, e.end = vid_b[e.start], vid_b[e.end]
        emap[EdgeRef(b, i)] = len(edges)
        edges.append(e)
    merged = Panel(name, np.array(verts), edges, pa.translation.copy(), pa.rotation.copy(),
                   pa.label)
    ident = (np.eye(2), np.zeros(2))
    m_b = (ra[:, :2].T @ rb[:, :2], (pb.translation - pa.translation) @ ra[:, :2])
    p0, p1 = pa.vertices[sa], pa.vertices[ta]
    t = (p1 - p0) / max(np.linalg.norm(p1 - p0), 1e-9)
    nrm = np.array([-t[1], t[0]])
    if (vb.mean(0) - p0) @ nrm < 0:
        nrm = -nrm
    return merged, emap, (ident, m_b, p0, nrm)


def _renumber(p: Panel, corners: list[int], ids: tuple[int, ...]) -> Panel | None:
    """`p` with its vertices renumbered so that corner j (a vertex index) gets id ids[j]."""
    n = len(p.vertices)
    if max(ids) >= n:
        return None
    new_of = dict(zip(corners, ids, strict=True))
    free = iter(sorted(set(range(n)) - set(ids)))
    for v in range(n):
        if v not in new_of:
            new_of[v] = next(free)
    verts = np.zeros_like(p.vertices)
    for old, new in new_of.items():
        verts[new] = p.vertices[old]
    edges = [Edge(new_of[e.start], new_of[e.end], e.kind, e.control, e.label) for e in p.edges]
    return Panel(p.name, verts, edges, p.translation.copy(), p.rotation.copy(), p.label)


def _source_type(slot: str, panel_name: str) -> str:
    """The template type whose panel `panel_name` fills `slot` (a registry type without a
    template of its own, e.g. a composed one, takes its panels' slots from these)."""
    from .. import templates

    reg = load_registry()
    return next(t for t in templates.TEMPLATE_TYPES
                if reg.types[t].get(panel_name, {}).get("slot") == slot)


# Designs drawn per template to find where its slot outlines are anchored (fixed seed).
_ANCHOR_DESIGNS = 16
_ANCHOR_SEED = 20240613


@lru_cache(maxsize=64)
def _anchors(slot: str, panel_name: str) -> tuple[tuple[tuple[int, ...], float], ...]:
    """Per axis (x, y) of the canonical layout: the slot corners (indices into the slot
    edges) whose mean coordinate our template keeps fixed over its designs, and that
    value (cm). E.g. a shirt front's centre-neck x, its neck points' y; a skirt's waist
    corners' y; a sleeve's armhole corner x and its cuff's centre y.

    The training outlines sit in these frames (the builders draw every design from such
    a point), so a foreign panel placed the same way lands where the encoder and the slot's
    UV frame expect it. Found from designs, not written per slot: one corner or the
    midpoint of two, whichever moves least."""
    from .. import templates
    from ..encoding.sampling import slot_samples
    from ..panels import slots_of

    src = _source_type(slot, panel_name)
    rng = np.random.default_rng(_ANCHOR_SEED)
    corners = []
    for _ in range(_ANCHOR_DESIGNS):
        p = templates.sample(src, rng)
        a = slots_of(p)[panel_name]
        corners.append(slot_samples(p.panels[panel_name], a, 2)[:, 0])
    c = np.stack(corners)  # (designs, l, 2) cm, canonical
    k = c.shape[1]
    sets = [(i,) for i in range(k)] + [(i, j) for i in range(k) for j in range(i + 1, k)]
    out = []
    for axis in (0, 1):
        spread = [float(c[:, list(s), axis].mean(1).std()) for s in sets]
        # Ties (several points fixed) go to the first: single corners before midpoints.
        best = next(s for s, v in zip(sets, spread, strict=True) if v <= min(spread) + 1e-6)
        out.append((best, float(c[:, list(best), axis].mean())))
    # The direction between two corners that turns least over the designs (a sleeve's
    # cuff, a skirt's waist ends, a shirt's neck points), among pairs far enough apart.
    pairs = [s for s in sets if len(s) == 2
             and np.linalg.norm(c[:, s[1]] - c[:, s[0]], axis=1).min() > 5.0]
    turn = []
    for i, j in pairs:
        d = c[:, j] - c[:, i]
        ang = np.arctan2(d[:, 1], d[:, 0])
        turn.append(float(np.abs(np.angle(np.exp(1j * (ang - ang[0])))).max()))
    i, j = next(p for p, v in zip(pairs, turn, strict=True) if v <= min(turn) + 1e-6)
    d = (c[:, j] - c[:, i]).mean(0)
    out.append(((i, j), float(np.arctan2(d[1], d[0]))))
    return tuple(out)


def _frame_to_reference(panel: Panel, ids: tuple[int, ...],
                        anchors: tuple[tuple[tuple[int, ...], float], ...]
                        ) -> tuple[np.ndarray, np.ndarray]:
    """The rigid in-plane move x ↦ R·x + t (R (2, 2) a rotation, t (2,) cm) of a slot
    panel's own 2D frame (slot corners at vertex ids `ids`) into the frame our templates
    draw that slot in: turned so its anchor direction, and shifted so its anchor points,
    lie where ours do (see `_anchors`).

    A panel's 2D frame is a free choice of its file (GarmentCode puts the origin at a
    bottom corner, y up from the hem or the waist, and cuts two of the four sleeve panels
    with the cuff on the other side), made up for by its 3D placement. The encoder sees
    panel-local samples, and the masks are drawn in each slot's UV frame, so the frame
    must be the one the training data use."""
    from ..uv.frames import is_mirrored

    # Worked out in the canonical layout the encoder sees (a clockwise loop mirrored in x:
    # GarmentCode draws back panels clockwise with no 3D turn, we turn them 180° about y).
    fx = np.diag([-1.0, 1.0]) if is_mirrored(panel) else np.eye(2)
    corners = panel.vertices[list(ids)] @ fx
    (i, j), direction = anchors[2]
    d = corners[j] - corners[i]
    a = direction - np.arctan2(d[1], d[0])
    r = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    corners = corners @ r.T
    t = np.array([value - corners[list(which), axis].mean()
                  for axis, (which, value) in enumerate(anchors[:2])])
    # Back in the panel's own layout: x ↦ fx·(r·fx·x + t), still a rotation.
    return fx @ r @ fx, fx @ t


def _move_frame(p: Panel, r: np.ndarray, t: np.ndarray) -> Panel:
    """The same cloth in 3D with its 2D frame moved by x ↦ r·x + t (r a rotation).

    Edge curvature is stored relative to each edge (control points along/across it, arc
    radius and sides), so only the vertices move; the 3D rotation and translation take
    the inverse move, so every 3D point stays where it was."""
    from ..pattern.geometry import euler_from_matrix

    q = p.copy()
    q.vertices = p.vertices @ r.T + t
    r3 = rotation_matrix(p.rotation).copy()
    block = np.eye(3)
    block[:2, :2] = r.T
    r3 = r3 @ block
    q.rotation = euler_from_matrix(r3)
    q.translation = p.translation - r3[:, :2] @ t
    return q


# ---- the matcher --------------------------------------------------------------------------

def _by_side(roles: list[PanelRole], n: int) -> list[PanelRole]:
    """Skirt panels in azimuth order, starting at the front centre, going to the wearer's
    right (−x) as skirt_4's front, right, back, left: angle of the centre about the garment."""
    cx = np.mean([r.centre[0] for r in roles])
    cz = np.mean([r.centre[2] for r in roles])
    ang = [(np.degrees(np.arctan2(-(r.centre[0] - cx), r.centre[2] - cz)) % 360.0, r.panel)
           for r in roles]
    start = min(ang, key=lambda a: min(a[0], 360 - a[0]))
    ordered = sorted(ang, key=lambda a: (a[0] - start[0]) % 360.0)
    return [next(r for r in roles if r.panel == name) for _, name in ordered]


_SKIRTS = {2: ("skirt_front", "skirt_back"),
           4: ("skirt4_front", "skirt4_right", "skirt4_back", "skirt4_left"),
           8: ("skirt8_front", "skirt8_right_2", "skirt8_right_1", "skirt8_right_0",
               "skirt8_back", "skirt8_left_0", "skirt8_left_1", "skirt8_left_2")}
# Parts placed by a key of their PanelRole: (role, group, key, key → slot, what is needed).
_KEYED = (
    ("sleeve", "sleeves", lambda r: (r.side, r.lr),
     {("front", "left"): "sleeve_lf", ("back", "left"): "sleeve_lb",
      ("front", "right"): "sleeve_rf", ("back", "right"): "sleeve_rb"},
     "a front and a back panel per arm"),
    ("hood", "hood", lambda r: r.lr, {"left": "hood_left", "right": "hood_right"},
     "a left and a right panel"),
    ("pants", "pants", lambda r: (r.side, r.lr),
     {("front", "left"): "pants_front_left", ("back", "left"): "pants_back_left",
      ("front", "right"): "pants_front_right", ("back", "right"): "pants_back_right"},
     "a front and a back panel per leg"),
    ("waistband", "waistband", lambda r: r.side, {"front": "wb_front", "back": "wb_back"},
     "a front and a back panel"),
)


# Corner vertex ids per slot panel, by pattern topology: while a user drags points of a
# GarmentCode garment, its corners stay the vertices they were (a refit costs 0.1–0.4 s).
_CORNERS: LRU[dict[str, list[int]]] = LRU(64)


def _topology(pattern: SewingPattern, rtype: str) -> tuple:
    return (rtype, tuple((n, tuple((e.start, e.end) for e in p.edges),
                          tuple(np.round(p.rotation, 3))) for n, p in pattern.panels.items()),
            tuple((s.a, s.b) for s in pattern.stitches))


def bridge_darts(pattern: SewingPattern) -> tuple[SewingPattern, int]:
    """The pattern with every dart bridged, and how many there were.

    A dart is two consecutive edges of one panel sewn to each other (GarmentCode's waist
    and bust darts: mouth → tip → mouth). Our templates have none, so no slot outline
    the encoder knows has the notch: the two legs become one straight edge across the
    mouth and the tip vertex goes; every other edge and vertex keeps its place."""
    firsts: dict[str, set[int]] = {}
    dart_stitches = set()
    for k, st in enumerate(pattern.stitches):
        if st.a.panel != st.b.panel or st.a.panel not in pattern.panels:
            continue
        p = pattern.panels[st.a.panel]
        n = len(p.edges)
        i, j = st.a.edge, st.b.edge
        first = i if (i + 1) % n == j else j if (j + 1) % n == i else None
        if first is None or n < 5 or p.edges[first].end != p.edges[(first + 1) % n].start:
            continue
        if (first + 1) % n in firsts.get(st.a.panel, set()) or (first - 1) % n in firsts.get(
                st.a.panel, set()):
            continue  # legs shared with another dart: not a plain V
        firsts.setdefault(st.a.panel, set()).add(first)
        dart_stitches.add(k)
    if not dart_stitches:
        return pattern, 0
    panels: dict[str, Panel] = {}
    emap: dict[EdgeRef, EdgeRef] = {}
    for name, p in pattern.panels.items():
        fs = firsts.get(name, set())
        n = len(p.edges)
        legs = {(f + 1) % n for f in fs}
        tips = {p.edges[f].end for f in fs}
        keep = [v for v in range(len(p.vertices)) if v not in tips]
        vid = {old: new for new, old in enumerate(keep)}
        edges: list[Edge] = []
        for i, e in enumerate(p.edges):
            if i in legs:
                continue
            if i in fs:
                edges.append(Edge(vid[e.start], vid[p.edges[(i + 1) % n].end], label=e.label))
                continue
            emap[EdgeRef(name, i)] = EdgeRef(name, len(edges))
            edges.append(Edge(vid[e.start], vid[e.end], e.kind, e.control, e.label))
        panels[name] = Panel(name, p.vertices[keep], edges, p.translation.copy(),
                             p.rotation.copy(), p.label)
    stitches = [Stitch(emap[st.a], emap[st.b], st.right_wrong)
                for k, st in enumerate(pattern.stitches)
                if k not in dart_stitches and st.a in emap and st.b in emap]
    out = dataclasses.replace(pattern, panels=panels, stitches=stitches)
    return out, len(dart_stitches)


def match_slots(pattern: SewingPattern, reg: Registry | None = None) -> SlotMatch:
    """Map every panel to a slot by structure (see the module doc); never raises."""
    reg = reg or load_registry()
    t = match_type(pattern, reg)
    if t is not None:
        return SlotMatch(pattern, pattern, t,
                         {p: d["slot"] for p, d in reg.types[t].items()}, direct=True)
    original = pattern
    pattern, n_darts = bridge_darts(pattern)
    roles = panel_roles(pattern, registry_roles=False)
    by_role: dict[str, list[PanelRole]] = {}
    for r in roles.values():
        by_role.setdefault(r.role, []).append(r)
    out = SlotMatch(original, None, None)
    if n_darts:
        out.notes.append(f"darts: {n_darts} bridged for the model (the slots have none; "
                         "the garment is shown without their shaping)")

    def refuse(part: str, panels: list[str], why: str) -> None:
        out.parts.append(f"{_PLURAL.get(part, part)}: {why}")
        for n in panels:
            out.reasons.setdefault(n, f"{_PLURAL.get(part, part)}: {why}")

    for role in ("cuff", "collar", "insert", ""):
        if by_role.get(role):
            refuse(role, [r.panel for r in by_role[role]], "no slot" if role else
                   "no slot (part not recognised)")
    # Groups and the (role, side, lr) → slot-panel plan, in the registry's own terms.
    plan: list[tuple[str, list[str]]] = []  # (slot role key, original panels)
    groups: list[str] = []
    torso = by_role.get("torso", [])
    lower = by_role.get("skirt", []) + by_role.get("pants", [])
    if torso:
        fronts = [r for r in torso if r.side == "front"]
        backs = [r for r in torso if r.side == "back"]
        open_front = (len(fronts) == 2
                      and _centre_stitch(pattern, *[r.panel for r in fronts]) is None)
        if len(backs) not in (1, 2) or len(fronts) not in (1, 2):
            refuse("torso", [r.panel for r in torso], f"{len(fronts)} front and {len(backs)} "
                   "back panels; the torso slots need one or two (halves) of each")
        elif open_front and lower:
            refuse("torso", [r.panel for r in torso],
                   "an open front over a skirt or pants has no slot")
        elif open_front:
            groups.append("jacket")
            left = [r for r in fronts if r.lr == "left"]
            right = [r for r in fronts if r.lr == "right"]
            if len(left) != 1 or len(right) != 1:
                refuse("torso", [r.panel for r in fronts], "open front halves not left/right")
            else:
                plan += [("jacket_front_left", [left[0].panel]),
                         ("jacket_front_right", [right[0].panel]),
                         ("jacket_back", _halves(backs))]
        else:
            g = "bodice" if lower else "shirt"
            groups.append(g)
            plan += [(f"{g}_front", _halves(fronts)), (f"{g}_back", _halves(backs))]
    skirts = by_role.get("skirt", [])
    if skirts and by_role.get("pants"):
        refuse("skirt", [r.panel for r in skirts + by_role["pants"]],
               "skirt and pants panels together")
    elif skirts and _levels(skirts) > 1:
        refuse("skirt", [r.panel for r in skirts], f"a skirt of {_levels(skirts)} levels has "
               "no slot (the skirt slots are one level of 2, 4 or 8 panels)")
    elif skirts:
        n = len(skirts)
        if n in _SKIRTS:
            groups.append(f"skirt_{n}")
            plan += [(s, [r.panel]) for s, r in zip(_SKIRTS[n], _by_side(skirts, n), strict=True)]
        else:
            refuse("skirt", [r.panel for r in skirts], f"{n} skirt panels; the skirt slots have "
                   "2, 4 or 8 (multi-level skirts have none)")
    for role, group, key, want, need in _KEYED:
        got = by_role.get(role, [])
        if not got or (role == "pants" and skirts):
            continue
        keyed = {key(r): r.panel for r in got}
        if len(got) == len(want) and set(keyed) == set(want):
            groups.append(group)
            plan += [(slot, [keyed[k]]) for k, slot in want.items()]
        else:
            refuse(role, [r.panel for r in got], f"{len(got)} {role} panels; the {group} slots "
                   f"need {need}")
    if out.parts:
        return out
    rtype = next((t for t in reg.types if set(reg.type_groups(t)) == set(groups)), None)
    if rtype is None:
        msg = "no garment type combines the groups " + ", ".join(groups)
        out.parts.append(msg)
        out.reasons = dict.fromkeys(pattern.panels, msg)
        return out
    slot_name = {d["slot"]: name for name, d in reg.types[rtype].items()}
    corners = _CORNERS.get(_topology(pattern, rtype), dict)
    panels: dict[str, Panel] = {}
    emap: dict[EdgeRef, EdgeRef] = {}
    dropped: set[int] = set()
    for slot, origin in plan:
        name = slot_name[slot]
        if len(origin) == 2:
            seam = _centre_stitch(pattern, *origin)
            joined = _merge(pattern, origin[0], origin[1], seam, name) if seam else None
            if seam is None or joined is None:
                refuse(roles[origin[0]].role, origin, f"the halves {origin[0]} and {origin[1]} "
                       "are not sewn flat along a centre seam")
                continue
            cand_panel, em, halves = joined
            dropped.add(pattern.stitches.index(seam))
            out._halves[name] = halves
            out.merged[name] = list(origin)
        else:
            src = pattern.panels[origin[0]]
            cand_panel = Panel(name, src.vertices.copy(), [e.copy() for e in src.edges],
                          src.translation.copy(), src.rotation.copy(), src.label)
            em = {EdgeRef(origin[0], i): i for i in range(len(src.edges))}
            out.merged[name] = list(origin)
        ref = _reference(slot, name)
        ids = tuple(reg.types[rtype][name]["starts"])
        ref_pts = _frame_2d(ref, place_points(ref, ref.vertices[list(ids)]))
        ref_box = _frame_2d(ref, place_points(ref, panel_outline(ref, 8)))
        ref_sense = np.sign(signed_area(ref_box))
        cand_box = _frame_2d(ref, place_points(cand_panel, panel_outline(cand_panel, 8)))
        if np.sign(signed_area(cand_box)) != ref_sense:
            cand_panel = _mirror_local(cand_panel)
            if name in out._halves:
                ma, mb, p0, nrm = out._halves[name]
                flip = np.diag([-1.0, 1.0])
                out._halves[name] = ((flip @ ma[0], flip @ ma[1]), (flip @ mb[0], flip @ mb[1]),
                                     flip @ p0, flip @ nrm)
            else:
                out._halves[name] = ((np.diag([-1.0, 1.0]), np.zeros(2)),)
        starts = [e.start for e in cand_panel.edges]
        cand = _frame_2d(ref, place_points(cand_panel, cand_panel.vertices[starts]))
        if name in corners:  # same loops as the last fit: an edit moved points, not corners
            picked, misfit = corners[name], 0.0
        else:
            # Normalised by the corners' own boxes: a curved hem or waist bulges past them.
            pen = _vertex_penalties(cand_panel)
            picks, misfit = _fit_turned(cand, cand, ref_pts, ref_pts, pen)
            picked = [starts[i] for i in picks]
        renum = _renumber(cand_panel, picked, ids) if len(starts) >= len(ids) else None
        if misfit <= MAX_CORNER_MISFIT and renum is not None:
            corners[name] = picked
        if misfit > MAX_CORNER_MISFIT or renum is None:
            refuse(roles[origin[0]].role, origin, f"{', '.join(origin)} do not have the shape "
                   f"of slot {slot} (corner misfit {misfit:.2f})")
            continue
        # The slot panel's 2D frame is the reference's (see _frame_to_reference); the
        # split-back maps learn the move.
        rot, shift = _frame_to_reference(renum, ids, _anchors(slot, name))
        renum = _move_frame(renum, rot, shift)
        out._halves[name] = _then(out._halves.get(name, ((np.eye(2), np.zeros(2)),)),
                                  rot, shift)
        panels[name] = renum
        for old, new in em.items():
            emap[old] = EdgeRef(name, new)
        for o in origin:
            out.slots[o] = slot
    if out.parts:
        out.slots = {}
        return out
    stitches = []
    for k, s in enumerate(pattern.stitches):
        if k in dropped or s.a not in emap or s.b not in emap:
            continue
        stitches.append(Stitch(emap[s.a], emap[s.b], s.right_wrong))
    order = [n for n in reg.types[rtype] if n in panels]
    sp = SewingPattern(name=pattern.name, panels={n: panels[n] for n in order},
                       stitches=stitches, properties=dict(pattern.properties),
                       garment_type=rtype)
    if match_type(sp, reg) != rtype:
        msg = f"the slot panels made from it do not fit {rtype}'s slot edges"
        out.parts.append(msg)
        out.reasons = dict.fromkeys(pattern.panels, msg)
        out.slots = {}
        return out
    out.slot_pattern, out.registry_type = sp, rtype
    return out


def _levels(skirts: list[PanelRole]) -> int:
    """How many tiers the skirt panels hang in: a panel whose top is at (or below) the
    bottom of the tier above starts a new tier. 1 for an ordinary skirt."""
    tiers, floor = 0, np.inf
    for r in sorted(skirts, key=lambda r: -r.top):
        if tiers == 0 or r.top <= floor + 2.0:
            tiers, floor = tiers + 1, r.bottom
        else:
            floor = min(floor, r.bottom)
    return tiers


def _halves(side: list[PanelRole]) -> list[str]:
    """One panel, or the two halves of one (left first)."""
    return [r.panel for r in sorted(side, key=lambda r: r.lr != "left")]
