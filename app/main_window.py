"""The main window: 2D pattern editor | 3D viewport, docks, menus, status bar.

It wires the document to the views and runs every model call on the worker thread:
an edit → `model.mesh(pattern)` on the "mesh" channel (latest wins) → the viewport.
Without model weights the window still works: the flat 3D placement of the panels is
shown and physics drape is offered.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from PySide6.QtCore import QEvent, Qt, QTimer, Signal
from PySide6.QtGui import QAction, QCloseEvent, QKeySequence
from PySide6.QtWidgets import (
    QApplication,
    QFileDialog,
    QLabel,
    QMainWindow,
    QMessageBox,
    QProgressBar,
    QPushButton,
    QSplitter,
    QToolBar,
    QVBoxLayout,
    QWidget,
)

from nsm_core.drape import build_box_mesh
from nsm_core.drape.transfer import readout_from_box
from nsm_core.errors import ModelFileError, NSMError, PatternError
from nsm_core.export import export_mesh, export_svg
from nsm_core.panels import load_registry
from nsm_core.pattern import save_pattern
from nsm_core.pattern.model import SewingPattern
from nsm_core.readout import ReadoutMesh

from .docks import InterpolationDock, SwapDock, group_variants
from .document import VARIANTS_KEY, Document, encodable_part
from .files import AUTOSAVE_MS, Autosaver, RecentFiles, default_example, example_files, load_any
from .files import settings as app_settings
from .pattern_view import PatternView
from .physics import DrapeJob
from .viewport import Viewport
from .worker import CoalescingWorker

APP_NAME = "NSM Studio"
MESSAGE_MS = 15_000
EXPORT_FILTERS = ("Wavefront OBJ (*.obj);;Binary glTF (*.glb);;Pattern SVG (*.svg);;"
                  "3D view PNG (*.png)")
IMPORT_KINDS = {  # kind → (menu / undo text, file-dialog filter)
    "photo": ("Import photo", "Images (*.png *.jpg *.jpeg *.bmp *.webp);;All files (*)"),
    "mesh": ("Import 3D garment",
             "Meshes (*.obj *.ply *.glb *.gltf *.stl *.off);;All files (*)"),
}


@dataclass
class MeshJobResult:
    """What a mesh job hands back: the mesh, where it came from and its timings (ms)."""

    kind: str  # "nsm" (model readout), "rest" (box mesh at rest), "interp", "drape"
    readout: ReadoutMesh
    timings: dict[str, float] = field(default_factory=dict)
    ghost: dict | None = None
    preview: SewingPattern | None = None
    note: str = ""


class ModelHost:
    """Holds the model (and the reconstruction networks once an import needs them);
    written and used only on the worker thread."""

    def __init__(self):
        self.model: Any = None
        self.reconstructor: Any = None


def default_reconstructor_factory(model: Any) -> Any:
    """`nsm_core.reconstruct.Reconstructor` on the loaded model and assets/model's E/H and
    PointNet (each loaded on first use; a missing file raises ModelFileError)."""
    from nsm_core.reconstruct import Reconstructor

    return Reconstructor(model=model)


def import_summary(rec: Any, name: str) -> str:
    """Status-bar text of a finished import: what came out and, when the input was a
    mesh (a ground truth), the reconstruction error against it."""
    text = f"Imported {name} as a {rec.garment_type} ({', '.join(rec.groups)})"
    if rec.chamfer is not None:
        text += (f"; reconstruction error against the imported mesh: Chamfer "
                 f"{rec.chamfer:.2f} cm, P2S {rec.p2s:.2f} cm")
    else:
        text += "; no ground truth for a photo, so no error figure"
    return text + ". Undo (Ctrl+Z) brings back the previous garment"


def default_model_factory() -> Any:
    """`GarmentModel.from_assets()`; ModelFileError when the pipeline or weights are missing."""
    try:
        from nsm_core.pipeline import GarmentModel
    except ImportError as exc:
        raise ModelFileError("nsm_core.pipeline", f"not available ({exc})") from None
    return GarmentModel.from_assets()


def rest_mesh(pattern: SewingPattern, note: str = "") -> MeshJobResult:
    """The flat 3D placement of every panel (box mesh at rest), as a mesh job result."""
    t0 = time.perf_counter()
    readout = readout_from_box(build_box_mesh(pattern))
    return MeshJobResult("rest", readout, {"rest_ms": (time.perf_counter() - t0) * 1e3},
                         note=note)


def compute_mesh(model: Any, pattern: SewingPattern, encodable: SewingPattern | None
                 ) -> MeshJobResult:
    """Worker-side: NSM mesh + ghost outlines of the encodable part, else the rest mesh."""
    if model is None:
        return rest_mesh(pattern)
    if encodable is None:
        return rest_mesh(pattern, "no panel NSM can encode: showing the flat placement")
    res = model.mesh(encodable)
    try:
        ghost = model.ghost_outlines(encodable)
    except Exception:  # noqa: BLE001 - the ghost is a hint; never lose the mesh over it
        ghost = None
    return MeshJobResult("nsm", res.readout, dict(res.timings), ghost)


def format_timings(t: dict[str, float]) -> str:
    """'encode 2 ms · decode 14 ms · …' for the status bar."""
    names = {"encode_ms": "encode", "decode_ms": "decode", "readout_ms": "readout",
             "total_ms": "total", "rest_ms": "flat placement", "interp_ms": "interpolate"}
    parts = [f"{names.get(k, k.removesuffix('_ms'))} "
             + (f"{v / 1e3:.1f} s" if v >= 10_000 else f"{v:.0f} ms") for k, v in t.items()]
    return " · ".join(parts)


class MainWindow(QMainWindow):
    """NSM Studio's main window.

    `model_factory` builds the GarmentModel on the worker thread (default: from the
    shipped assets); `drape_fn` replaces `drape_pattern` (tests); `interactive` enables
    the dialogs that block (save-changes and recovery questions).
    Signal mesh_ready(kind) after each mesh reaches the viewport.
    """

    mesh_ready = Signal(str)
    model_ready = Signal(bool)
    import_finished = Signal(bool)

    def __init__(self, pattern: SewingPattern | None = None, path: str | Path | None = None,
                 model_factory: Callable[[], Any] | None = None, drape_fn: Any = None,
                 interactive: bool = False, autosave_ms: int = AUTOSAVE_MS, parent=None,
                 reconstructor_factory: Callable[[Any], Any] | None = None):
        super().__init__(parent)
        self.setAttribute(Qt.WidgetAttribute.WA_DeleteOnClose)
        self.setObjectName("nsm_main_window")
        self.interactive = interactive
        self._drape_fn = drape_fn
        self._model_loaded = False
        self._model_error = ""
        self._host = ModelHost()
        self._last: MeshJobResult | None = None
        self._drape_job: DrapeJob | None = None
        self._drape_pattern: SewingPattern | None = None
        self._interp_b: SewingPattern | None = None
        self._interp_b_name = ""
        self._gammas: tuple[Any, Any] | None = None
        self._interp_preview: SewingPattern | None = None
        self._reconstructor_factory = reconstructor_factory or default_reconstructor_factory
        self._importing: tuple[str, str] | None = None  # (kind, file name) while running
        self.last_import: Any = None  # the last Reconstruction (tests, status)
        self.last_message = ""
        self.recent = RecentFiles()
        if pattern is None:
            path = default_example()
            pattern = load_any(path)
        self.doc = Document(pattern, path, self)
        self.worker = CoalescingWorker(self)
        self.worker.done.connect(self._on_job_done)
        self.worker.failed.connect(self._on_job_failed)
        self._build_ui()
        self._build_menus()
        self.doc.pattern_changed.connect(self._on_doc_changed)
        self.doc.path_changed.connect(self._update_title)
        self.doc.message.connect(self.show_message)
        self.doc.undo_stack.cleanChanged.connect(self._update_title)
        self.autosaver = Autosaver(self.doc, autosave_ms, self)
        self.autosaver.saved.connect(lambda p: self.statusBar().showMessage(
            f"Autosaved to {p}", 3000))
        self.autosaver.start()
        self._update_title()
        self._refresh_docks()
        self._report_unsupported()
        self.resize(1600, 960)
        factory = model_factory or default_model_factory
        host = self._host

        def load_model() -> Any:
            host.model = factory()
            return host.model

        self.model_state = "loading"  # then "ready" or "missing"
        self.worker.start()
        # The flat placement first (milliseconds), so the garment is on screen while the
        # model loads; the NSM mesh replaces it once the model is ready.
        pattern0 = self.doc.pattern.copy()
        self.worker.submit("mesh", lambda: rest_mesh(pattern0))
        self.worker.submit("model", load_model)
        self._set_model_label("NSM model: loading…")

    # --- UI ------------------------------------------------------------------------------
    def _build_ui(self) -> None:
        left = QWidget(self)
        lay = QVBoxLayout(left)
        lay.setContentsMargins(0, 0, 0, 0)
        lay.setSpacing(0)
        self.pattern_toolbar = QToolBar("2D pattern", left)
        lay.addWidget(self.pattern_toolbar)
        self.info_label = QLabel("Click a panel to see its name, slot and group.")
        self.info_label.setObjectName("panel_info")
        self.info_label.setStyleSheet("padding: 4px 8px; background: #f1f3f6; color: #333;"
                                      "border-bottom: 1px solid #dde1e6;")
        lay.addWidget(self.info_label)
        self.pattern_view = PatternView(self.doc, left)
        self.pattern_view.panel_selected.connect(self._on_panel_selected)
        self.pattern_view.hover_info.connect(lambda t: self.statusBar().showMessage(t, 4000))
        lay.addWidget(self.pattern_view, 1)
        self.viewport = Viewport(self)
        self.splitter = QSplitter(Qt.Orientation.Horizontal, self)
        self.splitter.addWidget(left)
        self.splitter.addWidget(self.viewport)
        self.splitter.setStretchFactor(0, 1)
        self.splitter.setStretchFactor(1, 1)
        self.splitter.setSizes([640, 640])
        self.setCentralWidget(self.splitter)

        self.swap_dock = SwapDock(self)
        self.swap_dock.swap_requested.connect(self.swap_group)
        self.interp_dock = InterpolationDock(self)
        self.interp_dock.b_requested.connect(self._on_b_requested)
        self.interp_dock.alpha_changed.connect(self._on_alpha)
        self.interp_dock.apply_requested.connect(self.apply_interpolation)
        self.addDockWidget(Qt.DockWidgetArea.RightDockWidgetArea, self.swap_dock)
        self.addDockWidget(Qt.DockWidgetArea.RightDockWidgetArea, self.interp_dock)
        self.resizeDocks([self.swap_dock], [290], Qt.Orientation.Horizontal)
        self.swap_dock.set_available(False, "Loading the NSM model…")
        self.interp_dock.set_available(False, "Loading the NSM model…")

        sb = self.statusBar()
        self.timing_label = QLabel("")
        self.timing_label.setObjectName("timings")
        self.model_label = QLabel("")
        self.progress = QProgressBar()
        self.progress.setRange(0, 1000)
        self.progress.setMaximumWidth(180)
        self.progress.setVisible(False)
        self.cancel_button = QPushButton("Cancel")
        self.cancel_button.setVisible(False)
        self.cancel_button.clicked.connect(self.cancel_drape)
        sb.addPermanentWidget(self.progress)
        sb.addPermanentWidget(self.cancel_button)
        sb.addPermanentWidget(self.timing_label)
        sb.addPermanentWidget(self.model_label)

    def _action(self, text: str, slot, shortcut=None, checkable: bool = False,
                checked: bool = False, tip: str = "") -> QAction:
        a = QAction(text, self)
        if shortcut is not None:
            if isinstance(shortcut, (list, tuple)):
                a.setShortcuts([QKeySequence(s) for s in shortcut])
            else:
                a.setShortcut(QKeySequence(shortcut))
        if checkable:
            a.setCheckable(True)
            a.setChecked(checked)
            a.toggled.connect(slot)
        else:
            a.triggered.connect(slot)
        if tip:
            a.setToolTip(tip)
            a.setStatusTip(tip)
        return a

    def _build_menus(self) -> None:
        mb = self.menuBar()
        m = mb.addMenu("&File")
        self.open_action = self._action("&Open…", self._open_dialog, QKeySequence.StandardKey.Open)
        m.addAction(self.open_action)
        self.recent_menu = m.addMenu("Open &Recent")
        self.recent_menu.aboutToShow.connect(self._fill_recent)
        ex = m.addMenu("Open &Example")
        for p in example_files():
            ex.addAction(p.stem, lambda p=p: self.open_file(p))
        self.import_photo_action = self._action(
            "Import &photo…", lambda: self._import_dialog("photo"),
            tip="Predict a sewing pattern from one front picture of a garment (networks E, H)")
        self.import_mesh_action = self._action(
            "Import 3D &garment…", lambda: self._import_dialog("mesh"),
            tip="Predict a sewing pattern from a 3D garment mesh (PointNet)")
        m.addAction(self.import_photo_action)
        m.addAction(self.import_mesh_action)
        m.addSeparator()
        self.save_action = self._action("&Save", self.save, QKeySequence.StandardKey.Save)
        m.addAction(self.save_action)
        m.addAction(self._action("Save &As…", self._save_as_dialog,
                                 QKeySequence.StandardKey.SaveAs))
        self.export_action = self._action("&Export…", self._export_dialog, "Ctrl+E",
                                          tip="Export OBJ, GLB, SVG or a PNG of the 3D view")
        m.addAction(self.export_action)
        m.addSeparator()
        m.addAction(self._action("&Quit", self.close, QKeySequence.StandardKey.Quit))

        m = mb.addMenu("&Edit")
        self.undo_action = self.doc.undo_stack.createUndoAction(self, "&Undo")
        self.undo_action.setShortcut(QKeySequence.StandardKey.Undo)
        self.redo_action = self.doc.undo_stack.createRedoAction(self, "&Redo")
        self.redo_action.setShortcuts([QKeySequence("Ctrl+Shift+Z"), QKeySequence("Ctrl+Y")])
        m.addAction(self.undo_action)
        m.addAction(self.redo_action)
        m.addSeparator()
        self.symmetric_action = self._action(
            "S&ymmetric editing", self._set_symmetric, "Ctrl+M", checkable=True,
            tip="Mirror a drag onto the left/right partner piece (or the other half)")
        m.addAction(self.symmetric_action)

        m = mb.addMenu("&View")
        self.ghost_action = self._action("PCA &ghost outlines", self.pattern_view.set_show_ghost,
                                         checkable=True, checked=True,
                                         tip="Faint outline of each panel as NSM's PCA sees it")
        fit = self._action("&Fit pattern", self.pattern_view.fit, "Ctrl+0")
        relayout = self._action("Re-&layout panels", self.pattern_view.relayout,
                                tip="Lay the panels out side by side again")
        for a in (self.ghost_action, fit, relayout):
            m.addAction(a)
        m.addSeparator()
        for a in self.viewport.toolbar.actions():
            if not a.isSeparator():
                m.addAction(a)
        m.addSeparator()
        m.addAction(self.swap_dock.toggleViewAction())
        m.addAction(self.interp_dock.toggleViewAction())

        m = mb.addMenu("&Simulate")
        self.drape_action = self._action("&Drape with physics", self.drape, "Ctrl+D",
                                         tip="Refine the current mesh with ~1 s of cloth "
                                             "simulation")
        self.scratch_action = self._action("Simulate from &scratch",
                                           lambda: self.drape(from_scratch=True),
                                           tip="Drape the flat panels from rest")
        self.cancel_action = self._action("&Cancel simulation", self.cancel_drape)
        self.cancel_action.setEnabled(False)
        for a in (self.drape_action, self.scratch_action, self.cancel_action):
            m.addAction(a)
        self.viewport.toolbar.addAction(self.drape_action)
        self.viewport.toolbar.addAction(self.scratch_action)

        m = mb.addMenu("&Help")
        m.addAction(self._action("&About NSM Studio", self._about))

        tb = self.pattern_toolbar
        # Toolbar buttons with short fixed labels (the menu items carry the command name
        # and the shortcuts; one shortcut bound twice would be ambiguous).
        stack = self.doc.undo_stack
        undo_tb = self._action("Undo", stack.undo, tip="Undo (Ctrl+Z)")
        redo_tb = self._action("Redo", stack.redo, tip="Redo (Ctrl+Shift+Z)")
        undo_tb.setEnabled(stack.canUndo())
        redo_tb.setEnabled(stack.canRedo())
        stack.canUndoChanged.connect(undo_tb.setEnabled)
        stack.canRedoChanged.connect(redo_tb.setEnabled)
        stack.undoTextChanged.connect(lambda t: undo_tb.setToolTip(f"Undo {t} (Ctrl+Z)"))
        stack.redoTextChanged.connect(lambda t: redo_tb.setToolTip(f"Redo {t} (Ctrl+Shift+Z)"))
        tb.addAction(undo_tb)
        tb.addAction(redo_tb)
        tb.addSeparator()
        tb.addAction(self.symmetric_action)
        tb.addAction(self.ghost_action)
        tb.addSeparator()
        tb.addAction(fit)
        tb.addAction(relayout)

    # --- messages ------------------------------------------------------------------------
    def show_message(self, text: str, ms: int = MESSAGE_MS) -> None:
        """Show a message on the status bar (errors too: the app keeps going)."""
        self.last_message = text
        self.statusBar().showMessage(text, ms)

    def _set_model_label(self, text: str) -> None:
        self.model_label.setText(text)

    def _update_title(self, *_args) -> None:
        self.setWindowTitle(f"{self.doc.title}[*] — {APP_NAME}")
        self.setWindowModified(self.doc.is_modified())

    def _report_unsupported(self) -> None:
        bad = self.doc.unsupported
        if bad:
            self.show_message(f"NSM cannot encode panel(s) {', '.join(bad)}: shown greyed in "
                              "2D; the other panels are meshed", 30_000)

    def _on_panel_selected(self, name: str) -> None:
        self.viewport.highlight_panel(name)
        if not name:
            self.info_label.setText("Click a panel to see its name, slot and group.")
            return
        a = self.doc.slots.get(name)
        if a is None:
            self.info_label.setText(f"<b>{name}</b> — not encodable by NSM (no slot)")
            return
        reg = load_registry()
        mirror = reg.slots[a.slot].mirror
        extra = f" · mirror slot <i>{mirror}</i>" if mirror else ""
        self.info_label.setText(f"<b>{name}</b> — slot <i>{a.slot}</i> · group "
                                f"<i>{reg.group_titles.get(a.group, a.group)}</i>{extra}")

    # --- the live pipeline ---------------------------------------------------------------
    def request_mesh(self) -> int:
        """Queue a mesh of the current document (latest request wins); returns its seq."""
        pattern = self.doc.pattern.copy()
        enc = self.doc.encodable
        enc = enc.copy() if enc is not None else None
        host = self._host
        return self.worker.submit("mesh", lambda: compute_mesh(host.model, pattern, enc))

    def _on_doc_changed(self, structural: bool) -> None:
        self._update_title()
        if structural:
            self._refresh_docks()
            self._report_unsupported()
        if self._interp_b is not None:
            # A's embedding changed: back to α = 1 and re-encode A against B.
            self.interp_dock.reset()
            self.pattern_view.set_preview(None)
            self._interp_preview = None
            self._prepare_interpolation()
        self.request_mesh()

    def _on_job_done(self, channel: str, seq: int, result: Any, elapsed_ms: float) -> None:
        if channel == "model":
            self._model_loaded = True
            self.model_state = "ready"
            self._set_model_label("NSM model: ready")
            self.swap_dock.set_available(True)
            self.interp_dock.set_available(True)
            self.model_ready.emit(True)
            self.request_mesh()
            return
        if not self.worker.is_current(channel, seq):
            return  # superseded by a newer request
        if channel == "mesh":
            self._show_result(result)
        elif channel == "swap":
            self._finish_swap(*result)
        elif channel == "interp_prepare":
            self._gammas = result
            self.interp_dock.set_b(self._interp_b_name, ready=True)
            self.show_message(f"Garment B '{self._interp_b_name}' loaded: move the slider")
        elif channel == "import":
            self._finish_import(result)

    def _on_job_failed(self, channel: str, seq: int, exc: Exception) -> None:
        if channel == "model":
            self._model_loaded = False
            self.model_state = "missing"
            self._model_error = str(exc)
            self._set_model_label("NSM model: not available")
            reason = "Needs the NSM model (not available)."
            self.swap_dock.set_available(False, reason)
            self.interp_dock.set_available(False, reason)
            self.show_message(f"NSM model not available ({exc}): showing the flat 3D placement"
                              " of the panels; physics drape still works", 60_000)
            self.model_ready.emit(False)
            self.request_mesh()
            return
        if not self.worker.is_current(channel, seq):
            return
        if channel == "mesh":
            self.show_message(f"3D update failed, keeping the last mesh: {exc}")
        elif channel == "swap":
            self.show_message(f"Swap failed: {exc}")
            self._refresh_docks()
        elif channel == "interp_prepare":
            self._gammas = None
            self.interp_dock.set_b(None, ready=False)
            self.show_message(f"Cannot interpolate with '{self._interp_b_name}': {exc}")
        elif channel == "import":
            kind, name = self._end_import()
            self.show_message(f"{IMPORT_KINDS[kind][0]} failed for {name}: {exc}. The "
                              f"current garment is unchanged", 60_000)
            self.import_finished.emit(False)

    def _show_result(self, result: MeshJobResult) -> None:
        self.viewport.show_mesh(result.readout, self.doc.pattern.panel_order)
        self._last = result
        label = format_timings(result.timings)
        if result.kind == "rest" and self._model_loaded:
            label = "flat placement · " + label
        self.timing_label.setText(label)
        if result.kind == "interp":
            self._interp_preview = result.preview
            self.pattern_view.set_preview(result.preview)
        elif result.ghost is not None:
            self.pattern_view.set_ghost(result.ghost)
        if result.note:
            self.show_message(result.note)
        self.mesh_ready.emit(result.kind)

    @property
    def current_mesh(self) -> ReadoutMesh | None:
        """The mesh the viewport shows (NSM, rest, interpolated or draped)."""
        return self._last.readout if self._last is not None else None

    @property
    def current_kind(self) -> str:
        """Where the shown mesh came from ('' before the first)."""
        return self._last.kind if self._last is not None else ""

    @property
    def model(self) -> Any:
        """The loaded model (None until loaded or when unavailable); use on the worker."""
        return self._host.model if self._model_loaded else None

    # --- panel-class swap --------------------------------------------------------------------
    def _refresh_docks(self) -> None:
        present: dict[str, str | None] = {}
        variants = self.doc.variants
        gtype = self.doc.pattern.garment_type or self.doc.pattern.name
        for a in self.doc.slots.values():
            v = variants.get(a.group)
            if v is None and gtype in group_variants(a.group):
                v = gtype
            present[a.group] = v
        self.swap_dock.refresh(present)

    def swap_group(self, group: str, variant: str) -> None:
        """Replace group `group` by `variant`'s panels ('' removes it), via the model."""
        if not self._model_loaded:
            self.show_message("Swapping panel groups needs the NSM model")
            return
        pattern = self.doc.pattern.copy()
        host = self._host
        v = variant or None
        self.worker.submit("swap", lambda: (host.model.swap_group(pattern, group, v), group,
                                            variant))

    def _finish_swap(self, candidate: SewingPattern, group: str, variant: str) -> None:
        candidate = candidate.copy()
        variants = dict(candidate.properties.get(VARIANTS_KEY) or self.doc.variants)
        if variant:
            variants[group] = variant
        else:
            variants.pop(group, None)
        candidate.properties[VARIANTS_KEY] = variants
        title = load_registry().group_titles.get(group, group)
        text = f"Swap {title} → {variant}" if variant else f"Remove {title}"
        if not self.doc.replace(candidate, text):
            self._refresh_docks()
            return
        self.show_message(text)

    # --- interpolation ---------------------------------------------------------------------
    def _on_b_requested(self, kind: str, value: str) -> None:
        try:
            if kind == "file":
                path = value
                if not path:
                    path, _ = QFileDialog.getOpenFileName(self, "Garment B", "",
                                                          "Patterns (*.json)")
                    if not path:
                        return
                pattern, name = load_any(path), Path(path).stem
            else:
                from nsm_core.templates import default_pattern

                pattern, name = default_pattern(value), value
        except (NSMError, ValueError) as exc:
            self.show_message(f"Cannot load garment B: {exc}")
            return
        self.set_interpolation_b(pattern, name)

    def set_interpolation_b(self, pattern: SewingPattern, name: str) -> None:
        """Use `pattern` as garment B (its embedding is computed on the worker)."""
        if not self._model_loaded:
            self.show_message("Interpolation needs the NSM model")
            return
        self._interp_b, self._interp_b_name = pattern, name
        self._gammas = None
        self.interp_dock.reset()
        self.interp_dock.set_b(f"{name} (encoding…)", ready=False)
        self._prepare_interpolation()

    def _prepare_interpolation(self) -> None:
        a = self.doc.encodable
        b, _ = encodable_part(self._interp_b) if self._interp_b is not None else (None, [])
        if a is None or b is None:
            self.show_message("Interpolation needs garments NSM can encode")
            return
        a, b = a.copy(), b.copy()
        host = self._host
        self._gammas = None
        self.interp_dock.set_b(f"{self._interp_b_name} (encoding…)", ready=False)
        self.worker.submit("interp_prepare",
                           lambda: (host.model.encode(a), host.model.encode(b), a, b))

    def _on_alpha(self, alpha: float) -> None:
        if self._gammas is None:
            return
        if alpha >= 1.0:
            self.pattern_view.set_preview(None)
            self._interp_preview = None
            self.request_mesh()
            return
        ga, gb, a, b = self._gammas
        # The structure (loops, stitches) comes from the nearer garment unless both agree.
        same = set(a.panels) == set(b.panels)
        template = a if same or alpha >= 0.5 else b
        host = self._host

        def job() -> MeshJobResult:
            t0 = time.perf_counter()
            gamma = host.model.interpolate(ga, gb, alpha)
            t1 = time.perf_counter()
            res = host.model.mesh(gamma, template=template)
            preview = host.model.pattern_from_gamma(gamma, template)
            timings = {"interp_ms": (t1 - t0) * 1e3, **dict(res.timings)}
            return MeshJobResult("interp", res.readout, timings, preview=preview)

        self.worker.submit("mesh", job)

    def apply_interpolation(self) -> bool:
        """Make the previewed interpolated pattern the document (undoable)."""
        if self._interp_preview is None:
            self.show_message("Move the slider first: nothing to apply")
            return False
        alpha = self.interp_dock.alpha
        return self.doc.replace(self._interp_preview.copy(),
                                f"Apply interpolation (α = {alpha:.2f})")

    # --- imports: photo / 3D garment → predicted pattern ------------------------------------
    def import_file(self, path: str | Path, kind: str) -> bool:
        """Reconstruct a garment from a photo (`kind` 'photo') or a 3D mesh ('mesh') on the
        worker; when it is done the predicted pattern becomes a new, untitled document
        (undoable). False when it cannot start (the message says why)."""
        path = Path(path)
        label = IMPORT_KINDS[kind][0]
        if self._importing is not None:
            self.show_message(f"An import is already running ({self._importing[1]})")
            return False
        if not self._model_loaded:
            self.show_message(f"{label} needs the NSM model, which is "
                              + ("still loading" if self.model_state == "loading"
                                 else "not available"))
            return False
        host, factory = self._host, self._reconstructor_factory

        def job() -> Any:
            if host.reconstructor is None:
                host.reconstructor = factory(host.model)
            rc = host.reconstructor
            if kind == "photo":
                from nsm_core.reconstruct import read_image

                return rc.from_image(read_image(path))
            from nsm_core.reconstruct import read_mesh

            return rc.from_mesh(read_mesh(path))

        self._importing = (kind, path.name)
        self.progress.setRange(0, 0)
        self.progress.setFormat("importing")
        self.progress.setVisible(True)
        self.import_photo_action.setEnabled(False)
        self.import_mesh_action.setEnabled(False)
        self.show_message(f"{label}: reconstructing from {path.name}…", 0)
        self.worker.submit("import", job)
        return True

    def _end_import(self) -> tuple[str, str]:
        kind, name = self._importing or ("photo", "")
        self._importing = None
        if self._drape_job is None:
            self.progress.setVisible(False)
        self.import_photo_action.setEnabled(True)
        self.import_mesh_action.setEnabled(True)
        return kind, name

    def _finish_import(self, rec: Any) -> None:
        kind, name = self._end_import()
        pattern = rec.pattern.copy()
        pattern.name = f"{Path(name).stem}_{rec.garment_type}"
        if not self.doc.open_new(pattern, f"{IMPORT_KINDS[kind][0]} {name}"):
            self.import_finished.emit(False)
            return
        self.last_import = rec
        self.pattern_view.fit()
        self.show_message(import_summary(rec, name), 120_000)
        self.import_finished.emit(True)

    def _import_dialog(self, kind: str) -> None:
        label, filters = IMPORT_KINDS[kind]
        path, _ = QFileDialog.getOpenFileName(self, label, str(self._dialog_dir()), filters)
        if path:
            self.import_file(path, kind)

    # --- physics -------------------------------------------------------------------------------
    def drape(self, from_scratch: bool = False) -> bool:
        """Start a physics drape off the GUI thread (refine the current mesh, or from rest)."""
        if self._drape_job is not None:
            self.show_message("A simulation is already running")
            return False
        start = None
        if not from_scratch and self._last is not None and self._last.kind != "rest":
            start = self._last.readout
        job = DrapeJob(self.doc.pattern, start=start, drape_fn=self._drape_fn, parent=self)
        job.progress.connect(self._on_drape_progress)
        job.finished_ok.connect(self._on_drape_done)
        job.failed.connect(self._on_drape_failed)
        job.cancelled.connect(self._on_drape_cancelled)
        job.finished.connect(self._on_drape_thread_finished)
        self._drape_job = job
        self._drape_pattern = self.doc.pattern
        self.progress.setRange(0, 0)  # busy until the solver reports (set-up takes a while)
        self.progress.setValue(0)
        self.progress.setVisible(True)
        self.cancel_button.setVisible(True)
        self.cancel_action.setEnabled(True)
        self.drape_action.setEnabled(False)
        self.scratch_action.setEnabled(False)
        what = "from scratch" if start is None else "from the current mesh"
        self.show_message(f"Physics drape {what}…", 0)
        job.start()
        return True

    def cancel_drape(self) -> None:
        """Stop the running simulation."""
        if self._drape_job is not None:
            self._drape_job.cancel()

    def _on_drape_progress(self, fraction: float, message: str) -> None:
        if self.progress.maximum() == 0:
            self.progress.setRange(0, 1000)
        self.progress.setValue(int(fraction * 1000))
        self.progress.setFormat(f"drape {fraction:.0%}")

    def _on_drape_done(self, mesh: ReadoutMesh, info: dict) -> None:
        if self._drape_pattern is not self.doc.pattern:
            self.show_message("Physics drape finished, but the pattern changed meanwhile: "
                              "result dropped")
            return
        q = info.get("quality")
        verdict = "" if q is None else (" · quality ok" if bool(q) else " · quality: check")
        what = "from scratch" if info.get("from_scratch") else "refined from the NSM mesh"
        text = (f"Physics drape {what}: {info['sim_s']:.2f} s simulated in "
                f"{info['wall_s']:.1f} s (total {info['total_s']:.1f} s){verdict}")
        self._show_result(MeshJobResult("drape", mesh, {"drape_ms": info["total_s"] * 1e3}))
        self.show_message(text, 60_000)

    def _on_drape_failed(self, message: str) -> None:
        self.show_message(message)

    def _on_drape_cancelled(self) -> None:
        self.show_message("Physics drape cancelled")

    def _on_drape_thread_finished(self) -> None:
        job, self._drape_job = self._drape_job, None
        self.progress.setVisible(False)
        self.cancel_button.setVisible(False)
        self.cancel_action.setEnabled(False)
        self.drape_action.setEnabled(True)
        self.scratch_action.setEnabled(True)
        if job is not None:
            job.deleteLater()

    # --- files ----------------------------------------------------------------------------------
    def open_file(self, path: str | Path) -> bool:
        """Open a pattern file; on error show the message and keep the current document."""
        try:
            pattern = load_any(path)
        except PatternError as exc:
            self.show_message(f"Cannot open {Path(path).name}: {exc}")
            return False
        self.doc.load(pattern, path)
        self.recent.add(path)
        self.pattern_view.fit()
        if not self.doc.unsupported:
            self.show_message(f"Opened {Path(path).name}")
        return True

    def _open_dialog(self) -> None:
        if not self._maybe_save():
            return
        path, _ = QFileDialog.getOpenFileName(self, "Open pattern", str(self._dialog_dir()),
                                              "Sewing patterns (*.json);;All files (*)")
        if path:
            self.open_file(path)

    def _dialog_dir(self) -> Path:
        return self.doc.path.parent if self.doc.path else Path.home()

    def _fill_recent(self) -> None:
        self.recent_menu.clear()
        paths = self.recent.paths()
        for p in paths:
            self.recent_menu.addAction(str(p), lambda p=p: self.open_file(p))
        if not paths:
            a = self.recent_menu.addAction("(none)")
            a.setEnabled(False)
        else:
            self.recent_menu.addSeparator()
            self.recent_menu.addAction("Clear", self.recent.clear)

    def save(self) -> bool:
        """Save to the document's file (asks for one when untitled)."""
        if self.doc.path is None:
            return self._save_as_dialog()
        return self.save_as(self.doc.path)

    def save_as(self, path: str | Path) -> bool:
        """Save the pattern (atomically) to `path`."""
        try:
            save_pattern(self.doc.pattern, path)
        except OSError as exc:
            self.show_message(f"Cannot save {path}: {exc}")
            return False
        self.doc.mark_saved(path)
        self.recent.add(path)
        self.autosaver.discard()
        self.show_message(f"Saved {Path(path).name}")
        return True

    def _save_as_dialog(self) -> bool:
        start = str(self.doc.path or (self._dialog_dir() / f"{self.doc.pattern.name}.json"))
        path, _ = QFileDialog.getSaveFileName(self, "Save pattern", start, "Pattern (*.json)")
        return self.save_as(path) if path else False

    def export_to(self, path: str | Path) -> bool:
        """Export by suffix: .obj/.glb (current mesh), .svg (pattern), .png (3D view)."""
        path = Path(path)
        suffix = path.suffix.lower()
        try:
            if suffix in (".obj", ".glb"):
                if self.current_mesh is None:
                    self.show_message("No mesh to export yet")
                    return False
                export_mesh(self.current_mesh, path)
            elif suffix == ".svg":
                export_svg(self.doc.pattern, path)
            elif suffix == ".png":
                self.viewport.screenshot(str(path))
            else:
                self.show_message(f"Unknown export format '{suffix}'")
                return False
        except (OSError, ValueError) as exc:
            self.show_message(f"Export failed: {exc}")
            return False
        self.show_message(f"Exported {path.name}")
        return True

    def _export_dialog(self) -> None:
        start = str(self._dialog_dir() / f"{self.doc.pattern.name}.obj")
        path, chosen = QFileDialog.getSaveFileName(self, "Export", start, EXPORT_FILTERS)
        if not path:
            return
        if not Path(path).suffix:
            path += "." + chosen.split("*.")[-1].rstrip(")")
        self.export_to(path)

    # --- recovery / closing -------------------------------------------------------------------
    def offer_recovery(self, ask: Callable[[], bool] | None = None) -> bool:
        """If an autosave from a crashed session exists, offer it; True when recovered."""
        if not self.autosaver.has_recovery():
            return False
        ask = ask or self._ask_recover
        if not ask():
            self.autosaver.discard()
            return False
        try:
            pattern, original = self.autosaver.load_recovery()
        except PatternError as exc:
            self.show_message(f"The recovery file is unreadable: {exc}")
            self.autosaver.discard()
            return False
        base = None
        if original is not None and original.is_file():
            try:
                base = load_any(original)
            except PatternError:
                base = None
        if base is not None:
            self.doc.load(base, original)
            self.doc.replace(pattern, "Recover autosaved changes")
        else:
            self.doc.load(pattern, None)
        self.pattern_view.fit()
        self.show_message("Recovered the autosaved pattern from the last session")
        return True

    def _ask_recover(self) -> bool:
        r = QMessageBox.question(self, APP_NAME, "NSM Studio did not close cleanly last time. "
                                 "Recover the autosaved pattern?")
        return r == QMessageBox.StandardButton.Yes

    def _maybe_save(self) -> bool:
        """Ask to save unsaved changes (interactive only); False means cancel."""
        if not self.interactive or not self.doc.is_modified():
            return True
        r = QMessageBox.question(
            self, APP_NAME, f"Save changes to {self.doc.title}?",
            QMessageBox.StandardButton.Save | QMessageBox.StandardButton.Discard
            | QMessageBox.StandardButton.Cancel)
        if r == QMessageBox.StandardButton.Cancel:
            return False
        if r == QMessageBox.StandardButton.Save:
            return self.save()
        return True

    def closeEvent(self, event: QCloseEvent) -> None:  # noqa: N802 - Qt's name
        """Clean exit: stop threads, drop the recovery file, release the 3D view."""
        if not self._maybe_save():
            event.ignore()
            return
        self.autosaver.stop()
        self.autosaver.discard()
        if self._drape_job is not None:
            self._drape_job.cancel()
            self._drape_job.wait(60_000)
        self.worker.stop()
        self.pattern_view.close_view()
        self.viewport.close_viewer()
        s = app_settings()
        s.setValue("window/geometry", self.saveGeometry())
        super().closeEvent(event)

    def _about(self) -> None:
        QMessageBox.about(self, APP_NAME, "<b>NSM Studio</b><br>Structure-preserving 3D "
                          "garment modelling with Neural Sewing Machines.")

    def _set_symmetric(self, on: bool) -> None:
        self.pattern_view.symmetric = bool(on)
        self.show_message("Symmetric editing " + ("on" if on else "off"), 3000)

    def showEvent(self, event) -> None:  # noqa: N802 - Qt's name
        """Fit the pattern once the view has its real size."""
        super().showEvent(event)
        if not getattr(self, "_shown_once", False):
            self._shown_once = True
            # Lay the panels out for the view's real shape, then fit them.
            QTimer.singleShot(0, self.pattern_view.relayout)


def process_deferred_deletes() -> None:
    """Run pending deleteLater()s (tests: after closing a window)."""
    QApplication.sendPostedEvents(None, QEvent.Type.DeferredDelete)
    QApplication.processEvents()

