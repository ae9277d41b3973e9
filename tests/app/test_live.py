"""The editor while it is used: meshes during a drag, swaps the dock offers, autosave of a
merged drag, 3D ↔ 2D selection, "refine when I pause" (the real window, under Xvfb)."""

from __future__ import annotations

import numpy as np
import pytest
from PySide6.QtCore import QPoint, Qt
from PySide6.QtTest import QTest

from nsm_core.pattern import load_pattern
from nsm_core.pattern.edit import HandleKey
from nsm_core.pattern.validate import validate
from nsm_core.swap import SEAM_TOLERANCE, seam_lengths

from .conftest import MESH_TIMEOUT_MS, TEE, settle, wait_mesh
from .fakes import FakeGarmentModel
from .test_main_window import drag

pytestmark = pytest.mark.gui


def test_a_continuous_mouse_drag_shows_meshes_while_it_moves(make_window, qtbot):
    w = make_window(model_factory=lambda: FakeGarmentModel(delay_s=0.05))
    view = w.pattern_view
    key = HandleKey("front", 4)
    view.centerOn(view.handle_item(key).scenePos())
    p0 = view.mapFromScene(view.handle_item(key).scenePos())
    px = view.transform().m11()
    vp = view.viewport()
    shown = []
    w.mesh_ready.connect(shown.append)
    QTest.mousePress(vp, Qt.MouseButton.LeftButton, Qt.KeyboardModifier.NoModifier, p0)
    for k in range(1, 61):  # ~1.5 s of mouse moves, 25 ms apart
        QTest.mouseMove(vp, p0 + QPoint(int(-k * 0.05 * px), 0))
        qtbot.wait(25)
    during = len(shown)
    end = p0 + QPoint(int(-3.0 * px), 0)
    QTest.mouseRelease(vp, Qt.MouseButton.LeftButton, Qt.KeyboardModifier.NoModifier, end)
    settle(qtbot, w)
    assert during >= 3  # intermediate meshes, not only the final one
    assert w.doc.undo_stack.count() == 1
    expect = w.model.mesh(w.doc.encodable).readout  # the final position is on screen
    assert np.array_equal(w.current_mesh.mesh.vertices, expect.mesh.vertices)


@pytest.fixture(scope="module")
def shipped_model():
    """The shipped model (skip when the assets are missing)."""
    from nsm_core.pipeline import MODEL_DIR, GarmentModel

    if not (MODEL_DIR / "model.pt").exists():
        pytest.skip("no shipped model")
    return GarmentModel.from_assets(threads=1)


def test_every_swap_the_dock_enables_is_valid_and_its_seams_match(make_window, qtbot,
                                                                  shipped_model):
    # The tee: its hoods were 13-21 % short at the neckline before seams were fitted
    # (tests/core/test_swap.py covers the dress, jacket and skirt starts on the model).
    w = make_window(path=TEE, model_factory=lambda: shipped_model)
    dock = w.swap_dock
    tried = 0
    for group, combo in dock.combos.items():
        current = combo.currentData()
        for i in range(combo.count()):
            data = combo.itemData(i)
            if data in (current, "__current__") or not dock.is_offered(group, data):
                continue
            before = w.doc.undo_stack.index()
            with qtbot.waitSignal(w.mesh_ready, timeout=MESH_TIMEOUT_MS):
                combo.setCurrentIndex(i)
                combo.activated.emit(i)
            settle(qtbot, w)
            assert w.doc.undo_stack.index() == before + 1, (group, data, w.last_message)
            validate(w.doc.pattern)
            worst = max((s.relative for s in seam_lengths(w.doc.pattern)), default=0.0)
            assert worst <= SEAM_TOLERANCE, (group, data, worst)
            assert not w.measure_dock.mismatched()
            tried += 1
            wait_mesh(qtbot, w, w.undo_action.trigger)
    assert tried >= 10
    # What no garment combines is greyed, with the reason in the tooltip.
    combo = dock.combos["waistband"]
    greyed = [combo.model().item(i) for i in range(1, combo.count())
              if not combo.model().item(i).isEnabled()]
    assert greyed and all("no garment" in it.toolTip() for it in greyed)


def test_autosave_after_a_merged_drag_holds_its_last_position(make_window, qtbot):
    w = make_window()
    view = w.pattern_view
    key = HandleKey("front", 5)
    start = view.handle_item(key).scenePos()
    view.begin_drag(key)
    view.drag_to(start + QPoint(1, 0))
    assert w.autosaver.save_now()  # half-way through the drag
    for k in range(2, 6):
        view.drag_to(start + QPoint(k, 0))
    view.end_drag()
    settle(qtbot, w)
    assert w.doc.undo_stack.count() == 1  # one merged command…
    assert w.autosaver.save_now()  # …whose later steps are new to the autosaver
    saved = load_pattern(w.autosaver.recovery_path)
    assert np.allclose(saved.panels["front"].vertices, w.doc.pattern.panels["front"].vertices)
    assert saved.panels["front"].vertices[5][0] == pytest.approx(
        load_pattern(TEE).panels["front"].vertices[5][0] + 5.0)
    assert not w.autosaver.save_now()  # nothing new since


def test_clicking_a_panel_in_3d_selects_it_in_the_pattern(make_window, qtbot):
    w = make_window()
    mesh = w.current_mesh
    i = mesh.panel_names.index("front")
    verts = np.asarray(mesh.mesh.vertices)[np.asarray(mesh.panel_id) == i]
    centre = verts[np.argmin(np.linalg.norm(verts - verts.mean(0), axis=1))]
    x, y = w.viewport.screen_point(centre + [0, 0, 1.0])  # just in front of its surface
    widget = w.viewport.plotter.interactor
    QTest.mouseClick(widget, Qt.MouseButton.LeftButton, Qt.KeyboardModifier.NoModifier,
                     QPoint(x, y))
    qtbot.waitUntil(lambda: w.pattern_view.selected_panel() == "front", timeout=5000)
    assert "front" in w.info_label.text()
    # A click beside the garment clears the selection.
    QTest.mouseClick(widget, Qt.MouseButton.LeftButton, Qt.KeyboardModifier.NoModifier,
                     QPoint(5, 5))
    qtbot.waitUntil(lambda: w.pattern_view.selected_panel() == "", timeout=5000)


def test_refine_when_i_pause_drapes_and_the_next_edit_takes_over(make_window, qtbot):
    w = make_window()
    w.act["refine_pause"].setChecked(True)
    with qtbot.waitSignal(w.mesh_ready, timeout=MESH_TIMEOUT_MS,
                          check_params_cb=lambda k: k == "drape"):
        drag(w, HandleKey("front", 5), (1.0, 0.0))
    qtbot.waitUntil(lambda: w.session.drape_job is None, timeout=MESH_TIMEOUT_MS)
    assert w.current_kind == "drape"
    wait_mesh(qtbot, w, lambda: drag(w, HandleKey("front", 5), (1.0, 0.0)), kind="nsm")
    assert w.current_kind == "nsm"


class _Ranged(FakeGarmentModel):
    """The fake model with the pipeline's coverage verdict: in range while `inside`."""

    inside = True

    def mesh(self, pattern_or_gamma, template=None):
        res = super().mesh(pattern_or_gamma, template)
        res.in_range = type(self).inside
        res.range_reason = "" if res.in_range else "sleeves: outline 4.0 cm off the space"
        return res


def test_refine_when_outside_the_range_drapes_only_designs_the_model_has_not_seen(
        make_window, qtbot, monkeypatch):
    monkeypatch.setattr(_Ranged, "inside", True)
    w = make_window(model_factory=_Ranged)
    w.act["refine_outside"].setChecked(True)
    wait_mesh(qtbot, w, lambda: drag(w, HandleKey("front", 5), (1.0, 0.0)), kind="nsm")
    qtbot.wait(2000)  # past the 1.5 s pause: an in-range design stays live
    assert w.session.drape_job is None and w.current_kind == "nsm"
    monkeypatch.setattr(_Ranged, "inside", False)
    with qtbot.waitSignal(w.mesh_ready, timeout=MESH_TIMEOUT_MS,
                          check_params_cb=lambda k: k == "drape"):
        drag(w, HandleKey("front", 5), (1.0, 0.0))
    qtbot.waitUntil(lambda: w.session.drape_job is None, timeout=MESH_TIMEOUT_MS)
    assert w.current_kind == "drape"
    # Switched off, an out-of-range edit stays live too.
    w.act["refine_outside"].setChecked(False)
    wait_mesh(qtbot, w, lambda: drag(w, HandleKey("front", 5), (1.0, 0.0)), kind="nsm")
    qtbot.wait(2000)
    assert w.session.drape_job is None and w.current_kind == "nsm"


def test_physics_progress_is_determinate_from_the_start(make_window, qtbot):
    w = make_window()
    values = []
    w.session.physics_progress.connect(lambda f, m: values.append(f))
    assert w.drape()
    assert w.progress.maximum() == 1000  # never the indeterminate busy bar
    qtbot.waitUntil(lambda: w.session.drape_job is None, timeout=MESH_TIMEOUT_MS)
    assert values and values[0] > 0 and values == sorted(values)


def test_symmetric_editing_says_when_the_partner_is_no_mirror_image(make_window, qtbot):
    w = make_window()
    wait_mesh(qtbot, w, lambda: drag(w, HandleKey("lfsleeve", 1), (5.0, 5.0)))
    w.symmetric_action.setChecked(True)
    wait_mesh(qtbot, w, lambda: drag(w, HandleKey("rfsleeve", 1), (1.0, 0.0)))
    assert "not mirrored" in w.last_message and "lfsleeve" in w.last_message
