"""Single-view reconstruction: training renders on disk, compositing and augmentation,
networks E/H, and `nsm train-image` (progress, checkpoint, resume, CSV log, model file)."""

from __future__ import annotations

import csv

import numpy as np
import pytest
import torch

from nsm_core.cli import main
from nsm_core.errors import ModelFileError
from nsm_core.model.heads import embedding_losses, epoch_generator, file_sha1, nsm_encoder
from nsm_core.model.image import (
    IMAGE_FORMAT,
    ImageNet,
    ImageNetConfig,
    ImageSet,
    ImageTrainConfig,
    augment,
    composite,
    downsample,
    image_to_input,
    load_image_net,
    missing_renders_message,
    read_render,
    render_dir,
    render_file,
    render_is_complete,
    train_image,
    write_render,
)
from nsm_core.pipeline import MODEL_DIR

from ..plugins.recon import TYPES, fake_views

torch.set_num_threads(1)


def test_render_files_round_trip_and_refuse_damage(tmp_path):
    path = render_file(tmp_path, "tee_00001")
    assert path.parent == render_dir(tmp_path)
    assert not render_is_complete(path, 1)
    views = fake_views(0, n=3)
    write_render(path, views)
    assert np.array_equal(read_render(path), views)
    assert render_is_complete(path, 3) and not render_is_complete(path, 4)
    path.write_bytes(path.read_bytes()[:100])  # a kill mid-copy
    with pytest.raises(ModelFileError, match="tee_00001"):
        read_render(path)
    assert not render_is_complete(path, 1)


def test_premultiplied_downsample_and_composite():
    rgba = np.zeros((1, 4, 4, 4), np.uint8)
    rgba[0, :2, :, :3] = (255, 0, 0)
    rgba[0, :2, :, 3] = 255  # top half opaque red, bottom half transparent
    small = downsample(rgba, 2)
    assert small.shape == (1, 4, 2, 2) and small.dtype == torch.uint8
    out = composite(small.float() / 255, torch.tensor([[0.0, 0.0, 1.0]]))
    assert torch.allclose(out[0, :, 0, 0], torch.tensor([1.0, 0.0, 0.0]))
    assert torch.allclose(out[0, :, 1, 0], torch.tensor([0.0, 0.0, 1.0]))  # background
    half = downsample(rgba, 1)  # area averaging: half covered
    assert int(half[0, 3, 0, 0]) in (127, 128)


def test_augmentation_is_seeded_and_stays_an_image():
    views = downsample(fake_views(1, n=4), 64)
    a = augment(views, torch.Generator().manual_seed(3))
    b = augment(views, torch.Generator().manual_seed(3))
    c = augment(views, torch.Generator().manual_seed(4))
    assert a.shape == (4, 3, 64, 64) and torch.equal(a, b) and not torch.equal(a, c)
    assert float(a.min()) >= 0.0 and float(a.max()) <= 1.0


@pytest.mark.parametrize("shape", [(300, 200, 3), (120, 160, 4), (64, 64)])
def test_any_picture_becomes_one_square_input(shape):
    img = np.random.default_rng(0).integers(0, 255, shape, dtype=np.uint8)
    x = image_to_input(img, 64)
    assert x.shape == (1, 3, 64, 64) and torch.isfinite(x).all()


def test_networks_e_and_h_shapes_and_losses():
    net = ImageNet(ImageNetConfig(res=64, widths=(8, 16), hidden=32))
    coef, logits = net(torch.zeros(2, 3, 64, 64))
    assert coef.shape == (2, 120) and logits.shape == (2, 10)
    gamma = torch.zeros(2, 130)
    gamma[:, 120] = 1.0  # group 0 present in both
    gamma[:, :12] = 0.5
    pred = torch.zeros(2, 120)
    pred[:, 12:] = 9.0  # absent groups: not counted
    big = torch.full((2, 10), -20.0)
    big[:, 0] = 20.0
    t = embedding_losses(pred, big, gamma, 12)
    assert t["l1"].item() == pytest.approx(0.5) and t["bce"].item() < 1e-6


def test_train_image_resumes_like_an_unbroken_run(tiny_dataset, tmp_path):
    root = str(tiny_dataset.root)
    kw = dict(data=root, res=64, batch=4, lr=1e-3, types=TYPES, threads=1)
    full = train_image(ImageTrainConfig(out=str(tmp_path / "a"), epochs=2, **kw),
                       progress=False, log=lambda m: None)
    assert full["n_train"] == 14 and full["n_test"] == 1 and full["epochs"] == 2
    train_image(ImageTrainConfig(out=str(tmp_path / "b"), epochs=1, **kw), progress=False,
                log=lambda m: None)
    msgs = []
    train_image(ImageTrainConfig(out=str(tmp_path / "b"), epochs=2, **kw), progress=False,
                log=msgs.append)
    assert any("resuming" in m for m in msgs)
    sha = file_sha1(MODEL_DIR / "encoder.npz")
    a = load_image_net(tmp_path / "a" / "model.pt", sha)
    b = load_image_net(tmp_path / "b" / "model.pt", sha)
    for k, v in a.state_dict().items():
        assert torch.allclose(v.float(), b.state_dict()[k].float(), atol=1e-6), k
    with (tmp_path / "b" / "log.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert [r["epoch"] for r in rows] == ["0", "1"] and "test_presence_acc" in rows[0]
    obj = torch.load(tmp_path / "a" / "model.pt", weights_only=True)
    assert obj["format"] == IMAGE_FORMAT and obj["encoder_sha1"] == sha
    # other settings than the checkpoint's are refused, naming them
    with pytest.raises(ModelFileError, match="res"):
        train_image(ImageTrainConfig(out=str(tmp_path / "b"), epochs=3,
                                     **{**kw, "res": 96}), progress=False, log=lambda m: None)


def test_image_model_files_fail_clearly(tmp_path):
    with pytest.raises(ModelFileError, match="no such model file"):
        load_image_net(tmp_path / "image.pt")
    (tmp_path / "image.pt").write_bytes(b"PK\x03\x04 not a model")
    with pytest.raises(ModelFileError, match=r"image\.pt"):
        load_image_net(tmp_path / "image.pt")
    from nsm_core.model.heads import save_net

    net = ImageNet(ImageNetConfig(res=64, widths=(8, 16), hidden=32))
    save_net(tmp_path / "e.pt", IMAGE_FORMAT, net, net.config.to_dict(), 0, "abc")
    assert isinstance(load_image_net(tmp_path / "e.pt", "abc"), ImageNet)
    with pytest.raises(ModelFileError, match="another PCA encoder"):
        load_image_net(tmp_path / "e.pt", "def")
    cfg = net.config.to_dict()
    cfg["hidden"] = 64  # the weights no longer fit
    save_net(tmp_path / "f.pt", IMAGE_FORMAT, net, cfg, 0, "abc")
    with pytest.raises(ModelFileError, match="do not match"):
        load_image_net(tmp_path / "f.pt")


def test_missing_renders_tell_the_command(tmp_path, tiny_dataset, capsys):
    from nsm_core.data import GarmentDataset

    (tmp_path / "d").mkdir()
    (tmp_path / "d" / "shard_tee_0000.npz").symlink_to(
        (tiny_dataset.root / "shard_tee_0000.npz").resolve())
    assert "python -m tools.render training" in missing_renders_message(tmp_path / "d")
    rc = main(["train-image", "--data", str(tmp_path / "d"), "--out", str(tmp_path / "r"),
               "--epochs", "1", "--no-progress"])
    assert rc == 1 and "python -m tools.render training" in capsys.readouterr().err
    # a garment without its render is left out, not an error
    ds = GarmentDataset(tmp_path / "d")
    recs = ds.records()
    write_render(render_file(ds.root, recs[0].id), fake_views(0))
    s = ImageSet([(ds, recs)], nsm_encoder()[0], res=64)
    assert len(s) == 1 and len(s.missing) == len(recs) - 1
    x, g = next(s.train_batches(4, epoch_generator(0, 0)))
    assert x.shape == (1, 3, 64, 64) and g.shape == (1, 130)
