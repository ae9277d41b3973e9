"""The 3D viewport: one embedded pyvista plotter with the body and the garment — in a
native X11 window where Qt runs on X11 (`vtk_native.NativePlotter`), else pyvistaqt's
QOpenGLWidget (`QtInteractor`).

The garment PolyData is created once; each new mesh replaces its points, faces and
colours in place (`copy_from`), so the actor, its properties and the camera stay put.
Rendering happens on demand only: pyvistaqt's auto-update timer (which re-rendered a few
times a second whether or not anything changed, ~170 ms each with software GL) is off;
a new mesh renders at once, other changes ask for one render on the next event-loop turn.
A click (press and release without dragging) on the garment names the panel under it.
"""

from __future__ import annotations

import time

import numpy as np
import pyvista as pv
import vtk
from PySide6.QtCore import QEvent, QObject, QPoint, QTimer, Signal
from PySide6.QtGui import QAction, QPixmap
from PySide6.QtWidgets import QToolBar, QVBoxLayout, QWidget
from pyvistaqt import QtInteractor

from nsm_core.body import load_body
from nsm_core.camera import camera_position
from nsm_core.colors import panel_rgb
from nsm_core.readout import ReadoutMesh

from .vtk_native import NativePlotter, native_available

BODY_COLOR = "#d9cfc7"
SEAM_COLOR = "#202020"
POLISH_MS = 500  # after the last new mesh (a pause, not a slow drag), one full-resolution
# render
DRAFT_BUDGET_MS = 10.0  # a draft render aims at this; its scale adapts (cost ~ scale²): the
# less of the 2 cores the renders take, the faster the model job beside them (at 30 ms:
# 12.6 against 14.4 meshes a second during a drag, idle machine, session 5; at 10 against
# 15 ms, edit → pixels 152 / 157 against 172 / 270 ms in two A/B pairs, session 6)
DRAFT_SCALES = (0.35, 1.0)  # the draft's fraction of the pixels' side, lowest and highest
_SEAM_JUMP = 3.0  # seam polyline breaks where consecutive samples are this × median apart


def _faces_vtk(faces: np.ndarray) -> np.ndarray:
    """(F, 3) triangles → VTK's flat [3, a, b, c, ...] cell array."""
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    return np.hstack([np.full((len(f), 1), 3, dtype=np.int64), f]).ravel()


def seam_polylines(vertices: np.ndarray, seam_pairs: np.ndarray) -> pv.PolyData:
    """Line segments along the seams: midpoints of consecutive stitched vertex pairs."""
    pairs = np.asarray(seam_pairs, dtype=np.int64).reshape(-1, 2)
    if len(pairs) < 2:
        return pv.PolyData()
    mid = (vertices[pairs[:, 0]] + vertices[pairs[:, 1]]) / 2.0
    step = np.linalg.norm(np.diff(mid, axis=0), axis=1)
    keep = np.nonzero(step < _SEAM_JUMP * max(float(np.median(step)), 1e-6))[0]
    if len(keep) == 0:
        return pv.PolyData()
    lines = np.stack([np.full(len(keep), 2), keep, keep + 1], 1).ravel()
    return pv.PolyData(mid, lines=lines)


class Viewport(QWidget):
    """Body + garment view with display toggles and camera presets.

    Signals: `mesh_shown()` after each new garment mesh is on screen, `panel_clicked(name)`
    when the user clicks a panel of the garment ('' for a click beside it).
    """

    mesh_shown = Signal()
    panel_clicked = Signal(str)
    CLICK_PX = 4  # a press and release this close together is a click, not a rotation

    def __init__(self, parent=None):
        super().__init__(parent)
        layout = QVBoxLayout(self)
        layout.setContentsMargins(0, 0, 0, 0)
        layout.setSpacing(0)
        self.toolbar = QToolBar("3D view", self)
        layout.addWidget(self.toolbar)
        # A native child window where X11 allows it (no whole-window GL composite per
        # flush, see app/vtk_native.py), else pyvistaqt's QOpenGLWidget.
        self.native = native_available()
        self.plotter = (NativePlotter(self) if self.native
                        else QtInteractor(self, auto_update=False))
        layout.addWidget(self.plotter.interactor, 1)
        self.last_show_ms = 0.0  # GUI-thread time of the last mesh: point update + render
        self.renders = 0
        self._render_queued = False
        self._press: tuple[int, int] | None = None
        self._picker = vtk.vtkCellPicker()
        self._picker.SetTolerance(0.002)
        self.plotter.interactor.installEventFilter(self)
        self.plotter.set_background("#eef0f3", top="#ffffff")
        self.plotter.enable_anti_aliasing("fxaa")
        # Software GL is fill-bound (a render costs ~ its pixel count) and FXAA is one more
        # full-screen pass: a new mesh renders as a draft (a fraction of the width and
        # height that keeps it near DRAFT_BUDGET_MS, scaled up by the blit); once the
        # meshes stop coming the view is polished at full resolution. FXAA only for
        # pictures (screenshots, window grabs): on screen it cost 25 of a 67 ms still
        # frame here, over the 50 ms an idle window may stall, for softer silhouettes.
        self._draft = False
        self._draft_scale = 0.5
        self._polish = QTimer(self)
        self._polish.setSingleShot(True)
        self._polish.setInterval(POLISH_MS)
        self._polish.timeout.connect(self._on_polish_timer)
        self.busy = lambda: False  # the window says when meshes are still on their way
        # Drafts show the 8k-face collision body (within 1 mm of the display one): at a
        # third of the pixels software GL is vertex-bound, and the 27k-face display body
        # was half of a draft's render (~10 of ~21 ms); still frames show the full body.
        self._body_visible = True
        self._body_actor, self._body_draft_actor = (
            self.plotter.add_mesh(pv.PolyData(np.asarray(b.vertices), _faces_vtk(b.faces)),
                                  color=BODY_COLOR, smooth_shading=True, specular=0.1,
                                  name=name)
            for b, name in ((load_body("display"), "body"),
                            (load_body("collision"), "body_draft")))
        self._body_draft_actor.SetVisibility(False)
        self._garment = pv.PolyData()
        self._garment_actor = None
        self._seams = pv.PolyData()
        self._seams_actor = None
        self._seams_visible = True
        self._wireframe = False
        self._has_mesh = False
        self._base_rgb = np.zeros((0, 3), np.uint8)
        self._names: list[str] = []
        self._highlight = ""
        self.plotter.add_axes(interactive=False, line_width=2)
        self._make_actions()
        self.view_front()

    # --- actions -------------------------------------------------------------------
    def _make_actions(self) -> None:
        def toggle(text: str, slot, checked: bool, tip: str) -> QAction:
            a = QAction(text, self)
            a.setCheckable(True)
            a.setChecked(checked)
            a.setToolTip(tip)
            a.toggled.connect(slot)
            self.toolbar.addAction(a)
            return a

        self.body_action = toggle("Body", self.set_body_visible, True, "Show the body")
        self.seams_action = toggle("Seams", self.set_seams_visible, True, "Show seam lines")
        self.wire_action = toggle("Wireframe", self.set_wireframe, False,
                                  "Show the mesh edges")
        self.toolbar.addSeparator()
        for text, slot in (("Front", self.view_front), ("Side", self.view_side),
                           ("Back", self.view_back)):
            a = QAction(text, self)
            a.setToolTip(f"{text} camera")
            a.triggered.connect(slot)
            self.toolbar.addAction(a)
        self.toolbar.addSeparator()

    # --- garment ---------------------------------------------------------------------
    @property
    def garment(self) -> pv.PolyData:
        """The garment PolyData the actor shows (updated in place)."""
        return self._garment

    def show_mesh(self, readout: ReadoutMesh, panel_order: list[str] | None = None) -> None:
        """Replace the garment geometry in place; colours by panel (same as the 2D view).

        `panel_order` is the document's panel list, so a panel keeps its colour index
        even when the mesh covers only part of the pattern.
        """
        t0 = time.perf_counter()
        v = np.asarray(readout.mesh.vertices, dtype=np.float64)
        order = panel_order or readout.panel_names
        index = {n: i for i, n in enumerate(order)}
        colour_of = np.array([panel_rgb(index.get(n, i)) for i, n in
                              enumerate(readout.panel_names)]).reshape(-1, 3)
        pid = np.asarray(readout.panel_id, dtype=np.int64)
        rgb = (colour_of[pid] * 255).astype(np.uint8) if len(colour_of) else \
            np.zeros((len(v), 3), np.uint8)
        self._base_rgb = rgb
        self._names = list(readout.panel_names)
        new = pv.PolyData(v, _faces_vtk(readout.mesh.faces))
        new.point_data["rgb"] = self._shaded_rgb(pid)
        new.point_data["panel_id"] = pid
        # trimesh's area-weighted vertex normals: smooth shading without pyvista copying
        # the dataset (which smooth_shading=True would do, breaking in-place updates).
        new.point_data["Normals"] = np.asarray(readout.mesh.vertex_normals, dtype=np.float32)
        new.point_data.active_normals_name = "Normals"
        self._garment.copy_from(new, deep=True)
        if self._garment_actor is None:
            self._garment_actor = self.plotter.add_mesh(
                self._garment, scalars="rgb", rgb=True, name="garment", specular=0.15,
                show_edges=self._wireframe, edge_color="#303030", line_width=0.5,
                reset_camera=False)
            self._garment_actor.prop.backface_culling = False
        self._seams.copy_from(seam_polylines(v, readout.seam_pairs), deep=True)
        if self._seams_actor is None and self._seams.n_points:
            self._seams_actor = self.plotter.add_mesh(self._seams, color=SEAM_COLOR,
                                                      line_width=2.5, name="seams",
                                                      reset_camera=False)
        if self._seams_actor is not None:
            self._seams_actor.SetVisibility(self._seams_visible and self._seams.n_points > 0)
        self._has_mesh = True
        self._set_draft(True)
        t1 = time.perf_counter()
        self.render_now()
        self._adapt_draft((time.perf_counter() - t1) * 1e3)
        self.last_show_ms = (time.perf_counter() - t0) * 1e3
        self._polish.start()
        self.mesh_shown.emit()

    def render_now(self) -> None:
        """Render at once (a new mesh: its pixels are what the user waits for)."""
        self._render_queued = False
        self.renders += 1
        self.plotter.render()

    def _adapt_draft(self, render_ms: float) -> None:
        """Next draft's scale: as large as keeps a render near DRAFT_BUDGET_MS (a fast
        machine drafts at full resolution, a loaded software-GL one at a third)."""
        lo, hi = DRAFT_SCALES
        want = self._draft_scale * (DRAFT_BUDGET_MS / max(render_ms, 1.0)) ** 0.5
        self._draft_scale = float(min(max(0.5 * (self._draft_scale + want), lo), hi))

    def _set_draft(self, on: bool) -> None:
        """Render at the draft scale (on), or at full resolution; FXAA off."""
        self.plotter.renderer.SetUseFXAA(False)
        if on == self._draft and not on:
            return
        self._draft = on
        self._show_body()
        s = self._draft_scale if on else 1.0
        if self.native:
            self.plotter.frame_scale = s  # drawn small, blitted up (app/vtk_native.py)
            return
        widget = self.plotter.interactor
        rw = self.plotter.render_window
        dpr = widget.devicePixelRatioF()
        w = max(1, round(widget.width() * dpr * s))
        h = max(1, round(widget.height() * dpr * s))
        iren = rw.GetInteractor()
        if tuple(rw.GetSize()) == (w, h):
            pass
        elif iren is not None:
            iren.UpdateSize(w, h)
        else:
            rw.SetSize(w, h)

    def _show_body(self) -> None:
        self._body_actor.SetVisibility(self._body_visible and not self._draft)
        self._body_draft_actor.SetVisibility(self._body_visible and self._draft)

    def defer_polish(self) -> None:
        """The user is still editing: keep drafting (the polish waits POLISH_MS more)."""
        if self._polish.isActive():
            self._polish.start()

    def _on_polish_timer(self) -> None:
        if self.busy():
            self._polish.start()  # more meshes are coming: a full render now would stall
            return
        self._polish_render()

    def _polish_render(self, fxaa: bool = False) -> None:
        """A full-resolution frame; with FXAA for a picture."""
        self._set_draft(False)
        self.plotter.renderer.SetUseFXAA(fxaa)
        self.render_now()

    def request_render(self) -> None:
        """Render once on the next event-loop turn, however many changes ask for it."""
        if not self._render_queued:
            self._render_queued = True
            QTimer.singleShot(0, self._deferred_render)

    def _deferred_render(self) -> None:
        if self._render_queued:
            self.render_now()

    # --- picking ---------------------------------------------------------------------
    def eventFilter(self, obj: QObject, event: QEvent) -> bool:  # noqa: N802 - Qt's name
        """Tell a click on the garment from a camera drag."""
        kind = event.type()
        if kind == QEvent.Type.MouseButtonPress:
            p = event.position()
            self._press = (int(p.x()), int(p.y()))
        elif kind == QEvent.Type.MouseButtonRelease and self._press is not None:
            p = event.position()
            x, y = int(p.x()), int(p.y())
            if abs(x - self._press[0]) + abs(y - self._press[1]) <= self.CLICK_PX:
                self.panel_clicked.emit(self.pick_panel(x, y))
            self._press = None
        return False

    def pick_panel(self, x: int, y: int) -> str:
        """Name of the garment panel under widget pixel (x, y) ('' when none)."""
        if self._garment_actor is None or not self._has_mesh:
            return ""
        if self._draft and not self.native:
            self._polish.stop()
            self._polish_render()  # picking reads full-resolution display coordinates
        ratio = self.plotter.interactor.devicePixelRatioF()
        h = self.plotter.interactor.height()
        self._picker.Pick(x * ratio, (h - y) * ratio, 0, self.plotter.renderer)
        if self._picker.GetActor() is not self._garment_actor:
            return ""
        cell = self._picker.GetCellId()
        if cell < 0 or cell >= self._garment.n_cells:
            return ""
        pid = np.asarray(self._garment.point_data["panel_id"])
        i = int(pid[self._garment.get_cell(cell).point_ids[0]])
        return self._names[i] if 0 <= i < len(self._names) else ""

    def screen_point(self, point: np.ndarray) -> tuple[int, int]:
        """Widget pixel of a 3D point (cm): where a click lands on it (tests, tools)."""
        if self._draft and not self.native:
            self._polish.stop()
            self._polish_render()
        ren = self.plotter.renderer
        ren.SetWorldPoint(*np.asarray(point, dtype=float), 1.0)
        ren.WorldToDisplay()
        dx, dy, _ = ren.GetDisplayPoint()
        ratio = self.plotter.interactor.devicePixelRatioF()
        return int(dx / ratio), int(self.plotter.interactor.height() - dy / ratio)

    def _shaded_rgb(self, pid: np.ndarray) -> np.ndarray:
        """Panel colours, the non-highlighted panels faded when one is highlighted."""
        rgb = self._base_rgb
        if not self._highlight or self._highlight not in self._names:
            return rgb
        other = pid != self._names.index(self._highlight)
        out = rgb.astype(np.float32)
        out[other] = 0.35 * out[other] + 0.65 * 215.0  # towards light grey
        return out.astype(np.uint8)

    def highlight_panel(self, name: str) -> None:
        """Emphasise one panel (the 2D selection) by fading the others; '' for none."""
        self._highlight = name
        if not self._has_mesh:
            return
        self._garment.point_data["rgb"] = self._shaded_rgb(
            np.asarray(self._garment.point_data["panel_id"]))
        self._garment.Modified()
        self.request_render()

    def has_mesh(self) -> bool:
        """True once a garment mesh has been shown."""
        return self._has_mesh

    # --- toggles -----------------------------------------------------------------------
    def set_body_visible(self, on: bool) -> None:
        """Show or hide the body."""
        self._body_visible = bool(on)
        self._show_body()
        self.request_render()

    def set_seams_visible(self, on: bool) -> None:
        """Show or hide the seam lines."""
        self._seams_visible = bool(on)
        if self._seams_actor is not None:
            self._seams_actor.SetVisibility(self._seams_visible)
        self.request_render()

    def set_wireframe(self, on: bool) -> None:
        """Draw the garment's mesh edges over its surface."""
        self._wireframe = bool(on)
        if self._garment_actor is not None:
            self._garment_actor.prop.show_edges = self._wireframe
        self.request_render()

    # --- cameras -------------------------------------------------------------------------
    def _look_from(self, view: str) -> None:
        self.plotter.camera_position = camera_position(view)
        self.request_render()

    def view_front(self) -> None:
        """Camera in front of the body (it faces +z)."""
        self._look_from("front")

    def view_side(self) -> None:
        """Camera on the body's left (+x)."""
        self._look_from("side")

    def view_back(self) -> None:
        """Camera behind the body."""
        self._look_from("back")

    def screenshot(self, path: str) -> None:
        """Save a PNG of the 3D view (at full resolution)."""
        self._polish.stop()
        self._polish_render(fxaa=True)
        self.plotter.screenshot(str(path))

    def paint_grab(self, pixmap: QPixmap, top: QWidget) -> QPixmap:
        """`pixmap` (a `grab()` of `top`) with the 3D image drawn in: a native window's
        pixels are not in Qt's backing store (the FBO widget's are: nothing to do)."""
        if self.native:
            self._polish.stop()
            self._polish_render(fxaa=True)
            self.plotter.grab_into(pixmap, self.plotter.mapTo(top, QPoint(0, 0)))
        return pixmap

    def close_viewer(self) -> None:
        """Release the VTK render window (call before the widget goes away)."""
        self.plotter.close()
