"""Physics refine off the GUI thread (the mesh transfer lives in nsm_core.drape.transfer)."""

from __future__ import annotations

import time
from typing import Any

from PySide6.QtCore import QThread, Signal

from nsm_core.drape import DrapeCancelled, build_box_mesh, drape_pattern
from nsm_core.drape.transfer import init_from_readout, readout_from_box
from nsm_core.errors import NSMError
from nsm_core.pattern.model import SewingPattern
from nsm_core.readout import ReadoutMesh

REFINE_SECONDS = 1.0  # simulated seconds for "Drape with physics" from the NSM mesh
SCRATCH_SECONDS = 2.0  # simulated seconds for "Simulate from scratch"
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
