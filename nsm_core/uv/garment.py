"""Per-slot masks and UV-position / normal maps of a whole draped garment."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..lru import LRU
from ..panels import slots_of
from ..pattern.geometry import panel_outline
from ..pattern.model import Panel, SewingPattern
from .frames import PanelFrames, SlotFrame, fitted_frames, load_frames, panel_points_in_frame
from .maps import bake_panel_maps, rasterize_mask

OUTLINE_SAMPLES = 32  # points per edge when rasterising a mask


@dataclass
class SlotMaps:
    """One slot of one garment at resolution R: mask (R, R) bool, position and normal
    maps (R, R, 3) float32 (cm / unit), zero where the mask is 0."""

    slot: str
    panel: str
    mask: np.ndarray
    position: np.ndarray
    normal: np.ndarray | None


_MASKS: LRU[np.ndarray] = LRU(512)
_OUTLINES: LRU[np.ndarray] = LRU(512)


def canonical_outline(panel: Panel) -> np.ndarray:
    """(K, 2) cm: the panel's outline in its slot's canonical layout, OUTLINE_SAMPLES
    points per edge (memoised, read-only) — what its mask and its own frame are made of."""
    def compute() -> np.ndarray:
        pts = panel_points_in_frame(panel, panel_outline(panel, OUTLINE_SAMPLES))
        pts.setflags(write=False)
        return pts

    return _OUTLINES.get(panel.geometry_key(), compute)


def pattern_frames(pattern: SewingPattern, frames: dict[str, SlotFrame] | None = None
                   ) -> dict[str, SlotFrame]:
    """The frames the pattern's slots are baked, decoded and read out in: `frames`
    (default the shipped ones) as they are for slot frames; for PanelFrames, one fitted to
    each panel's own outline (`frames.fitted_frames`). Idempotent."""
    frames = frames if frames is not None else load_frames()
    if not isinstance(frames, PanelFrames):
        return frames
    return fitted_frames(frames, {a.slot: canonical_outline(pattern.panels[name])
                                  for name, a in slots_of(pattern).items()})


def panel_mask(panel: Panel, frame: SlotFrame, res: int) -> np.ndarray:
    """(R, R) bool mask of one panel's real outline in its frame (memoised)."""
    def compute() -> np.ndarray:
        mask = rasterize_mask(frame.to_texel(canonical_outline(panel), res), res)
        mask.setflags(write=False)  # shared by every caller: nobody may change it
        return mask

    return _MASKS.get((panel.geometry_key(), frame, res), compute)


def pattern_masks(pattern: SewingPattern, res: int, frames: dict[str, SlotFrame] | None = None
                  ) -> dict[str, np.ndarray]:
    """(R, R) bool mask per slot, rasterised from the pattern's real outlines."""
    frames = pattern_frames(pattern, frames)
    return {a.slot: panel_mask(pattern.panels[name], frames[a.slot], res)
            for name, a in slots_of(pattern).items()}


def _vertex_normals(positions: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted vertex normals (V, 3) of a triangle mesh."""
    fn = np.cross(positions[faces[:, 1]] - positions[faces[:, 0]],
                  positions[faces[:, 2]] - positions[faces[:, 0]])
    vn = np.zeros_like(positions)
    for k in range(3):
        np.add.at(vn, faces[:, k], fn)
    return vn / np.maximum(np.linalg.norm(vn, axis=1, keepdims=True), 1e-12)


def bake_garment(pattern: SewingPattern, box, positions: np.ndarray, res: int,
                 frames: dict[str, SlotFrame] | None = None, normals: bool = True
                 ) -> dict[str, SlotMaps]:
    """Bake every slot of a draped garment: `box` its BoxMesh, positions (N, 3) cm."""
    frames = pattern_frames(pattern, frames)
    masks = pattern_masks(pattern, res, frames)
    out = {}
    for name, a in slots_of(pattern).items():
        pos3, uv2, faces = box.panel_mesh(name, positions)
        panel = pattern.panels[name]
        tex = frames[a.slot].to_texel(panel_points_in_frame(panel, uv2), res)
        vn = _vertex_normals(pos3, faces) if normals else None
        pmap, nmap = bake_panel_maps(tex, faces, pos3, masks[a.slot], vn)
        out[a.slot] = SlotMaps(a.slot, name, masks[a.slot], pmap, nmap)
    return out
