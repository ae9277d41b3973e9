"""An affine frame per slot: pattern cm → map texels, resolution-independent.

A frame is a square window `origin + [0, extent]²` cm of the slot's canonical 2D
layout (clockwise panels mirrored in x, see docs/panel_slots.md). At resolution R the
texel size is s = extent / R cm; texel (i, j) = row i from the top, column j.

Two kinds of frame set. *Slot frames* (a plain dict, v1's model): one fixed window per
slot, fitted to hold every panel the slot will see, so a small panel uses a small part of
its map. *Panel frames* (`PanelFrames`, mode "panel" in the file): each panel's window is
fitted to its own outline (`uv.garment.pattern_frames`), so every panel uses its whole map;
design space v2's slot windows are 1.6-2.6× a median panel's own (hoods 89 cm for 39 cm
panels), which at 64² doubled the error of a drape baked into maps and read back. D
learns slot frames faster, though (docs/model.md, "Slot frames or panel frames"): they
stay the default.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from ..assets import FRAMES_PATH
from ..errors import ModelFileError
from ..pattern.geometry import sample_edge, signed_area
from ..pattern.model import Panel

MARGIN = 0.06  # share of the extent left free around the largest panel of a slot


@dataclass(frozen=True)
class SlotFrame:
    """Square pattern-space window of one slot: lower-left `origin` (2,) cm, side `extent` cm."""

    slot: str
    origin: tuple[float, float]
    extent: float

    def cm_per_texel(self, res: int) -> float:
        """Texel size s in cm at resolution `res`."""
        return self.extent / res

    def to_texel(self, points: np.ndarray, res: int) -> np.ndarray:
        """Canonical 2D points (N, 2) cm → continuous texel coords (N, 2) as (col, row)."""
        p = (np.asarray(points, dtype=np.float64) - self.origin) / self.extent * res
        return np.stack([p[:, 0], res - p[:, 1]], axis=1)

    def from_texel(self, texel: np.ndarray, res: int) -> np.ndarray:
        """Continuous texel coords (N, 2) (col, row) → canonical 2D points (N, 2) cm."""
        t = np.asarray(texel, dtype=np.float64)
        p = np.stack([t[:, 0], res - t[:, 1]], axis=1) / res * self.extent
        return p + self.origin

    def to_unit(self, points: np.ndarray) -> np.ndarray:
        """Canonical 2D points (N, 2) cm → grid_sample coords (N, 2) in [−1, 1] (x right,
        y down)."""
        p = (np.asarray(points, dtype=np.float64) - self.origin) / self.extent
        return np.stack([2 * p[:, 0] - 1, 1 - 2 * p[:, 1]], axis=1)


def is_mirrored(panel: Panel) -> bool:
    """True for a clockwise loop: a panel drawn mirrored, flipped back by its rotation."""
    pts = np.concatenate([sample_edge(panel, e, 5)[:-1] for e in panel.edges])
    return signed_area(pts) < 0


def panel_points_in_frame(panel: Panel, points: np.ndarray) -> np.ndarray:
    """Panel-local 2D points (N, 2) cm → the slot's canonical layout (mirrored when clockwise)."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    return p * [-1.0, 1.0] if is_mirrored(panel) else p.copy()


def fit_frames(outlines: dict[str, list[np.ndarray]], margin: float = MARGIN
               ) -> dict[str, SlotFrame]:
    """Frames that hold every canonical outline (K, 2) cm given per slot, with a margin."""
    frames = {}
    for slot, polys in outlines.items():
        pts = np.concatenate(polys)
        lo, hi = pts.min(0), pts.max(0)
        extent = float((hi - lo).max()) * (1 + 2 * margin)
        centre = (lo + hi) / 2
        origin = centre - extent / 2
        frames[slot] = SlotFrame(slot, (float(origin[0]), float(origin[1])), extent)
    return frames


class PanelFrames(dict):
    """Slot frames (dict slot → SlotFrame) of a model whose maps are fitted to each panel:
    the frame a garment's panel is baked, decoded and read out in is the square around its
    own canonical outline with `margin` (`fit_frames` of that outline alone). The slot
    frames say which slots the model has and hold the slot's design space."""

    def __init__(self, frames: dict[str, SlotFrame], margin: float = MARGIN):
        super().__init__(frames)
        self.margin = float(margin)


def fitted_frames(frames: dict[str, SlotFrame], outlines: dict[str, np.ndarray]
                  ) -> dict[str, SlotFrame]:
    """The frames one garment's slots use: `frames` itself for slot frames; for
    PanelFrames, a frame fitted to each slot's canonical outline (K, 2) cm in `outlines`."""
    if not isinstance(frames, PanelFrames):
        return frames
    return {slot: fit_frames({slot: [q]}, frames.margin)[slot] for slot, q in outlines.items()}


def save_frames(frames: dict[str, SlotFrame], path: Path = FRAMES_PATH) -> None:
    """Write frames as JSON {units, [mode, margin,] frames: {slot: {origin, extent}}}."""
    from ..fileio import atomic_write_text

    data = {s: {"origin": list(f.origin), "extent": f.extent} for s, f in frames.items()}
    doc: dict = {"units": "cm"}
    if isinstance(frames, PanelFrames):
        doc.update(mode="panel", margin=frames.margin)
    doc["frames"] = data
    atomic_write_text(path, json.dumps(doc, indent=1) + "\n")


def load_frames(path: str | None = None) -> dict[str, SlotFrame]:
    """The slot frames of a `uv_frames.json` (default the shipped `assets/uv_frames.json`).

    Cached per file version (resolved path, modification time, size): a long-lived
    process (the app, a training run rewritten by --no-resume) reads a rewritten file
    again instead of being served the old frames. Callers must not modify the result."""
    p = Path(path) if path else FRAMES_PATH
    try:
        st = p.stat()
        version: tuple = (str(p.resolve()), st.st_mtime_ns, st.st_size)
    except OSError:
        version = (str(p), None, None)  # (reading it below raises the clear error)
    return _load_frames_version(*version)


@lru_cache(maxsize=8)
def _load_frames_version(path: str, mtime_ns: int | None, size: int | None
                         ) -> dict[str, SlotFrame]:
    """`load_frames` of one version of a file (the cache key; the last two only key)."""
    p = Path(path)
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
        frames = {s: SlotFrame(s, (float(d["origin"][0]), float(d["origin"][1])),
                               float(d["extent"])) for s, d in doc["frames"].items()}
        mode = doc.get("mode", "slot")
        margin = float(doc.get("margin", MARGIN))
    except (OSError, ValueError, KeyError, TypeError, IndexError, AttributeError) as exc:
        raise ModelFileError(p, f"cannot read the slot UV frames ({exc})") from None
    if mode == "panel":
        return PanelFrames(frames, margin)
    if mode != "slot":
        raise ModelFileError(p, f"unknown UV frame mode {mode!r} (slot or panel)")
    return frames
