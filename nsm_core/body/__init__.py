"""The T-pose body: meshes, landmarks and signed distance, read from `assets/body/`.

Frame: cm, y up, feet at y = 0, facing +z, left arm along +x. The assets are built by
`python -m nsm_core.body.build` (needs the optional `anny` package); reading them needs
only numpy and trimesh.
"""

from __future__ import annotations

import copy
import functools
import json
from pathlib import Path
from typing import Literal

import numpy as np
import trimesh

from nsm_core.assets import BODY_DIR
from nsm_core.body.sdf import SDFGrid
from nsm_core.errors import ModelFileError

MESH_FILES = {"display": "body_display.ply", "collision": "body_collision.ply"}
LANDMARKS_FILE = "body.json"
SDF_FILE = "body_sdf.npz"

__all__ = [
    "BODY_DIR",
    "SDFGrid",
    "body_landmarks",
    "body_sdf_grid",
    "body_signed_distance",
    "load_body",
]

_REBUILD = "rebuild with `python -m nsm_core.body.build`"


def _existing(name: str) -> Path:
    path = BODY_DIR / name
    if not path.is_file():
        raise ModelFileError(path, f"missing; {_REBUILD}")
    return path


@functools.cache
def _load_mesh(kind: str) -> trimesh.Trimesh:
    path = _existing(MESH_FILES[kind])
    try:
        # process=False keeps the vertex order, which landmarks and callers may index.
        mesh = trimesh.load_mesh(path, file_type="ply", process=False)
    except Exception as exc:  # trimesh raises many types on a bad file
        raise ModelFileError(path, f"unreadable PLY ({exc}); {_REBUILD}") from exc
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise ModelFileError(path, f"not a triangle mesh; {_REBUILD}")
    if not np.isfinite(mesh.vertices).all():
        raise ModelFileError(path, f"non-finite vertices; {_REBUILD}")
    return mesh


def load_body(kind: Literal["display", "collision"] = "display") -> trimesh.Trimesh:
    """The T-pose body mesh, vertices (V, 3) cm; a fresh copy of the cached load each call.

    `display` is the full Anny mesh (~13k vertices); `collision` a closed ~8k-face
    decimation for cloth collision.
    """
    if kind not in MESH_FILES:
        raise ValueError(f"kind must be one of {sorted(MESH_FILES)}, got {kind!r}")
    return _load_mesh(kind).copy()


@functools.cache
def _load_landmarks() -> dict:
    path = _existing(LANDMARKS_FILE)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ModelFileError(path, f"unreadable JSON ({exc}); {_REBUILD}") from exc
    if not isinstance(data, dict) or data.get("units") != "cm" or "height" not in data:
        raise ModelFileError(path, f"not a body landmark file; {_REBUILD}")
    return data


def body_landmarks() -> dict:
    """Landmark measurements of the body (cm): heights, girths, widths, section z extents, joints.

    Keys include height, shoulder_height (skin above the shoulder joint), shoulder_width
    (between the shoulder joints), armpit_height, neck_height, neck_girth, crotch_height,
    chest (bust point) / waist (narrowest) / hip (seat) / lower_torso_max (widest girth),
    each {height, girth, width, front_z, back_z}; wrist_x, elbow_x, fingertip_x,
    upperarm/wrist/thigh girths, knee/ankle heights and joints (name -> [x, y, z]).
    A deep copy each call.
    """
    return copy.deepcopy(_load_landmarks())


@functools.cache
def body_sdf_grid() -> SDFGrid:
    """The precomputed signed-distance grid of the display mesh (cm; negative inside)."""
    path = _existing(SDF_FILE)
    try:
        return SDFGrid.load(path)
    except Exception as exc:  # zip, npy and key errors all mean a bad file here
        raise ModelFileError(path, f"unreadable distance grid ({exc}); {_REBUILD}") from exc


def body_signed_distance(points: np.ndarray) -> np.ndarray:
    """Signed distance (N,) float64 cm from points (N, 3) cm to the body skin; negative inside.

    Trilinear interpolation of a ~1.25 cm grid: within a few mm of the exact distance
    near the skin; beyond the grid box (15 cm past the body) an upper bound.
    """
    return body_sdf_grid()(points)
