"""Landmarks of the T-pose body that templates are cut for and placed around.

Our body frame, used everywhere in NSM Studio: cm, y up, feet at y = 0, facing +z,
arms straight along ±x (the person's left arm at +x). The numbers describe an adult of
about 170 cm; they are deliberately gathered here, in one place, because a measured body
mesh will replace them later. Girths are full circumferences, half-widths are along x,
half-depths along z.
"""

from __future__ import annotations

HEIGHT = 170.0
HEAD_TOP_Y = 170.0
HEAD_CENTRE_Y = 158.0
HEAD_HALF_WIDTH = 8.0
HEAD_HALF_DEPTH = 10.0

NECK_Y = 145.0  # neck base, front
SIDE_NECK_Y = 147.0  # where a garment's neck point (shoulder seam meets neckline) sits
NECK_RADIUS = 6.0

SHOULDER_Y = 140.0
SHOULDER_X = 18.0  # shoulder joint
ARMPIT_Y = 125.0

CHEST_GIRTH = 90.0
CHEST_HALF_WIDTH = 16.0
CHEST_HALF_DEPTH = 11.0

WAIST_Y = 105.0
WAIST_GIRTH = 75.0
WAIST_HALF_WIDTH = 14.0
WAIST_HALF_DEPTH = 9.5

HIP_Y = 88.0
HIP_GIRTH = 95.0
HIP_HALF_WIDTH = 18.0
HIP_HALF_DEPTH = 12.0

CROTCH_Y = 78.0
LEG_X = 9.0  # leg axes at x = ±LEG_X
KNEE_Y = 48.0
ANKLE_Y = 8.0

ARM_Y = 140.0  # arm axis height in the T-pose
ARM_RADIUS = 5.0
WRIST_X = 80.0

# How far panels are laid off the body surface before draping (cm).
CLEARANCE = 4.0

# Derived placement planes (cm): where flat panels are laid, a clearance off the body.
TORSO_Z = CHEST_HALF_DEPTH + CLEARANCE  # torso fronts at +TORSO_Z, backs at -TORSO_Z
SLEEVE_Z = ARM_RADIUS + CLEARANCE  # sleeve pieces in front of / behind the arm
HIP_Z = HIP_HALF_DEPTH + CLEARANCE  # skirt and pants fronts/backs
HIP_X = HIP_HALF_WIDTH + CLEARANCE  # skirt side panels
WAISTBAND_Z = WAIST_HALF_DEPTH + CLEARANCE + 1.0
HOOD_X = HEAD_HALF_WIDTH + CLEARANCE  # hood halves beside the head
