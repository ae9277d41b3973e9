"""The standard views of the garment on the body, shared by the app's 3D viewport and the
off-screen renders (single-view reconstruction trains on the app's front view)."""

from __future__ import annotations

import numpy as np

FOCAL = (0.0, 100.0, 0.0)  # cm: about hip height of the 170 cm body
CAMERA_DISTANCE = 360.0  # cm
VIEW_UP = (0.0, 1.0, 0.0)
VIEW_ANGLE = 30.0  # degrees, vertical field of view (VTK's default)
DIRECTIONS = {"front": (0.0, 0.15, 1.0), "side": (1.0, 0.15, 0.0), "back": (0.0, 0.15, -1.0)}


def camera_position(view: str) -> list[tuple[float, float, float]]:
    """[position, focal point, view up] of a named view ('front', 'side', 'back'), cm."""
    d = np.asarray(DIRECTIONS[view], dtype=float)
    pos = np.asarray(FOCAL) + CAMERA_DISTANCE * d / np.linalg.norm(d)
    x, y, z = (float(v) for v in pos)
    return [(x, y, z), FOCAL, VIEW_UP]
