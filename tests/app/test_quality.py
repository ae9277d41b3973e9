"""The quality mesh on a pause (app/quality.py), on `EditorSession` without a display: it
follows the live mesh of the latest edit, an edit meanwhile drops it, a folder without a
quality model costs nothing, a failing one is said once, and export writes what is shown."""

from __future__ import annotations

import numpy as np
import pytest

from app.jobs import ManualPost
from app.session import EditorSession, describe
from nsm_core.pattern import load_pattern
from nsm_core.pattern.edit import HandleKey, move_handle

from .conftest import TEE
from .fakes import FakeGarmentModel
from .test_session import pump


class _Quality(FakeGarmentModel):
    """A 'quality model': the fake's mesh lifted 1 cm, so its answer is told apart."""

    def mesh(self, pattern_or_gamma, template=None):
        res = super().mesh(pattern_or_gamma, template)
        res.readout.mesh.vertices = res.readout.mesh.vertices + [0.0, 1.0, 0.0]
        return res


@pytest.fixture
def make():
    made = []

    def build(factory) -> tuple[EditorSession, ManualPost]:
        post = ManualPost()
        s = EditorSession(load_pattern(TEE), TEE, post, model_factory=FakeGarmentModel,
                          quality_factory=factory)
        made.append(s)
        s.start()
        pump(post, lambda: s.model_state == "ready" and s.jobs.is_idle() and s.last is not None
             and s.last.kind == "nsm")
        return s, post

    yield build
    for s in made:
        s.close()


def test_a_pause_shows_the_quality_mesh_of_the_latest_edit(make, tmp_path):
    loads: list[object] = []
    s, post = make(lambda live: loads.append(live) or _Quality())
    live = s.last
    assert s.quality.wanted() and s.quality.request()
    pump(post, lambda: s.jobs.is_idle() and s.last.kind == "quality")
    assert loads == [s.host.model]  # loaded once, on the live model's encoder
    q = s.last
    assert q.seq == live.seq and describe(q)[0].startswith("Quality mesh")
    assert np.allclose(q.readout.mesh.vertices, live.readout.mesh.vertices + [0, 1, 0])
    assert not s.quality.wanted()  # nothing new to refine
    # Export writes what is shown: the quality mesh.
    out = tmp_path / "g.obj"
    assert s.export_to(out)
    import trimesh

    got = trimesh.load(out, process=False, force="mesh")
    assert np.allclose(got.vertices.max(0)[1], q.readout.mesh.vertices.max(0)[1], atol=1e-3)
    # The next edit brings the live preview back, and its own pause another quality mesh.
    key = HandleKey("front", 5)
    p = s.doc.pattern
    s.doc.edit(move_handle(p, key, p.panels["front"].vertices[5] + [2.0, 0.0]), "Move")
    pump(post, lambda: s.jobs.is_idle() and s.last.kind == "nsm")
    assert s.quality.request()
    pump(post, lambda: s.jobs.is_idle() and s.last.kind == "quality")
    assert len(loads) == 1


def test_an_edit_during_the_quality_mesh_drops_it(make):
    s, post = make(lambda live: _Quality(delay_s=0.2))
    assert s.quality.request()
    key = HandleKey("front", 5)
    p = s.doc.pattern
    s.doc.edit(move_handle(p, key, p.panels["front"].vertices[5] + [2.0, 0.0]), "Move")
    pump(post, s.jobs.is_idle)
    assert s.last.kind == "nsm"  # the stale quality mesh never replaced the new live one
    assert s.last.seq == s.jobs.latest("mesh")


def test_without_a_quality_model_the_live_preview_stays(make):
    s, post = make(lambda live: None)
    live = s.last
    assert s.quality.request()
    pump(post, s.jobs.is_idle)
    assert s.last is live and s.quality.state == "none"
    assert not s.quality.wanted() and not s.quality.request()  # not tried again


def test_a_quality_model_that_fails_to_load_is_said_once(make):
    said: list[str] = []

    def broken(live):
        raise RuntimeError("model_128.pt: trained against another encoder")

    s, post = make(broken)
    s.message.connect(lambda text, ms: said.append(text))
    live = s.last
    assert s.quality.request()
    pump(post, s.jobs.is_idle)
    assert s.last is live and s.quality.state == "failed"
    want = ("The quality model is not available (model_128.pt: trained against another "
            "encoder): the live preview stays")
    assert [t for t in said if "quality model is not available" in t] == [want]
    assert not s.quality.request()


def test_switched_off_it_asks_for_nothing(make):
    s, _post = make(lambda live: _Quality())
    s.quality.set_enabled(False)
    assert not s.quality.wanted() and not s.quality.request()
    s.quality.set_enabled(True)
    assert s.quality.wanted()


def test_the_shipped_default_needs_a_real_model():
    from app.quality import default_quality_factory

    assert default_quality_factory(FakeGarmentModel()) is None


@pytest.mark.gui
def test_the_window_shows_the_quality_mesh_after_a_drag_pauses_and_exports_it(
        make_window, qtbot, tmp_path):
    from PySide6.QtCore import QPoint, Qt

    from .conftest import MESH_TIMEOUT_MS, settle
    from .test_main_window import view_pos

    w = make_window(quality_factory=lambda live: _Quality())
    assert w.act["quality_pause"].isChecked()  # on by default
    # The first live mesh's pause already brings one.
    qtbot.waitUntil(lambda: w.current_kind == "quality", timeout=MESH_TIMEOUT_MS)
    view = w.pattern_view
    key = HandleKey("front", 4)
    view.centerOn(view.handle_item(key).scenePos())
    p0 = view_pos(w, key)
    target = p0 + QPoint(int(-4 * view.transform().m11()), 0)
    vp = view.viewport()
    kinds: list[str] = []
    w.mesh_ready.connect(kinds.append)
    qtbot.mousePress(vp, Qt.MouseButton.LeftButton, pos=p0)
    for k in range(1, 5):
        qtbot.mouseMove(vp, p0 + (target - p0) * (k / 4))
        qtbot.wait(20)
    qtbot.mouseRelease(vp, Qt.MouseButton.LeftButton, pos=target)
    qtbot.waitUntil(lambda: kinds and kinds[-1] == "quality", timeout=MESH_TIMEOUT_MS)
    assert "nsm" in kinds and kinds.index("nsm") < len(kinds) - 1  # live first, then quality
    settle(qtbot, w)
    live = w.session.host.model.mesh(w.doc.encodable).readout.mesh.vertices
    shown = w.current_mesh.mesh.vertices
    assert np.allclose(shown, live + [0, 1, 0])  # the quality mesh of the dragged pattern
    qtbot.waitUntil(lambda: "quality mesh" in w.measure_dock.measure_note.text(),
                    timeout=MESH_TIMEOUT_MS)  # the dock says what it measured
    out = tmp_path / "paused.obj"
    assert w.session.export_to(out)
    import trimesh

    got = trimesh.load(out, process=False, force="mesh")
    assert got.vertices[:, 1].max() == pytest.approx(shown[:, 1].max(), abs=1e-3)
    # Switched off, a pause leaves the live preview on screen.
    w.act["quality_pause"].setChecked(False)
    kinds.clear()
    p = w.doc.pattern
    w.doc.edit(move_handle(p, key, p.panels["front"].vertices[4] + [1.0, 0.0]), "Move")
    qtbot.waitUntil(lambda: "nsm" in kinds, timeout=MESH_TIMEOUT_MS)
    qtbot.wait(800)
    settle(qtbot, w)
    assert w.current_kind == "nsm" and "quality" not in kinds
