"""The editor's model, Qt-free: `EditorSession` holds the document, the undo facade, the
background jobs and the swap / interpolation / import / physics state (napari's
`ViewerModel`); the Qt window and docks are thin views over it.

Every model call runs on the job thread (`jobs.JobRunner`), each with its own callbacks;
the live preview's meshes are computed in a child process of their own from there
(`model_process.ModelProcess`: no GIL shared with the GUI thread), in-process while it
loads or restarts. Meshes use latest-wins coalescing, and a finished mesh is shown
whenever it is newer than the one on screen, even if a still newer edit is pending: during
a drag the 3D follows the mouse at the model's pace instead of waiting for the mouse to
stop.
"""

from __future__ import annotations

import gc
import os
import time
from collections.abc import Callable
from contextlib import suppress
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np

from nsm_core.drape import build_box_mesh
from nsm_core.drape.transfer import readout_from_box
from nsm_core.errors import ModelFileError, NSMError, PatternError
from nsm_core.panels import load_registry
from nsm_core.pattern import save_pattern
from nsm_core.pattern.model import SewingPattern
from nsm_core.readout import ReadoutMesh

from .commands import Event
from .document import VARIANTS_KEY, Document, encodable_part, load_any
from .jobs import JobRunner, Post
from .model_process import ModelProcess, ModelProcessError, model_process_enabled
from .physics import DrapeJob, DrapeOutcome, DrapeServer
from .quality import QualityMesher

TORCH_THREADS_ENV = "NSM_TORCH_THREADS"
IMPORT_KINDS = {  # kind → (menu / undo text, file-dialog filter)
    "photo": ("Import photo", "Images (*.png *.jpg *.jpeg *.bmp *.webp);;All files (*)"),
    "mesh": ("Import 3D garment",
             "Meshes (*.obj *.ply *.glb *.gltf *.stl *.off);;All files (*)"),
}
KIND_WORDS = {"nsm": "Live preview", "rest": "Flat layout", "interp": "Blend preview",
              "drape": "Physics drape", "physics": "Physics drape",
              "quality": "Quality mesh"}


@runtime_checkable
class GarmentModelAPI(Protocol):
    """What the editor needs of a garment model (`nsm_core.pipeline.GarmentModel`; the
    test fake in `tests/app/fakes.py` satisfies it too)."""

    def encode(self, pattern: SewingPattern) -> np.ndarray:
        """γ of a pattern."""

    def mesh(self, source: Any, template: SewingPattern | None = None) -> Any:
        """An object with `.readout` (ReadoutMesh) and `.timings` (ms) for a pattern or γ."""

    def pattern_from_gamma(self, gamma: np.ndarray, template: SewingPattern) -> SewingPattern:
        """γ's outlines on `template`'s structure."""

    def ghost_outlines(self, pattern: SewingPattern, gamma: np.ndarray | None = None
                       ) -> dict[str, np.ndarray]:
        """The model's view of each panel, (K, 2) panel-local cm (`gamma`: its γ, if known)."""

    def interpolate(self, gamma_a: np.ndarray, gamma_b: np.ndarray, alpha: float
                    ) -> np.ndarray:
        """γ = α·γ_A + (1 − α)·γ_B."""

    def swap_group(self, pattern: SewingPattern, group: str, variant: str | None
                   ) -> SewingPattern:
        """The pattern with one basic panel group replaced (None: removed)."""


@dataclass
class MeshJobResult:
    """What a mesh job hands back: the mesh, where it came from and its timings (ms)."""

    kind: str  # "nsm", "rest" (flat layout), "interp", "drape", "physics", "quality" (128²)
    readout: ReadoutMesh
    timings: dict[str, float] = field(default_factory=dict)
    ghost: dict | None = None
    preview: SewingPattern | None = None
    note: str = ""
    in_range: bool | None = None  # the model's coverage verdict, when the pipeline gives one
    range_reason: str = ""  # why it is out of range
    seq: int = 0
    submitted: float = 0.0  # perf_counter() of the edit that asked for it
    # The job thread's own CPU time and voluntary context switches (waits: mostly for
    # the GIL) during the model's mesh, where the OS reports them (Linux): the mesh's
    # total_ms − job_cpu_ms is time spent waiting.
    job_cpu_ms: float | None = None
    job_waits: int | None = None
    # perf_counter() when the job thread started and finished this live-preview mesh
    # (0: not recorded); with `submitted`, where an edit's time to the screen goes.
    started: float = 0.0
    finished: float = 0.0


def thread_usage() -> tuple[float, int] | None:
    """(CPU seconds, voluntary context switches) of the calling thread; None where the
    OS has no per-thread usage (only Linux reports RUSAGE_THREAD)."""
    with suppress(ImportError, AttributeError, OSError):
        import resource

        ru = resource.getrusage(resource.RUSAGE_THREAD)  # type: ignore[attr-defined]
        return time.thread_time(), ru.ru_nvcsw
    return None


def torch_threads() -> int:
    """Threads for the decoder: $NSM_TORCH_THREADS, default 1. On a loaded machine one
    thread decodes in ~13 ms where two collapse to ~100 ms (they wait on each other)."""
    try:
        return max(1, int(os.environ.get(TORCH_THREADS_ENV, "1")))
    except ValueError:
        return 1


def default_model_factory() -> Any:
    """`GarmentModel.from_assets()` on `torch_threads()`; ModelFileError when missing."""
    try:
        from nsm_core.pipeline import GarmentModel
    except ImportError as exc:
        raise ModelFileError("nsm_core.pipeline", f"not available ({exc})") from None
    return GarmentModel.from_assets(threads=torch_threads())


def default_reconstructor_factory(model: Any) -> Any:
    """`nsm_core.reconstruct.Reconstructor` on the loaded model (E/H and PointNet load on
    first use; a missing file raises ModelFileError)."""
    from nsm_core.reconstruct import Reconstructor

    return Reconstructor(model=model)


def rest_mesh(pattern: SewingPattern, note: str = "") -> MeshJobResult:
    """The flat 3D placement of every panel (box mesh at rest), as a mesh job result."""
    t0 = time.perf_counter()
    readout = readout_from_box(build_box_mesh(pattern))
    return MeshJobResult("rest", readout, {"rest_ms": (time.perf_counter() - t0) * 1e3},
                         note=note)


def _coverage(res: Any) -> bool | None:
    for name in ("in_range", "in_distribution"):
        v = getattr(res, name, None)
        if v is not None:
            return bool(v)
    return None


def compute_mesh(model: Any, pattern: SewingPattern, encodable: SewingPattern | None
                 ) -> MeshJobResult:
    """Job side: the model's mesh + its view of the outlines, else the flat layout."""
    if model is None:
        return rest_mesh(pattern)
    if encodable is None:
        return rest_mesh(pattern, "the model knows none of these pieces: showing the flat "
                                  "layout (use Simulate → Drape with physics)")
    u0 = thread_usage()
    res = model.mesh(encodable)
    u1 = thread_usage()
    try:
        gamma = getattr(res, "gamma", None)
        ghost = (model.ghost_outlines(encodable) if gamma is None
                 else model.ghost_outlines(encodable, gamma))
    except Exception:  # noqa: BLE001 - the ghost is a hint; never lose the mesh over it
        ghost = None
    out = MeshJobResult("nsm", res.readout, dict(res.timings), ghost, in_range=_coverage(res),
                        range_reason=str(getattr(res, "range_reason", "") or ""))
    if u0 is not None and u1 is not None:
        out.job_cpu_ms, out.job_waits = (u1[0] - u0[0]) * 1e3, u1[1] - u0[1]
    return out


def describe(result: MeshJobResult) -> tuple[str, str]:
    """(status text, tooltip) for a shown mesh: 'Live preview 14 ms' and the breakdown."""
    t = result.timings
    total = t.get("total_ms", sum(v for k, v in t.items() if k != "show_ms"))
    word = KIND_WORDS.get(result.kind, result.kind)
    text = f"{word} {total / 1e3:.1f} s" if total >= 10_000 else f"{word} {total:.0f} ms"
    if result.in_range is False:
        text += " · outside what the model has seen"
    names = {"encode_ms": "reading the pattern", "coverage_ms": "range check",
             "decode_ms": "network", "masks_ms": "outlines",
             "readout_ms": "building the mesh", "total_ms": "total", "rest_ms": "flat layout",
             "interp_ms": "blending", "show_ms": "drawing (GUI thread)", "drape_ms": "physics",
             "handover_ms": "hand-over from the model process"}
    tip = "\n".join(f"{names.get(k, k)}: {v:.1f} ms" for k, v in t.items())
    if result.in_range is False:
        tip = ("This design is outside what the model was trained on"
               + (f" ({result.range_reason})" if result.range_reason else "")
               + ": the preview is less exact; Simulate → Drape with physics refines it "
               "(Simulate → Refine when outside the model's range does so on every "
               "pause).\n\n"
               + tip)
    return text, tip


class ModelHost:
    """The model and the reconstruction networks; used only on the job thread."""

    def __init__(self) -> None:
        self.model: Any = None
        self.reconstructor: Any = None


class EditorSession:
    """Document + jobs + editing state, no widgets.

    Events: mesh_changed(MeshJobResult), model_changed(state), message(text, ms),
    interp_changed(), import_finished(ok), physics_changed(running),
    physics_progress(fraction, text).
    """

    def __init__(self, pattern: SewingPattern, path: str | Path | None, post: Post,
                 model_factory: Callable[[], Any] | None = None, drape_fn: Any = None,
                 reconstructor_factory: Callable[[Any], Any] | None = None,
                 physics_fn: Any = None, process_factory: Callable[[], Any] | None = None,
                 quality_factory: Callable[[Any], Any] | None = None):
        self.doc = Document(pattern, path)
        self.post = post
        self.jobs = JobRunner(post)
        self.host = ModelHost()
        self._model_factory = model_factory or default_model_factory
        self._reconstructor_factory = reconstructor_factory or default_reconstructor_factory
        self._drape_fn = drape_fn
        self._physics_fn = physics_fn
        self._drape_server: DrapeServer | None = None
        # The live preview's meshes in a child process with its own GIL (app/model_process):
        # by default with the shipped model; `process_factory` (a module-level callable)
        # for tests; $NSM_MODEL_PROCESS=0 keeps them on the job thread.
        if process_factory is None and model_factory is None and model_process_enabled():
            process_factory = default_model_factory
        self.mesh_process = ModelProcess(process_factory) if process_factory else None
        # The 128² quality mesh on a pause (`quality_factory(live model)` → its model or
        # None; default the shipped folder's `model_128.pt`).
        self.quality = QualityMesher(self, quality_factory)
        self.mesh_changed = Event()
        self.model_changed = Event()
        self.message = Event()
        self.interp_changed = Event()
        self.import_finished = Event()
        self.physics_changed = Event()
        self.physics_progress = Event()
        self.model_state = "loading"  # then "ready" or "missing"
        self.model_error = ""
        self.last: MeshJobResult | None = None
        self.last_message = ""
        self.last_import: Any = None
        self.importing: tuple[str, str] | None = None
        self.drape_job: DrapeJob | None = None
        self._drape_pattern: SewingPattern | None = None
        self.interp_b: SewingPattern | None = None
        self.interp_b_name = ""
        self.gammas: tuple[Any, Any, SewingPattern, SewingPattern] | None = None
        self.interp_preview: SewingPattern | None = None
        self.alpha = 0.0
        self.swapping = False
        self._shown_seq = 0
        self._physics_next = False
        self.doc.pattern_changed.connect(self._on_doc_changed)
        self.doc.message.connect(self.say)

    # --- lifetime ------------------------------------------------------------------------
    def start(self) -> None:
        """The flat layout first (milliseconds), then load the model; its mesh follows."""
        self.jobs.start()
        if self.mesh_process is not None:
            self.mesh_process.start()  # loads its own model beside the in-process one
        pattern0 = self.doc.pattern.copy()
        self._submit_mesh(lambda: rest_mesh(pattern0))
        host, factory = self.host, self._model_factory

        def load() -> Any:
            host.model = factory()
            # Everything alive now (modules, the model, Qt/VTK wrappers) stays alive: a
            # full collection here, then frozen out of later ones. Otherwise the model's
            # first memory trim runs that collection mid-drag, holding the GIL (and so
            # the GUI) for ~350 ms.
            gc.collect()
            gc.freeze()
            return host.model

        self.jobs.submit("model", load, self._model_loaded, self._model_failed)

    def close(self) -> None:
        """Stop the jobs and any drape (the window is closing)."""
        if self.drape_job is not None:
            self.drape_job.cancel()
            self.drape_job.wait(10.0)
        self.jobs.stop()
        if self.mesh_process is not None:
            self.mesh_process.close()
        if self._drape_server is not None:
            self._drape_server.close()

    def say(self, text: str, ms: int = 15_000) -> None:
        """Tell the user something (status bar)."""
        self.last_message = text
        self.message.emit(text, ms)

    @property
    def model(self) -> Any:
        """The loaded model (None until ready); use only on the job thread."""
        return self.host.model if self.model_state == "ready" else None

    def _model_loaded(self, _model: Any) -> None:
        self.model_state = "ready"
        self.model_changed.emit("ready")
        self.request_mesh()

    def _model_failed(self, exc: Exception) -> None:
        self.model_state, self.model_error = "missing", str(exc)
        self.model_changed.emit("missing")
        self.say(f"The garment model is not available ({exc}): showing the flat layout of "
                 "the pieces; physics drape still works", 60_000)
        self.request_mesh()

    # --- the live preview ----------------------------------------------------------------
    def _submit_mesh(self, fn: Callable[[], MeshJobResult]) -> int:
        t0 = time.perf_counter()
        box: dict[str, int] = {}

        def done(result: MeshJobResult) -> None:
            result.seq, result.submitted = box["seq"], t0
            self._deliver_mesh(result)

        def failed(exc: Exception) -> None:
            if self.jobs.is_current("mesh", box["seq"]):
                self.say(f"3D update failed, keeping the last mesh: {exc}")

        box["seq"] = self.jobs.submit("mesh", fn, done, failed)
        return box["seq"]

    def _deliver_mesh(self, result: MeshJobResult) -> None:
        if result.seq <= self._shown_seq:
            return  # an older answer overtaken by one already on screen
        self._shown_seq = result.seq
        if result.kind == "interp":
            self.interp_preview = result.preview
        self.show(result)

    def show(self, result: MeshJobResult) -> None:
        """Make `result` the current mesh and tell the views."""
        self.last = result
        self.mesh_changed.emit(result)
        if result.note:
            self.say(result.note)

    def request_mesh(self) -> int:
        """Queue a mesh of the current document (latest request wins); returns its seq."""
        pattern = self.doc.pattern.copy()
        enc = self.doc.encodable
        enc = enc.copy() if enc is not None else None
        host, proc = self.host, self.mesh_process

        def job() -> MeshJobResult:
            t0 = time.perf_counter()
            model = host.model if self.model_state == "ready" else None
            res = None
            if proc is not None and model is not None and enc is not None:
                try:
                    res = proc.mesh(pattern, enc)
                except ModelProcessError as exc:
                    text = str(exc)
                    self.post(lambda: self.say(text, 30_000))
                    # this edit is meshed here, so it is not lost
            if res is None:
                res = compute_mesh(model, pattern, enc)
            res.started, res.finished = t0, time.perf_counter()
            return res

        return self._submit_mesh(job)

    def _on_doc_changed(self, structural: bool) -> None:
        if self.drape_job is not None and getattr(self.drape_job, "auto", False):
            self.drape_job.cancel()  # "refine when I pause": the live model takes over
        if self.interp_b is not None:
            self.alpha, self.interp_preview = 0.0, None
            self._prepare_interpolation()
        self.request_mesh()

    # --- files ---------------------------------------------------------------------------
    def open_file(self, path: str | Path) -> bool:
        """Open a pattern file; on error say why and keep the current document."""
        try:
            pattern = load_any(path)
        except PatternError as exc:
            self.say(f"Cannot open {Path(path).name}: {exc}")
            return False
        self.doc.load(pattern, path)
        if self.doc.unsupported:
            self.report_unsupported()
            if self.drape_job is not None:
                self.drape_job.cancel()
                self._physics_next = True  # once the running drape has ended
            else:
                self.drape(physics_path=True)
        else:
            self.say(f"Opened {Path(path).name}")
        return True

    def report_unsupported(self) -> None:
        """Name the pieces the model cannot preview."""
        bad = self.doc.unsupported
        if bad:
            self.say(f"The live preview does not know piece(s) {', '.join(bad)}: shown greyed "
                     "in 2D; the other pieces are previewed, and the whole garment is "
                     "draped with physics in the background", 30_000)

    def save_as(self, path: str | Path) -> bool:
        """Save the pattern (atomically) to `path`."""
        try:
            save_pattern(self.doc.pattern, path)
        except OSError as exc:
            self.say(f"Cannot save {path}: {exc}")
            return False
        self.doc.mark_saved(path)
        self.say(f"Saved {Path(path).name}")
        return True

    def export_to(self, path: str | Path) -> bool:
        """Export by suffix: .obj/.glb (current mesh), .svg/.dxf (pattern)."""
        from nsm_core.export import export_dxf, export_mesh, export_svg

        path = Path(path)
        suffix = path.suffix.lower()
        try:
            if suffix in (".obj", ".glb"):
                if self.last is None:
                    self.say("No mesh to export yet")
                    return False
                export_mesh(self.last.readout, path)
            elif suffix == ".svg":
                export_svg(self.doc.pattern, path)
            elif suffix == ".dxf":
                export_dxf(self.doc.pattern, path)
            else:
                self.say(f"Unknown export format '{suffix}'")
                return False
        except (OSError, ValueError, NSMError) as exc:
            self.say(f"Export failed: {exc}")
            return False
        self.say(f"Exported {path.name}")
        return True

    # --- panel-group swaps ---------------------------------------------------------------
    def present_groups(self) -> dict[str, str | None]:
        """{group: current variant or None (present, variant unknown)} of the document."""
        from nsm_core.swap import group_variants

        present: dict[str, str | None] = {}
        variants = self.doc.variants
        gtype = self.doc.pattern.garment_type or self.doc.pattern.name
        for a in self.doc.slots.values():
            v = variants.get(a.group)
            if v is None and gtype in group_variants(a.group):
                v = gtype
            present[a.group] = v
        return present

    def swap_options(self) -> dict[str, dict[str, str]]:
        """{group: {variant ('' = remove): why it is refused, '' when offered}}."""
        from nsm_core.swap import swap_options

        enc = self.doc.encodable
        return {} if enc is None else swap_options(enc)

    def swap_group(self, group: str, variant: str) -> bool:
        """Replace group `group` by `variant`'s panels ('' removes it), seams fitted."""
        if self.model_state != "ready":
            self.say("Swapping pieces needs the garment model")
            return False
        reason = self.swap_options().get(group, {}).get(variant, "")
        if reason:
            self.say(f"Cannot swap: {reason}")
            return False
        from nsm_core.swap import fit_seams

        pattern, host, v = self.doc.pattern.copy(), self.host, variant or None

        def job() -> SewingPattern:
            return fit_seams(host.model.swap_group(pattern, group, v))

        def failed(exc: Exception) -> None:
            self.swapping = False
            self.say(f"Swap failed: {exc}")
            self.model_changed.emit(self.model_state)  # the docks show the truth again

        self.swapping = True
        self.jobs.submit("swap", job, lambda c: self._finish_swap(c, group, variant), failed)
        return True

    def _finish_swap(self, candidate: SewingPattern, group: str, variant: str) -> None:
        self.swapping = False
        candidate = candidate.copy()
        variants = dict(candidate.properties.get(VARIANTS_KEY) or self.doc.variants)
        if variant:
            variants[group] = variant
        else:
            variants.pop(group, None)
        candidate.properties[VARIANTS_KEY] = variants
        title = load_registry().group_titles.get(group, group)
        text = f"Swap {title} → {variant}" if variant else f"Remove {title}"
        if self.doc.replace(candidate, text):
            self.say(text)
        else:
            self.model_changed.emit(self.model_state)

    # --- interpolation -------------------------------------------------------------------
    def set_interpolation_b(self, pattern: SewingPattern, name: str) -> bool:
        """Use `pattern` as the other garment of the blend (encoded on the job thread)."""
        if self.model_state != "ready":
            self.say("Blending needs the garment model")
            return False
        self.interp_b, self.interp_b_name = pattern, name
        self.alpha = 0.0
        return self._prepare_interpolation()

    def _prepare_interpolation(self) -> bool:
        a = self.doc.encodable
        b, _ = encodable_part(self.interp_b) if self.interp_b is not None else (None, [])
        self.gammas = None
        self.interp_changed.emit()
        if a is None or b is None:
            self.say("Blending needs garments the model knows")
            return False
        a, b, host = a.copy(), b.copy(), self.host

        def failed(exc: Exception) -> None:
            self.gammas = None
            self.interp_changed.emit()
            self.say(f"Cannot blend with '{self.interp_b_name}': {exc}")

        def done(res) -> None:
            self.gammas = res
            self.interp_changed.emit()
            self.say(f"'{self.interp_b_name}' is ready: move the slider towards it")

        self.jobs.submit("interp_prepare",
                         lambda: (host.model.encode(a), host.model.encode(b), a, b), done, failed)
        return True

    def set_alpha(self, alpha: float) -> None:
        """Blend position: 0 the current garment, 1 the other one (γ = (1−α)·γ_A + α·γ_B)."""
        self.alpha = float(alpha)
        if self.gammas is None:
            return
        if self.alpha <= 0.0:
            self.interp_preview = None
            self.interp_changed.emit()
            self.request_mesh()
            return
        ga, gb, a, b = self.gammas
        # The structure (loops, stitches) comes from the nearer garment unless both agree.
        template = a if set(a.panels) == set(b.panels) or self.alpha <= 0.5 else b
        host, w = self.host, 1.0 - self.alpha

        def job() -> MeshJobResult:
            t0 = time.perf_counter()
            gamma = host.model.interpolate(ga, gb, w)
            t1 = time.perf_counter()
            res = host.model.mesh(gamma, template=template)
            preview = host.model.pattern_from_gamma(gamma, template)
            return MeshJobResult("interp", res.readout,
                                 {"interp_ms": (t1 - t0) * 1e3, **dict(res.timings)},
                                 preview=preview)

        self._submit_mesh(job)

    def apply_interpolation(self) -> bool:
        """Make the previewed blend the document (undoable)."""
        if self.interp_preview is None:
            self.say("Move the slider first: nothing to apply")
            return False
        return self.doc.replace(self.interp_preview.copy(),
                                f"Apply blend ({self.alpha:.0%} {self.interp_b_name})")

    # --- imports -------------------------------------------------------------------------
    def import_file(self, path: str | Path, kind: str) -> bool:
        """Reconstruct a garment from a photo ('photo') or a 3D mesh ('mesh'); the
        prediction becomes a new, untitled document (undoable). False when it cannot start."""
        path = Path(path)
        label = IMPORT_KINDS[kind][0]
        if self.importing is not None:
            self.say(f"An import is already running ({self.importing[1]})")
            return False
        if self.model_state != "ready":
            self.say(f"{label} needs the garment model, which is "
                     + ("still loading" if self.model_state == "loading" else "not available"))
            return False
        host, factory = self.host, self._reconstructor_factory

        def job() -> Any:
            if host.reconstructor is None:
                host.reconstructor = factory(host.model)
            if kind == "photo":
                from nsm_core.reconstruct import read_image

                return host.reconstructor.from_image(read_image(path))
            from nsm_core.reconstruct import read_mesh

            return host.reconstructor.from_mesh(read_mesh(path))

        def failed(exc: Exception) -> None:
            self.importing = None
            self.say(f"{label} failed for {path.name}: {exc}. The current garment is "
                     "unchanged", 60_000)
            self.import_finished.emit(False)

        self.importing = (kind, path.name)
        self.say(f"{label}: reconstructing from {path.name}…", 0)
        self.jobs.submit("import", job, lambda rec: self._finish_import(rec, kind, path.name),
                         failed)
        return True

    def _finish_import(self, rec: Any, kind: str, name: str) -> None:
        self.importing = None
        pattern = rec.pattern.copy()
        pattern.name = f"{Path(name).stem}_{rec.garment_type}"
        if not self.doc.open_new(pattern, f"{IMPORT_KINDS[kind][0]} {name}"):
            self.import_finished.emit(False)
            return
        self.last_import = rec
        text = f"Imported {name} as a {rec.garment_type} ({', '.join(rec.groups)})"
        if rec.chamfer is not None:
            text += (f"; reconstruction error against the imported mesh: Chamfer "
                     f"{rec.chamfer:.2f} cm, P2S {rec.p2s:.2f} cm")
        else:
            text += "; no ground truth for a photo, so no error figure"
        self.say(text + ". Undo (Ctrl+Z) brings back the previous garment", 120_000)
        self.import_finished.emit(True)

    # --- physics -------------------------------------------------------------------------
    def drape(self, from_scratch: bool = False, auto: bool = False,
              physics_path: bool = False) -> bool:
        """Start a physics drape in the background (refine the current mesh, or from
        rest); `auto` marks a "refine when I pause" run, which the next edit cancels;
        `physics_path` drapes the whole pattern the way `nsm export` does for what the
        live model cannot show (cached by pattern digest)."""
        if self.drape_job is not None:
            if not auto:
                self.say("A simulation is already running")
            return False
        start = None
        if not from_scratch and self.last is not None and self.last.kind != "rest":
            start = self.last.readout
        child = self._physics_fn is None if physics_path else self._drape_fn is None
        if child and self._drape_server is None:
            self._drape_server = DrapeServer()
        job = DrapeJob(self.doc.pattern, self.post, start=start, drape_fn=self._drape_fn,
                       server=self._drape_server, physics_path=physics_path,
                       physics_fn=self._physics_fn, on_progress=self.physics_progress.emit,
                       on_done=self._drape_done, on_failed=self.say,
                       on_cancelled=lambda: self.say("Physics drape cancelled"),
                       on_finished=self._drape_finished)
        job.auto = auto  # type: ignore[attr-defined]
        self.drape_job, self._drape_pattern = job, self.doc.pattern
        what = "of the whole pattern" if physics_path else (
            "from scratch" if start is None else "from the live preview")
        self.say(f"Physics drape {what}…", 0)
        self.physics_changed.emit(True)
        job.start()
        return True

    def cancel_drape(self) -> None:
        """Stop the running simulation (it ends within about a second)."""
        if self.drape_job is not None:
            self.drape_job.cancel()

    def _drape_done(self, out: DrapeOutcome) -> None:
        if self._drape_pattern is not self.doc.pattern:
            self.say("Physics drape finished, but the pattern changed meanwhile: result dropped")
            return
        info = out.info
        if info.get("physics_path"):
            self.show(MeshJobResult("physics", out.mesh, {"drape_ms": info["total_s"] * 1e3}))
            note = "" if info.get("accepted", True) else " (quality: check)"
            bad = ", ".join(self.doc.unsupported) or "some pieces"
            self.say(f"Physics drape of the whole garment (the live preview does not know "
                     f"{bad}; shown greyed in 2D): "
                     + ("from the physics cache" if info.get("cached") else
                        f"draped in {info['total_s']:.1f} s") + note, 60_000)
            return
        q = info.get("quality")
        verdict = "" if q is None else (" · quality ok" if bool(q) else " · quality: check")
        what = "from scratch" if info.get("from_scratch") else "refined from the live preview"
        self.show(MeshJobResult("drape", out.mesh, {"drape_ms": info["total_s"] * 1e3}))
        self.say(f"Physics drape {what}: {info['sim_s']:.2f} s simulated in "
                 f"{info['wall_s']:.1f} s (total {info['total_s']:.1f} s){verdict}", 60_000)

    def _drape_finished(self) -> None:
        self.drape_job = None
        self.physics_changed.emit(False)
        if self._physics_next:
            self._physics_next = False
            self.drape(physics_path=True)
