"""The main window end to end, on the fake model (tests/app/fakes.py), under Xvfb."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import trimesh
from PySide6.QtCore import QPoint, QPointF, Qt
from PySide6.QtGui import QImage
from scipy.spatial import cKDTree

from app.files import example_files
from nsm_core.errors import ModelFileError
from nsm_core.export import read_dxf_pieces, read_glb_extras, weld
from nsm_core.pattern import load_pattern, save_pattern
from nsm_core.pattern.edit import HandleKey
from nsm_core.pattern.model import Edge, Panel

from .conftest import DRESS, TEE, TEE_B, settle, wait_mesh
from .fakes import FakeDrape

pytestmark = pytest.mark.gui
REPO = Path(__file__).resolve().parents[2]
SLEEVES = ("lfsleeve", "lbsleeve", "rfsleeve", "rbsleeve")


def panel_vertices(mesh, name: str) -> np.ndarray:
    """3D vertices (n, 3) cm of one panel of a ReadoutMesh."""
    i = mesh.panel_names.index(name)
    return np.asarray(mesh.mesh.vertices)[np.asarray(mesh.panel_id) == i]


def view_pos(window, key: HandleKey) -> QPoint:
    """Viewport pixel position of a handle."""
    view = window.pattern_view
    return view.mapFromScene(view.handle_item(key).scenePos())


def drag(window, key: HandleKey, delta_cm, steps: int = 4) -> bool:
    """Drag a handle by delta (cm, pattern axes) in a few steps, programmatically."""
    view = window.pattern_view
    start = view.handle_item(key).scenePos()
    view.begin_drag(key)
    ok = True
    for k in range(1, steps + 1):
        f = k / steps
        ok = view.drag_to(QPointF(start.x() + f * delta_cm[0], start.y() - f * delta_cm[1]))
    view.end_drag()
    return ok


def mesh_distance(a, b) -> float:
    """Symmetric mean nearest-vertex distance between two meshes, cm."""
    va, vb = np.asarray(a.mesh.vertices), np.asarray(b.mesh.vertices)
    return 0.5 * (cKDTree(vb).query(va)[0].mean() + cKDTree(va).query(vb)[0].mean())


def test_opens_with_example_and_shows_nsm_mesh(make_window):
    w = make_window()
    assert w.current_kind == "nsm"
    assert set(w.current_mesh.panel_names) == set(w.doc.pattern.panels)
    assert w.timing_label.text().startswith("Live preview") and "ms" in w.timing_label.text()
    assert "total" in w.timing_label.toolTip() and "drawing" in w.timing_label.toolTip()
    assert w.viewport.garment.n_points == len(w.current_mesh.mesh.vertices)
    assert "tee.json" in w.windowTitle()


def test_open_file_replaces_document(make_window, qtbot):
    w = make_window()
    mesh = wait_mesh(qtbot, w, lambda: w.open_file(DRESS))
    assert set(w.doc.pattern.panels) == set(load_pattern(DRESS).panels)
    assert set(mesh.panel_names) == set(w.doc.pattern.panels)
    assert w.doc.path == DRESS and not w.doc.is_modified()
    assert w.doc.undo_stack.count() == 0
    assert str(DRESS.resolve()) in [str(p) for p in w.recent.paths()]


def test_mouse_drag_of_vertex_changes_mesh_locally(make_window, qtbot):
    w = make_window()
    before = w.current_mesh
    view = w.pattern_view
    key = HandleKey("front", 4)  # hem corner at (-27, -42) cm
    view.centerOn(view.handle_item(key).scenePos())  # on screen (see the hover test)
    p0 = view_pos(w, key)
    px = view.transform().m11()
    target = p0 + QPoint(int(-5 * px), int(5 * px))  # 5 cm left, 5 cm down
    vp = view.viewport()
    with qtbot.waitSignal(w.mesh_ready, timeout=30_000):
        qtbot.mousePress(vp, Qt.MouseButton.LeftButton, pos=p0)
        for k in range(1, 5):
            qtbot.mouseMove(vp, p0 + (target - p0) * (k / 4))
        qtbot.mouseRelease(vp, Qt.MouseButton.LeftButton, pos=target)
    settle(qtbot, w)
    after = w.current_mesh
    start = load_pattern(TEE).panels["front"].vertices[4]
    moved = w.doc.pattern.panels["front"].vertices[4] - start
    assert moved[0] == pytest.approx(-5, abs=0.5) and moved[1] == pytest.approx(-5, abs=0.5)
    assert w.doc.undo_stack.count() == 1  # the steps of one drag merged
    # Far away (the sleeves) nothing moved; the front grew only at the dragged corner.
    for name in SLEEVES:
        assert np.array_equal(panel_vertices(before, name), panel_vertices(after, name))
    # (Seam vertices are welded to the back at the mean position, so the corner moves by
    # about half the drag in the flat placement.)
    fb, fa = panel_vertices(before, "front"), panel_vertices(after, "front")
    assert fa[:, 1].min() < fb[:, 1].min() - 2.0
    assert fa[:, 0].max() == pytest.approx(fb[:, 0].max())
    assert fa[:, 1].max() == pytest.approx(fb[:, 1].max())


def test_undo_restores_exact_mesh_and_redo_reapplies(make_window, qtbot):
    w = make_window()
    original = w.doc.pattern
    first = w.current_mesh
    poly, actor = w.viewport.garment, w.viewport._garment_actor
    wait_mesh(qtbot, w, lambda: drag(w, HandleKey("back", 4), (3.0, -2.0)))
    # The viewport updated its one PolyData in place (same actor, same dataset).
    assert w.viewport.garment is poly and w.viewport._garment_actor is actor
    assert np.array_equal(poly.points, w.current_mesh.mesh.vertices)
    edited = w.current_mesh
    assert not np.array_equal(panel_vertices(first, "back"), panel_vertices(edited, "back"))
    undone = wait_mesh(qtbot, w, w.undo_action.trigger)
    assert w.doc.pattern is original
    assert np.array_equal(undone.mesh.vertices, first.mesh.vertices)
    assert np.array_equal(undone.mesh.faces, first.mesh.faces)
    redone = wait_mesh(qtbot, w, w.redo_action.trigger)
    assert np.array_equal(redone.mesh.vertices, edited.mesh.vertices)
    assert not w.redo_action.isEnabled() and w.undo_action.isEnabled()


def test_shortcuts_are_bound(make_window):
    w = make_window()
    assert w.undo_action.shortcut().toString() == "Ctrl+Z"
    assert {s.toString() for s in w.redo_action.shortcuts()} == {"Ctrl+Shift+Z", "Ctrl+Y"}
    assert w.open_action.shortcut().toString() == "Ctrl+O"
    assert w.save_action.shortcut().toString() == "Ctrl+S"
    assert w.export_action.shortcut().toString() == "Ctrl+E"


def test_separate_drags_are_separate_undo_steps_and_control_points_drag(make_window, qtbot):
    w = make_window()
    wait_mesh(qtbot, w, lambda: drag(w, HandleKey("front", 5), (2.0, 0.0)))
    wait_mesh(qtbot, w, lambda: drag(w, HandleKey("front", 5), (2.0, 0.0)))
    key = HandleKey("front", 0, edge=2)  # the armhole curve's control point
    before = w.doc.pattern.panels["front"].edges[2].control
    wait_mesh(qtbot, w, lambda: drag(w, key, (1.5, 0.5)))
    assert w.doc.undo_stack.count() == 3
    assert w.doc.pattern.panels["front"].edges[2].control != before
    assert w.doc.pattern.panels["front"].vertices[5][0] == pytest.approx(
        load_pattern(TEE).panels["front"].vertices[5][0] + 4.0)


def test_invalid_edit_is_refused_and_document_untouched(make_window, qtbot):
    w = make_window()
    pattern, mesh = w.doc.pattern, w.current_mesh
    calls = w.model.calls.get("mesh", 0)
    # Pull the hem corner across the opposite side seam: a self-intersecting outline.
    ok = drag(w, HandleKey("front", 4), (80.0, 10.0), steps=1)
    settle(qtbot, w)
    assert not ok
    assert "refused" in w.last_message and "front" in w.last_message
    assert w.doc.pattern is pattern and w.doc.undo_stack.count() == 0
    assert w.current_mesh is mesh and w.model.calls.get("mesh", 0) == calls


def test_symmetric_drag_mirrors_onto_partner_piece(make_window, qtbot):
    w = make_window()
    w.symmetric_action.setChecked(True)
    base = w.doc.pattern
    wait_mesh(qtbot, w, lambda: drag(w, HandleKey("rfsleeve", 1), (2.0, 3.0)))
    d_r = w.doc.pattern.panels["rfsleeve"].vertices - base.panels["rfsleeve"].vertices
    d_l = w.doc.pattern.panels["lfsleeve"].vertices - base.panels["lfsleeve"].vertices
    assert np.allclose(d_r[1], [2, 3], atol=0.3)
    # lfsleeve is rotated (180°, 180°, 0): a world-x mirror is (x, −y) in its own frame.
    moved = np.nonzero(np.abs(d_l).sum(1) > 1e-9)[0]
    assert len(moved) == 1 and np.allclose(d_l[moved[0]], [2, -3], atol=0.3)
    assert w.doc.undo_stack.count() == 1


def test_selecting_a_panel_shows_name_slot_and_group(make_window, qtbot):
    w = make_window()
    view = w.pattern_view
    centre = load_pattern(TEE).panels["back"].vertices.mean(0)
    view.centerOn(view.scene_point("back", centre + [0, -15]))
    pos = view.mapFromScene(view.scene_point("back", centre + [0, -15]))
    qtbot.mouseClick(view.viewport(), Qt.MouseButton.LeftButton, pos=pos)
    assert view.selected_panel() == "back"
    text = w.info_label.text()
    assert "back" in text and "shirt_back" in text and "Shirt torso" in text
    # The 3D view fades the other panels.
    rgb = np.asarray(w.viewport.garment.point_data["rgb"])
    pid = np.asarray(w.viewport.garment.point_data["panel_id"])
    back = w.current_mesh.panel_names.index("back")
    assert np.array_equal(rgb[pid == back], w.viewport._base_rgb[pid == back])
    assert not np.array_equal(rgb[pid != back], w.viewport._base_rgb[pid != back])


def test_hovered_edge_shows_its_length(make_window, qtbot):
    w = make_window()
    view = w.pattern_view
    from nsm_core.pattern.geometry import edge_length

    p = load_pattern(TEE).panels["front"]
    mid = (p.vertices[4] + p.vertices[5]) / 2  # the hem (a straight edge)
    hem = next(e for e in p.edges if (e.start, e.end) == (4, 5))
    assert hem.kind == "straight"
    # Bring it to the view centre: pytest-xvfb's default screen (800×600) is smaller than
    # the window, and hover events off the screen are not delivered.
    view.centerOn(view.scene_point("front", mid))
    qtbot.mouseMove(view.viewport(), view.mapFromScene(view.scene_point("front", mid)))
    qtbot.wait(20)
    assert f"{edge_length(p, hem):.1f} cm" in view._length_tag.text()


def test_swap_group_remove_and_add_back(make_window, qtbot):
    w = make_window()
    mesh = wait_mesh(qtbot, w, lambda: w.swap_group("sleeves", ""))
    assert not set(SLEEVES) & set(w.doc.pattern.panels)
    assert set(mesh.panel_names) == {"front", "back"}
    assert w.swap_dock.combos["sleeves"].currentData() == ""
    mesh = wait_mesh(qtbot, w, lambda: w.swap_group("sleeves", "tee"))
    assert set(SLEEVES) <= set(mesh.panel_names)
    assert w.doc.variants["sleeves"] == "tee"
    assert w.swap_dock.combos["sleeves"].currentData() == "tee"
    wait_mesh(qtbot, w, w.undo_action.trigger)
    assert not set(SLEEVES) & set(w.doc.pattern.panels)
    assert w.doc.undo_stack.count() == 2


def test_interpolation_slider_gives_continuous_meshes_and_apply_is_undoable(make_window, qtbot):
    w = make_window()
    original = w.doc.pattern
    mesh_a = w.current_mesh
    w.set_interpolation_b(load_pattern(TEE_B), "tee_variant")
    qtbot.waitUntil(lambda: w.interp_dock.slider.isEnabled(), timeout=30_000)
    # The slider's ends carry both garments' names; α = 0 is the current garment.
    assert w.interp_dock.a_end.text() == original.name
    assert w.interp_dock.b_end.text() == "tee_variant"
    meshes = [wait_mesh(qtbot, w, lambda a=alpha: w.interp_dock.set_alpha(a), kind="interp")
              for alpha in (0.2, 0.4, 0.6, 0.8, 1.0)]
    steps = [mesh_distance(a, b) for a, b in zip([mesh_a] + meshes[:-1], meshes, strict=True)]
    total = mesh_distance(mesh_a, meshes[-1])
    assert total > 1.0
    assert all(0 < s < 0.6 * total for s in steps)  # small steps, each one moving
    b_mesh = w.model.mesh(load_pattern(TEE_B)).readout
    # α = 1 has B's outline (on A's curve settings, in this fake): nearer B than A.
    assert mesh_distance(meshes[-1], b_mesh) < 0.5 * mesh_distance(meshes[-1], mesh_a)
    assert w.pattern_view._preview  # 2D outlines follow
    wait_mesh(qtbot, w, lambda: w.interp_dock.set_alpha(0.5), kind="interp")
    applied = w.apply_interpolation()
    settle(qtbot, w)
    assert applied and w.doc.undo_stack.count() == 1
    va = w.doc.pattern.panels["front"].vertices
    expect = 0.5 * original.panels["front"].vertices + 0.5 * load_pattern(TEE_B).panels[
        "front"].vertices
    assert np.allclose(va, expect, atol=1e-4)
    assert w.interp_dock.alpha == 0.0
    wait_mesh(qtbot, w, w.undo_action.trigger)
    assert w.doc.pattern is original


def test_every_export_reloads(make_window, tmp_path):
    w = make_window()
    for suffix in ("obj", "glb", "svg", "dxf", "png"):
        assert w.export_to(tmp_path / f"g.{suffix}"), w.last_message
    obj = trimesh.load(tmp_path / "g.obj", process=False, group_material=True)
    assert set(obj.geometry) >= set(w.doc.pattern.panels)
    glb = trimesh.load(tmp_path / "g.glb", process=False)
    assert set(glb.geometry) >= set(w.doc.pattern.panels)
    n = sum(len(g.faces) for g in glb.geometry.values())
    assert n == len(weld(w.current_mesh).faces)  # welded: no seam strips
    assert set(read_dxf_pieces(tmp_path / "g.dxf")) == set(w.doc.pattern.panels)
    assert len(read_glb_extras(tmp_path / "g.glb")["stitch_pairs"]) == len(
        w.current_mesh.seam_pairs)
    assert ET.parse(tmp_path / "g.svg").getroot().tag.endswith("svg")
    img = QImage(str(tmp_path / "g.png"))
    assert not img.isNull() and img.width() > 100
    assert not w.export_to(tmp_path / "g.xyz") and "Unknown" in w.last_message


def test_invalid_file_shows_message_and_keeps_document(make_window, tmp_path):
    w = make_window()
    pattern = w.doc.pattern
    bad = tmp_path / "bad.json"
    bad.write_text("{ not json")
    assert not w.open_file(bad)
    assert "Cannot open bad.json" in w.last_message
    spec = json.loads(TEE.read_text())
    spec["pattern"]["stitches"].append([{"panel": "front", "edge": 99},
                                        {"panel": "back", "edge": 0}])
    bad2 = tmp_path / "bad_stitch.json"
    bad2.write_text(json.dumps(spec))
    assert not w.open_file(bad2)
    assert "edge 99" in w.last_message
    assert w.doc.pattern is pattern and w.doc.path == TEE


def test_unencodable_panels_are_greyed_and_named(make_window, qtbot, tmp_path):
    p = load_pattern(TEE)
    p.panels["pocket"] = Panel("pocket", np.array([[0, 0], [12, 0], [12, 14], [0, 14]]),
                               [Edge(0, 1), Edge(1, 2), Edge(2, 3), Edge(3, 0)],
                               translation=np.array([8.0, 100.0, 20.0]))
    path = tmp_path / "tee_pocket.json"
    save_pattern(p, path)
    w = make_window()
    shown = []
    w.session.mesh_changed.connect(shown.append)
    wait_mesh(qtbot, w, lambda: w.open_file(path), kind="nsm")
    assert w.doc.unsupported == ["pocket"]
    assert "pocket" in w.last_message and "greyed" in w.last_message
    live = next(r.readout for r in shown if r.kind == "nsm")
    assert "pocket" not in live.panel_names and "front" in live.panel_names
    assert w.pattern_view._name_tags["pocket"].text().endswith("(not in the live preview)")
    # The whole garment, pocket included, is draped by the physics path, marked so.
    qtbot.waitUntil(lambda: w.current_kind == "physics", timeout=30_000)
    assert "pocket" in w.current_mesh.panel_names
    assert w.timing_label.text().startswith("Physics")
    # The pocket is still editable in 2D (it is part of the document).
    wait_mesh(qtbot, w, lambda: drag(w, HandleKey("pocket", 2), (2.0, 2.0)))
    assert w.doc.pattern.panels["pocket"].vertices[2] == pytest.approx([14, 16])


def test_autosave_recovery_after_crash(make_window, qtbot, data_dir):
    w = make_window()
    wait_mesh(qtbot, w, lambda: drag(w, HandleKey("front", 5), (4.0, 0.0)))
    edited = w.doc.pattern.panels["front"].vertices.copy()
    assert w.autosaver.save_now()
    assert w.autosaver.recovery_path.is_file()
    crash = data_dir.parent / "crash_copy"
    shutil.copytree(data_dir, crash)  # what a crash would leave behind
    w.close()
    assert not w.autosaver.recovery_path.is_file()  # a clean exit deletes it
    shutil.rmtree(data_dir)
    shutil.copytree(crash, data_dir)
    w2 = make_window()
    assert w2.offer_recovery(ask=lambda: True)
    settle(qtbot, w2)
    assert np.allclose(w2.doc.pattern.panels["front"].vertices, edited)
    assert w2.doc.path == TEE and w2.doc.is_modified()
    wait_mesh(qtbot, w2, w2.undo_action.trigger)  # back to the file on disk
    assert np.allclose(w2.doc.pattern.panels["front"].vertices,
                       load_pattern(TEE).panels["front"].vertices)
    w2.close()
    assert not (data_dir / "recovery.json").exists()


def test_declined_recovery_is_discarded(make_window, data_dir):
    data_dir.mkdir(parents=True, exist_ok=True)
    save_pattern(load_pattern(TEE_B), data_dir / "recovery.json")
    w = make_window()
    assert not w.offer_recovery(ask=lambda: False)
    assert not (data_dir / "recovery.json").exists()
    assert w.doc.path == TEE


def test_window_works_without_model_weights(make_window, qtbot):
    def missing():
        raise ModelFileError("assets/model/decoder.pt", "file not found")

    w = make_window(model_factory=missing)
    assert w.current_kind == "rest"
    assert "not available" in w.last_message and "decoder.pt" in w.last_message
    assert not w.interp_dock.slider.isEnabled()
    assert not w.swap_dock.combos["sleeves"].isEnabled()
    assert w.drape_action.isEnabled()
    mesh = wait_mesh(qtbot, w, lambda: drag(w, HandleKey("front", 5), (3.0, 0.0)))
    assert w.current_kind == "rest" and "front" in mesh.panel_names


def test_physics_drape_from_current_mesh_and_from_scratch(make_window, qtbot):
    fake = FakeDrape()
    w = make_window(drape_fn=fake)
    nsm = w.current_mesh
    with qtbot.waitSignal(w.mesh_ready, timeout=30_000,
                          check_params_cb=lambda k: k == "drape"):
        assert w.drape()
    qtbot.waitUntil(lambda: w._drape_job is None, timeout=10_000)
    call = fake.calls[-1]
    assert call["sim_seconds"] == pytest.approx(1.0)
    assert call["init"].shape == (call["n"], 3)
    # The start positions lie on the NSM mesh (here: the coarse flat placement, whose
    # welded seams sit mid-air between panels, so only most points are close).
    d = cKDTree(nsm.mesh.vertices).query(call["init"])[0]
    assert np.median(d) < 1.0 and np.percentile(d, 90) < 2.0
    assert "Physics drape" in w.last_message and "simulated" in w.last_message
    assert w.current_kind == "drape"
    with qtbot.waitSignal(w.mesh_ready, timeout=30_000,
                          check_params_cb=lambda k: k == "drape"):
        w.drape(from_scratch=True)
    qtbot.waitUntil(lambda: w._drape_job is None, timeout=10_000)
    assert fake.calls[-1]["init"] is None and "from scratch" in w.last_message


def test_physics_drape_can_be_cancelled(make_window, qtbot):
    w = make_window(drape_fn=FakeDrape(block=True))
    assert w.drape()
    assert w.progress.isVisible() or not w.isVisible()
    qtbot.wait(50)
    assert w.cancel_button.isEnabled()
    w.cancel_drape()
    qtbot.waitUntil(lambda: w._drape_job is None, timeout=10_000)
    assert "cancelled" in w.last_message
    assert w.current_kind == "nsm" and not w.progress.isVisible()


def test_save_and_save_as_are_atomic_round_trips(make_window, qtbot, tmp_path):
    w = make_window()
    wait_mesh(qtbot, w, lambda: drag(w, HandleKey("front", 5), (1.0, 1.0)))
    assert w.doc.is_modified() and w.isWindowModified()
    out = tmp_path / "mine.json"
    assert w.save_as(out)
    assert not w.doc.is_modified() and w.doc.path == out
    again = load_pattern(out)
    assert np.allclose(again.panels["front"].vertices, w.doc.pattern.panels["front"].vertices)
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_examples_are_valid_and_encodable():
    from nsm_core.panels import supported_panels

    files = example_files()
    assert {p.stem for p in files} >= {"tee", "tee_variant", "dress"}
    for p in files:
        assert supported_panels(load_pattern(p))[1] == []


def test_screenshot_mode_saves_window_grab(tmp_path):
    out = tmp_path / "shot.png"
    env = {**__import__("os").environ, "NSM_STUDIO_DATA_DIR": str(tmp_path / "d")}
    r = subprocess.run([sys.executable, str(REPO / "main.py"), "--screenshot", str(out),
                        "--size", "1200x760", str(TEE)], cwd=REPO, env=env,
                       capture_output=True, text=True, timeout=240)
    assert r.returncode == 0, r.stderr[-2000:]
    img = QImage(str(out))
    assert img.width() == 1200 and img.height() == 760


def test_gui_never_waits_for_a_slow_model_and_requests_coalesce(make_window, qtbot):
    from .fakes import FakeGarmentModel

    w = make_window(model_factory=lambda: FakeGarmentModel(delay_s=0.4))
    calls = w.model.calls["mesh"]
    view = w.pattern_view
    key = HandleKey("front", 5)
    start = view.handle_item(key).scenePos()
    t0 = __import__("time").perf_counter()
    view.begin_drag(key)
    for k in range(1, 11):
        assert view.drag_to(QPointF(start.x() + 0.4 * k, start.y()))
        qtbot.wait(5)
    view.end_drag()
    gui_s = __import__("time").perf_counter() - t0
    # Waiting for ten meshes at 0.4 s each would take 4 s; the GUI only pays for its own
    # work (validation, the 2D update, showing the meshes that did arrive).
    assert gui_s < 3.0
    settle(qtbot, w)
    qtbot.waitUntil(lambda: w.current_mesh is not None and w.worker.is_idle(), timeout=10_000)
    ran = w.model.calls["mesh"] - calls
    assert 1 <= ran < 10
    # The last mesh is the one of the final pattern.
    expect = w.model.mesh(w.doc.encodable).readout
    assert np.array_equal(w.current_mesh.mesh.vertices, expect.mesh.vertices)


@pytest.mark.parametrize("rel", ["templates/basic_tee/jacket_hood.json",
                                 "templates/skirts/skirt_8_panels.json",
                                 "samples/tee_0ADQ2LDQJA/specification.json"])
def test_opens_reference_templates_and_dataset_specifications(make_window, qtbot,
                                                              reference_dir, rel):
    w = make_window()
    path = reference_dir / rel
    mesh = wait_mesh(qtbot, w, lambda: w.open_file(path))
    assert w.doc.path == path and set(mesh.panel_names) <= set(w.doc.pattern.panels)
    assert len(mesh.mesh.faces) > 0


def test_wheel_zooms_and_right_drag_pans_the_pattern(make_window, qtbot):
    from PySide6.QtCore import QPointF as P
    from PySide6.QtGui import QWheelEvent

    w = make_window()
    view = w.pattern_view
    vp = view.viewport()
    centre = QPoint(vp.width() // 2, vp.height() // 2)
    s0 = view.transform().m11()
    ev = QWheelEvent(P(centre), P(view.mapToGlobal(centre)), QPoint(0, 0), QPoint(0, 240),
                     Qt.MouseButton.NoButton, Qt.KeyboardModifier.NoModifier,
                     Qt.ScrollPhase.NoScrollPhase, False)
    view.wheelEvent(ev)
    assert view.transform().m11() == pytest.approx(s0 * 1.0015 ** 240, rel=1e-3)
    before = view.mapToScene(centre)
    qtbot.mousePress(vp, Qt.MouseButton.RightButton, pos=centre)
    qtbot.mouseMove(vp, centre + QPoint(60, 30))
    qtbot.mouseRelease(vp, Qt.MouseButton.RightButton, pos=centre + QPoint(60, 30))
    after = view.mapToScene(centre)
    assert after.x() < before.x() - 1 and after.y() < before.y() - 0.5
    assert w.doc.undo_stack.count() == 0  # panning never edits
