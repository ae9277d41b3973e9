"""File → Import photo / Import 3D garment: the predicted pattern opens as a new, untitled
document (undoable), the reconstruction error is shown for a mesh, failures keep the
current garment. Runs the real NSM model with small untrained E/H and PointNet files."""

from __future__ import annotations

import pytest
from PIL import Image

from nsm_core.model.image import IMAGE_FILE
from nsm_core.pattern.validate import validate
from nsm_core.pipeline import GarmentModel
from nsm_core.reconstruct import Reconstructor

from ..plugins.recon import fake_views, models_without
from .conftest import MESH_TIMEOUT_MS, TEE, settle

pytestmark = pytest.mark.gui


@pytest.fixture
def nsm_window(make_window, tiny_models):
    def make(folder=tiny_models):
        return make_window(model_factory=lambda: GarmentModel.from_run(folder, threads=1),
                           reconstructor_factory=lambda m: Reconstructor(model=m,
                                                                         folder=folder))
    return make


def _import(qtbot, w, path, kind, ok=True):
    with qtbot.waitSignal(w.import_finished, timeout=MESH_TIMEOUT_MS) as blocker:
        assert w.import_file(path, kind)
    assert blocker.args == [ok]
    settle(qtbot, w)


def test_import_photo_opens_the_prediction_undoably(nsm_window, qtbot, tmp_path):
    w = nsm_window()
    before = w.doc.pattern
    png = tmp_path / "front.png"
    Image.fromarray(fake_views(2, 1)[0]).save(png)
    _import(qtbot, w, png, "photo")
    rec = w.last_import
    validate(w.doc.pattern)
    assert w.doc.pattern is not before and w.doc.path is None and w.doc.is_modified()
    assert set(w.doc.pattern.panels) == set(rec.pattern.panels)
    assert "untitled" in w.windowTitle() and rec.garment_type in w.last_message
    assert "no ground truth" in w.last_message
    assert w.current_kind == "nsm" and set(w.current_mesh.panel_names) == set(
        w.doc.pattern.panels)
    w.doc.undo_stack.undo()  # the previous garment and its file come back
    assert w.doc.pattern is before and w.doc.path == TEE
    w.doc.undo_stack.redo()
    assert w.doc.path is None and set(w.doc.pattern.panels) == set(rec.pattern.panels)


def test_import_3d_garment_shows_the_error_against_it(nsm_window, qtbot, tmp_path,
                                                     tiny_dataset):
    w = nsm_window()
    g = tiny_dataset.load(tiny_dataset.records()[0])
    obj = tmp_path / "scan.obj"
    g.box.to_trimesh(g.positions).export(obj)
    _import(qtbot, w, obj, "mesh")
    rec = w.last_import
    assert rec.chamfer is not None and rec.chamfer > 0
    assert "Chamfer" in w.last_message and f"{rec.chamfer:.2f}" in w.last_message
    assert w.doc.undo_stack.count() == 1 and "Import 3D garment" in w.doc.undo_stack.text(0)


def test_failed_imports_keep_the_garment(nsm_window, qtbot, tmp_path, tiny_models):
    w = nsm_window()
    before = w.doc.pattern
    bad = tmp_path / "broken.png"
    bad.write_bytes(b"\x89PNG not really")
    _import(qtbot, w, bad, "photo", ok=False)
    assert "failed" in w.last_message and "broken.png" in w.last_message
    assert w.doc.pattern is before and w.doc.undo_stack.count() == 0
    # no E/H weights: says which command makes them; the app keeps working
    w2 = nsm_window(models_without(tiny_models, tmp_path, IMAGE_FILE))
    png = tmp_path / "a.png"
    Image.fromarray(fake_views(0, 1)[0]).save(png)
    _import(qtbot, w2, png, "photo", ok=False)
    assert "nsm train-image" in w2.last_message and w2.doc.undo_stack.count() == 0
    assert w2.import_photo_action.isEnabled()


def test_import_needs_the_model(make_window, tmp_path):
    from nsm_core.errors import ModelFileError

    def missing():
        raise ModelFileError("assets/model/model.pt", "no such model file")

    w = make_window(model_factory=missing)
    assert not w.import_file(tmp_path / "x.png", "photo")
    assert "needs the garment model" in w.last_message
