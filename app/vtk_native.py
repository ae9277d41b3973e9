"""A pyvista plotter in a native-window Qt widget (VTK's own QWidget-based interactor).

pyvistaqt's `QtInteractor` is a `QOpenGLWidget`: VTK renders into Qt's framebuffer
objects and Qt then composites the *whole* top-level window through OpenGL on every
flush (any repaint anywhere, e.g. the pattern view on each mouse move). With software GL
(llvmpipe) that composite of a 1600 × 960 window was the largest share of the GUI
thread's time during a drag. `NativePlotter` instead gives VTK a native X11 child window
(`vtkmodules.qt.QVTKRenderWindowInteractor` with its default `QVTKRWIBase = "QWidget"`):
VTK draws straight into it and the rest of the window stays on Qt's raster backing
store, flushed with cheap image copies of the dirty regions only.

Draft frames (`frame_scale` < 1) render into VTK's framebuffer at a fraction of the width and
height, which is then blitted, scaled up, into the window's back buffer before the swap
(the FBO widget's blit did the same). `QWidget.grab()` does not see a native window's
pixels: `grab_into` paints the 3D image into a widget grab. Only X11 (Qt's `xcb` platform) gives
VTK a window it can draw into; elsewhere (Wayland, macOS, Windows) the editor keeps
pyvistaqt's widget (`native_available`).
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from typing import Any

import numpy as np
from PySide6.QtCore import QPoint
from PySide6.QtGui import QGuiApplication, QImage, QPainter, QPixmap
from PySide6.QtWidgets import QWidget
from pyvista.plotting import BasePlotter
from pyvista.plotting.render_window_interactor import RenderWindowInteractor
from vtkmodules.qt.QVTKRenderWindowInteractor import QVTKRenderWindowInteractor
from vtkmodules.vtkRenderingCore import vtkRenderWindow

NATIVE_ENV = "NSM_NATIVE_3D"  # "0" keeps pyvistaqt's QOpenGLWidget even on X11
_GL_READ_FRAMEBUFFER, _GL_DRAW_FRAMEBUFFER, _GL_BACK = 0x8CA8, 0x8CA9, 0x0405
_GL_COLOR_BUFFER_BIT, _GL_LINEAR = 0x4000, 0x2601


def native_available() -> bool:
    """True when the native-window view can run: Qt on X11, not turned off by $NSM_NATIVE_3D."""
    if os.environ.get(NATIVE_ENV, "1") == "0":
        return False
    return QGuiApplication.platformName() == "xcb"


@contextlib.contextmanager
def _no_plotter_init() -> Iterator[None]:
    """PySide6 continues `QWidget.__init__`'s cooperative chain into `BasePlotter.__init__`
    (with no arguments); skip that call, the real one follows (as pyvistaqt does)."""
    init = BasePlotter.__init__
    BasePlotter.__init__ = lambda *a, **k: None  # type: ignore[method-assign]
    try:
        yield
    finally:
        BasePlotter.__init__ = init  # type: ignore[method-assign]


class NativePlotter(QVTKRenderWindowInteractor, BasePlotter):
    """pyvista's plotting API on a native-window VTK widget; renders on demand only.

    `interactor` is the widget itself (as for pyvistaqt's `QtInteractor`).
    """

    def __init__(self, parent: QWidget | None = None, multi_samples: int = 0):
        with _no_plotter_init():
            QVTKRenderWindowInteractor.__init__(self, parent)
        BasePlotter.__init__(self)
        self.interactor = self
        rw = self.GetRenderWindow()
        if BasePlotter.render_window.fset is not None:  # pyvista ≥ 0.50
            self.render_window = rw
        else:
            self.ren_win = rw
        rw.SetMultiSamples(multi_samples)
        for renderer in self.renderers:
            rw.AddRenderer(renderer)
        self.iren = RenderWindowInteractor(self, interactor=rw.GetInteractor())
        self.iren.interactor.RemoveObservers("MouseMoveEvent")  # as pyvistaqt: no render
        self.iren.initialize()  # per hover move
        self.enable_trackball_style()
        self._first_time = False  # BasePlotter renders only once "shown"
        self.frame_scale = 1.0  # the next renders' fraction of the window's width and height

    def paintEvent(self, ev: Any) -> None:  # noqa: N802 - Qt's name
        """An expose (shown, uncovered, resized) redraws the scene, once it is realised."""
        if not self._closed and self.isVisible():
            self.render()

    def render(self) -> None:
        """Render now, on the calling (GUI) thread, at `frame_scale` of the window's size."""
        if self._closed:
            return
        if self.frame_scale >= 1.0:
            BasePlotter.render(self)
            return
        rw = self.render_window
        w, h = rw.GetSize()
        dw, dh = max(1, round(w * self.frame_scale)), max(1, round(h * self.frame_scale))
        # The base class's SetSize only records the size (the X11 subclass's would resize
        # the window); the framebuffers follow at the render's start.
        vtkRenderWindow.SetSize(rw, dw, dh)
        rw.SetFrameBlitModeToNoBlit()
        rw.SwapBuffersOff()  # no resolve, no swap: the frame stays in the render buffer
        try:
            BasePlotter.render(self)
            st = rw.GetState()
            st.PushFramebufferBindings()
            fb = rw.GetRenderFramebuffer()
            fb.Bind(_GL_READ_FRAMEBUFFER)
            fb.ActivateReadBuffer(0)
            st.vtkglBindFramebuffer(_GL_DRAW_FRAMEBUFFER, 0)  # the window's back buffer
            st.vtkglDrawBuffer(_GL_BACK)
            st.vtkglViewport(0, 0, w, h)
            st.vtkglScissor(0, 0, w, h)
            st.vtkglBlitFramebuffer(0, 0, dw, dh, 0, 0, w, h, _GL_COLOR_BUFFER_BIT, _GL_LINEAR)
            st.PopFramebufferBindings()
            rw.SwapBuffersOn()
            rw.Frame()  # with NoBlit: resolve into the display buffer, then swap
        finally:
            vtkRenderWindow.SetSize(rw, w, h)  # picking and the next full frame see the
            rw.SetFrameBlitModeToBlitToHardware()  # window's real size
            rw.SwapBuffersOn()

    def _check_has_ren_win(self) -> None:
        """Make the GL context current before pyvista's is-current check (screenshots)."""
        if self.render_window is not None:
            self.render_window.MakeCurrent()
        BasePlotter._check_has_ren_win(self)

    def grab_into(self, pixmap: QPixmap, offset: QPoint) -> None:
        """Paint the 3D view's current image onto `pixmap` at `offset` (a window grab)."""
        img = np.ascontiguousarray(self.screenshot(return_img=True)[:, :, :3])
        qimg = QImage(img.data, img.shape[1], img.shape[0], img.strides[0],
                      QImage.Format.Format_RGB888)
        painter = QPainter(pixmap)
        painter.drawImage(offset, qimg.scaled(self.width(), self.height()))
        painter.end()

    def close(self) -> None:  # type: ignore[override]
        """Release the render window now (the widget stays until Qt deletes it)."""
        if getattr(self, "_closed", True):
            return
        BasePlotter.close(self)
        QVTKRenderWindowInteractor.close(self)
        # The render window owns an X display connection, closed when it is destroyed:
        # let go of it here, or Python's exit destroys it after the X server may be gone
        # (under xvfb-run / pytest-xvfb), and Xlib ends the process with status 1.
        self._Iren.SetRenderWindow(None)
        self._Iren = _Inert()  # Qt may still deliver a leave event or two
        self._RenderWindow = None


class _Inert:
    """Stands in for the released VTK interactor: every call does nothing."""

    def __getattr__(self, name: str) -> Any:
        return lambda *a, **k: None
