"""Where the shipped assets live: the one place that knows the assets folder.

In a checkout (and an editable install) that is `assets/` beside `nsm_core/`; an installed
wheel carries the same tree as package data in `nsm_core/_assets/` (see `setup.py`).
Every module that reads an asset takes its path from here, never from the current
directory.
"""

from __future__ import annotations

from pathlib import Path

_PACKAGE = Path(__file__).resolve().parent


def _root() -> Path:
    """The assets folder: the wheel's package data, else the checkout's `assets/`."""
    bundled = _PACKAGE / "_assets"
    if (bundled / "panel_groups.json").is_file():
        return bundled
    return _PACKAGE.parent / "assets"


ASSETS_DIR = _root()
REGISTRY_PATH = ASSETS_DIR / "panel_groups.json"  # panel slots and basic panel groups
FRAMES_PATH = ASSETS_DIR / "uv_frames.json"  # UV frame of each slot
BODY_DIR = ASSETS_DIR / "body"  # T-pose body meshes, landmarks, signed distance grid
MODEL_DIR = ASSETS_DIR / "model"  # the shipped NSM model: decoder, encoder, E/H, PointNet
EXAMPLES_DIR = ASSETS_DIR / "examples"  # example garments the app and `nsm export` open


def asset(*parts: str) -> Path:
    """Path of a file or folder under the assets folder, e.g. asset("examples", "tee.json")."""
    return ASSETS_DIR.joinpath(*parts)
