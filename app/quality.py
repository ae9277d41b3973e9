"""The quality mesh: the document meshed again by the 128² model when the user pauses.

The live preview is the 64² model (tens of ms, so it follows the mouse); a model folder
may also hold a quality decoder (`model_128.pt`, `GarmentModel.quality_from_run`) on the
same encoder, frames and design space, finer but several times slower. `QualityMesher`
(Qt-free; the window's `QualityController` times the pause) re-meshes the document with
it once the live mesh of the latest edit is on screen and nothing else is waiting, and
shows the answer only when no edit came meanwhile. It loads the quality model on the job
thread the first time it is wanted; a folder without one costs nothing, and one that
fails to load is said once and not tried again. Export writes whatever is shown, and a
physics refine on a pause starts from it.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

QUALITY_PAUSE_MS = 400  # after the last live mesh: a drag pauses, not a frame gap


def default_quality_factory(model: Any) -> Any | None:
    """The quality model of the shipped model folder on the live `model`'s encoder and
    frames; None when none ships (or the live model is not a `GarmentModel`)."""
    from nsm_core.pipeline import MODEL_DIR, GarmentModel

    from .session import torch_threads

    if not isinstance(model, GarmentModel):
        return None
    return GarmentModel.quality_from_run(MODEL_DIR, live=model, threads=torch_threads())


class QualityMesher:
    """Re-mesh the document with the quality model on a pause (`request`)."""

    def __init__(self, session: Any, factory: Callable[[Any], Any] | None = None):
        self.s = session
        self.enabled = True
        self._factory = factory or default_quality_factory
        self.state = "unloaded"  # then "ready", "none" (no quality model) or "failed"
        self.model: Any = None
        self.error = ""

    def set_enabled(self, on: bool) -> None:
        """Turn "quality mesh when I pause" on or off (off: the live mesh stays)."""
        self.enabled = bool(on)
        if not on:
            self.s.jobs.cancel("quality")

    def wanted(self) -> bool:
        """Whether a pause now should bring a quality mesh: on, a quality model that may
        exist, and the live mesh of the latest edit on screen."""
        s = self.s
        last = s.last
        return (self.enabled and self.state in ("unloaded", "ready")
                and s.model_state == "ready" and last is not None and last.kind == "nsm"
                and s.doc.encodable is not None and s.jobs.latest("mesh") == last.seq)

    def request(self) -> bool:
        """Queue the quality mesh of the document as it is; False when not `wanted`."""
        if not self.wanted():
            return False
        s = self.s
        seq = s.last.seq
        pattern, enc = s.doc.pattern.copy(), s.doc.encodable.copy()
        host = s.host

        def job() -> Any:
            from .session import compute_mesh

            if self.state == "unloaded":
                self._load(host.model)
            if self.model is None:
                return None
            t0 = time.perf_counter()
            res = compute_mesh(self.model, pattern, enc)
            res.kind = "quality"
            res.started, res.finished = t0, time.perf_counter()
            return res

        def done(res: Any) -> None:
            if self.state == "failed" and self.error:
                s.say(f"The quality model is not available ({self.error}): the live "
                      "preview stays", 30_000)
                self.error = ""  # said once
            if res is None:
                return
            last = s.last
            # An edit since (a newer live mesh asked for or shown) makes this one stale.
            if last is None or last.seq != seq or s.jobs.latest("mesh") != seq:
                return
            res.seq, res.submitted = seq, getattr(last, "submitted", 0.0)
            s.show(res)

        def failed(exc: Exception) -> None:
            if s.jobs.is_current("quality", box["seq"]):
                s.say(f"Quality mesh failed, keeping the live preview: {exc}")

        box = {"seq": s.jobs.submit("quality", job, done, failed)}
        return True

    def _load(self, live: Any) -> None:
        """Load the quality model (job thread): ready, none, or failed with the reason."""
        try:
            self.model = self._factory(live)
        except Exception as exc:  # noqa: BLE001 - the live preview carries on without it
            self.model, self.state, self.error = None, "failed", str(exc)
            return
        self.state = "ready" if self.model is not None else "none"


__all__ = ["QUALITY_PAUSE_MS", "QualityMesher", "default_quality_factory"]
