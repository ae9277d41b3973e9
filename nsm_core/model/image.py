"""Single-view reconstruction: networks E (image → per-group PCA coefficients) and H
(image → which basic panel groups are present), the training-image dataset and training.

Training images are rendered by `python -m tools.render training --data DIR` (rendering
needs pyvista, which nsm_core never imports) into `DIR/renders_<size>/<id>.npz`: one
`rgba` array (V, size, size, 4) uint8 per garment, V views (view 0 is the app's front
camera; the others jitter camera and lights), alpha 0 on the background. At train time
each sample is one random view composited on a random background colour, with a small
shift and a brightness change.
"""

from __future__ import annotations

import itertools
import os
import zipfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn

from ..errors import ModelFileError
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

RENDER_VERSION = 1


def render_dir(root: str | os.PathLike, size: int = 256) -> Path:
    """The folder of a dataset's training renders at `size`²."""
    return Path(root) / f"renders_{int(size)}"


def render_file(root: str | os.PathLike, garment_id: str, size: int = 256) -> Path:
    """The render file of one garment."""
    return render_dir(root, size) / f"{garment_id}.npz"


def write_render(path: Path, rgba: np.ndarray) -> None:
    """Store (V, S, S, 4) uint8 views of one garment, compressed, atomically."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_open(path) as f:
        np.savez_compressed(f, rgba=np.asarray(rgba, dtype=np.uint8),
                            version=np.int32(RENDER_VERSION))


def read_render(path: Path) -> np.ndarray:
    """(V, S, S, 4) uint8 views of one garment; ModelFileError when unreadable."""
    try:
        with open_npz(path) as z:
            if int(z["version"]) != RENDER_VERSION:
                raise ModelFileError(path, f"render version {int(z['version'])}, this code "
                                           f"reads {RENDER_VERSION}")
            rgba = z["rgba"]
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as exc:
        raise ModelFileError(path, f"unreadable render ({type(exc).__name__}: {exc})"
                             ) from None
    if rgba.ndim != 4 or rgba.shape[-1] != 4:
        raise ModelFileError(path, f"render of shape {rgba.shape}, expected (V, S, S, 4)")
    return rgba


def render_is_complete(path: Path, n_views: int) -> bool:
    """True when `path` holds at least `n_views` readable views."""
    if not path.is_file():
        return False
    try:
        return len(read_render(path)) >= n_views
    except ModelFileError:
        return False


def missing_renders_message(root: str | os.PathLike, size: int = 256) -> str:
    """What to run when the training renders are absent."""
    return (f"no training renders in {render_dir(root, size)}; make them with "
            f"`python -m tools.render training --data {root}` (pyvista, off-screen; "
            f"resumable)")


# ---- networks E and H ------------------------------------------------------------------

IMAGE_FORMAT = "nsm-image"
IMAGE_FILE = "image.pt"


@dataclass
class ImageNetConfig(NetConfig):
    """E/H architecture: `res`² RGB input, stride-2 conv blocks of `widths`, a 4×4 pooled
    feature map flattened into a `hidden`-wide feature shared by both heads."""

    widths: tuple[int, ...] = (32, 48, 64, 96, 128)
    res: int = 128


def _conv(cin: int, cout: int, stride: int) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(cin, cout, 3, stride, 1, bias=False), nn.BatchNorm2d(cout),
                         nn.ReLU(inplace=True))


class _Down(nn.Module):
    """A stride-2 3×3 convolution, then a residual 3×3 convolution (BatchNorm, ReLU)."""

    def __init__(self, cin: int, cout: int):
        super().__init__()
        self.down = _conv(cin, cout, 2)
        self.res = _conv(cout, cout, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = self.down(x)
        return y + self.res(y)


class ImageNet(HeadNet):
    """Networks E and H on one compact conv encoder (the paper uses a U-Net's encoder):
    image (B, 3, res, res) normalised → (coefficients (B, G·h), presence logits (B, G)).
    BatchNorm and the residual convolutions matter: with GroupNorm and plain stacks the
    heads sat at the marginal answer for ten epochs before learning started."""

    config: ImageNetConfig

    def __init__(self, config: ImageNetConfig):
        super().__init__()
        self.config = config
        w = config.widths
        blocks = [_conv(3, w[0], 2)] + [_Down(a, b) for a, b in itertools.pairwise(w)]
        self.backbone = nn.Sequential(*blocks, nn.AdaptiveAvgPool2d(4), nn.Flatten(),
                                      nn.Linear(w[-1] * 16, config.hidden),
                                      nn.ReLU(inplace=True))
        self.heads = EmbeddingHeads(config.hidden, config.n_groups, config.h, config.hidden)

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return self.heads(self.backbone(x))


def normalise(rgb: torch.Tensor) -> torch.Tensor:
    """(B, 3, R, R) float in [0, 1] → the network's input scale."""
    return (rgb - 0.5) / 0.25


# ---- the image set and its augmentations -------------------------------------------------

def downsample(rgba: np.ndarray, res: int) -> torch.Tensor:
    """(V, S, S, 4) uint8 straight-alpha views → (V, 4, res, res) uint8, colour
    premultiplied by alpha (area averaging keeps the outline's partial coverage right)."""
    t = torch.from_numpy(np.array(rgba, dtype=np.uint8)).permute(0, 3, 1, 2).float() / 255
    t = torch.cat([t[:, :3] * t[:, 3:], t[:, 3:]], dim=1)
    if t.shape[-1] != res:
        t = nn.functional.interpolate(t, size=(res, res), mode="area")
    return (t * 255).round().to(torch.uint8)


def composite(views: torch.Tensor, background: torch.Tensor) -> torch.Tensor:
    """Premultiplied (B, 4, R, R) float [0, 1] on background colours (B, 3) → (B, 3, R, R)."""
    return views[:, :3] + background[:, :, None, None] * (1 - views[:, 3:])


def augment(views: torch.Tensor, gen: torch.Generator) -> torch.Tensor:
    """Train-time augmentation of premultiplied views (B, 4, R, R) uint8 → RGB (B, 3, R, R)
    in [0, 1]: scale ×0.99–1.01 and shift ±2 % of the frame (the camera's aim),
    brightness ×0.75–1.25 and a tint on the garment and body, a random background colour
    (half of them white, as the app's renders), a little pixel noise. Scale is kept
    small on purpose: garment size is what γ encodes, and ±7 % scale jitter (the first
    try) left E's coefficient error near that of predicting the mean."""
    b = len(views)
    x = views.float() / 255

    def u(lo, hi, *shape):
        return lo + (hi - lo) * torch.rand(*shape, generator=gen)

    s = u(0.99, 1.01, b)
    theta = torch.zeros(b, 2, 3)
    theta[:, 0, 0] = theta[:, 1, 1] = 1 / s
    theta[:, :, 2] = u(-0.02, 0.02, b, 2)
    grid = nn.functional.affine_grid(theta, list(x.shape), align_corners=False)
    x = nn.functional.grid_sample(x, grid, align_corners=False, padding_mode="zeros")
    bright = u(0.75, 1.25, b, 1, 1, 1)
    tint = u(0.92, 1.08, b, 3, 1, 1)
    rgb = (x[:, :3] * bright * tint).clamp(0, 1)
    rgb = torch.minimum(rgb, x[:, 3:])  # stay premultiplied
    bg = torch.rand(b, 3, generator=gen)
    bg[torch.rand(b, generator=gen) < 0.5] = 1.0
    out = composite(torch.cat([rgb, x[:, 3:]], 1), bg)
    out = out + 0.02 * torch.randn(out.shape, generator=gen)
    return out.clamp(0, 1)


def plain(views: torch.Tensor) -> torch.Tensor:
    """Premultiplied views (B, 4, R, R) uint8 on white, unaugmented → RGB (B, 3, R, R)."""
    return composite(views.float() / 255, torch.ones(len(views), 3))


class ImageSet:
    """The rendered views of dataset records at `res`² (premultiplied, uint8, in memory)
    and their γ targets, over `sources` (one (GarmentDataset, records) per dataset folder,
    each with its own renders). Records without a render file are left out (`missing`)."""

    def __init__(self, sources: list, encoder, res: int = 128, size: int = 256,
                 progress: bool = False):
        from tqdm import tqdm

        for ds, _ in sources:
            if not render_dir(ds.root, size).is_dir():
                raise ModelFileError(render_dir(ds.root, size),
                                     missing_renders_message(ds.root, size))
        pairs = [(ds, r) for ds, recs in sources for r in recs]
        have, views, self.missing = [], [], []
        for ds, r in tqdm(pairs, desc="reading renders", unit="garment",
                          disable=not progress, leave=False):
            path = render_file(ds.root, r.id, size)
            if not path.is_file():
                self.missing.append(r.id)
                continue
            views.append(downsample(read_render(path), res))
            have.append((ds, r))
        self.records = [r for _, r in have]
        self.views = views
        self.gamma = gamma_targets(have, encoder)

    def __len__(self) -> int:
        return len(self.records)

    def train_batches(self, batch: int, gen: torch.Generator, max_steps: int | None = None
                      ) -> Iterator[tuple[torch.Tensor, torch.Tensor]]:
        """Shuffled, augmented batches: per garment view 0 (the app's camera and colours)
        half of the time, else one of the jittered views."""
        order = torch.randperm(len(self), generator=gen).tolist()
        for step, idx in enumerate(batched(len(self), batch, order)):
            if max_steps is not None and step >= max_steps:
                break
            pick = []
            for i in idx:
                n = len(self.views[i])
                other = int(torch.randint(1, max(n, 2), (1,), generator=gen)) % n
                pick.append(0 if float(torch.rand(1, generator=gen)) < 0.5 else other)
            v = torch.stack([self.views[i][k] for i, k in zip(idx, pick, strict=True)])
            yield normalise(augment(v, gen)), self.gamma[idx]

    def test_batches(self, batch: int) -> Iterator[tuple[torch.Tensor, torch.Tensor]]:
        """View 0 (the app's front camera) on white, in order."""
        for idx in batched(len(self), batch):
            yield normalise(plain(torch.stack([self.views[i][0] for i in idx]))), \
                self.gamma[idx]


# ---- training ----------------------------------------------------------------------------

@dataclass
class ImageTrainConfig(NetTrainConfig):
    """One `nsm train-image` run."""

    res: int = 128


IMAGE = NetKind(IMAGE_FORMAT, ImageNet, ImageNetConfig, ("res", "seed", "types", "limit"),
                "res")


def train_image(cfg: ImageTrainConfig, progress: bool = True, log=None) -> dict:
    """Train (or resume) E and H on the rendered training splits of its dataset folders
    (see `heads.train_net`; ImageSet names what to run when a folder has no renders)."""
    return train_net(cfg, IMAGE, lambda sources, encoder, split: ImageSet(
        sources, encoder, cfg.res, progress=progress), progress, log)


def load_image_net(path: str | os.PathLike, encoder_sha1: str | None = None) -> ImageNet:
    """E/H from an `image.pt` / a run's `model.pt`; ModelFileError when unusable."""
    net = IMAGE.load(path, encoder_sha1)
    assert isinstance(net, ImageNet)  # IMAGE builds ImageNets
    return net


# ---- inference -----------------------------------------------------------------------------

def image_to_input(image: np.ndarray, res: int) -> torch.Tensor:
    """Any photo or render (H, W, 3|4) uint8 → the network input (1, 3, res, res): a
    transparent background goes white, the image is centre-cropped to a square and
    area-resized (the app's front view is square, so its renders pass through whole)."""
    a = np.asarray(image)
    if a.ndim == 2:
        a = np.repeat(a[..., None], 3, axis=2)
    if a.dtype != np.uint8:
        a = np.clip(a, 0, 255).astype(np.uint8)
    if a.shape[2] == 4:
        rgba = a
    else:
        rgba = np.concatenate([a[..., :3], np.full(a.shape[:2] + (1,), 255, np.uint8)], 2)
    h, w = rgba.shape[:2]
    k = min(h, w)
    rgba = rgba[(h - k) // 2:(h - k) // 2 + k, (w - k) // 2:(w - k) // 2 + k]
    return normalise(plain(downsample(rgba[None], res)))


def predict_image(model: ImageNet, image: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(coefficients (G·h,), presence probabilities (G,)) of one image."""
    return predict(model, image_to_input(image, model.config.res))
