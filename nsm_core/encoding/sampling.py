"""Slot-edge sampling: each slot edge (a run of panel edges) as m arc-length-uniform points.

Points are 2D, cm, in the slot's canonical layout (clockwise panels mirrored in x, see
`nsm_core.uv.panel_points_in_frame`). A run of several panel edges is one curve: the
samples are uniform in arc length over the whole run, so the PCA layout does not depend
on where the run's inner vertices sit.
"""

from __future__ import annotations

import numpy as np

from ..lru import LRU
from ..panels import Registry, SlotAssignment, load_registry, slots_of
from ..pattern.geometry import sample_edge
from ..pattern.model import Panel, SewingPattern
from ..uv.frames import is_mirrored

DENSE_PER_CURVE = 65  # points per curved panel edge before arc-length resampling


def dense_run(panel: Panel, run: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
    """A run as a dense polyline (n, 2) cm (panel-local) and its cumulative arc length (n,) cm.

    Curved edges are sampled uniformly in arc length with DENSE_PER_CURVE points; a
    straight edge needs only its endpoints. Inner joints appear once.
    """
    parts = []
    for k, ei in enumerate(run):
        e = panel.edges[ei]
        pts = sample_edge(panel, e, 2 if e.kind == "straight" else DENSE_PER_CURVE)
        parts.append(pts if k == 0 else pts[1:])
    poly = np.concatenate(parts)
    cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(poly, axis=0), axis=1))])
    return poly, cum


def resample_polyline(poly: np.ndarray, cum: np.ndarray, fractions: np.ndarray) -> np.ndarray:
    """Points (k, 2) on a polyline (n, 2) at arc-length fractions (k,) ∈ [0, 1]."""
    total = cum[-1]
    if total <= 0.0:
        return np.repeat(poly[:1], len(fractions), axis=0)
    target = np.clip(np.asarray(fractions, dtype=np.float64), 0.0, 1.0) * total
    return np.stack([np.interp(target, cum, poly[:, 0]), np.interp(target, cum, poly[:, 1])], 1)


def sample_run(panel: Panel, run: tuple[int, ...], m: int) -> np.ndarray:
    """m ≥ 2 points (m, 2) cm, panel-local, uniform in arc length over a run, endpoints exact."""
    if m < 2:
        raise ValueError("a slot edge sample needs at least its two endpoints (m >= 2)")
    poly, cum = dense_run(panel, run)
    out = resample_polyline(poly, cum, np.linspace(0.0, 1.0, m))
    out[0], out[-1] = poly[0], poly[-1]
    return out


_SAMPLES: LRU[np.ndarray] = LRU(512)


def slot_samples(panel: Panel, assignment: SlotAssignment, m: int) -> np.ndarray:
    """(l, m, 2) cm samples of every slot edge of a panel, canonical layout (mirror undone).

    Memoised on the panel's shape: while one panel is dragged the others are not resampled.
    """
    def compute() -> np.ndarray:
        pts = np.stack([sample_run(panel, run, m) for run in assignment.runs])
        if is_mirrored(panel):
            pts = pts * np.array([-1.0, 1.0])
        pts.setflags(write=False)  # shared between callers
        return pts

    return _SAMPLES.get((panel.geometry_key(), assignment.runs, m), compute)


def group_samples(pattern: SewingPattern, m: int, reg: Registry | None = None
                  ) -> dict[str, np.ndarray]:
    """Per present group: (l, m−1, 2) cm, slot edges of its slots in registry order.

    Each slot edge keeps its first m−1 points: its last point is the next slot edge's
    first (corners are shared), so dropping it keeps PCA free of duplicated coordinates.
    Raises UnsupportedPanelError (from `slots_of`) for a pattern NSM cannot encode.
    """
    reg = reg or load_registry()
    by_slot = {a.slot: a for a in slots_of(pattern, reg).values()}
    out = {}
    for g, slots in reg.groups.items():
        if not any(s in by_slot for s in slots):
            continue
        parts = [slot_samples(pattern.panels[by_slot[s].panel], by_slot[s], m)[:, :-1]
                 for s in slots]
        out[g] = np.concatenate(parts).astype(np.float64)
    return out
