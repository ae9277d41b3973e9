"""Controllers between the session and the Qt widgets: files and dialogs, physics
progress, the docks. Each holds no editing logic (that is `EditorSession`'s): it turns
widget events into session calls and session events into widget state."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from PySide6.QtCore import QTimer
from PySide6.QtWidgets import QFileDialog, QMessageBox

from nsm_core.errors import NSMError, PatternError

from .files import Autosaver, RecentFiles, example_files, load_any
from .quality import QUALITY_PAUSE_MS
from .session import IMPORT_KINDS, MeshJobResult

if TYPE_CHECKING:
    from .main_window import MainWindow

APP_NAME = "NSM Studio"
EXPORT_FILTERS = ("Binary glTF, metres (*.glb);;Wavefront OBJ, cm (*.obj);;"
                  "Pattern DXF-AAMA (*.dxf);;Pattern SVG (*.svg);;3D view PNG (*.png)")
REFINE_PAUSE_MS = 1500


class FilesController:
    """Open / save / export / import dialogs, recent files, autosave and recovery."""

    def __init__(self, window: MainWindow, autosave_ms: int):
        self.w = window
        self.s = window.session
        self.recent = RecentFiles()
        self.autosaver = Autosaver(self.s.doc, autosave_ms, window)
        self.autosaver.saved.connect(lambda p: window.statusBar().showMessage(
            f"Autosaved to {p}", 3000))
        self.autosaver.start()

    def open_file(self, path: str | Path) -> bool:
        """Open a pattern file (the session says why when it cannot)."""
        if not self.s.open_file(path):
            return False
        self.recent.add(path)
        self.w.pattern_view.fit()
        return True

    def open_dialog(self) -> None:
        """Ask for a pattern file and open it."""
        if not self.maybe_save():
            return
        path, _ = QFileDialog.getOpenFileName(self.w, "Open pattern", str(self.dialog_dir()),
                                              "Sewing patterns (*.json);;All files (*)")
        if path:
            self.open_file(path)

    def dialog_dir(self) -> Path:
        """Where dialogs start: the document's folder, else home."""
        return self.s.doc.path.parent if self.s.doc.path else Path.home()

    def fill_recent(self, menu) -> None:
        """Rebuild the Open Recent menu."""
        menu.clear()
        paths = self.recent.paths()
        for p in paths:
            menu.addAction(str(p), lambda p=p: self.open_file(p))
        if not paths:
            menu.addAction("(none)").setEnabled(False)
        else:
            menu.addSeparator()
            menu.addAction("Clear", self.recent.clear)

    def fill_examples(self, menu) -> None:
        """The bundled examples."""
        for p in example_files():
            menu.addAction(p.stem, lambda p=p: self.open_file(p))

    def save(self) -> bool:
        """Save to the document's file (asks for one when untitled)."""
        if self.s.doc.path is None:
            return self.save_as_dialog()
        return self.save_as(self.s.doc.path)

    def save_as(self, path: str | Path) -> bool:
        """Save the pattern (atomically) to `path`; the recovery file goes."""
        if not self.s.save_as(path):
            return False
        self.recent.add(path)
        self.autosaver.discard()
        return True

    def save_as_dialog(self) -> bool:
        """Ask where to save."""
        doc = self.s.doc
        start = str(doc.path or (self.dialog_dir() / f"{doc.pattern.name}.json"))
        path, _ = QFileDialog.getSaveFileName(self.w, "Save pattern", start, "Pattern (*.json)")
        return self.save_as(path) if path else False

    def export_to(self, path: str | Path) -> bool:
        """Export by suffix: .glb/.obj (garment), .dxf/.svg (pattern), .png (3D view)."""
        path = Path(path)
        if path.suffix.lower() != ".png":
            return self.s.export_to(path)
        try:
            self.w.viewport.screenshot(str(path))
        except (OSError, ValueError) as exc:
            self.s.say(f"Export failed: {exc}")
            return False
        self.s.say(f"Exported {path.name}")
        return True

    def export_dialog(self) -> None:
        """Ask for an export file; its type follows the chosen filter."""
        start = str(self.dialog_dir() / f"{self.s.doc.pattern.name}.glb")
        path, chosen = QFileDialog.getSaveFileName(self.w, "Export", start, EXPORT_FILTERS)
        if not path:
            return
        if not Path(path).suffix:
            path += "." + chosen.split("*.")[-1].rstrip(")")
        self.export_to(path)

    def import_dialog(self, kind: str) -> None:
        """Ask for a photo or a 3D garment to reconstruct."""
        label, filters = IMPORT_KINDS[kind]
        path, _ = QFileDialog.getOpenFileName(self.w, label, str(self.dialog_dir()), filters)
        if path:
            self.s.import_file(path, kind)

    def offer_recovery(self, ask: Callable[[], bool] | None = None) -> bool:
        """If an autosave from a crashed session exists, offer it; True when recovered."""
        if not self.autosaver.has_recovery():
            return False
        if not (ask or self._ask_recover)():
            self.autosaver.discard()
            return False
        try:
            pattern, original = self.autosaver.load_recovery()
        except PatternError as exc:
            self.s.say(f"The recovery file is unreadable: {exc}")
            self.autosaver.discard()
            return False
        base = None
        if original is not None and original.is_file():
            try:
                base = load_any(original)
            except PatternError:
                base = None
        doc = self.s.doc
        if base is not None:
            doc.load(base, original)
            doc.replace(pattern, "Recover autosaved changes")
        else:
            doc.load(pattern, None)
        self.w.pattern_view.fit()
        self.s.say("Recovered the autosaved pattern from the last session")
        return True

    def _ask_recover(self) -> bool:
        r = QMessageBox.question(self.w, APP_NAME, "NSM Studio did not close cleanly last "
                                 "time. Recover the autosaved pattern?")
        return r == QMessageBox.StandardButton.Yes

    def maybe_save(self) -> bool:
        """Ask to save unsaved changes (interactive only); False means cancel."""
        doc = self.s.doc
        if not self.w.interactive or not doc.is_modified():
            return True
        b = QMessageBox.StandardButton
        r = QMessageBox.question(self.w, APP_NAME, f"Save changes to {doc.title}?",
                                 b.Save | b.Discard | b.Cancel)
        if r == b.Cancel:
            return False
        return self.save() if r == b.Save else True

    def load_b(self, kind: str, value: str) -> None:
        """The blend dock asked for another garment: a file ('' to browse) or a type."""
        try:
            if kind == "file":
                path = value
                if not path:
                    path, _ = QFileDialog.getOpenFileName(self.w, "Blend with", "",
                                                          "Patterns (*.json)")
                    if not path:
                        return
                pattern, name = load_any(path), Path(path).stem
            else:
                from nsm_core.templates import default_pattern

                pattern, name = default_pattern(value), value
        except (NSMError, ValueError) as exc:
            self.s.say(f"Cannot load the garment to blend with: {exc}")
            return
        self.s.set_interpolation_b(pattern, name)


class QualityController:
    """Times the pause after a live mesh and asks for the quality mesh (`app/quality.py`)."""

    def __init__(self, window: MainWindow):
        self.s = window.session
        self.timer = QTimer(window)
        self.timer.setSingleShot(True)
        self.timer.setInterval(QUALITY_PAUSE_MS)
        self.timer.timeout.connect(self._paused)
        self.s.mesh_changed.connect(self._on_mesh)

    def set_enabled(self, on: bool) -> None:
        """View → Quality mesh when I pause."""
        self.s.quality.set_enabled(on)
        if not on:
            self.timer.stop()
        elif self.s.last is not None and self.s.last.kind == "nsm":
            self.timer.start()

    def _on_mesh(self, result) -> None:
        if result.kind == "nsm" and self.s.quality.enabled:
            self.timer.start()  # restarts: QUALITY_PAUSE_MS after the last live mesh
        else:
            self.timer.stop()

    def _paused(self) -> None:
        if not self.s.jobs.is_idle():
            self.timer.start()  # an edit's mesh is still on its way: wait for it
            return
        self.s.quality.request()


class PhysicsController:
    """Progress bar, cancel button and the drape actions; "refine when I pause"."""

    def __init__(self, window: MainWindow):
        self.w = window
        self.s = window.session
        self.refine_on_pause = False
        self.refine_outside = False  # only designs outside the model's training range
        self.pause_timer = QTimer(window)
        self.pause_timer.setSingleShot(True)
        self.pause_timer.setInterval(REFINE_PAUSE_MS)
        self.pause_timer.timeout.connect(self._paused)
        self.s.physics_progress.connect(self._on_progress)
        self.s.physics_changed.connect(self._on_running)
        self.s.doc.pattern_changed.connect(lambda _s: self._edited())

    def drape(self) -> bool:
        """Refine the current mesh with physics."""
        return self.s.drape()

    def drape_scratch(self) -> bool:
        """Drape from the flat layout."""
        return self.s.drape(from_scratch=True)

    def cancel(self) -> None:
        """Stop the simulation."""
        self.s.cancel_drape()

    def set_refine_on_pause(self, on: bool) -> None:
        """Turn "refine when I pause" on or off."""
        self.refine_on_pause = bool(on)
        if not self._waiting():
            self.pause_timer.stop()

    def set_refine_outside(self, on: bool) -> None:
        """Turn "refine when outside the model's range" on or off: on a pause, a design the
        model says it was not trained on is refined with physics (the others stay live)."""
        self.refine_outside = bool(on)
        if not self._waiting():
            self.pause_timer.stop()

    def _waiting(self) -> bool:
        return self.refine_on_pause or self.refine_outside

    def _edited(self) -> None:
        if self._waiting():
            self.pause_timer.start()  # restarts: 1.5 s after the last edit

    def _paused(self) -> None:
        last = self.s.last
        # From the live preview or, once shown, its quality mesh.
        if self.s.jobs.is_idle() and last is not None and last.kind in ("nsm", "quality"):
            if self.refine_on_pause or (self.refine_outside and last.in_range is False):
                self.s.drape(auto=True)
        elif self._waiting():
            self.pause_timer.start()  # the live preview is still catching up

    def _on_progress(self, fraction: float, text: str) -> None:
        bar = self.w.progress
        bar.setValue(int(fraction * 1000))
        bar.setFormat(f"physics {fraction:.0%}")
        bar.setToolTip(text)

    def _on_running(self, running: bool) -> None:
        w = self.w
        w.progress.setRange(0, 1000)
        w.progress.setValue(0)
        w.progress.setFormat("physics 0%")
        w.progress.setVisible(running)
        w.cancel_button.setVisible(running)
        w.act["cancel"].setEnabled(running)
        w.act["drape"].setEnabled(not running)
        w.act["scratch"].setEnabled(not running)


class DocksController:
    """Swap, blend and measurement docks ↔ the session."""

    def __init__(self, window: MainWindow):
        self.w = window
        self.s = window.session
        w = window
        w.swap_dock.swap_requested.connect(self.s.swap_group)
        w.interp_dock.b_requested.connect(lambda k, v: w.files.load_b(k, v))
        w.interp_dock.alpha_changed.connect(self.s.set_alpha)
        w.interp_dock.apply_requested.connect(self.s.apply_interpolation)
        self.s.model_changed.connect(lambda _state: self.refresh())
        self.s.interp_changed.connect(self._on_interp)
        self.s.doc.pattern_changed.connect(self._on_doc_changed)

    def refresh(self) -> None:
        """Swap rows for the current garment: what is offered, what is greyed and why."""
        w, s = self.w, self.s
        if s.model_state != "ready":
            reason = ("Loading the garment model…" if s.model_state == "loading"
                      else "Needs the garment model (not available).")
            w.swap_dock.set_available(False, reason)
            w.interp_dock.set_available(False, reason)
            return
        w.swap_dock.set_available(True)
        w.swap_dock.refresh(s.present_groups(), s.swap_options())
        w.interp_dock.set_available(True)

    def _on_doc_changed(self, structural: bool) -> None:
        if structural:
            self.refresh()
        self.w.measure_dock.set_pattern(self.s.doc.pattern)

    def _on_interp(self) -> None:
        s, dock = self.s, self.w.interp_dock
        if s.interp_b is None:
            return
        dock.set_names(s.doc.pattern.name or "current", s.interp_b_name)
        dock.set_b(s.interp_b_name if s.gammas is not None else
                   f"{s.interp_b_name} (reading…)", ready=s.gammas is not None)
        if s.interp_preview is None:
            dock.reset()
        self.w.pattern_view.set_preview(s.interp_preview)

    def on_mesh(self, result: MeshJobResult) -> None:
        """Measurements follow the mesh on screen."""
        groups = {n: a.group for n, a in self.s.doc.slots.items()}
        self.w.measure_dock.set_mesh(result.readout, result.kind, groups)
