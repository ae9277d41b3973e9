"""The 19 garment types: their parameters, how they assemble components, and their seams.

Each type lists its parameter space (name → (lo, hi, default), cm unless noted) and a
builder from resolved parameters to pieces (in the reference template's panel order)
and seams (named by vertex names; see `_build.stitch_all`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from . import body_frame as B
from . import components as C
from ._build import Piece

Range = tuple[float, float, float]  # (lo, hi, default)
Seam = tuple[tuple[str, str, str], tuple[str, str, str]]

# ---- parameter groups --------------------------------------------------------------

NECK_ARM: dict[str, Range] = {
    "chest_width": (46.0, 62.0, 52.0),
    "neck_width": (13.0, 24.0, 17.0),
    "front_neck_depth": (2.0, 18.0, 8.0),
    "back_neck_depth": (0.5, 5.0, 2.0),
    "neck_curve": (0.0, 1.0, 0.6),
    "shoulder_width": (34.0, 46.0, 38.0),
    "shoulder_slope": (3.0, 7.0, 5.0),
    "armhole_depth": (15.0, 23.0, 18.0),
    "armhole_curve": (0.1, 0.4, 0.25),
}
TOP_BODY: dict[str, Range] = {"length": (45.0, 80.0, 64.0), "hem_ratio": (0.85, 1.3, 1.0)}
JACKET_BODY: dict[str, Range] = {"length": (50.0, 90.0, 70.0), "hem_ratio": (0.9, 1.3, 1.05),
                                 "opening": (1.0, 12.0, 3.0)}
SLEEVE: dict[str, Range] = {"sleeve_length": (4.0, 50.0, 18.0), "cuff_ratio": (0.7, 1.2, 0.9),
                            "sleeve_angle": (0.0, 25.0, 10.0)}
HOOD: dict[str, Range] = {"hood_height": (30.0, 42.0, 36.0), "hood_depth": (2.0, 12.0, 6.0),
                          "hood_top": (6.0, 16.0, 10.0), "front_neck_depth": (3.0, 10.0, 6.0)}
BODICE: dict[str, Range] = {"bodice_length": (34.0, 41.0, 36.0),
                            "waist_width": (36.0, 48.0, 40.0)}
BODICE_WB: dict[str, Range] = {"bodice_length": (34.0, 40.0, 35.0),
                               "waist_width": (36.0, 48.0, 40.0),
                               "waistband_width": (3.0, 8.0, 5.0)}
SKIRT: dict[str, Range] = {"skirt_length": (35.0, 95.0, 60.0),
                           "waist_girth": (70.0, 86.0, 76.0),
                           "hip_girth": (102.0, 118.0, 106.0), "flare": (1.05, 2.5, 1.4)}
DRESS_SKIRT: dict[str, Range] = {"skirt_length": (35.0, 88.0, 60.0),
                                 "hip_girth": (102.0, 118.0, 106.0), "flare": (1.05, 2.5, 1.4)}
WAISTBAND: dict[str, Range] = {"waistband_width": (3.0, 10.0, 5.0)}
LEGS: dict[str, Range] = {"hip_girth": (102.0, 120.0, 108.0), "crotch_drop": (1.0, 8.0, 4.0),
                          "inseam": (6.0, 68.0, 62.0), "leg_width": (14.0, 40.0, 22.0),
                          "front_crotch": (3.0, 8.0, 5.0), "back_crotch": (7.0, 14.0, 10.0)}
PANTS: dict[str, Range] = {"waist_girth": (74.0, 90.0, 82.0), **LEGS}

# ---- the widened ("own", design space v2) ranges ---------------------------------------
# What designers make rather than what v1 sampled: crop to knee-length tops, sleeves from cap
# to past the wrist, mini to floor-length skirts, flare towards a full circle, skinny to
# wide-bell legs, deep V / scoop / boat necklines. Defaults stay v1's. Skirt waists stay
# close to the body's (68.2 cm) so that the skirt hangs from the waist instead of sliding
# to the hips, which is what v1's "slid down" rejects were.
WIDE: dict[str, tuple[float, float]] = {
    "chest_width": (44.0, 68.0),
    "neck_width": (12.0, 32.0),
    "front_neck_depth": (1.0, 28.0),
    "back_neck_depth": (0.5, 12.0),
    "shoulder_width": (32.0, 48.0),
    "shoulder_slope": (2.0, 8.0),
    "armhole_depth": (14.0, 26.0),
    "armhole_curve": (0.05, 0.45),
    "opening": (0.5, 16.0),
    "sleeve_length": (4.0, 62.0),
    "cuff_ratio": (0.5, 1.7),
    "sleeve_angle": (0.0, 30.0),
    "hood_height": (28.0, 46.0),
    "hood_depth": (1.0, 16.0),
    "hood_top": (4.0, 20.0),
    "bodice_length": (32.0, 44.0),
    "waist_width": (34.0, 52.0),
    "waistband_width": (2.5, 12.0),
    "waist_girth": (72.0, 94.0),
    "hip_girth": (100.0, 130.0),
    "flare": (1.0, 4.0),
    "crotch_drop": (0.5, 12.0),
    "inseam": (4.0, 74.0),
    "leg_width": (12.0, 56.0),
    "front_crotch": (2.5, 9.0),
    "back_crotch": (6.0, 16.0),
}
# Per-type overrides where one parameter name means different garments.
WIDE_BY_TYPE: dict[str, dict[str, tuple[float, float]]] = {
    "top": {"length": (35.0, 100.0), "hem_ratio": (0.8, 1.8)},
    "jacket": {"length": (40.0, 110.0), "hem_ratio": (0.85, 1.7)},
    "skirt": {"skirt_length": (25.0, 100.0)},
    "dress": {"skirt_length": (25.0, 95.0), "flare": (1.0, 3.5)},
}


# Where v2 samples *less* than v1: a skirt waist more than ~8 cm looser than the body's
# hangs on the hips, and a heavy flared skirt then slides (v1's "slid down" rejects).
NARROW_BY_TYPE: dict[str, dict[str, tuple[float, float]]] = {
    "skirt": {"waist_girth": (69.0, 76.0)},
    # Trousers sit 3 cm below the waist; with more than ~10 cm of ease long legs pull them
    # down 7-37 cm (the first v2 shards).
    "pants": {"waist_girth": (72.0, 82.0)},
}


# A hood's halves stand in the planes x = ±HOOD_X beside the head, their neckline cut to
# the front's: under a V deeper than ~14 cm, or a neck narrower than ~16 cm, the hood's
# lower front cuts through the front panel before the first step (own space, 90 hooded
# designs: V ≥ 20 cm crossed in 61 %, V < 12 cm with a neck ≥ 16 cm in 4 %), and the
# penetration-free pre-drape keeps the crossing (such drapes do not come to rest).
# A hood shorter than ~34 cm cannot go over this body's head (25.6 cm from the neck base
# to the crown, more along the back of the head): it sits crumpled around the neck and
# does not come to rest. Over 160 hooded v2 drapes (sessions 7-8), hoods under 34 cm
# passed 22 of 60 (137 s of CPU per accepted drape), 34 cm and taller 70 of 100 (48 s).
NARROW_HOODED: dict[str, tuple[float, float]] = {"front_neck_depth": (1.0, 14.0),
                                                 "neck_width": (16.0, 32.0),
                                                 "hood_height": (34.0, 46.0)}


# Heavy legs need a snug waist: own-space trousers whose hem width × inseam exceeds
# HEAVY_LEGS_CM2 (palazzo legs) passed 22 of 52, the rest creeping or sliding down; one
# redrawn at a 72 instead of a 78.5 cm waist rested in 1.1 s, 3.7 cm below its placement
# instead of sliding 14 cm, and another at 72 (drawn 80.6) rested too. Their drawn waist
# is mapped into HEAVY_LEGS_WAIST (linearly, so the draw stays uniform and the random
# stream unchanged).
HEAVY_LEGS_CM2 = 1500.0
HEAVY_LEGS_WAIST = (72.0, 74.0)


def coupled(garment_type: str, values: dict[str, float], ranges: dict[str, Range]
            ) -> dict[str, float]:
    """Own-space parameter draws with the couplings above applied (a new dict)."""
    out = dict(values)
    if _family(garment_type) == "pants" and "waist_girth" in out \
            and out["leg_width"] * out["inseam"] > HEAVY_LEGS_CM2:
        lo, hi, _ = ranges["waist_girth"]
        t = (out["waist_girth"] - lo) / (hi - lo) if hi > lo else 0.0
        out["waist_girth"] = HEAVY_LEGS_WAIST[0] + t * (HEAVY_LEGS_WAIST[1] - HEAVY_LEGS_WAIST[0])
    return out


def widen(params: dict[str, Range], family: str, hooded: bool = False) -> dict[str, Range]:
    """The v2 ("own") sampling ranges of a parameter space: v1's widened, except the few
    `NARROW_BY_TYPE` (and, with a hood, `NARROW_HOODED`) entries that v2 samples
    narrower; defaults kept (clamped into range)."""
    over = {**WIDE, **WIDE_BY_TYPE.get(family, {})}
    narrow = {**NARROW_BY_TYPE.get(family, {}), **(NARROW_HOODED if hooded else {})}
    out = {}
    for k, (lo, hi, d) in params.items():
        if k in narrow:
            nlo, nhi = narrow[k]
            out[k] = (nlo, nhi, min(max(d, nlo), nhi))
            continue
        wlo, whi = over.get(k, (lo, hi))
        out[k] = (min(lo, wlo), max(hi, whi), d)
    return out


PARAM_DOCS: dict[str, str] = {
    "chest_width": "front (and back) panel width at the armpit line, cm",
    "neck_width": "distance between the two neck points, cm",
    "front_neck_depth": "front neckline drop below the neck points, cm",
    "back_neck_depth": "back neckline drop below the neck points, cm",
    "neck_curve": "front neckline shape: 0 = V, 1 = round",
    "shoulder_width": "distance between the shoulder tips, cm",
    "shoulder_slope": "drop from neck point to shoulder tip, cm",
    "armhole_depth": "vertical depth of the armhole below the shoulder tip, cm",
    "armhole_curve": "armhole (and sleeve cap) curvature, relative to its chord",
    "length": "garment length from the neck point to the hem, cm",
    "hem_ratio": "hem width relative to the chest width",
    "opening": "gap between the two front halves of the jacket, cm",
    "sleeve_length": "sleeve length along its top seam, cm (cap sleeve to long sleeve)",
    "cuff_ratio": "sleeve width at the cuff relative to its width at the cap",
    "sleeve_angle": "slant of the sleeve cap, degrees (longer top seam than underarm)",
    "hood_height": "hood height from the front neck to the top seam, cm",
    "hood_depth": "how far the hood's back curve reaches behind the neckline, cm",
    "hood_top": "length of the seam across the top of the hood, cm",
    "bodice_length": "bodice length from the neck point to the waist seam, cm",
    "waist_width": "bodice width at the waist seam, per panel, cm",
    "waistband_width": "waistband height, cm",
    "skirt_length": "skirt length at the centre, from the top corners to the hem, cm",
    "waist_girth": "garment waist circumference, cm",
    "hip_girth": "garment hip circumference, cm",
    "flare": "hem circumference relative to the hip circumference",
    "crotch_drop": "crotch point below the body's crotch, cm (sets the rise)",
    "inseam": "leg length from the crotch point to the hem, cm (shorts to full length)",
    "leg_width": "front leg width at the hem, cm (slim to wide)",
    "front_crotch": "front crotch extension, cm",
    "back_crotch": "back crotch extension, cm",
}


def _merge(*groups: dict[str, Range]) -> dict[str, Range]:
    out: dict[str, Range] = {}
    for g in groups:
        out.update(g)
    return out


# ---- seams by component ------------------------------------------------------------


def torso_seams(fr: str, fl: str, back: str) -> list[Seam]:
    """Shoulder and side seams of a torso (fr/fl: the panels holding the right/left front)."""
    return [((back, "r_shoulder", "r_neck"), (fr, "r_neck", "r_shoulder")),
            ((back, "r_bot", "r_armpit"), (fr, "r_armpit", "r_bot")),
            ((back, "l_armpit", "l_bot"), (fl, "l_bot", "l_armpit")),
            ((back, "l_neck", "l_shoulder"), (fl, "l_shoulder", "l_neck"))]


def sleeve_seams(fr: str, fl: str, back: str) -> list[Seam]:
    """Sleeve caps into the armholes, and each sleeve's top and underarm seams."""
    cap = ("cap_bot", "cap_top")
    return [(("rfsleeve", *cap), (fr, "r_shoulder", "r_armpit")),
            (("rbsleeve", *cap), (back, "r_armpit", "r_shoulder")),
            (("lfsleeve", *cap), (fl, "l_armpit", "l_shoulder")),
            (("lbsleeve", *cap), (back, "l_shoulder", "l_armpit")),
            (("lbsleeve", "wrist_bot", "cap_bot"), ("lfsleeve", "cap_bot", "wrist_bot")),
            (("lbsleeve", "cap_top", "wrist_top"), ("lfsleeve", "wrist_top", "cap_top")),
            (("rbsleeve", "cap_bot", "wrist_bot"), ("rfsleeve", "wrist_bot", "cap_bot")),
            (("rbsleeve", "wrist_top", "cap_top"), ("rfsleeve", "cap_top", "wrist_top"))]


def hood_seams(fr: str, fl: str, back: str) -> list[Seam]:
    """The hood's top and back seams, and its neckline to the torso's."""
    return [(("Rhood", "ft", "bt"), ("Lhood", "bt", "ft")),
            (("Rhood", "bt", "bn"), ("Lhood", "bn", "bt")),
            (("Rhood", "sn", "fb"), (fr, "cf_neck", "r_neck")),
            (("Lhood", "fb", "sn"), (fl, "l_neck", "cf_neck")),
            (("Rhood", "bn", "sn"), (back, "r_neck", "cb_neck")),
            (("Lhood", "sn", "bn"), (back, "cb_neck", "l_neck"))]


def side_seams(a: str, a_side: str, b: str, b_side: str, hip: bool = True) -> list[Seam]:
    """The seam(s) joining side `a_side` of panel a to side `b_side` of b ('r' or 'l')."""
    if not hip:
        return [((a, f"{a_side}_top", f"{a_side}_hem"), (b, f"{b_side}_hem", f"{b_side}_top"))]
    return [((a, f"{a_side}_top", f"{a_side}_hip"), (b, f"{b_side}_hip", f"{b_side}_top")),
            ((a, f"{a_side}_hip", f"{a_side}_hem"), (b, f"{b_side}_hem", f"{b_side}_hip"))]


def leg_seams() -> list[Seam]:
    """Out- and inseams of both legs and the front and back crotch seams."""
    return [(("Rfront", "s_waist", "s_hem"), ("Rback", "s_hem", "s_waist")),
            (("Rfront", "i_hem", "crotch"), ("Rback", "crotch", "i_hem")),
            (("Lfront", "s_hem", "s_waist"), ("Lback", "s_waist", "s_hem")),
            (("Lfront", "crotch", "i_hem"), ("Lback", "i_hem", "crotch")),
            (("Rback", "c_waist", "crotch"), ("Lback", "crotch", "c_waist")),
            (("Rfront", "crotch", "c_waist"), ("Lfront", "c_waist", "crotch"))]


def legs_to(front: str, back: str) -> list[Seam]:
    """Leg tops to a split bottom edge (a pants waistband or a jumpsuit bodice)."""
    return [(("Rfront", "c_waist", "s_waist"), (front, "r_bot", "c_bot")),
            (("Lfront", "s_waist", "c_waist"), (front, "c_bot", "l_bot")),
            (("Lback", "c_waist", "s_waist"), (back, "l_bot", "c_bot")),
            (("Rback", "s_waist", "c_waist"), (back, "c_bot", "r_bot"))]


def band_sides() -> list[Seam]:
    """The two short side seams of a waistband."""
    return [(("wb_back", "r_bot", "r_top"), ("wb_front", "r_top", "r_bot")),
            (("wb_back", "l_top", "l_bot"), ("wb_front", "l_bot", "l_top"))]


def joined(upper: str, upper_back: str, lower: str, lower_back: str, lower_edge=("r_top", "l_top"),
           upper_edge=("r_bot", "l_bot")) -> list[Seam]:
    """Bottom edges of an upper front/back pair sewn to the top edges of a lower pair."""
    return [((lower, lower_edge[1], lower_edge[0]), (upper, *upper_edge)),
            ((upper_back, upper_edge[1], upper_edge[0]), (lower_back, *lower_edge))]


# ---- builders ----------------------------------------------------------------------

Built = tuple[list[Piece], list[Seam]]


def _top(hood: bool, sleeves: bool, jacket: bool) -> Callable[[dict], Built]:
    def build(p: dict) -> Built:
        opening = p["opening"] if jacket else 0.0
        t = C.torso(p, B.SIDE_NECK_Y - p["length"], p["chest_width"] / 2 * p["hem_ratio"],
                    opening=opening)
        pieces: list[Piece] = []
        back = C.shirt_back(t, hood)
        if jacket:
            fronts = list(C.jacket_fronts(t, opening))
            fr, fl = "front_right", "front_left"
        else:
            fronts = [C.shirt_front(t)]
            fr = fl = "front"
        seams = torso_seams(fr, fl, "back")
        if sleeves:
            sl = {s.panel.name: s for s in C.sleeves(p, t, combo_loop=False)}
            pieces += [sl["lfsleeve"], back, sl["lbsleeve"], sl["rfsleeve"], sl["rbsleeve"]]
            seams += sleeve_seams(fr, fl, "back")
        else:
            pieces.append(back)
        pieces += fronts
        if hood:
            pieces += C.hood(p, t)
            seams += hood_seams(fr, fl, "back")
        return pieces, seams
    return build


def _bodice_torso(p: dict, waist_y: float, drop: float = 0.0, split: bool = False) -> C.Torso:
    return C.torso(p, waist_y, p["waist_width"] / 2, centre_bottom=split, bottom_drop=drop)


def _dress(sleeves: bool) -> Callable[[dict], Built]:
    def build(p: dict) -> Built:
        waist_y = B.SIDE_NECK_Y - p["bodice_length"]
        hip = p["hip_girth"] / 2
        g = C.gore(p["waist_width"], hip, hip * p["flare"], waist_y - B.HIP_Y, p["skirt_length"])
        drop = -float(g.curves[("l_top", "r_top")][0][1]) if ("l_top", "r_top") in g.curves else 0.0
        t = _bodice_torso(p, waist_y, drop)
        pieces = [C.bodice_back(t, False, "top_back"), C.bodice_front(t, False, "top_front")]
        pieces += C.gore_front_back(g, waist_y, ("skirt_front", "skirt_back"))
        seams = torso_seams("top_front", "top_front", "top_back")
        seams += side_seams("skirt_back", "r", "skirt_front", "r")
        seams += side_seams("skirt_back", "l", "skirt_front", "l")
        seams += joined("top_front", "top_back", "skirt_front", "skirt_back")
        if sleeves:
            sl = {s.panel.name: s for s in C.sleeves(p, t, combo_loop=True)}
            pieces += [sl["lfsleeve"], sl["lbsleeve"], sl["rbsleeve"], sl["rfsleeve"]]
            seams += sleeve_seams("top_front", "top_front", "top_back")
        return pieces, seams
    return build


def _rect_hem(top_w: float, hip_girth: float, flare: float, length: float,
              hip_depth: float) -> float:
    """Hem width (cm) of a 4-vertex skirt: the flare asked for, but at least enough for
    its straight sides to clear the hips."""
    hip_depth = max(hip_depth, 8.0)
    spread = max(0.0, hip_girth / 2 - top_w) / 2 * length / hip_depth
    return max(flare * hip_girth / 2, top_w + 2 * spread)


def _wb_dress(p: dict) -> Built:
    waist_y = B.SIDE_NECK_Y - p["bodice_length"]
    wb = p["waistband_width"]
    top_y = waist_y - wb
    ww = p["waist_width"]
    t = _bodice_torso(p, waist_y)
    def hem(side: float) -> float:
        return _rect_hem(ww, p["hip_girth"], p["flare"], side, top_y - B.HIP_Y)

    pieces = [C.bodice_back(t, False, "top_back"), C.bodice_front(t, False, "top_front")]
    pieces += C.rect_skirt(ww, hem, p["skirt_length"], top_y, ("skirt_front", "skirt_back"))
    pieces += C.waistband(ww, wb, waist_y - wb / 2, split=False)
    seams = torso_seams("top_front", "top_front", "top_back")
    seams += side_seams("skirt_back", "r", "skirt_front", "r", hip=False)
    seams += side_seams("skirt_back", "l", "skirt_front", "l", hip=False)
    seams += joined("wb_front", "wb_back", "skirt_front", "skirt_back")
    seams += joined("top_front", "top_back", "wb_front", "wb_back")
    seams += band_sides()
    return pieces, seams


def _jumpsuit(sleeves: bool, band: bool) -> Callable[[dict], Built]:
    def build(p: dict) -> Built:
        waist_y = B.SIDE_NECK_Y - p["bodice_length"]
        ww = p["waist_width"]
        if band:
            wb = p["waistband_width"]
            t = _bodice_torso(p, waist_y)
            tops = [C.bodice_back(t, False, "top_back"), C.bodice_front(t, False, "top_front")]
            lg = C.legs(p, ww / 2, waist_y - wb)
            pieces = lg + C.waistband(ww, wb, waist_y - wb / 2, split=True) + tops
            seams = leg_seams() + legs_to("wb_front", "wb_back") + band_sides()
            seams += torso_seams("top_front", "top_front", "top_back")
            seams += joined("top_front", "top_back", "wb_front", "wb_back")
            return pieces, seams
        t = _bodice_torso(p, waist_y, split=True)
        pieces = [C.bodice_back(t, True, "up_back"), C.bodice_front(t, True, "up_front")]
        seams = torso_seams("up_front", "up_front", "up_back")
        if sleeves:
            sl = {s.panel.name: s for s in C.sleeves(p, t, combo_loop=True)}
            pieces += [sl["rbsleeve"], sl["rfsleeve"], sl["lfsleeve"], sl["lbsleeve"]]
            seams += sleeve_seams("up_front", "up_front", "up_back")
        pieces += C.legs(p, ww / 2, waist_y)
        seams += leg_seams() + legs_to("up_front", "up_back")
        return pieces, seams
    return build


def _pants(band: bool) -> Callable[[dict], Built]:
    def build(p: dict) -> Built:
        w = p["waist_girth"] / 4
        if not band:
            return C.legs(p, w, B.PANTS_TOP_Y), leg_seams()
        wb = p["waistband_width"]
        pieces = C.legs(p, w, B.PANTS_TOP_Y - wb / 2) + C.waistband(2 * w, wb, B.PANTS_TOP_Y,
                                                                     split=True)
        return pieces, leg_seams() + legs_to("wb_front", "wb_back") + band_sides()
    return build


def _skirt_gores(p: dict, fracs: list[float]) -> list[C.GoreShape]:
    """Gores for an n-panel skirt: every seam tapers and flares by the same amount, so
    all side seams match whatever the panel widths. `fracs` are the gores' shares of the
    girth; a 2-panel skirt passes one gore ([0.5]) that makes both its front and back."""
    n = round(len(fracs) / sum(fracs))  # panels around the body: each has two side seams
    hip, waist = p["hip_girth"], p["waist_girth"]
    t = (hip - waist) / (2 * n)
    s = (p["flare"] - 1) * hip / (2 * n)
    hd = B.WAIST_Y - B.HIP_Y
    widest = C.gore(max(fracs) * hip - 2 * t, max(fracs) * hip, max(fracs) * hip + 2 * s, hd,
                    p["skirt_length"])
    return [C.gore(f * hip - 2 * t, f * hip, f * hip + 2 * s, hd, p["skirt_length"],
                   side_length=widest.length) for f in fracs]


def _skirt2(p: dict) -> Built:
    (g,) = _skirt_gores(p, [0.5])
    f, b = C.gore_front_back(g, B.WAIST_Y)
    seams = side_seams("back", "r", "front", "r") + side_seams("back", "l", "front", "l")
    return [b, f], seams


def _skirt4(p: dict) -> Built:
    gf, gs, gb, gl = _skirt_gores(p, [0.3, 0.2, 0.3, 0.2])
    phi = C.cone_tilt(gf, 4)
    top = B.WAIST_Y
    pieces = [C.gore_piece("front", gf, C.LOOP_GORE4, 0.0, phi, top),
              C.gore_piece("right", gs, C.LOOP_GORE4, -90.0, phi, top),
              C.gore_piece("back", gb, C.LOOP_GORE4_BACK, 180.0, phi, top, back_rotation=True),
              C.gore_piece("left", gl, C.LOOP_GORE4, 90.0, phi, top)]
    seams = (side_seams("right", "l", "front", "r") + side_seams("left", "r", "front", "l")
             + side_seams("left", "l", "back", "l") + side_seams("right", "r", "back", "r"))
    return pieces, seams


SKIRT8_RING = [("front", 0.0), ("left_2", 45.0), ("left_1", 90.0), ("left_0", 135.0),
               ("back", -180.0), ("right_0", -135.0), ("right_1", -90.0), ("right_2", -45.0)]


def _skirt8(p: dict) -> Built:
    gores = _skirt_gores(p, [1 / 8] * 8)
    phi = C.cone_tilt(gores[0], 8)
    built = {}
    for (name, yaw), g in zip(SKIRT8_RING, gores, strict=True):
        built[name] = C.gore_piece(name, g, C.LOOP_GORE_FRONT, yaw, phi, B.WAIST_Y)
    seams = []
    for k, (name, _) in enumerate(SKIRT8_RING):
        nxt = SKIRT8_RING[(k + 1) % 8][0]
        seams += side_seams(name, "l", nxt, "r")
    order = ["back", "right_0", "right_1", "right_2", "left_0", "left_1", "left_2", "front"]
    return [built[n] for n in order], seams


def _skirt_waistband(p: dict) -> Built:
    wb = p["waistband_width"]
    top_y = B.WAIST_Y - wb / 2
    top_w = p["waist_girth"] / 2
    def hem(side: float) -> float:
        return _rect_hem(top_w, p["hip_girth"], p["flare"], side, top_y - B.HIP_Y)

    f, b = C.rect_skirt(top_w, hem, p["skirt_length"], top_y, ("front", "back"))
    wbk, wf = C.waistband(top_w, wb, B.WAIST_Y, split=False)
    seams = side_seams("back", "r", "front", "r", hip=False)
    seams += side_seams("back", "l", "front", "l", hip=False)
    seams += joined("wb_front", "wb_back", "front", "back") + band_sides()
    return [f, wbk, wf, b], seams


@dataclass(frozen=True)
class GarmentType:
    """One template type: its parameter space and its builder."""

    name: str
    params: dict[str, Range]  # v1 ranges (what dataset v1 sampled)
    build: Callable[[dict], Built]
    wide: dict[str, Range]  # v2 sampling ranges ("own" space), see `widen`

    @property
    def valid(self) -> dict[str, tuple[float, float]]:
        """The values `build` accepts: the union of the v1 and v2 ranges."""
        return {k: (min(lo, self.wide[k][0]), max(hi, self.wide[k][1]))
                for k, (lo, hi, _) in self.params.items()}


def _types() -> dict[str, GarmentType]:
    top = _merge(NECK_ARM, TOP_BODY)
    jacket = _merge(NECK_ARM, JACKET_BODY)
    bodice = _merge(NECK_ARM, BODICE)
    defs = {
        "tee": (_merge(top, SLEEVE), _top(False, True, False)),
        "tee_sleeveless": (top, _top(False, False, False)),
        "jacket": (_merge(jacket, SLEEVE), _top(False, True, True)),
        "jacket_hood": (_merge(jacket, SLEEVE, HOOD), _top(True, True, True)),
        "dress_sleeveless": (_merge(bodice, DRESS_SKIRT), _dress(False)),
        "wb_dress_sleeveless": (_merge(NECK_ARM, BODICE_WB, DRESS_SKIRT), _wb_dress),
        "jumpsuit_sleeveless": (_merge(bodice, LEGS), _jumpsuit(False, False)),
        "pants_straight_sides": (PANTS, _pants(False)),
        "wb_pants_straight": (_merge(PANTS, WAISTBAND), _pants(True)),
        "skirt_2_panels": (SKIRT, _skirt2),
        "skirt_4_panels": (SKIRT, _skirt4),
        "skirt_8_panels": (SKIRT, _skirt8),
        "tee_hood": (_merge(top, SLEEVE, HOOD), _top(True, True, False)),
        "jacket_sleeveless": (jacket, _top(False, False, True)),
        "jacket_hood_sleeveless": (_merge(jacket, HOOD), _top(True, False, True)),
        "dress": (_merge(bodice, SLEEVE, DRESS_SKIRT), _dress(True)),
        "jumpsuit": (_merge(bodice, SLEEVE, LEGS), _jumpsuit(True, False)),
        "wb_jumpsuit_sleeveless": (_merge(NECK_ARM, BODICE_WB, LEGS), _jumpsuit(False, True)),
        "skirt_waistband": (_merge(SKIRT, WAISTBAND), _skirt_waistband),
    }
    return {k: GarmentType(k, dict(sorted(v[0].items())), v[1],
                           dict(sorted(widen(v[0], _family(k), "hood" in k).items())))
            for k, v in defs.items()}


def _family(garment_type: str) -> str:
    if garment_type.startswith("jacket"):
        return "jacket"
    if garment_type.startswith("tee"):
        return "top"
    if garment_type.startswith("skirt"):
        return "skirt"
    if "pants" in garment_type:
        return "pants"
    if "dress" in garment_type:
        return "dress"
    return "other"


GARMENT_TYPES: dict[str, GarmentType] = _types()
