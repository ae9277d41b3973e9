"""Shared garment components: torso, bodice, jacket fronts, sleeves, hood, skirts, pants.

Every component works in cm in our body frame (see `body_frame`). Flat pieces are first
drawn in *front-view world 2D* (x = world x, y = world height) and then laid in a plane
z = const by `flat_piece`, so that their 3D placement is exact by construction. Panels
keep the local orientation of the reference templates (a back panel with rotation 0 has
a clockwise loop; one turned 180° about y has a counter-clockwise loop), so that every
loop is counter-clockwise seen from outside the garment.

Vertex orders and loops (the tuples below) reproduce the reference templates' vertex
ids and edge loops, which the slot registry indexes.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from . import body_frame as B
from ._build import (
    Piece,
    Point,
    flat_piece,
    make_piece,
    mirror_x,
    pt,
    quad_length,
    solve_increasing,
)

P = Mapping[str, float]  # resolved template parameters

# ---- vertex orders (vertex id → name) and loops (vertex ids in loop order) ----------

TOP_FRONT = ("cf_neck", "r_neck", "r_shoulder", "r_armpit", "r_bot", "l_bot", "l_armpit",
             "l_shoulder", "l_neck")
TOP_BACK = ("r_neck", "r_shoulder", "r_armpit", "r_bot", "l_bot", "l_armpit", "l_shoulder",
            "l_neck")
TOP_BACK_HOOD = TOP_BACK + ("cb_neck",)
JUMP_FRONT = ("cf_neck", "r_neck", "r_shoulder", "r_armpit", "r_bot", "c_bot", "l_bot",
              "l_armpit", "l_shoulder", "l_neck")
JUMP_BACK = ("r_neck", "r_shoulder", "r_armpit", "r_bot", "c_bot", "l_bot", "l_armpit",
             "l_shoulder", "l_neck")
JACKET_RIGHT = ("cf_neck", "r_neck", "r_shoulder", "r_armpit", "r_bot", "cf_bot")
JACKET_LEFT = ("cf_neck", "cf_bot", "l_bot", "l_armpit", "l_shoulder", "l_neck")

LOOP_TOP_FRONT = (0, 1, 2, 3, 4, 5, 6, 7, 8)
LOOP_TOP_BACK = (0, 7, 6, 5, 4, 3, 2, 1)
LOOP_TOP_BACK_HOOD = (8, 7, 6, 5, 4, 3, 2, 1, 0)
LOOP_BODICE_FRONT = (4, 5, 6, 7, 8, 0, 1, 2, 3)
LOOP_BODICE_BACK = (4, 3, 2, 1, 0, 7, 6, 5)
LOOP_JUMP_FRONT = (4, 5, 6, 7, 8, 9, 0, 1, 2, 3)
LOOP_JUMP_BACK = (5, 4, 3, 2, 1, 0, 8, 7, 6)
LOOP_6 = (0, 1, 2, 3, 4, 5)

# Sleeves: front-right and back-left share one vertex order, back-right and front-left
# the other (their local y runs downwards in the world).
SLEEVE_UP = ("wrist_top", "cap_top", "cap_bot", "wrist_bot")
SLEEVE_DOWN = ("wrist_bot", "cap_bot", "cap_top", "wrist_top")
LOOP_SLEEVE_TOP = (0, 3, 2, 1)  # tees and jackets
LOOP_SLEEVE_COMBO = (3, 2, 1, 0)  # dresses and jumpsuits

HOOD_LEFT = ("ft", "bt", "bn", "sn", "fb")
HOOD_RIGHT = ("fb", "sn", "bn", "bt", "ft")
LOOP_HOOD = (0, 4, 3, 2, 1)

# Skirt gore, front view: r = −x, l = +x; for a gore laid around the body, "r"/"l" are
# the local −x/+x sides.
GORE = ("r_top", "l_top", "l_hip", "l_hem", "r_hem", "r_hip")
LOOP_GORE_FRONT = (4, 3, 2, 1, 0, 5)  # skirt_2 / dress front, skirt_8 gores
LOOP_GORE_BACK = (3, 4, 5, 0, 1, 2)  # skirt_2 / dress back (turned 180°)
LOOP_GORE4 = (1, 0, 5, 4, 3, 2)  # skirt_4 front and sides
LOOP_GORE4_BACK = (0, 1, 2, 3, 4, 5)  # skirt_4 back (rotation 0, clockwise)

RECT = ("r_top", "l_top", "l_hem", "r_hem")  # 4-vertex skirt of skirt_waistband / wb dress
LOOP_RECT_FRONT = (3, 2, 1, 0)
LOOP_RECT_BACK = (2, 3, 0, 1)
BAND4 = ("r_top", "l_top", "l_bot", "r_bot")
BAND5 = ("r_top", "l_top", "l_bot", "c_bot", "r_bot")
LOOP_BAND5_FRONT = (4, 3, 2, 1, 0)
LOOP_BAND5_BACK = (2, 3, 4, 0, 1)

LEG = ("c_waist", "s_waist", "s_hem", "i_hem", "crotch")
LOOP_LEG_A = (0, 1, 2, 3, 4)  # Rfront, Lback
LOOP_LEG_B = (4, 3, 2, 1, 0)  # Lfront, Rback

ROT_0 = (0.0, 0.0, 0.0)
ROT_Y180 = (0.0, 180.0, 0.0)
ROT_X180 = (180.0, 0.0, 0.0)
ROT_Z180 = (180.0, 180.0, 0.0)  # = a half turn about z, written as the reference does

MIN_UNDERARM = 3.0  # cm: shortest sleeve underarm seam we cut
HOOD_YAW = 6.0  # degrees the hood halves turn in towards the back


def _mirror_all(pts: dict[str, Point]) -> dict[str, Point]:
    """Add l_* for every r_* point (and vice versa), mirrored about x = 0."""
    out = dict(pts)
    for k, v in pts.items():
        if k.startswith("r_"):
            out.setdefault("l_" + k[2:], mirror_x(v))
        elif k.startswith("l_"):
            out.setdefault("r_" + k[2:], mirror_x(v))
    return out


def _mirror_curves(curves: dict) -> dict:
    """Add the mirrored curve of every edge between r_*/centre points."""
    def flip(n: str) -> str:
        return "l_" + n[2:] if n.startswith("r_") else ("r_" + n[2:] if n.startswith("l_") else n)
    out = dict(curves)
    for (a, b), cs in curves.items():
        key = (flip(a), flip(b))
        if key not in out and (key[1], key[0]) not in out:
            out[key] = [mirror_x(c) for c in cs]
    return out


# ---- torso (shirt, jacket, bodice) -------------------------------------------------


@dataclass
class Torso:
    """Front-view outline of a torso: points and curves of front and back, plus seam lengths."""

    front: dict[str, Point]
    front_curves: dict
    back: dict[str, Point]
    back_curves: dict
    armhole_length: float  # cm, shoulder tip → armpit, same on front and back
    front_neck_length: float  # cm, one half of the front neckline
    back_neck_length: float  # cm, one half of the back neckline (hooded back)
    armpit_x: float  # cm, |x| of the armpit
    shoulder_x: float  # cm, |x| of the shoulder tip
    cf_neck_y: float  # cm, height of the front neckline's centre
    bottom_y: float  # cm, height of the hem / waist seam


def torso(p: P, bottom_y: float, bottom_half: float, *, opening: float = 0.0,
          centre_bottom: bool = False, bottom_drop: float = 0.0) -> Torso:
    """Shirt/bodice outline: neck, shoulders, armholes, sides down to `bottom_y` (cm).

    `bottom_half` is the half width at the bottom edge; `opening` the gap between the two
    halves of an open front (jackets); `bottom_drop` (cm) lowers the bottom edge's
    quadratic control point at the centre, to match a skirt's dipped waist exactly.
    """
    y_np = B.SIDE_NECK_Y
    nw2, sw2, cw2 = p["neck_width"] / 2, p["shoulder_width"] / 2, p["chest_width"] / 2
    y_s = y_np - p["shoulder_slope"]
    y_a = y_s - p["armhole_depth"]
    cf_y = y_np - p["front_neck_depth"]
    o2 = opening / 2
    neck = pt(-nw2, y_np)
    shoulder = pt(-sw2, y_s)
    armpit = pt(-cw2, y_a)
    base = {"r_neck": neck, "r_shoulder": shoulder, "r_armpit": armpit,
            "r_bot": pt(-bottom_half, bottom_y)}
    if centre_bottom:
        base["c_bot"] = pt(0.0, bottom_y)

    # Armhole: concave, bulging towards the body; the same curve front and back.
    e = armpit - shoulder
    perp = np.array([-e[1], e[0]])
    arm_c = shoulder + 0.65 * e + p["armhole_curve"] * perp
    curves: dict = {("r_shoulder", "r_armpit"): [arm_c]}
    if bottom_drop > 0 and not centre_bottom:
        curves[("r_bot", "l_bot")] = [pt(0.0, bottom_y - bottom_drop)]

    # Front neckline from the centre (at x = −o/2) up to the neck point: 0 = V, 1 = round.
    cf = pt(-o2, cf_y)
    mid = (cf + neck) / 2
    corner = pt(-nw2, cf_y)
    neck_c = mid + 0.9 * p["neck_curve"] * (corner - mid)
    front = _mirror_all({**base, "cf_neck": cf})
    fcurves = dict(curves)
    if p["neck_curve"] > 1e-3:
        fcurves[("cf_neck", "r_neck")] = [neck_c]
    fcurves = _mirror_curves(fcurves)
    front_neck_len = quad_length(cf, fcurves.get(("cf_neck", "r_neck"), []), neck)

    back = _mirror_all(dict(base))
    db = p["back_neck_depth"]
    back["cb_neck"] = pt(0.0, y_np - db)
    bcurves = _mirror_curves(dict(curves))
    bcurves[("r_neck", "l_neck")] = [pt(0.0, y_np - 2 * db)]
    return Torso(front, fcurves, back, bcurves,
                 armhole_length=quad_length(shoulder, [arm_c], armpit),
                 front_neck_length=front_neck_len,
                 back_neck_length=float(np.hypot(nw2, db)),
                 armpit_x=cw2, shoulder_x=sw2, cf_neck_y=cf_y, bottom_y=bottom_y)


def _front_anchor(t: Torso) -> tuple[float, float, float]:
    return (0.0, B.ARMPIT_Y, B.front_plane(t.bottom_y, B.SIDE_NECK_Y))


def _back_anchor(t: Torso) -> tuple[float, float, float]:
    return (0.0, B.ARMPIT_Y, B.back_plane(t.bottom_y, B.SIDE_NECK_Y))


def shirt_front(t: Torso, name: str = "front") -> Piece:
    """The one-piece front of a tee (9 vertices)."""
    return flat_piece(name, t.front, TOP_FRONT, LOOP_TOP_FRONT, t.front_curves, ROT_0,
                      _front_anchor(t))


def shirt_back(t: Torso, hood: bool, name: str = "back") -> Piece:
    """The back of a tee/jacket (8 vertices; 9 with the hood's centre-back neck point)."""
    if hood:
        curves = {k: v for k, v in t.back_curves.items() if k != ("r_neck", "l_neck")}
        return flat_piece(name, t.back, TOP_BACK_HOOD, LOOP_TOP_BACK_HOOD, curves, ROT_0,
                          _back_anchor(t))
    return flat_piece(name, t.back, TOP_BACK, LOOP_TOP_BACK, t.back_curves, ROT_0,
                      _back_anchor(t))


def jacket_fronts(t: Torso, opening: float) -> tuple[Piece, Piece]:
    """The two halves of an open front, their centre edges `opening` cm apart."""
    o2 = opening / 2
    bot_y = t.front["r_bot"][1]
    right = {k: v for k, v in t.front.items() if not k.startswith("l_")}
    right["cf_bot"] = pt(-o2, bot_y)
    left = {k: v for k, v in t.front.items() if not k.startswith("r_")}
    left["cf_neck"] = mirror_x(t.front["cf_neck"])
    left["cf_bot"] = pt(o2, bot_y)
    lcurves = {}
    rcurves = {}
    for (a, b), cs in t.front_curves.items():
        if a.startswith("l_") or b.startswith("l_"):
            lcurves[(a, b)] = cs
        else:
            rcurves[(a, b)] = cs
    fr = flat_piece("front_right", right, JACKET_RIGHT, LOOP_6, rcurves, ROT_0, _front_anchor(t))
    fl = flat_piece("front_left", left, JACKET_LEFT, LOOP_6, lcurves, ROT_0, _front_anchor(t))
    return fr, fl


def bodice_front(t: Torso, split: bool, name: str) -> Piece:
    """Dress/jumpsuit bodice front; `split` adds the centre waist vertex where legs attach."""
    if split:
        return flat_piece(name, t.front, JUMP_FRONT, LOOP_JUMP_FRONT, t.front_curves, ROT_0,
                          _front_anchor(t))
    return flat_piece(name, t.front, TOP_FRONT, LOOP_BODICE_FRONT, t.front_curves, ROT_0,
                      _front_anchor(t))


def bodice_back(t: Torso, split: bool, name: str) -> Piece:
    """Dress/jumpsuit bodice back, turned 180° about y as the reference lays it."""
    if split:
        return flat_piece(name, t.back, JUMP_BACK, LOOP_JUMP_BACK, t.back_curves, ROT_Y180,
                          _back_anchor(t))
    return flat_piece(name, t.back, TOP_BACK, LOOP_BODICE_BACK, t.back_curves, ROT_Y180,
                      _back_anchor(t))


# ---- sleeves -----------------------------------------------------------------------


def sleeves(p: P, t: Torso, combo_loop: bool) -> list[Piece]:
    """Four flat sleeve pieces (front/back × right/left) around the horizontal arms.

    The cap's length equals the armhole's; the sleeve height at the cap follows from it.
    In sleeve coordinates u runs from the cap's top corner out along the arm, v up from
    the arm axis; the cap bulges towards the body (−u).
    """
    k = p["armhole_curve"]
    ls = p["sleeve_length"]
    tan_a = math.tan(math.radians(p["sleeve_angle"]))

    def cap(h: float) -> tuple[Point, Point, Point]:
        dx = min(h * tan_a, ls - MIN_UNDERARM)
        b, top = pt(dx, -h / 2), pt(0.0, h / 2)
        e = top - b
        c = b + 0.3 * e + k * np.array([-e[1], e[0]])
        return b, c, top

    target = t.armhole_length
    def cap_length(h: float) -> float:
        b, c, top = cap(h)
        return quad_length(b, [c], top)

    h = solve_increasing(cap_length, target, 1.0, 2.0 * target, iters=40)
    cb, cc, ct = cap(h)
    wc = p["cuff_ratio"] * h
    uv = {"cap_top": ct, "cap_bot": cb, "wrist_top": pt(ls, wc / 2), "wrist_bot": pt(ls, -wc / 2)}
    # How far the cap reaches in past its top corner, so the piece clears the torso.
    ts = np.linspace(0, 1, 65)[:, None]
    bez = (1 - ts) ** 2 * cb + 2 * ts * (1 - ts) * cc + ts ** 2 * ct
    reach = max(0.0, -float(bez[:, 0].min()))
    x0 = max(t.armpit_x, t.shoulder_x) + 2.0 + reach
    z_front, z_back = B.sleeve_planes(x0 - reach, x0 + ls)
    loop = LOOP_SLEEVE_COMBO if combo_loop else LOOP_SLEEVE_TOP
    out = []
    for side, sx in (("r", -1.0), ("l", 1.0)):
        def world(q: Point, sx: float = sx) -> Point:
            return pt(sx * (x0 + q[0]), B.ARM_Y + q[1])
        wpts = {n: world(q) for n, q in uv.items()}
        curves = {("cap_bot", "cap_top"): [world(cc)]}
        for fb, z in (("f", z_front), ("b", z_back)):
            if side == "r":
                rot, names = (ROT_0, SLEEVE_UP) if fb == "f" else (ROT_X180, SLEEVE_DOWN)
            else:
                rot, names = (ROT_Z180, SLEEVE_DOWN) if fb == "f" else (ROT_Y180, SLEEVE_UP)
            out.append(flat_piece(f"{side}{fb}sleeve", wpts, names, loop, curves, rot,
                                  (sx * x0, B.ARM_Y, z)))
    return out


# ---- hood --------------------------------------------------------------------------


def hood(p: P, t: Torso) -> list[Piece]:
    """Two hood halves in the planes x = ±HOOD_X beside the head, facing outwards.

    Profile coordinates: p forward (world +z), q up, origin at the front of the neckline.
    The neckline edges are cut to the torso's front and back neckline halves.
    """
    lf, lb = t.front_neck_length, t.back_neck_length
    al, be = math.radians(50.0), math.radians(12.0)
    fb = pt(0.0, 0.0)
    sn = fb + lf * np.array([-math.cos(al), math.sin(al)])
    bn = sn + lb * np.array([-math.cos(be), -math.sin(be)])
    hgt = p["hood_height"]
    ft = pt(2.0, hgt)
    bt = pt(2.0 - p["hood_top"], hgt)
    p_back = min(bn[0], bt[0]) - p["hood_depth"]
    m = pt(p_back, (bn[1] + bt[1]) / 2)
    ctrl = 2 * m - (bn + bt) / 2  # the quadratic passes through m at t = ½
    prof = {"fb": fb, "sn": sn, "bn": bn, "bt": bt, "ft": ft}
    z_fb = B.HEAD_CENTRE_Z - (p_back + ft[0]) / 2  # centre the hood's depth on the head
    y_fb = t.cf_neck_y + 4.0  # keeps the hood's lower edge off the shoulders
    out = []
    # Left: local (−p, q), Ry(90) maps local x → −z. Right: local (−p, −q), Rz(180)·Ry(90).
    # The halves converge a little towards the back, as a hood wraps the head; this also
    # keeps the hood's back neckline running against the torso's, not square to it.
    yaw = 90.0 + HOOD_YAW
    for name, names, qs, rot, x in (("Lhood", HOOD_LEFT, 1.0, (0.0, yaw, 0.0), B.HOOD_X),
                                    ("Rhood", HOOD_RIGHT, -1.0, (0.0, yaw, 180.0), -B.HOOD_X)):
        local = {k: pt(-v[0], qs * v[1]) for k, v in prof.items()}
        curves = {("bn", "bt"): [pt(-ctrl[0], qs * ctrl[1])]}
        out.append(make_piece(name, local, names, LOOP_HOOD, curves, rot, (x, y_fb, z_fb)))
    return out


# ---- skirts ------------------------------------------------------------------------


def _arc_drop(chord: float, half_angle: float) -> float:
    """Control-point drop (cm) of a quadratic across `chord` whose end tangents dip by
    `half_angle` (rad): the tangents' crossing, so the edge meets the seams square."""
    half_angle = min(abs(half_angle), math.radians(25.0))
    return 0.5 * chord * math.tan(half_angle)


@dataclass
class GoreShape:
    """A symmetric skirt gore in its own front view: origin at the top centre, y up (cm)."""

    pts: dict[str, Point]
    curves: dict
    hip_depth: float
    length: float  # cm, top corners to hem corners (vertical)
    centre_length: float  # cm, top corners down to the hem's lowest point, at the centre


def _side_length(centre_length: float, shape_of, lo: float) -> float:
    """Side height (cm) whose curved hem reaches `centre_length` at the centre.

    `shape_of(side)` gives (hem width, seam spread, seam height above the hem) in cm.
    """
    def centre(side: float) -> float:
        hem_w, s, h = shape_of(side)
        return side + 0.5 * _arc_drop(hem_w, math.atan2(s, h))

    return solve_increasing(centre, centre_length, lo, centre_length, iters=40)


def gore(top_w: float, hip_w: float, hem_w: float, hip_depth: float, centre_length: float,
         curve_top: bool = True, side_length: float | None = None) -> GoreShape:
    """Gore with its waist and hem curved as arcs square to the side seams (cm).

    `centre_length` is measured at the centre, from the top corners to the hem, so the
    flared hem's dip (its centre hangs lower than its corners) stays within it; gores
    sewn to a wider one pass its `side_length` instead, so that their seams match.
    """
    t = (hip_w - top_w) / 2
    s = (hem_w - hip_w) / 2
    if side_length is None:
        length = _side_length(centre_length, lambda side: (hem_w, s, side - hip_depth),
                              min(hip_depth + 3.0, centre_length))
    else:
        length = side_length
    pts = {"r_top": pt(-top_w / 2, 0), "r_hip": pt(-hip_w / 2, -hip_depth),
           "r_hem": pt(-hem_w / 2, -length)}
    pts = _mirror_all(pts)
    curves: dict = {}
    if curve_top:
        d = _arc_drop(top_w, math.atan2(t, hip_depth))
        if d > 1e-3:
            curves[("l_top", "r_top")] = [pt(0.0, -d)]
    d = _arc_drop(hem_w, math.atan2(s, length - hip_depth))
    if d > 1e-3:
        curves[("r_hem", "l_hem")] = [pt(0.0, -length - d)]
    return GoreShape(pts, curves, hip_depth, length, length + d / 2)


def gore_piece(name: str, g: GoreShape, loop: tuple[int, ...], yaw: float, tilt: float,
               top_y: float, back_rotation: bool = False) -> Piece:
    """Lay a gore (local = its front view) facing azimuth `yaw` (deg, 0 = front), leaning
    out by `tilt` (deg) towards the hem, its top centre at height `top_y`, clear of the body.

    `back_rotation` keeps the reference's rotation-0 back panel (a clockwise loop, facing
    −z) instead of turning the gore 180° about y.
    """
    rotation = (tilt, 0.0, 0.0) if back_rotation else (-tilt, yaw, 0.0)
    # The tilted panel spans cos(tilt) of its length in height.
    bottom_y = top_y - g.centre_length * math.cos(math.radians(tilt))
    r = B.cone_plane(yaw, top_y, bottom_y, tilt)
    a = math.radians(yaw)
    return make_piece(name, g.pts, GORE, loop, g.curves, rotation,
                      (r * math.sin(a), top_y, r * math.cos(a)))


def gore_front_back(g: GoreShape, top_y: float, names=("front", "back")) -> list[Piece]:
    """Front and back of a 2-panel skirt: flat at z = ±HIP_Z, the back turned 180° about y."""
    world = {k: v + pt(0, top_y) for k, v in g.pts.items()}
    wcurves = {k: [c + pt(0, top_y) for c in v] for k, v in g.curves.items()}
    lo = top_y - g.centre_length
    f = flat_piece(names[0], world, GORE, LOOP_GORE_FRONT, wcurves, ROT_0,
                   (0.0, top_y, B.front_plane(lo, top_y)))
    b = flat_piece(names[1], world, GORE, LOOP_GORE_BACK, wcurves, ROT_Y180,
                   (0.0, top_y, B.back_plane(lo, top_y)))
    return [f, b]


def cone_tilt(g: GoreShape, n: int) -> float:
    """Tilt (deg) of gores laid on a cone that the flared skirt would roughly form."""
    s = (g.pts["l_hem"][0] - g.pts["l_hip"][0])
    slant = math.hypot(g.length - g.hip_depth, s)
    return math.degrees(math.asin(min(0.7, max(0.0, n * s / (math.pi * slant)))))


def rect_skirt(top_w: float, hem_for, centre_length: float, top_y: float,
               names: tuple[str, str] = ("skirt_front", "skirt_back")) -> list[Piece]:
    """The 4-vertex skirt front/back hanging from a waistband (straight top, curved hem).

    `hem_for(side_length)` gives the hem width (cm) for a side height; `centre_length`
    is measured at the centre, down to the hem's lowest point.
    """
    def shape(side: float) -> tuple[float, float, float]:
        hem = hem_for(side)
        return hem, (hem - top_w) / 2, side

    length = _side_length(centre_length, shape, 0.6 * centre_length)
    hem_w = hem_for(length)
    pts = _mirror_all({"r_top": pt(-top_w / 2, top_y), "r_hem": pt(-hem_w / 2, top_y - length)})
    s = (hem_w - top_w) / 2
    curves: dict = {}
    d = _arc_drop(hem_w, math.atan2(s, length))
    if d > 1e-3:
        curves[("r_hem", "l_hem")] = [pt(0.0, top_y - length - d)]
    lo = top_y - length - d / 2
    f = flat_piece(names[0], pts, RECT, LOOP_RECT_FRONT, curves, ROT_0,
                   (0.0, top_y, B.front_plane(lo, top_y)))
    b = flat_piece(names[1], pts, RECT, LOOP_RECT_BACK, curves, ROT_Y180,
                   (0.0, top_y, B.back_plane(lo, top_y)))
    return [f, b]


def waistband(width: float, height: float, centre_y: float, split: bool) -> list[Piece]:
    """Back and front waistband: `width` per panel, `height` tall, centred at `centre_y` (cm)."""
    pts = _mirror_all({"r_top": pt(-width / 2, centre_y + height / 2),
                       "r_bot": pt(-width / 2, centre_y - height / 2)})
    lo, hi = centre_y - height / 2, centre_y + height / 2
    zf, zb = B.front_plane(lo, hi), B.back_plane(lo, hi)
    if split:
        pts["c_bot"] = pt(0.0, centre_y - height / 2)
        f = flat_piece("wb_front", pts, BAND5, LOOP_BAND5_FRONT, {}, ROT_0,
                       (0.0, centre_y, zf))
        b = flat_piece("wb_back", pts, BAND5, LOOP_BAND5_BACK, {}, ROT_Y180,
                       (0.0, centre_y, zb))
    else:
        f = flat_piece("wb_front", pts, BAND4, LOOP_RECT_FRONT, {}, ROT_0,
                       (0.0, centre_y, zf))
        b = flat_piece("wb_back", pts, BAND4, LOOP_RECT_BACK, {}, ROT_Y180,
                       (0.0, centre_y, zb))
    return [b, f]


# ---- pants -------------------------------------------------------------------------


def _outseam(total: float, hip_depth: float, bulge: float) -> list[Point]:
    """Cubic controls of a side seam (0,0) → (0,−total) bulging out by `bulge` at the hip."""
    if bulge < 0.05:
        return []
    y1, y2 = -0.75 * hip_depth, -min(2.2 * hip_depth, 0.75 * total)

    def reach(beta: float) -> float:
        ts = np.linspace(0, 1, 129)
        x = 3 * ts * (1 - ts) ** 2 * (-beta) + 3 * ts ** 2 * (1 - ts) * (-0.25 * beta)
        return -float(x.min())

    beta = solve_increasing(reach, bulge, 0.0, 10.0 * bulge + 1.0)
    return [pt(-beta, y1), pt(-0.25 * beta, y2)]


LEG_SPREAD_CM = 12.0  # how much further apart legs that widen may be laid (cm)


def legs(p: P, waist_w: float, top_y: float) -> list[Piece]:
    """Four pant-leg pieces (front/back × right/left) hanging from `top_y` (cm).

    Piece coordinates: x from the side seam (0) in towards the crotch, y down from the
    top. Front and back share the side seam and the inseam's shape, so both seams match.
    """
    # The crotch point is cut a little below the body's crotch, wherever the top sits.
    rise = top_y - (B.CROTCH_Y - p["crotch_drop"])
    inseam = p["inseam"]
    total = rise + inseam
    hip_depth = min(max(top_y - B.HIP_Y, 6.0), rise - 4.0)
    # At least a little hip curve: the reference cuts the side seam curved.
    bulge = max(1.0, p["hip_girth"] / 4 - waist_w)
    out_ctrl = _outseam(total, hip_depth, bulge)
    front_x = waist_w + p["front_crotch"]
    back_x = waist_w + p["back_crotch"]
    # The inseam may taper in or out, by at most a quarter / half of its length.
    taper = float(np.clip(front_x - p["leg_width"], -0.5 * inseam, 0.25 * inseam))
    pieces = []
    for tag, cx, ext, z, rot_r, rot_l, loop_r, loop_l in (
            ("front", front_x, p["front_crotch"], B.front_plane(top_y - total, top_y), ROT_0,
             ROT_0, LOOP_LEG_A, LOOP_LEG_B),
            ("back", back_x, p["back_crotch"], B.back_plane(top_y - total, top_y), ROT_Y180,
             ROT_Y180, LOOP_LEG_B, LOOP_LEG_A)):
        q = {"s_waist": pt(0, 0), "c_waist": pt(waist_w, 0), "crotch": pt(cx, -rise),
             "i_hem": pt(cx - taper, -total), "s_hem": pt(0, -total)}
        crotch_c = pt(waist_w - 0.2 * ext, -rise + 0.4 * ext)
        ie = q["crotch"] - q["i_hem"]
        in_c = q["i_hem"] + 0.95 * ie + 0.1 * np.array([-ie[1], ie[0]])
        qcurves = {("crotch", "c_waist"): [crotch_c], ("i_hem", "crotch"): [in_c]}
        if out_ctrl:
            qcurves[("s_waist", "s_hem")] = out_ctrl
        # The crotch points lie 1 cm off the centre line. Legs that widen below the crotch
        # reach past it: the two legs' panels, welded along the inseams midway between
        # front and back, then start crossing each other, which the drape never undoes
        # (v2 jumpsuits with 90-250 crossing pairs, "not at rest"). Such legs are laid
        # further apart, by at most LEG_SPREAD_CM so the centre seams stay closable.
        inner = max([v[0] for v in q.values()] + [c[0] for cs in qcurves.values() for c in cs])
        side_x = cx + 1.0 + float(np.clip(inner - cx, 0.0, LEG_SPREAD_CM))
        for side, sx, rot, loop in (("R", -1.0, rot_r, loop_r), ("L", 1.0, rot_l, loop_l)):
            def world(v: Point, sx: float = sx, side_x: float = side_x) -> Point:
                return pt(sx * (side_x - v[0]), top_y + v[1])
            wpts = {n: world(v) for n, v in q.items()}
            wcurves = {k: [world(c) for c in cs] for k, cs in qcurves.items()}
            pieces.append(flat_piece(f"{side}{tag}", wpts, LEG, loop, wcurves, rot,
                                     (sx * side_x, top_y, z)))
    by = {pc.panel.name: pc for pc in pieces}
    return [by[n] for n in ("Lback", "Rback", "Rfront", "Lfront")]  # the reference's order
