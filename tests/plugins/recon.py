"""Reconstruction fixtures (a plugin, see tests/conftest.py) and helpers: a two-shard
dataset linked from the committed one, with synthetic training renders, and a model folder
with small untrained E/H and PointNet files beside the shipped NSM model."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
import torch

from nsm_core.model.heads import file_sha1, nsm_encoder, save_net
from nsm_core.model.image import (
    IMAGE_FILE,
    IMAGE_FORMAT,
    ImageNet,
    ImageNetConfig,
    render_file,
    write_render,
)
from nsm_core.model.pointnet import POINTNET_FILE, POINTNET_FORMAT, PointNet, PointNetConfig
from nsm_core.pipeline import MODEL_DIR

from .data import DATA

SHARDS = ("shard_tee_0000.npz", "shard_skirt_4_panels_0000.npz")
TYPES = "tee,skirt_4_panels"


def fake_views(seed: int, n: int = 2, size: int = 256) -> np.ndarray:
    """(n, size, size, 4) uint8: a coloured block on a transparent background."""
    rng = np.random.default_rng(seed)
    v = np.zeros((n, size, size, 4), np.uint8)
    for k in range(n):
        top = int(rng.integers(40, 120))
        v[k, top:top + 90, 90:170, :3] = rng.integers(0, 255, 3)
        v[k, top:top + 90, 90:170, 3] = 255
    return v


@pytest.fixture(scope="session")
def tiny_dataset(tmp_path_factory):
    """A dataset folder of two linked committed shards (10 tees, a few 4-panel skirts)
    with synthetic renders for every garment; skips when the shards are absent."""
    from nsm_core.data import GarmentDataset

    if not all((DATA / s).is_file() for s in SHARDS):
        pytest.skip("data/garments lacks the shards these tests use")
    root = tmp_path_factory.mktemp("tiny_dataset")
    for s in SHARDS:
        (root / s).symlink_to(DATA / s)
    ds = GarmentDataset(root)
    for i, r in enumerate(ds.records()):
        write_render(render_file(root, r.id), fake_views(i))
    return ds


@pytest.fixture(scope="session")
def tiny_models(tmp_path_factory):
    """A model folder: the shipped NSM model plus untrained, small E/H and PointNet files
    made against its encoder."""
    if not (MODEL_DIR / "model.pt").is_file():
        pytest.skip("no shipped NSM model in assets/model")
    folder = tmp_path_factory.mktemp("models")
    for name in ("model.pt", "encoder.npz", "uv_frames.json"):
        shutil.copy(MODEL_DIR / name, folder / name)
    encoder, _ = nsm_encoder(folder)
    sha = file_sha1(folder / "encoder.npz")
    torch.manual_seed(0)
    g, h = len(encoder.groups), encoder.h
    img = ImageNet(ImageNetConfig(res=64, widths=(8, 16, 16), hidden=32, n_groups=g, h=h))
    save_net(folder / IMAGE_FILE, IMAGE_FORMAT, img, img.config.to_dict(), 0, sha)
    pn = PointNet(PointNetConfig(points=256, widths=(16, 32), hidden=32, n_groups=g, h=h))
    save_net(folder / POINTNET_FILE, POINTNET_FORMAT, pn.eval(), pn.config.to_dict(), 0, sha)
    return folder


def models_without(folder: Path, tmp: Path, name: str) -> Path:
    """A copy of a model folder without one file."""
    out = tmp / "models"
    shutil.copytree(folder, out)
    (out / name).unlink()
    return out
