"""What networks E/H (image) and the PointNet (3D garment) share: the two output heads
(per-group PCA coefficients and group presence), their losses, the choice of a group
combination the templates support, the model files, and the training loop (checkpoint
every epoch, resume after a kill, fixed seeds, CSV log).

Both predict the shipped NSM embedding γ (`GarmentModel.from_assets().encoder`): the
first n_groups·h entries are the coefficients (E's output), the last n_groups the
presence flags (H's output). A model file records the SHA-1 of the encoder file whose γ
it learnt, so a model trained against another encoder (the decoder and PCA were
retrained) is refused rather than silently predicting the wrong garments.
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
import os
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
import torch
from torch import nn

from ..errors import ModelFileError
from ..fileio import atomic_write_text
from .checkpoint import VERSION, load_weights, read_model_file, save_atomic
from .loop import Epochs, cosine_lr, epoch_generator, run_epochs, run_pass

logger = logging.getLogger(__name__)
N = TypeVar("N", bound=nn.Module)


@dataclass
class NetConfig:
    """What E/H and the PointNet share in their architecture: a backbone of `widths`, a
    `hidden`-wide feature, heads for `n_groups` groups of `h` coefficients."""

    widths: tuple[int, ...] = ()
    hidden: int = 256
    n_groups: int = 10
    h: int = 12

    def to_dict(self) -> dict:
        """JSON-friendly dict (stored in the model file)."""
        d = asdict(self)
        d["widths"] = list(self.widths)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> NetConfig:
        """The config a model file stores."""
        d = dict(d)
        d["widths"] = tuple(d["widths"])
        return cls(**d)


class HeadNet(nn.Module):
    """What E/H and the PointNet are to the training loop and the model files: a module
    with its `config`, from an input batch to (coefficients (B, G·h), presence logits (B, G))."""

    config: NetConfig


@dataclass
class NetTrainConfig:
    """One training run of E/H or the PointNet; `epochs` is the total, resumed included."""

    # A dataset folder, a comma-separated list of them, or a list (`data_folders`): the
    # union of their train splits trains, of their test splits tests.
    data: str | list[str]
    out: str
    epochs: int = 30
    batch: int = 32
    lr: float = 1e-3
    seed: int = 0
    threads: int | None = None
    resume: bool = True
    max_steps: int | None = None  # per epoch, for smoke runs
    limit: int | None = None  # at most N garments per type
    types: str = "base"
    model: str | None = None  # the NSM model folder whose encoder gives γ (default assets)

    def to_dict(self) -> dict:
        """JSON-friendly dict (stored in the checkpoint)."""
        return asdict(self)


class EmbeddingHeads(nn.Module):
    """feature (B, F) → (coefficients (B, G·h) whitened PCA units, presence logits (B, G))."""

    def __init__(self, features: int, n_groups: int, h: int, hidden: int = 256):
        super().__init__()
        self.n_groups, self.h = int(n_groups), int(h)
        self.coef = nn.Sequential(nn.Linear(features, hidden), nn.ReLU(inplace=True),
                                  nn.Linear(hidden, n_groups * h))
        self.presence = nn.Sequential(nn.Linear(features, hidden // 2), nn.ReLU(inplace=True),
                                      nn.Linear(hidden // 2, n_groups))

    def forward(self, f: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return self.coef(f), self.presence(f)


def embedding_losses(coef: torch.Tensor, logits: torch.Tensor, gamma: torch.Tensor,
                     h: int, w_presence: float = 1.0) -> dict[str, torch.Tensor]:
    """{"total", "l1", "bce"}: L1 (mean per coefficient) over the groups present in the
    true γ (B, G·h + G), and BCE of the presence logits against its flags."""
    g = logits.shape[1]
    target, flags = gamma[:, :g * h], gamma[:, g * h:]
    mask = flags.repeat_interleave(h, dim=1)
    l1 = ((coef - target).abs() * mask).sum() / mask.sum().clamp_min(1.0)
    bce = nn.functional.binary_cross_entropy_with_logits(logits, flags)
    return {"total": l1 + w_presence * bce, "l1": l1, "bce": bce}


def supported_combinations(registry, types: Iterable[str] | None = None
                           ) -> list[tuple[str, tuple[str, ...]]]:
    """(template type, its groups) for every type the templates can build."""
    from ..templates import TEMPLATE_TYPES

    return [(t, tuple(registry.type_groups(t))) for t in (types or TEMPLATE_TYPES)]


def choose_groups(prob: np.ndarray, registry) -> tuple[str, list[str]]:
    """The supported group combination most likely under independent presence
    probabilities `prob` (G,) (registry group order): the thresholded set when the
    templates support it, else the nearest by H's probabilities. Returns (type, groups)."""
    p = np.clip(np.asarray(prob, dtype=np.float64), 1e-6, 1 - 1e-6)
    names = registry.group_names
    best, best_ll = None, -math.inf
    for t, groups in supported_combinations(registry):
        on = np.array([g in groups for g in names])
        ll = float(np.log(p[on]).sum() + np.log(1 - p[~on]).sum())
        if ll > best_ll:
            best, best_ll = (t, [g for g in names if g in groups]), ll
    if best is None:
        raise ValueError("the registry lists no supported group combination")
    return best


def assemble_gamma(coef: np.ndarray, prob: np.ndarray, encoder) -> tuple[np.ndarray, str]:
    """(γ (dim,) float32, template type) from predicted coefficients (G·h,) and presence
    probabilities (G,): coefficients of absent groups zeroed, flags of the chosen
    supported combination set to 1."""
    t, groups = choose_groups(prob, encoder.registry)
    gamma = np.zeros(encoder.dim, dtype=np.float32)
    pres = encoder.presence_slice()
    for g in groups:
        sl = encoder.group_slice(g)
        gamma[sl] = np.asarray(coef, dtype=np.float32)[sl]
        gamma[pres.start + encoder.groups.index(g)] = 1.0
    return gamma, t


def file_sha1(path: str | os.PathLike) -> str:
    """SHA-1 hex digest of a file's bytes."""
    return hashlib.sha1(Path(path).read_bytes()).hexdigest()


# ---- model files ---------------------------------------------------------------------

def save_net(path: str | os.PathLike, fmt: str, model: nn.Module, config: dict, epoch: int,
             encoder_sha1: str, extra: dict | None = None) -> None:
    """Inference file {"format", "version", "config", "state_dict", "epoch",
    "encoder_sha1", ...extra}, atomically; loads with torch.load(weights_only=True)."""
    save_atomic({"format": fmt, "version": VERSION, "config": dict(config),
                 "state_dict": model.state_dict(), "epoch": int(epoch),
                 "encoder_sha1": str(encoder_sha1), **(extra or {})}, path)


def load_net(path: str | os.PathLike, fmt: str, build: Callable[[dict], N],
             encoder_sha1: str | None = None) -> tuple[N, dict]:
    """(model in eval mode, the file's dict) of a file written by `save_net`. A missing,
    truncated, unsafe or mismatched file raises ModelFileError; so does one trained on
    another encoder than `encoder_sha1` (when given)."""
    path = Path(path)
    obj = read_model_file(path, fmt)
    cfg = obj.get("config")
    if not isinstance(cfg, dict):
        raise ModelFileError(path, "no config in the file")
    try:
        model = build(cfg)
    except (TypeError, ValueError, KeyError) as exc:
        raise ModelFileError(path, f"bad config ({exc})") from None
    load_weights(path, model, obj.get("state_dict"))
    if encoder_sha1 is not None and obj.get("encoder_sha1") != encoder_sha1:
        raise ModelFileError(path, "trained against another PCA encoder than the decoder's "
                                   "(the NSM model was retrained): retrain it with "
                                   "`nsm train-image` / `nsm train-pointnet`")
    return model.eval(), obj


# ---- training ------------------------------------------------------------------------

LOG_TERMS = ("total", "l1", "bce", "presence_acc")


def presence_accuracy(logits: torch.Tensor, gamma: torch.Tensor) -> float:
    """Share of garments whose whole thresholded presence vector is right."""
    from ..encoding.pca import PRESENCE_THRESHOLD

    g = logits.shape[1]
    flags = gamma[:, -g:] > PRESENCE_THRESHOLD
    return float(((torch.sigmoid(logits) > PRESENCE_THRESHOLD) == flags).all(dim=1)
                 .float().mean())


LR_FLOOR = 0.05  # E/H and the PointNet anneal to lr/20 (D's cosine goes to 0)


def _run(model: nn.Module, batches: Iterator, opt, h: int, bar=None, grad_clip: float = 10.0
         ) -> dict[str, float]:
    def step(batch: tuple[torch.Tensor, torch.Tensor]) -> tuple[dict, int]:
        x, gamma = batch
        coef, logits = model(x)
        terms: dict[str, Any] = dict(embedding_losses(coef, logits, gamma, h))
        terms["presence_acc"] = presence_accuracy(logits.detach(), gamma)
        return terms, len(gamma)

    return run_pass(model, batches, step, LOG_TERMS, opt, grad_clip, bar,
                    postfix=("l1", "bce"))


def fit(model: nn.Module, *, run: Path, fmt: str, net_config: dict, train_config: dict,
        fixed: Iterable[str], encoder_sha1: str, h: int,
        train_batches: Callable[[int, torch.Generator], Iterator],
        test_batches: Callable[[], Iterator], n_train: int, epochs: int, lr: float,
        seed: int, resume: bool = True, progress: bool = True,
        log: Callable[[str], None] | None = None, data: list[dict] | None = None
        ) -> list[dict]:
    """Train `model` (Adam, cosine schedule) for `epochs` in total, resuming from
    RUN/checkpoint.pt when there is one made with the same `fixed` settings and (when
    `data` is given: one {"folder": folder_id, "train", "test"} per dataset folder) on
    the same folders. After every epoch: RUN/checkpoint.pt, RUN/model.pt (format `fmt`)
    and RUN/log.csv. Returns the history (one dict per epoch)."""
    from ..data.dataset import folders_changed, write_folders

    run.mkdir(parents=True, exist_ok=True)
    ck_path = run / "checkpoint.pt"
    ck_fmt = fmt + "-checkpoint"
    opt = torch.optim.Adam(model.parameters(), lr=lr, weight_decay=0.0)
    history: list[dict] = []
    start = 0
    if resume and ck_path.is_file():
        ck = read_model_file(ck_path, ck_fmt)
        old = ck.get("train_config") or {}
        diff = [f"{k}={old.get(k)!r} (now {train_config.get(k)!r})" for k in fixed
                if old.get(k) != train_config.get(k)]
        if ck.get("encoder_sha1") != encoder_sha1:
            diff.append("the PCA encoder")
        if data is not None and (changed := folders_changed(
                ck.get("data"), old.get("data"), [d["folder"] for d in data])) is not None:
            diff.append(changed)
        if diff:
            raise ModelFileError(ck_path, "the checkpoint was made with other settings: "
                                 + ", ".join(diff) + "; use another --out or --no-resume")
        try:
            model.load_state_dict(ck["model"])
            opt.load_state_dict(ck["optimizer"])
        except (KeyError, ValueError, RuntimeError) as exc:
            raise ModelFileError(ck_path, f"checkpoint does not fit the model ({exc})"
                                 ) from None
        history = list(ck.get("history", []))
        start = int(ck["epoch"]) + 1
        (log or logger.info)(f"resuming {run} after epoch {start}")
    if data is not None:
        write_folders(run, data)
    def save(epoch: int, history: list[dict]) -> None:
        save_atomic({"format": ck_fmt, "version": VERSION, "epoch": epoch,
                     "model": model.state_dict(), "optimizer": opt.state_dict(),
                     "train_config": dict(train_config), "encoder_sha1": encoder_sha1,
                     "history": history, **({"data": data} if data is not None else {})},
                    ck_path)
        save_net(run / "model.pt", fmt, model, net_config, epoch, encoder_sha1)

    spec = Epochs(
        lr_at=lambda e: cosine_lr(lr, e, epochs, LR_FLOOR),
        train_pass=lambda e, bar: _run(model, train_batches(e, epoch_generator(seed, e)), opt,
                                       h, bar),
        test_pass=lambda e: _run(model, test_batches(), None, h),
        save=save,
        describe=lambda r: (f"train L1 {r['train_l1']:.4f} BCE {r['train_bce']:.4f} | "
                            f"test L1 {r['test_l1']:.4f} BCE {r['test_bce']:.4f} "
                            f"presence {r['test_presence_acc']:.3f}"),
        n_train=n_train, terms=LOG_TERMS)
    return run_epochs(opt, spec, run, start, epochs, history, progress, log)


def gamma_targets(pairs: list, encoder) -> torch.Tensor:
    """(N, dim) float32 γ under `encoder` of each (GarmentDataset, record) pair's pattern."""
    if not pairs:
        return torch.zeros(0, encoder.dim)
    return torch.from_numpy(np.stack([encoder.encode(ds.load(r, with_box=False).pattern)
                                      for ds, r in pairs]).astype(np.float32))


def batched(n: int, batch: int, order: list[int] | None = None) -> Iterator[list[int]]:
    """Index lists of `batch` (the last may be shorter) over range(n) or `order`."""
    order = list(range(n)) if order is None else order
    for s in range(0, len(order), batch):
        yield order[s:s + batch]


def nsm_encoder(model_dir: str | os.PathLike | None = None):
    """(PCAEncoder, SHA-1 of its file) of an NSM model folder (default assets/model)."""
    from ..assets import MODEL_DIR
    from ..encoding import PCAEncoder

    path = Path(model_dir or MODEL_DIR) / "encoder.npz"
    return PCAEncoder.load(path), file_sha1(path)


@dataclass(frozen=True)
class NetKind:
    """One kind of network into γ (E/H, the PointNet): its file format, module and config
    classes, the training settings a resumed run must keep, and the training-config field
    that sizes its input (copied into the network config)."""

    fmt: str
    module: type[HeadNet]
    config: type[NetConfig]
    fixed: tuple[str, ...]
    size: str

    def build(self, encoder, cfg: NetTrainConfig) -> HeadNet:
        """A fresh network for `encoder`'s γ layout."""
        return self.module(self.config(**{self.size: getattr(cfg, self.size)},
                                       n_groups=len(encoder.groups), h=encoder.h))

    def load(self, path: str | os.PathLike, encoder_sha1: str | None = None) -> HeadNet:
        """The network of a model file; ModelFileError when unusable (see `load_net`)."""
        model, _ = load_net(path, self.fmt,
                            lambda c: self.module(self.config.from_dict(c)), encoder_sha1)
        return model


@torch.inference_mode()
def predict(model: nn.Module, x: torch.Tensor) -> tuple[np.ndarray, np.ndarray]:
    """(coefficients (G·h,), presence probabilities (G,)) of one input batch of size 1."""
    coef, logits = model.eval()(x)
    return coef[0].numpy(), torch.sigmoid(logits[0]).numpy()


def train_net(cfg: NetTrainConfig, kind: NetKind, make_set: Callable, progress: bool = True,
              log: Callable[[str], None] | None = None) -> dict:
    """The common run of `nsm train-image` / `nsm train-pointnet`: γ targets from the NSM
    encoder, `make_set(sources, encoder, split)` for the train and test splits of
    `cfg.types` (`sources`: one (GarmentDataset, records) per folder of `cfg.data`; it
    returns an object with train_batches(batch, gen, max_steps), test_batches(batch),
    `missing` and len), a fresh `kind` network, then `fit`. Returns
    {"run", "epochs", "history", "n_train", "n_test", "missing", "folders"}."""
    from ..data.dataset import folder_counts, open_datasets, select_records
    from ..templates import resolve_types

    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    say = log or logger.info
    datasets = open_datasets(cfg.data)
    encoder, sha = nsm_encoder(cfg.model)
    types = resolve_types(cfg.types)
    t0 = time.perf_counter()
    sources = {split: [(ds, select_records(ds, split, types, cfg.limit)) for ds in datasets]
               for split in ("train", "test")}
    counts = folder_counts(datasets, [r for _, r in sources["train"]],
                           [r for _, r in sources["test"]], say)
    sets = {split: make_set(sources[split], encoder, split) for split in ("train", "test")}
    train_set, test_set = sets["train"], sets["test"]
    missing = list(train_set.missing) + list(test_set.missing)
    if not len(train_set):
        raise ValueError(f"{cfg.data}: no training garments of types {cfg.types}"
                         + (f" ({len(missing)} left out for want of inputs)" if missing
                            else ""))
    say(f"{len(train_set)} train / {len(test_set)} test garments read in "
        f"{time.perf_counter() - t0:.0f} s" + (f"; {len(missing)} left out for want of "
                                               f"inputs" if missing else ""))
    torch.manual_seed(cfg.seed)
    model = kind.build(encoder, cfg)
    steps = len(train_set) if cfg.max_steps is None else min(len(train_set),
                                                              cfg.max_steps * cfg.batch)
    history = fit(model, run=Path(cfg.out), fmt=kind.fmt, net_config=model.config.to_dict(),
                  train_config=cfg.to_dict(), fixed=kind.fixed, encoder_sha1=sha, h=encoder.h,
                  train_batches=lambda e, g: train_set.train_batches(cfg.batch, g,
                                                                    cfg.max_steps),
                  test_batches=lambda: test_set.test_batches(64), n_train=steps,
                  epochs=cfg.epochs, lr=cfg.lr, seed=cfg.seed, resume=cfg.resume,
                  progress=progress, log=log, data=counts)
    atomic_write_text(Path(cfg.out) / "train_config.json",
                      json.dumps(cfg.to_dict(), indent=1) + "\n")
    return {"run": cfg.out, "epochs": len(history), "history": history,
            "n_train": len(train_set), "n_test": len(test_set), "missing": missing,
            "folders": counts}
