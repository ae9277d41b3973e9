"""Image / 3D garment → γ → mesh and pattern: the group choice, the Reconstructor, input
errors, `nsm reconstruct`, `nsm eval --task`, and the two real samples in ../shared."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from PIL import Image

from nsm_core import templates
from nsm_core.cli import main
from nsm_core.errors import ModelFileError
from nsm_core.model.heads import assemble_gamma, choose_groups, nsm_encoder
from nsm_core.model.image import IMAGE_FILE
from nsm_core.pattern.io import load_pattern
from nsm_core.pattern.validate import validate
from nsm_core.pipeline import MODEL_DIR
from nsm_core.reconstruct import (
    InputFileError,
    Reconstructor,
    read_mesh,
    surface_errors,
    unit_scale,
    write_output,
)

from ..plugins.recon import TYPES, fake_views, models_without

torch.set_num_threads(1)


@pytest.fixture(scope="module")
def encoder():
    if not (MODEL_DIR / "encoder.npz").is_file():
        pytest.skip("no shipped encoder")
    return nsm_encoder()[0]


@pytest.fixture(scope="module")
def rc(tiny_models):
    return Reconstructor(folder=tiny_models, threads=1)


def _prob(encoder, groups, on=0.9, off=0.1):
    return np.array([on if g in groups else off for g in encoder.groups])


def test_a_supported_thresholded_combination_is_kept(encoder):
    for t in ("tee", "jacket_hood", "skirt_8_panels", "wb_pants_straight"):
        groups = encoder.registry.type_groups(t)
        chosen_type, chosen = choose_groups(_prob(encoder, groups), encoder.registry)
        assert set(chosen) == set(groups)
        assert set(encoder.registry.type_groups(chosen_type)) == set(groups)


def test_an_unsupported_combination_falls_back_to_the_nearest(encoder):
    # shirt and jacket torsos at once, nothing else sure: no template has both.
    prob = _prob(encoder, {"shirt", "jacket", "sleeves"}, on=0.8, off=0.05)
    prob[encoder.groups.index("jacket")] = 0.6
    t, groups = choose_groups(prob, encoder.registry)
    assert set(groups) == {"shirt", "sleeves"} and t == "tee"
    # whatever H says, the choice is a type the templates build
    rng = np.random.default_rng(0)
    supported = {frozenset(encoder.registry.type_groups(t)) for t in templates.TEMPLATE_TYPES}
    for _ in range(50):
        _, groups = choose_groups(rng.uniform(size=len(encoder.groups)), encoder.registry)
        assert frozenset(groups) in supported


def test_assembled_gamma_zeroes_the_absent_groups(encoder):
    coef = np.ones(len(encoder.groups) * encoder.h, np.float32)
    gamma, t = assemble_gamma(coef, _prob(encoder, {"shirt", "sleeves"}), encoder)
    assert t == "tee" and encoder.present_groups(gamma) == ["shirt", "sleeves"]
    assert np.all(gamma[encoder.group_slice("shirt")] == 1)
    assert np.all(gamma[encoder.group_slice("pants")] == 0)


def test_image_reconstruction_writes_a_valid_pattern_and_a_mesh(rc, tmp_path):
    img = fake_views(3, n=1)[0]
    rec = rc.from_image(img)
    validate(rec.pattern)
    assert rec.source == "image" and rec.chamfer is None
    assert set(rec.groups) == set(rc.model.registry.type_groups(rec.garment_type))
    assert len(rec.result.readout.mesh.faces) > 100
    write_output(rec, tmp_path / "p.json")
    validate(load_pattern(tmp_path / "p.json"))
    write_output(rec, tmp_path / "m.obj")
    assert (tmp_path / "m.obj").stat().st_size > 1000
    s = rec.summary()
    assert json.loads(json.dumps(s))["garment_type"] == rec.garment_type


def test_mesh_reconstruction_scores_against_the_input_and_aligns_other_frames(
        rc, tiny_dataset):
    g = tiny_dataset.load(tiny_dataset.records()[0])
    gt = g.box.to_trimesh(g.positions)
    rec = rc.from_mesh(gt, align=True)
    assert np.allclose(rec.shift, 0, atol=1.0) and rec.scale == 1.0  # on our body: kept
    assert rec.chamfer is not None and np.isfinite(rec.chamfer) and rec.chamfer > 0
    c, p = surface_errors(rec.result.readout.mesh, gt)
    assert c == pytest.approx(rec.chamfer) and p == pytest.approx(rec.p2s)
    # the same garment in millimetres, centred at the origin: brought back onto the body
    other = gt.copy()
    other.apply_translation(-other.bounds.mean(axis=0))
    other.apply_scale(10.0)
    assert unit_scale(other) == 0.1
    moved = rc.from_mesh(other, align=True, score=False)
    lo, hi = moved.input_mesh.bounds
    plo, phi = moved.result.readout.mesh.bounds
    assert abs(hi[1] - phi[1]) < 1.0 and abs((lo[0] + hi[0]) - (plo[0] + phi[0])) < 2.0


def test_bad_inputs_and_missing_models_fail_clearly(rc, tiny_models, tmp_path):
    (tmp_path / "bad.png").write_bytes(b"not a png")
    with pytest.raises(InputFileError, match="not a readable image"):
        rc.from_file(tmp_path / "bad.png")
    with pytest.raises(InputFileError, match="unknown kind"):
        rc.from_file(tmp_path / "x.docx")
    (tmp_path / "empty.obj").write_text("# nothing\n")
    with pytest.raises(InputFileError):
        read_mesh(tmp_path / "empty.obj")
    with pytest.raises(InputFileError, match="no such file"):
        rc.from_file(tmp_path / "gone.obj")
    bare = Reconstructor(folder=models_without(tiny_models, tmp_path, IMAGE_FILE))
    Image.fromarray(fake_views(0, 1)[0]).save(tmp_path / "a.png")
    with pytest.raises(ModelFileError, match="nsm train-image"):
        bare.from_file(tmp_path / "a.png")


def test_reconstruct_and_eval_commands(tiny_models, tiny_dataset, tmp_path, capsys):
    Image.fromarray(fake_views(0, 1)[0]).save(tmp_path / "a.png")
    assert main(["reconstruct", str(tmp_path / "a.png"), "--out", str(tmp_path / "a.json"),
                 "--model", str(tiny_models), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["source"] == "image" and (tmp_path / "a.json").is_file()
    assert main(["reconstruct", str(tmp_path / "a.png"), "--out", str(tmp_path / "a.svg"),
                 "--model", str(tiny_models)]) == 2
    capsys.readouterr()
    for task in ("image", "pointcloud"):
        assert main(["eval", "--task", task, "--model", str(tiny_models), "--data",
                     str(tiny_dataset.root), "--types", *TYPES.split(","), "--limit", "1",
                     "--json", "--no-progress"]) == 0
        rep = json.loads(capsys.readouterr().out)
        assert rep["task"] == task and rep["n_garments"] == 1 and rep["sources"] == [task]
        assert set(rep["rows"]) >= {"t-shirt", "All", "unseen"}
        assert rep["rows"]["t-shirt"]["n"] == 1
        assert 0.0 <= rep["presence_accuracy"] <= 1.0
        if rep["rows"]["t-shirt"][task]["chamfer"] is not None:
            assert rep["rows"]["t-shirt"][task]["chamfer"] > 0


def test_shipped_reconstruction_models_match_the_shipped_decoder():
    """The shipped E/H and PointNet were trained against the shipped encoder's γ; when
    the NSM model is retrained, they must be retrained too (this test says so)."""
    from nsm_core.model.pointnet import POINTNET_FILE

    if not all((MODEL_DIR / f).is_file() for f in (IMAGE_FILE, POINTNET_FILE, "model.pt")):
        pytest.skip("no shipped reconstruction models")
    rc = Reconstructor(threads=1)
    assert rc.image_net is not None and rc.pointnet is not None


def test_real_samples_load_and_land_on_the_body(reference_dir, rc):
    """The two Maya-draped samples (another body, another frame) come in as meshes and
    images; alignment puts them where our garments hang."""
    from nsm_core.reconstruct import read_image

    for obj in sorted(reference_dir.glob("samples/*/*_sim.obj")):
        mesh = read_mesh(obj)
        assert unit_scale(mesh) == 1.0 and len(mesh.faces) > 1000
        shift = rc._first_guess_shift(mesh)
        assert shift is not None and shift[1] > 50  # centred near 0; ours: feet at 0
    for png in sorted(reference_dir.glob("samples/*/*_camera_front.png")):
        assert read_image(png).shape[2] in (3, 4)
