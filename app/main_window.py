"""The main window: assembly only. 2D pattern editor | 3D viewport, docks, menus from the
action table, status bar — all views over one `EditorSession` (app/session.py), which
holds the document, the jobs and the editing state.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from PySide6.QtCore import QEvent, Qt, QTimer, Signal
from PySide6.QtGui import QCloseEvent
from PySide6.QtWidgets import (
    QApplication,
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

from nsm_core.panels import load_registry
from nsm_core.pattern.model import SewingPattern
from nsm_core.readout import ReadoutMesh

from .actions import ACTIONS, build_actions
from .controllers import (
    APP_NAME,
    DocksController,
    FilesController,
    PhysicsController,
    QualityController,
)
from .docks import InterpolationDock, SwapDock
from .files import AUTOSAVE_MS, default_example, load_any
from .files import settings as app_settings
from .measure_dock import MeasureDock
from .pattern_view import PatternView
from .qtpost import Coalesce, QtPost
from .session import EditorSession, MeshJobResult, describe
from .viewport import Viewport


class MainWindow(QMainWindow):
    """NSM Studio's main window.

    `model_factory` builds the garment model on the job thread (default: the shipped
    assets); `drape_fn` / `physics_fn` replace the physics process (tests); `interactive`
    enables the
    dialogs that block (save-changes and recovery questions).
    Signals: mesh_ready(kind) after each mesh reaches the viewport, model_ready(ok),
    import_finished(ok). `shows.pending()`: a finished mesh waits for its turn on screen.
    """

    mesh_ready = Signal(str)
    model_ready = Signal(bool)
    import_finished = Signal(bool)

    def __init__(self, pattern: SewingPattern | None = None, path: str | Path | None = None,
                 model_factory: Callable[[], Any] | None = None, drape_fn: Any = None,
                 interactive: bool = False, autosave_ms: int = AUTOSAVE_MS, parent=None,
                 reconstructor_factory: Callable[[Any], Any] | None = None,
                 physics_fn: Any = None, quality_factory: Callable[[Any], Any] | None = None):
        super().__init__(parent)
        self.setAttribute(Qt.WidgetAttribute.WA_DeleteOnClose)
        self.setObjectName("nsm_main_window")
        self.interactive = interactive
        if pattern is None:
            path = default_example()
            pattern = load_any(path)
        self._post = QtPost(self)
        self.session = s = EditorSession(pattern, path, self._post, model_factory, drape_fn,
                                         reconstructor_factory, physics_fn,
                                         quality_factory=quality_factory)
        self.doc = s.doc
        self.frames: list[tuple[float, float]] = []  # per mesh: (edit, on screen) s, perf_counter
        self._build_ui()
        self.files = FilesController(self, autosave_ms)
        self.physics = PhysicsController(self)
        self.quality = QualityController(self)
        self.docks = DocksController(self)
        self.act = build_actions(self, self)
        self._build_menus()
        # Meshes reach the view one per event-loop turn, the newest of each kind
        # (qtpost.Coalesce).
        self.shows = Coalesce(self._show_result, self, key=lambda r: r.kind, first=True)
        s.mesh_changed.connect(self.shows.offer)
        s.message.connect(lambda text, ms: self.statusBar().showMessage(text, ms))
        s.model_changed.connect(self._on_model)
        s.import_finished.connect(self._on_import)
        s.doc.path_changed.connect(self._update_title)
        s.doc.undo_stack.changed.connect(self._on_stack)
        s.doc.pattern_changed.connect(self._on_doc_changed)
        self.viewport.busy = lambda: not s.jobs.is_idle() or self.shows.pending()
        self._on_stack()
        self.docks.refresh()
        s.report_unsupported()
        self.measure_dock.set_pattern(s.doc.pattern)
        self.resize(1600, 960)
        self.model_label.setText("Garment model: loading…")
        s.start()

    # --- UI ------------------------------------------------------------------------------
    def _build_ui(self) -> None:
        left = QWidget(self)
        lay = QVBoxLayout(left)
        lay.setContentsMargins(0, 0, 0, 0)
        lay.setSpacing(0)
        self.pattern_toolbar = QToolBar("2D pattern", left)
        lay.addWidget(self.pattern_toolbar)
        self.info_label = QLabel("Click a piece to see its name, slot and group.")
        self.info_label.setObjectName("panel_info")
        self.info_label.setStyleSheet("padding: 4px 8px; background: #f1f3f6; color: #333;"
                                      "border-bottom: 1px solid #dde1e6;")
        lay.addWidget(self.info_label)
        self.pattern_view = PatternView(self.doc, left)
        self.pattern_view.panel_selected.connect(self._on_panel_selected)
        self.pattern_view.hover_info.connect(lambda t: self.statusBar().showMessage(t, 4000))
        self.pattern_view.notice.connect(self.session.say)
        lay.addWidget(self.pattern_view, 1)
        self.viewport = Viewport(self)
        self.viewport.panel_clicked.connect(self.pattern_view.select_panel)
        self.splitter = QSplitter(Qt.Orientation.Horizontal, self)
        self.splitter.addWidget(left)
        self.splitter.addWidget(self.viewport)
        self.splitter.setSizes([640, 640])
        self.setCentralWidget(self.splitter)
        self.swap_dock = SwapDock(self)
        self.interp_dock = InterpolationDock(self)
        self.measure_dock = MeasureDock(self)
        self.measure_dock.seam_selected.connect(self.pattern_view.select_edge)
        self.measure_dock.mismatches.connect(self.pattern_view.set_seam_warnings)
        right = Qt.DockWidgetArea.RightDockWidgetArea
        for dock in (self.swap_dock, self.interp_dock, self.measure_dock):
            self.addDockWidget(right, dock)
        self.resizeDocks([self.swap_dock], [300], Qt.Orientation.Horizontal)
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
        self.cancel_button.clicked.connect(lambda: self.session.cancel_drape())
        for wdg in (self.progress, self.cancel_button, self.timing_label, self.model_label):
            sb.addPermanentWidget(wdg)

    def _build_menus(self) -> None:
        menus: dict[str, Any] = {}
        bars = {"pattern": self.pattern_toolbar, "viewport": self.viewport.toolbar}
        for spec in ACTIONS:
            if spec.menu not in menus:
                menus[spec.menu] = self.menuBar().addMenu(spec.menu)
            m = menus[spec.menu]
            if spec.separator_before:
                m.addSeparator()
            m.addAction(self.act[spec.key])
            if spec.toolbar:
                bars[spec.toolbar].addAction(self.act[spec.key])
            if spec.key == "open":
                self.recent_menu = m.addMenu("Open &Recent")
                self.recent_menu.aboutToShow.connect(
                    lambda: self.files.fill_recent(self.recent_menu))
                self.files.fill_examples(m.addMenu("Open &Example"))
        view = menus["&View"]
        view.addSeparator()
        for a in self.viewport.toolbar.actions():
            if not a.isSeparator() and a not in (self.act["drape"], self.act["scratch"]):
                view.addAction(a)
        view.addSeparator()
        for dock in (self.swap_dock, self.interp_dock, self.measure_dock):
            view.addAction(dock.toggleViewAction())
        self.act["cancel"].setEnabled(False)
        self.undo_action, self.redo_action = self.act["undo"], self.act["redo"]
        for key in ("open", "save", "export", "symmetric", "drape", "scratch", "ghost"):
            setattr(self, f"{key}_action", self.act[key])
        self.cancel_action = self.act["cancel"]
        self.import_photo_action = self.act["import_photo"]
        self.import_mesh_action = self.act["import_mesh"]

    # --- session → views -------------------------------------------------------------------
    @property
    def last_message(self) -> str:
        """The last status-bar message (tests, tools)."""
        return self.session.last_message

    def _on_model(self, state: str) -> None:
        ok = state == "ready"
        self.shows.discard("rest")  # a flat layout not yet shown: the model's mesh follows
        self.model_label.setText(f"Garment model: {'ready' if ok else 'not available'}")
        self.model_ready.emit(ok)

    def _on_import(self, ok: bool) -> None:
        if ok:
            self.pattern_view.fit()
        self.import_finished.emit(ok)

    def _on_stack(self) -> None:
        stack = self.doc.undo_stack
        for action, can, text, key in ((self.act["undo"], stack.canUndo(),
                                         stack.undoText(), "Ctrl+Z"),
                                        (self.act["redo"], stack.canRedo(),
                                         stack.redoText(), "Ctrl+Shift+Z")):
            word = "Undo" if action is self.act["undo"] else "Redo"
            action.setEnabled(can)
            action.setText(f"&{word} {text}".rstrip())
            action.setToolTip(f"{word} {text} ({key})".replace("  ", " "))
        self._update_title()

    def _update_title(self, *_args) -> None:
        # Each step of a drag lands here: only a real change talks to the X server.
        title, modified = f"{self.doc.title}[*] — {APP_NAME}", self.doc.is_modified()
        if title != self.windowTitle():
            self.setWindowTitle(title)
        if modified != self.isWindowModified():
            self.setWindowModified(modified)

    def _on_doc_changed(self, structural: bool) -> None:
        self.viewport.defer_polish()
        if self.session.interp_b is not None:
            self.interp_dock.reset()
            self.pattern_view.set_preview(None)

    def _on_panel_selected(self, name: str) -> None:
        self.viewport.highlight_panel(name)
        self.measure_dock.select_panel(name)
        if not name:
            self.info_label.setText("Click a piece to see its name, slot and group.")
            return
        a = self.doc.slots.get(name)
        if a is None:
            self.info_label.setText(f"<b>{name}</b> — the live preview does not know this "
                                    "piece")
            return
        reg = load_registry()
        mirror = reg.slots[a.slot].mirror
        extra = f" · mirror slot <i>{mirror}</i>" if mirror else ""
        self.info_label.setText(f"<b>{name}</b> — slot <i>{a.slot}</i> · group "
                                f"<i>{reg.group_titles.get(a.group, a.group)}</i>{extra}")

    def _show_result(self, result: MeshJobResult) -> None:
        self.viewport.show_mesh(result.readout, self.doc.pattern.panel_order)
        result.timings["show_ms"] = self.viewport.last_show_ms
        if result.submitted:
            self.frames.append((result.submitted, time.perf_counter()))
        text, tip = describe(result)
        self.timing_label.setText(text)
        self.timing_label.setToolTip(tip)
        if result.kind == "interp":
            self.pattern_view.set_preview(result.preview)
        elif result.ghost is not None:
            self.pattern_view.set_ghost(result.ghost)
        self.docks.on_mesh(result)
        self.mesh_ready.emit(result.kind)

    # --- the session's API, for menus, tools and tests -------------------------------------
    @property
    def worker(self):
        """The job runner (is_idle, submit)."""
        return self.session.jobs

    @property
    def current_mesh(self) -> ReadoutMesh | None:
        """The mesh the viewport shows (live preview, flat layout, blend or drape)."""
        return self.session.last.readout if self.session.last is not None else None

    @property
    def current_kind(self) -> str:
        """Where the shown mesh came from ('' before the first)."""
        return self.session.last.kind if self.session.last is not None else ""

    @property
    def model_state(self) -> str:
        """'loading', 'ready' or 'missing'."""
        return self.session.model_state

    @property
    def model(self) -> Any:
        """The loaded model (None until ready); use it only off the GUI thread."""
        return self.session.model

    @property
    def autosaver(self):
        """The recovery-file writer."""
        return self.files.autosaver

    @property
    def recent(self):
        """Recent files."""
        return self.files.recent

    @property
    def last_import(self) -> Any:
        """The last Reconstruction."""
        return self.session.last_import

    @property
    def _drape_job(self):
        return self.session.drape_job

    def request_mesh(self) -> int:
        """Queue a mesh of the current document."""
        return self.session.request_mesh()

    def open_file(self, path: str | Path) -> bool:
        """Open a pattern file; on error say why and keep the current document."""
        return self.files.open_file(path)

    def save(self) -> bool:
        """Save (asks for a file when untitled)."""
        return self.files.save()

    def save_as(self, path: str | Path) -> bool:
        """Save the pattern (atomically) to `path`."""
        return self.files.save_as(path)

    def export_to(self, path: str | Path) -> bool:
        """Export by suffix (.glb, .obj, .dxf, .svg, .png)."""
        return self.files.export_to(path)

    def offer_recovery(self, ask: Callable[[], bool] | None = None) -> bool:
        """Offer an autosave left by a crash; True when recovered."""
        return self.files.offer_recovery(ask)

    def import_file(self, path: str | Path, kind: str) -> bool:
        """Reconstruct a garment from a photo or a 3D mesh."""
        return self.session.import_file(path, kind)

    def swap_group(self, group: str, variant: str) -> bool:
        """Replace a basic panel group ('' removes it)."""
        return self.session.swap_group(group, variant)

    def set_interpolation_b(self, pattern: SewingPattern, name: str) -> bool:
        """The other garment of the blend."""
        return self.session.set_interpolation_b(pattern, name)

    def apply_interpolation(self) -> bool:
        """Make the previewed blend the document."""
        return self.session.apply_interpolation()

    def drape(self, from_scratch: bool = False) -> bool:
        """Start a physics drape in the background."""
        return self.session.drape(from_scratch)

    def cancel_drape(self) -> None:
        """Stop the running simulation."""
        self.session.cancel_drape()

    def undo(self) -> None:
        """Undo the last edit."""
        self.doc.undo_stack.undo()

    def redo(self) -> None:
        """Redo the undone edit."""
        self.doc.undo_stack.redo()

    def set_symmetric(self, on: bool) -> None:
        """Mirror drags onto the partner piece."""
        self.pattern_view.symmetric = bool(on)
        self.session.say("Symmetric editing " + ("on" if on else "off"), 3000)

    def about(self) -> None:
        """The About box."""
        QMessageBox.about(self, APP_NAME, "<b>NSM Studio</b><br>Structure-preserving 3D "
                          "garment modelling with Neural Sewing Machines.")

    def grab(self, *args):
        """QWidget.grab, with the 3D view's pixels (a native window is not in Qt's)."""
        pixmap = super().grab(*args)
        return self.viewport.paint_grab(pixmap, self) if not args else pixmap

    # --- closing ---------------------------------------------------------------------------
    def closeEvent(self, event: QCloseEvent) -> None:  # noqa: N802 - Qt's name
        """Clean exit: stop jobs and physics, drop the recovery file, release the 3D view."""
        if not self.files.maybe_save():
            event.ignore()
            return
        self.files.autosaver.stop()
        self.files.autosaver.discard()
        self.physics.pause_timer.stop()
        self.quality.timer.stop()
        self.shows.discard()
        self.session.close()
        self.pattern_view.close_view()
        self.viewport.close_viewer()
        app_settings().setValue("window/geometry", self.saveGeometry())
        super().closeEvent(event)

    def showEvent(self, event) -> None:  # noqa: N802 - Qt's name
        """Lay the pattern out once the view has its real size."""
        super().showEvent(event)
        if not getattr(self, "_shown_once", False):
            self._shown_once = True
            QTimer.singleShot(0, self.pattern_view.relayout)


def process_deferred_deletes() -> None:
    """Run pending deleteLater()s (tests: after closing a window)."""
    QApplication.sendPostedEvents(None, QEvent.Type.DeferredDelete)
    QApplication.processEvents()
