"""The native-window 3D view and the one-step-per-turn GUI queue (under Xvfb): drafts reach
the screen scaled up, window grabs hold the 3D pixels, closing releases VTK's X
connection; queued steps run one per event-loop turn, newest value first-come order."""

from __future__ import annotations

import contextlib
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from PySide6.QtCore import QCoreApplication, QPoint
from PySide6.QtGui import QGuiApplication, QImage

from app.main_window import process_deferred_deletes
from app.qtpost import Coalesce, turn_queue
from nsm_core.pattern.edit import HandleKey

from .conftest import settle, wait_mesh
from .test_main_window import drag

pytestmark = pytest.mark.gui


@pytest.fixture
def x11(qapp) -> None:
    """Skip where Qt is not on X11 (the native view is X11 only)."""
    if QGuiApplication.platformName() != "xcb":
        pytest.skip("the native view runs on X11 only")


def _sockets() -> int:
    """Open socket descriptors of this process (X connections among them)."""
    n = 0
    for fd in Path("/proc/self/fd").iterdir():
        with contextlib.suppress(OSError):  # the listing's own descriptor is gone
            n += str(fd.readlink()).startswith("socket:")
    return n


def _on_screen(w) -> np.ndarray:
    """The 3D view's pixels as the X server shows them, (H, W, 3) uint8."""
    widget = w.viewport.plotter.interactor
    QCoreApplication.processEvents()
    return _rgb(widget.screen().grabWindow(int(widget.winId())).toImage())


def _rgb(img: QImage) -> np.ndarray:
    """(H, W, 3) uint8 copy of a QImage."""
    img = img.convertToFormat(QImage.Format.Format_RGB888)
    raw = np.frombuffer(bytes(img.constBits()), np.uint8)
    rows = raw[:img.height() * img.bytesPerLine()].reshape(img.height(), img.bytesPerLine())
    return rows[:, :img.width() * 3].reshape(img.height(), img.width(), 3).copy()


def _garment_pixels(rgb: np.ndarray) -> int:
    """Pixels far from the grey/white background and the beige body: the garment."""
    r, g, b = (rgb[..., i].astype(int) for i in range(3))
    return int(((np.abs(r - g) + np.abs(g - b) + np.abs(r - b)) > 120).sum())


def test_the_3d_view_is_a_native_window_and_drafts_reach_the_screen(x11, make_window, qtbot):
    w = make_window()
    assert w.viewport.native
    still = _on_screen(w)
    assert _garment_pixels(still) > 500  # the still frame: body and garment drawn
    wait_mesh(qtbot, w, lambda: drag(w, HandleKey("front", 4), (1.0, 0.0)))
    assert w.viewport._draft and w.viewport.plotter.frame_scale < 1.0
    draft = _on_screen(w)
    # Drawn small and blitted up to the whole window: the garment covers about as many
    # pixels as in the still frame (a missing blit leaves black, a missing scale-up a
    # garment in one corner).
    assert _garment_pixels(draft) > 0.7 * _garment_pixels(still)
    assert (draft.reshape(-1, 3).max(1) < 10).mean() < 0.01  # not black
    # The render window keeps its real size between drafts: picking and the interactor
    # see window pixels, not draft pixels.
    size = w.viewport.plotter.render_window.GetSize()
    dpr = w.viewport.plotter.interactor.devicePixelRatioF()
    assert size[0] == round(w.viewport.plotter.interactor.width() * dpr)


def test_a_window_grab_holds_the_3d_pixels(x11, make_window):
    w = make_window()
    pix = w.grab()
    widget = w.viewport.plotter.interactor
    top_left = widget.mapTo(w, QPoint(0, 0))
    arr = _rgb(pix.toImage().copy(top_left.x(), top_left.y(), widget.width(),
                                  widget.height()))
    assert _garment_pixels(arr) > 500


def test_closing_the_window_releases_the_x_connection_of_the_3d_view(x11, make_window):
    before = _sockets()
    w = make_window()
    assert _sockets() > before  # VTK's own display connection
    w.close()
    process_deferred_deletes()
    assert _sockets() == before


def test_queued_steps_run_one_per_event_loop_turn(qapp):
    calls: list[tuple[str, int]] = []
    a = Coalesce(lambda v: calls.append(("a", v)))
    b = Coalesce(lambda v: calls.append(("b", v)))
    a.offer(1)
    b.offer(1)
    a.offer(2)  # replaces a's 1 and goes behind b
    assert a.pending() and b.pending()
    deadline = time.perf_counter() + 2.0
    while (a.pending() or b.pending()) and time.perf_counter() < deadline:
        seen = len(calls)
        QCoreApplication.processEvents()
        assert len(calls) - seen <= 1  # never two steps in one pass
    assert calls == [("b", 1), ("a", 2)]
    a.offer(3)
    a.flush()  # runs now, without waiting for a turn
    assert calls[-1] == ("a", 3) and not a.pending()
    b.offer(4)
    b.discard()
    QCoreApplication.processEvents()
    assert calls[-1] == ("a", 3) and not turn_queue().waiting((id(b), None))


def test_coalesced_drag_edits_keep_their_spacing(qapp):
    times: list[float] = []
    c = Coalesce(lambda _v: times.append(time.perf_counter()), min_interval_ms=40)
    t_end = time.perf_counter() + 0.5
    while time.perf_counter() < t_end:
        c.offer(0)
        QCoreApplication.processEvents()
        time.sleep(0.002)
    c.flush()
    gaps = np.diff(times[:-1]) * 1e3  # the final flush may come at once
    assert len(times) >= 5 and gaps.min() >= 39.0


def test_meshes_of_other_kinds_are_all_shown(make_window, qtbot):
    w = make_window()
    shown: list[str] = []
    w.mesh_ready.connect(shown.append)
    s = w.session
    last = s.last
    # Three results delivered in one pass: each kind reaches the view, newest last.
    s.show(replace(last, kind="physics"))
    s.show(replace(last, kind="nsm"))
    s.show(replace(last, kind="nsm", seq=last.seq + 1))
    qtbot.waitUntil(lambda: len(shown) == 2, timeout=5000)
    settle(qtbot, w)
    assert shown == ["physics", "nsm"] and w.current_kind == "nsm"


def test_finished_meshes_go_before_waiting_drag_edits(qapp):
    calls: list[str] = []
    edits = Coalesce(lambda v: calls.append(f"edit {v}"))
    shows = Coalesce(lambda v: calls.append(f"show {v}"), key=lambda v: v[0], first=True)
    edits.offer(1)
    shows.offer("physics")
    shows.offer("nsm")  # ahead of the edit, behind the other waiting show
    deadline = time.perf_counter() + 2.0
    while (edits.pending() or shows.pending()) and time.perf_counter() < deadline:
        QCoreApplication.processEvents()
    assert calls == ["show physics", "show nsm", "edit 1"]


def test_a_flat_layout_waiting_for_the_screen_is_dropped_once_the_model_is_ready(qapp):
    calls: list[str] = []
    shows = Coalesce(calls.append, key=lambda v: v, first=True)
    shows.offer("rest")
    shows.offer("nsm")
    shows.discard("rest")  # what MainWindow does when the model's state arrives
    deadline = time.perf_counter() + 2.0
    while shows.pending() and time.perf_counter() < deadline:
        QCoreApplication.processEvents()
    assert calls == ["nsm"]
