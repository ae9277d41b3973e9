"""Physics refine off the GUI thread, and the two small mesh helpers it needs.

`readout_from_box` and `init_from_readout` are pure numpy/scipy (no Qt) in nsm_core
style; they belong in `nsm_core` (next to `drape.boxmesh` / `readout`) and live here only
until the core takes them.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import trimesh
from PySide6.QtCore import QThread, Signal
from scipy.spatial import cKDTree

from nsm_core.drape import BoxMesh, DrapeCancelled, build_box_mesh, drape_pattern
from nsm_core.errors import NSMError
from nsm_core.pattern.model import SewingPattern
from nsm_core.readout import ReadoutMesh

REFINE_SECONDS = 1.0  # simulated seconds for "Drape with physics" from the NSM mesh
SCRATCH_SECONDS = 2.0  # simulated seconds for "Simulate from scratch"
_IDW_K = 4  # readout vertices blended per box vertex


def readout_from_box(box: BoxMesh, positions: np.ndarray | None = None) -> ReadoutMesh:
    """A box mesh (welded positions (N, 3) cm, default at rest) as a ReadoutMesh.

    Uses the box's panel table, so every panel keeps its own vertices; the two sides of a
    seam are separate vertices at the same place, listed in `seam_pairs`, as in the NSM
    readout. `slot_id` is −1 (a box mesh has no slots).
    """
    pos = box.vertices if positions is None else np.asarray(positions, dtype=np.float64)
    verts = pos[box.panel_vert_to_vertex]
    mesh = trimesh.Trimesh(vertices=verts, faces=box.panel_faces, process=False)
    n = len(verts)
    return ReadoutMesh(mesh=mesh, panel_id=box.panel_vert_panel.copy(),
                       slot_id=np.full(n, -1, dtype=np.int64), uv=box.panel_verts.copy(),
                       seam_pairs=box.stitch_pairs.copy(), panel_names=list(box.panel_names))


def init_from_readout(box: BoxMesh, readout: ReadoutMesh) -> np.ndarray:
    """Start positions (N, 3) cm for `box`'s welded vertices, taken from an NSM mesh.

    Each box vertex takes the position of the readout surface at the same pattern point:
    inverse-distance blend of the K readout vertices of the same panel nearest in
    panel-local 2D (both meshes carry pattern UVs in cm). A panel the readout lacks (not
    encodable) stays at its rest placement.
    """
    out = box.vertices.copy()
    rv = np.asarray(readout.mesh.vertices, dtype=np.float64)
    rpid = np.asarray(readout.panel_id)
    for p, name in enumerate(box.panel_names):
        sel = np.nonzero(box.panel_id == p)[0]
        if len(sel) == 0:
            continue
        if name in readout.panel_names:
            rsel = np.nonzero(rpid == readout.panel_names.index(name))[0]
        else:
            rsel = np.zeros(0, dtype=np.int64)
        if len(rsel) == 0:
            continue
        k = min(_IDW_K, len(rsel))
        dist, j = cKDTree(readout.uv[rsel]).query(box.uv[sel], k=k)
        dist, j = dist.reshape(len(sel), k), j.reshape(len(sel), k)
        w = 1.0 / np.maximum(dist, 1e-6) ** 2
        w /= w.sum(1, keepdims=True)
        out[sel] = np.einsum("nk,nkd->nd", w, rv[rsel][j])
    return out


class DrapeJob(QThread):
    """One physics run on its own thread: from scratch, or refining from an NSM mesh.

    Signals: progress(fraction, message), finished_ok(ReadoutMesh, info dict),
    failed(message), cancelled(). `cancel()` is safe from the GUI thread.
    """

    progress = Signal(float, str)
    finished_ok = Signal(object, object)
    failed = Signal(str)
    cancelled = Signal()

    def __init__(self, pattern: SewingPattern, start: ReadoutMesh | None = None,
                 sim_seconds: float | None = None, drape_fn: Any = None, parent=None):
        super().__init__(parent)
        self._pattern = pattern.copy()
        self._start = start
        self._seconds = sim_seconds if sim_seconds is not None else (
            REFINE_SECONDS if start is not None else SCRATCH_SECONDS)
        self._drape = drape_fn or drape_pattern  # tests pass a fast stand-in
        self._cancel = False

    @property
    def from_scratch(self) -> bool:
        """True when the run starts from the box mesh at rest."""
        return self._start is None

    def cancel(self) -> None:
        """Ask the simulation to stop at its next frame."""
        self._cancel = True

    def run(self) -> None:
        """Build the start positions, simulate, and report (never raises)."""
        t0 = time.perf_counter()
        try:
            init = None
            if self._start is not None:
                box = build_box_mesh(self._pattern)
                init = init_from_readout(box, self._start)
            result = self._drape(self._pattern, init_mesh=init, sim_seconds=self._seconds,
                                 progress=lambda f, m: self.progress.emit(float(f), str(m)),
                                 cancel=lambda: self._cancel)
            mesh = readout_from_box(result.box, result.positions)
            info = {"wall_s": float(getattr(result, "wall_seconds", 0.0)),
                    "total_s": time.perf_counter() - t0,
                    "sim_s": float(getattr(result, "sim_seconds", self._seconds)),
                    "quality": getattr(result, "quality", None),
                    "from_scratch": self.from_scratch}
            self.finished_ok.emit(mesh, info)
        except DrapeCancelled:
            self.cancelled.emit()
        except (NSMError, ValueError, RuntimeError) as exc:
            self.failed.emit(f"physics drape failed: {exc}")
        except Exception as exc:  # noqa: BLE001 - a solver crash must not take the app down
            self.failed.emit(f"physics drape failed ({type(exc).__name__}): {exc}")
