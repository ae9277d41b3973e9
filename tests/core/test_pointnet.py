"""3D garment → embedding: area-uniform point sampling, the PointNet, `nsm train-pointnet`."""

from __future__ import annotations

import numpy as np
import pytest
import torch
import trimesh

from nsm_core.cli import main
from nsm_core.errors import ModelFileError
from nsm_core.model.heads import file_sha1
from nsm_core.model.pointnet import (
    POOL,
    PointNet,
    PointNetConfig,
    PointNetTrainConfig,
    load_pointnet,
    sample_points,
    to_input,
    train_pointnet,
)
from nsm_core.pipeline import MODEL_DIR

from ..plugins.recon import TYPES

torch.set_num_threads(1)


def test_points_are_uniform_by_area_and_seeded():
    # Two squares side by side, areas 1 and 9 cm²: a tenth of the points on the small one.
    small = trimesh.Trimesh([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], [[0, 1, 2], [0, 2, 3]])
    big = trimesh.Trimesh([[2, 0, 0], [5, 0, 0], [5, 3, 0], [2, 3, 0]], [[0, 1, 2], [0, 2, 3]])
    mesh = trimesh.util.concatenate([small, big])
    p = sample_points(mesh, 20000, seed=1)
    assert p.shape == (20000, 3) and p.dtype == np.float32
    assert abs(float((p[:, 0] < 1.5).mean()) - 0.1) < 0.01
    assert np.array_equal(p, sample_points(mesh, 20000, seed=1))


def test_pointnet_ignores_point_order_and_count():
    net = PointNet(PointNetConfig(widths=(16, 32), hidden=32)).eval()
    pts = np.random.default_rng(0).normal(0, 20, (500, 3)) + (0, 110, 0)
    a = net(to_input(pts))
    b = net(to_input(pts[::-1].copy()))
    assert all(torch.allclose(x, y, atol=1e-5) for x, y in zip(a, b, strict=True))
    c = net(to_input(np.concatenate([pts, pts])))  # duplicating points: same max pool
    assert torch.allclose(a[0], c[0], atol=1e-5)
    assert a[0].shape == (1, 120) and a[1].shape == (1, 10)


def test_train_pointnet_checkpoints_resumes_and_caches_points(tiny_dataset, tmp_path):
    kw = dict(data=str(tiny_dataset.root), out=str(tmp_path / "run"), points=256, batch=4,
              types=TYPES, threads=1)
    out = train_pointnet(PointNetTrainConfig(epochs=1, **kw), progress=False,
                         log=lambda m: None)
    assert out["n_train"] == 14 and out["epochs"] == 1
    with np.load(tmp_path / "run" / "points_train.npz") as z:
        assert len(z.files) == 14 and z[z.files[0]].shape == (POOL, 3)
    msgs = []
    train_pointnet(PointNetTrainConfig(epochs=2, **kw), progress=False, log=msgs.append)
    assert any("resuming" in m for m in msgs)
    net = load_pointnet(tmp_path / "run" / "model.pt", file_sha1(MODEL_DIR / "encoder.npz"))
    assert net.config.points == 256 and not net.training
    with pytest.raises(ModelFileError, match="no such model file"):
        load_pointnet(tmp_path / "nothing.pt")
    # the CLI says where it went and exits 0; a bad dataset folder exits 1
    assert main(["train-pointnet", "--data", str(tiny_dataset.root), "--out",
                 str(tmp_path / "run"), "--epochs", "2", "--points", "256", "--types", TYPES,
                 "--no-progress"]) == 0
    assert main(["train-pointnet", "--data", str(tmp_path / "none"), "--out",
                 str(tmp_path / "r2"), "--no-progress"]) == 1
