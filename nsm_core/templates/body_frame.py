"""Landmarks of the T-pose body that templates are cut for and placed around.

Our body frame, used everywhere in NSM Studio: cm, y up, feet at y = 0, facing +z, arms
straight along ±x (the person's left arm at +x). The numbers are those of the body in
`assets/body/body.json` (an adult of about 170 cm), rounded; they are kept here as
constants, in one place, because templates import nothing but `pattern`, and a test
checks them against the body asset so that a rebuilt body cannot drift away unnoticed.
The torso is not centred on z = 0 (the bust and belly are ahead of the seat), so panels
are placed from a height profile of the body rather than from one depth. Girths are full
circumferences, half-widths are along x.
"""

from __future__ import annotations

HEIGHT = 169.8
HEAD_TOP_Y = 169.8
HEAD_CENTRE_Y = 159.0
HEAD_CENTRE_Z = 5.5
HEAD_HALF_WIDTH = 8.5

NECK_Y = 144.2  # neck base
NECK_GIRTH = 33.6
SIDE_NECK_Y = 145.0  # where a garment's neck point (shoulder seam meets neckline) sits

SHOULDER_Y = 138.6  # top of the shoulder at the shoulder joint
SHOULDER_X = 16.4  # shoulder joints at x = ±SHOULDER_X
ARMPIT_Y = 129.7

CHEST_Y = 123.7
CHEST_GIRTH = 86.3
CHEST_HALF_WIDTH = 14.1
CHEST_FRONT_Z = 14.2
CHEST_BACK_Z = -6.7

WAIST_Y = 110.9
WAIST_GIRTH = 68.2
WAIST_HALF_WIDTH = 12.5
WAIST_FRONT_Z = 12.6
WAIST_BACK_Z = -4.4

HIP_Y = 89.2
HIP_GIRTH = 96.1
HIP_HALF_WIDTH = 18.2
HIP_FRONT_Z = 10.4
HIP_BACK_Z = -11.5

CROTCH_Y = 80.2
HIP_JOINT_X = 10.2
KNEE_Y = 49.8
ANKLE_Y = 8.1
ANKLE_X = 16.7  # the legs stand slightly apart

ARM_Y = 134.2  # arm axis (shoulder, elbow and wrist joints) in the T-pose
ARM_Z = 1.6
ARM_RADIUS = 4.2  # upper arm
WRIST_X = 64.8
FINGERTIP_X = 83.4

# How far panels are laid off the body surface before draping (cm).
CLEARANCE = 4.0

# The body's extent in 5 cm height bands (arms excluded): (band bottom y, front-most z,
# back-most z, half width), cm. Flat panels are laid a clearance beyond the extremes of
# the bands they span, so that the bust, the belly and the seat never poke through.
PROFILE_BAND = 5.0
PROFILE: tuple[tuple[float, float, float, float], ...] = (
    (0, 19.4, -5.3, 22.6), (5, 9.7, -5.1, 20.3), (10, 3.7, -5.1, 19.7), (15, 2.5, -5.5, 19.8),
    (20, 3.2, -5.9, 20.4), (25, 3.8, -6.3, 20.7), (30, 4.9, -6.5, 20.9), (35, 5.3, -6.3, 20.4),
    (40, 5.9, -5.9, 19.8), (45, 8.4, -4.5, 18.8), (50, 9.8, -3.3, 17.9), (55, 10.3, -3.4, 17.8),
    (60, 10.7, -4.3, 17.8), (65, 11.1, -4.3, 18.3), (70, 11.2, -5.2, 18.8), (75, 10.9, -7.3, 19.1),
    (80, 10.5, -10.5, 19.2), (85, 10.6, -11.5, 18.7), (90, 11.6, -10.8, 17.5),
    (95, 12.4, -9.6, 16.4), (100, 12.7, -6.9, 14.7), (105, 12.3, -4.6, 13.1),
    (110, 12.7, -4.6, 12.6), (115, 12.8, -5.4, 13.2), (120, 14.3, -7.1, 14.5),
    (125, 13.5, -7.8, 15.8), (130, 10.7, -7.7, 15.9), (135, 7.9, -7.3, 16.0),
    (140, 6.8, -4.9, 12.2), (145, 14.2, -1.9, 6.4),
)


def _bands(y_lo: float, y_hi: float) -> list[tuple[float, float, float, float]]:
    rows = [r for r in PROFILE if r[0] < y_hi and r[0] + PROFILE_BAND > y_lo]
    return rows or [min(PROFILE, key=lambda r: abs(r[0] - y_lo))]


def front_plane(y_lo: float, y_hi: float) -> float:
    """z (cm) for a front panel spanning heights [y_lo, y_hi]: clear of the body in front."""
    return max(r[1] for r in _bands(y_lo, y_hi)) + CLEARANCE


def back_plane(y_lo: float, y_hi: float) -> float:
    """z (cm) for a back panel spanning heights [y_lo, y_hi]: clear of the body behind."""
    return min(r[2] for r in _bands(y_lo, y_hi)) - CLEARANCE


def support(yaw_deg: float, band: tuple[float, float, float, float]) -> float:
    """Distance (cm) from the y axis of the body's supporting plane facing azimuth `yaw_deg`
    (0 = front, 90 = left) in one band, the band's cross-section taken as an ellipse."""
    import math

    _, front, back, half_w = band
    a = math.radians(yaw_deg)
    cz, depth = (front + back) / 2, (front - back) / 2
    return cz * math.cos(a) + math.hypot(half_w * math.sin(a), depth * math.cos(a))


def cone_plane(yaw_deg: float, top_y: float, bottom_y: float, tilt_deg: float) -> float:
    """Horizontal distance (cm) at `top_y` of a panel facing `yaw_deg`, leaning out by
    `tilt_deg` downwards, that keeps a clearance from the body all the way down."""
    import math

    t = math.tan(math.radians(tilt_deg))
    return max(support(yaw_deg, r) + CLEARANCE - (top_y - min(r[0] + PROFILE_BAND, top_y)) * t
               for r in _bands(bottom_y, top_y))


# The arms' extent in 5 cm bands of |x| (above y = 115): (band start |x|, front-most z,
# back-most z), cm; the hand (|x| ≈ 65–80) is thicker than the forearm.
ARM_PROFILE = (
    (15, 8.4, -5.1), (20, 5.8, -3.7), (25, 5.2, -2.9), (30, 5.7, -2.6), (35, 5.8, -2.5),
    (40, 5.2, -2.0), (45, 5.3, -1.8), (50, 4.7, -1.6), (55, 4.2, -1.5), (60, 4.4, -0.9),
    (65, 6.7, -2.4), (70, 9.1, -3.2), (75, 5.7, -4.6), (80, 5.7, -3.0),
)


def sleeve_planes(x_lo: float, x_hi: float) -> tuple[float, float]:
    """(front z, back z) in cm for sleeve pieces spanning |x| in [x_lo, x_hi]."""
    rows = [r for r in ARM_PROFILE if r[0] < x_hi and r[0] + PROFILE_BAND > x_lo]
    rows = rows or [ARM_PROFILE[-1]]
    return max(r[1] for r in rows) + CLEARANCE, min(r[2] for r in rows) - CLEARANCE


HOOD_X = HEAD_HALF_WIDTH + CLEARANCE  # hood halves beside the head
PANTS_TOP_Y = WAIST_Y - 3.0  # trousers sit a little below the natural waist
