"""3D garment → pattern embedding: a PointNet on points sampled from the garment's surface,
with the same two heads as networks E/H (per-group PCA coefficients, group presence).

Points are sampled uniformly by area on the draped mesh and kept in the body frame
(absolute cm: the body is always the same, so where cloth sits tells the garment type);
the network sees `(p − FOCAL) / 50 cm`. Training draws a fresh subset of a per-garment
pool each step, with a little jitter and a small global shift.
"""

from __future__ import annotations

import hashlib
import os
import zipfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
import trimesh
from torch import nn

from ..camera import FOCAL
from ..fileio import atomic_open, open_npz
from .heads import (
    EmbeddingHeads,
    HeadNet,
    NetConfig,
    NetKind,
    NetTrainConfig,
    batched,
    gamma_targets,
    predict,
    train_net,
)

POINTNET_FORMAT = "nsm-pointnet"
POINTNET_FILE = "pointnet.pt"
POOL = 4096  # points kept per training garment
SCALE = 50.0  # cm


def sample_points(mesh: trimesh.Trimesh, n: int, seed: int = 0) -> np.ndarray:
    """(n, 3) float32 cm, uniform by area on the mesh surface (seeded)."""
    pts, _ = trimesh.sample.sample_surface(mesh, int(n), seed=int(seed))
    return np.asarray(pts, dtype=np.float32)


def to_input(points: np.ndarray | torch.Tensor) -> torch.Tensor:
    """(B, N, 3) or (N, 3) cm in the body frame → the network input (B, N, 3)."""
    p = torch.as_tensor(np.asarray(points, dtype=np.float32))
    if p.ndim == 2:
        p = p[None]
    return (p - torch.tensor(FOCAL, dtype=torch.float32)) / SCALE


@dataclass
class PointNetConfig(NetConfig):
    """Shared per-point MLP of `widths` (linear, BatchNorm, ReLU) → max pool →
    a `hidden`-wide feature → the two heads; `points` is the input size used in training."""

    widths: tuple[int, ...] = (64, 128, 256)
    points: int = 1024


class PointNet(HeadNet):
    """(B, N, 3) normalised points → (coefficients (B, G·h), presence logits (B, G));
    any N (max pooling). The shared MLP runs as linear layers on all B·N points at once
    (faster on a CPU than 1×1 convolutions)."""

    config: PointNetConfig

    def __init__(self, config: PointNetConfig):
        super().__init__()
        self.config = config
        layers, cin = [], 3
        for w in config.widths:
            layers += [nn.Linear(cin, w, bias=False), nn.BatchNorm1d(w), nn.ReLU(inplace=True)]
            cin = w
        self.mlp = nn.Sequential(*layers)
        self.feature = nn.Sequential(nn.Linear(cin, config.hidden), nn.ReLU(inplace=True))
        self.heads = EmbeddingHeads(config.hidden, config.n_groups, config.h, config.hidden)

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        b, n, _ = x.shape
        f = self.mlp(x.reshape(b * n, 3)).reshape(b, n, -1).amax(dim=1)
        return self.heads(self.feature(f))


class PointSet:
    """A pool of POOL surface points (cm) per dataset record and its γ target, over
    `sources` (one (GarmentDataset, records) per dataset folder); the pools are cached in
    `cache` (an .npz keyed by garment id, prefixed by its folder's digest when there are
    several folders: ids repeat across folders) so a resumed run starts quickly."""

    def __init__(self, sources: list, encoder, n_points: int = 1024,
                 cache: Path | None = None, progress: bool = False):
        from tqdm import tqdm

        from ..data.dataset import folder_id

        stored: dict[str, Any] = {}  # (Any: np.savez types its **arrays as its options)
        if cache is not None and cache.is_file():
            try:
                with open_npz(cache) as z:
                    stored = {k: z[k] for k in z.files}
            except (OSError, ValueError, EOFError, zipfile.BadZipFile):
                stored = {}
        pairs = [(ds, r) for ds, recs in sources for r in recs]
        tags = {id(ds): ("" if len(sources) == 1 else hashlib.sha1(
            folder_id(ds.root).encode()).hexdigest()[:8] + "_") for ds, _ in sources}
        pools, new = [], False
        for ds, r in tqdm(pairs, desc="sampling points", unit="garment",
                          disable=not progress, leave=False):
            key = tags[id(ds)] + r.id
            p = stored.get(key)
            if p is None or p.shape != (POOL, 3):
                g = ds.load(r)
                p = sample_points(g.box.to_trimesh(g.positions), POOL, seed=r.index)
                stored[key] = p
                new = True
            pools.append(p)
        if cache is not None and new:
            cache.parent.mkdir(parents=True, exist_ok=True)
            with atomic_open(cache) as f:
                np.savez(f, **stored)
        self.records = [r for _, r in pairs]
        self.n_points = int(n_points)
        self.missing: list[str] = []
        self.points = torch.from_numpy(np.stack(pools)) if pools else torch.zeros(0, POOL, 3)
        self.gamma = gamma_targets(pairs, encoder)

    def __len__(self) -> int:
        return len(self.records)

    def train_batches(self, batch: int, gen: torch.Generator, max_steps: int | None = None
                      ) -> Iterator[tuple[torch.Tensor, torch.Tensor]]:
        """Shuffled batches of `n_points` random pool points per garment, jittered 0.3 cm,
        shifted ±1.5 cm as a whole."""
        n = self.n_points
        order = torch.randperm(len(self), generator=gen).tolist()
        for step, idx in enumerate(batched(len(self), batch, order)):
            if max_steps is not None and step >= max_steps:
                break
            pick = torch.argsort(torch.rand(len(idx), POOL, generator=gen), dim=1)[:, :n]
            p = torch.gather(self.points[idx], 1, pick[..., None].expand(-1, -1, 3))
            p = p + 0.3 * torch.randn(p.shape, generator=gen)
            p = p + 3.0 * (torch.rand(len(idx), 1, 3, generator=gen) - 0.5)
            yield to_input(p), self.gamma[idx]

    def test_batches(self, batch: int) -> Iterator[tuple[torch.Tensor, torch.Tensor]]:
        """The first `n_points` pool points of each garment (a fixed sample), in order."""
        for idx in batched(len(self), batch):
            yield to_input(self.points[idx, :self.n_points]), self.gamma[idx]


@dataclass
class PointNetTrainConfig(NetTrainConfig):
    """One `nsm train-pointnet` run."""

    epochs: int = 40
    points: int = 1024


POINTNET = NetKind(POINTNET_FORMAT, PointNet, PointNetConfig,
                   ("points", "seed", "types", "limit"), "points")


def train_pointnet(cfg: PointNetTrainConfig, progress: bool = True, log=None) -> dict:
    """Train (or resume) the PointNet on (draped mesh, γ) pairs (see `heads.train_net`);
    the point pools are cached in RUN/points_<split>.npz."""
    return train_net(cfg, POINTNET, lambda sources, encoder, split: PointSet(
        sources, encoder, cfg.points, Path(cfg.out) / f"points_{split}.npz", progress),
        progress, log)


def load_pointnet(path: str | os.PathLike, encoder_sha1: str | None = None) -> PointNet:
    """The PointNet of a `pointnet.pt` / a run's `model.pt`; ModelFileError when unusable."""
    net = POINTNET.load(path, encoder_sha1)
    assert isinstance(net, PointNet)  # POINTNET builds PointNets
    return net


def predict_points(model: PointNet, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(coefficients (G·h,), presence probabilities (G,)) of (N, 3) cm body-frame points."""
    return predict(model, to_input(points))
