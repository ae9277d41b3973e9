"""Training D: data → encoder fit → epochs with checkpoints, CSV log and loss curves.

A run folder RUN holds everything a later session needs:
`encoder.npz` (PCA fitted on the train split at the start), `uv_frames.json` (the
frames the maps live in), `checkpoint.pt` (written atomically after every epoch; a
killed run resumes from it), `model.pt` (the latest weights for inference),
`log.csv` (per epoch, every loss term on train and test), `loss_curve.png` and
`data.json` (the dataset folders and their garment counts).

Several dataset folders (`--data A --data B`, or `A,B`) train on the union of their
train splits and test on the union of their test splits; each folder keeps its own
split and its own map cache. The checkpoint records the folders, and a resume on others
is refused like one with other settings.

Determinism: the seed fixes the initial weights, and epoch e shuffles with its own
generator seeded (seed, e), so a resumed run sees the same batches as an unbroken one.

Under `torchrun` every rank runs `train` (see `distributed.py`): rank 0 resolves the
frames, fits the encoder and the normalisation and writes every file; all ranks bake
their part of the map cache and train on their share of each global batch.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import math
import os
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import MISSING, asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ..encoding import PCAEncoder
from ..errors import ModelFileError
from ..fileio import atomic_write_text
from ..panels import load_registry
from ..uv.frames import SlotFrame, load_frames, save_frames
from .checkpoint import (
    CHECKPOINT_FORMAT,
    VERSION,
    build_decoder,
    check_slots,
    decoder_config_from,
    load_decoder,
    read_model_file,
    save_atomic,
    save_decoder,
)
from .data import MapDataset, collate_garments, frames_from_patterns
from .decoder import Decoder, DecoderConfig
from .distributed import Dist, session
from .loop import STOP_FILE, Epochs, cosine_lr, epoch_generator, run_epochs, run_pass
from .losses import LossWeights, loss_counts, nsm_losses

logger = logging.getLogger(__name__)

TERMS = ("total", "rec", "inn", "int", "nor")
# Settings that must not change when a run resumes (they change what is learnt).
_FIXED = ("res", "seed", "m", "h", "whiten", "stitch_samples", "hidden", "slot_dim", "base",
          "channels", "profile_input", "w_int_late", "w_int_from")


@dataclass
class TrainConfig:
    """One training run. Lengths in cm; `epochs` is the total, counting resumed ones."""

    # A dataset folder, a comma-separated list of them, or a list (`data_folders`).
    data: str | list[str]
    out: str
    res: int = 64
    epochs: int = 40
    batch: int = 8
    lr: float = 1e-3
    seed: int = 0
    weights: LossWeights = field(default_factory=LossWeights)
    m: int = 16
    h: int = 12
    whiten: bool = True
    stitch_samples: int = 16
    hidden: int = 256
    slot_dim: int = 32
    base: int = 8
    channels: tuple[int, ...] = (96, 48, 24, 16)
    frames: str | None = None
    threads: int | None = None
    resume: bool = True
    max_steps: int | None = None  # per epoch, for smoke runs
    grad_clip: float = 10.0
    # Garment types to learn from; the default keeps the unseen combinations unseen, as
    # the paper's evaluation needs (None: every type in the dataset).
    types: str | tuple[str, ...] | None = "base"
    # A fitted PCA (encoder.npz) to use instead of fitting one: keeps γ the same as for
    # models trained on it (image E/H, PointNet) and for γ the user has saved.
    encoder: str | None = None
    # Weights (model.pt) to start from instead of a fresh network: fine-tuning a shipped
    # model on a grown dataset. Only read when the run starts (not on resume).
    init: str | None = None
    lr_schedule: str = "constant"  # or "cosine": lr·½(1 + cos(π·epoch/epochs))
    # cpu, cuda or auto (CUDA when there is one); not fixed on resume: a run may move.
    device: str = "cpu"
    # Tell D each garment's drape profile (its folder's `build.json`), so folders draped
    # with other physics (v1, v2) do not teach it their average (`decoder.py`).
    profile_input: bool = False
    # A step schedule for L_int: from epoch `w_int_from` (0-based) on, its weight is
    # `w_int_late` instead of weights.int (None: the same weight throughout). Pulling seams
    # shut fights L_rec while it still has centimetres to fix (the L_int study).
    w_int_late: float | None = None
    w_int_from: int | None = None
    # "bf16": D's convolution stack runs under bfloat16 autocast while training (the
    # weights, the optimiser, the losses and D's output layers stay float32); "fp32" off.
    # Not fixed on resume: it changes the speed, not what is learnt.
    precision: str = "fp32"
    # GB of decompressed training (and, as much again, test) items each process keeps in
    # memory (a 64² garment ~0.4 MB, 128² ~1.7 MB); 0 reads every item from disk each epoch.
    ram_gb: float = 2.0

    def __post_init__(self) -> None:
        if (self.w_int_late is None) != (self.w_int_from is None):
            raise ValueError("w_int_late and w_int_from (--w-int-late, --w-int-from) go "
                             "together")
        if not self.ram_gb >= 0:
            raise ValueError(f"ram_gb must be >= 0, not {self.ram_gb!r}")
        if self.precision not in ("fp32", "bf16"):
            raise ValueError(f"precision must be fp32 or bf16, not {self.precision!r}")

    def to_dict(self) -> dict:
        """JSON-friendly dict (stored in the checkpoint)."""
        d = asdict(self)
        d["channels"] = list(self.channels)
        return d


class FolderMaps(MapDataset):
    """The MapDatasets of several dataset folders as one, in folder order. Each folder
    keeps its own cache files (garment ids may repeat across folders); everything
    MapDataset derives from its items (γ, the normalisation, the batches, a rank's part)
    spans them all."""

    def __init__(self, parts: list[MapDataset]):
        first = parts[0]
        super().__init__(first.dataset, [r for p in parts for r in p.records], first.res,
                         first.frames, first.k, first.reg)
        self.parts = list(parts)
        self._at = [(p, j) for p in self.parts for j in range(len(p))]

    def origin(self, i: int) -> tuple[Any, Any]:
        """(GarmentDataset, GarmentRecord) of item i."""
        part, j = self._at[i]
        return part.dataset, part.records[j]

    def path(self, i: int) -> Path:
        """Cache file of item i (in its own folder's cache)."""
        part, j = self._at[i]
        return part.path(j)

    def _arrays(self, i: int, keys: Iterable[str] | None = None) -> dict[str, np.ndarray]:
        part, j = self._at[i]
        return part._arrays(j, keys)

    def profile_of(self, i: int) -> str:
        """The drape profile of item i's own folder."""
        part, _ = self._at[i]
        return part.dataset.profile


def run_profiles(datasets) -> tuple[str, ...]:
    """The drape profiles a profile-input D learns: those of the run's folders, in
    `drape.profiles.PROFILES` order (a profile of no folder gets no untrained row)."""
    from ..drape.profiles import PROFILES

    have = {ds.profile for ds in datasets}
    unknown = sorted(have - set(PROFILES))
    if unknown:
        raise ValueError(f"unknown drape profile(s) {unknown} in the dataset folders' "
                         f"build.json (known: {', '.join(PROFILES)})")
    return tuple(p for p in PROFILES if p in have)


def _resolve_types(types: str | tuple[str, ...] | None) -> list[str] | None:
    """Types to train on; None (every type in the dataset) for 'all' or None."""
    from ..templates import resolve_types

    if types is None or types == "all":
        return None
    return resolve_types(types) if isinstance(types, str) else list(types)


def _resolve_frames(cfg: TrainConfig, run: Path, patterns, resuming: bool
                    ) -> dict[str, SlotFrame]:
    """The run's frames: RUN/uv_frames.json on resume, else --frames, the shipped ones, or
    frames fitted to the dataset's patterns when none are shipped yet."""
    mine = run / "uv_frames.json"
    if resuming and mine.is_file():
        return _read_frames(mine)
    if cfg.frames:
        frames = load_frames(cfg.frames)
    else:
        try:
            frames = load_frames()
        except ModelFileError:
            frames = frames_from_patterns(patterns())
    save_frames(frames, mine)
    return frames


def _read_frames(path: Path) -> dict[str, SlotFrame]:
    """A run's own frames file (`load_frames` reads it again once --no-resume rewrote it:
    it caches per file version)."""
    return load_frames(str(path))


def epoch_lr(cfg: TrainConfig, epoch: int) -> float:
    """Learning rate of `epoch` (0-based) under the run's schedule."""
    if cfg.lr_schedule == "constant":
        return cfg.lr
    if cfg.lr_schedule == "cosine":
        return cosine_lr(cfg.lr, epoch, cfg.epochs)
    raise ValueError(f"unknown lr schedule {cfg.lr_schedule!r} (constant or cosine)")


def epoch_weights(cfg: TrainConfig, epoch: int) -> LossWeights:
    """The loss weights of `epoch` (0-based): `cfg.weights`, with L_int's replaced by
    `w_int_late` from epoch `w_int_from` on."""
    if cfg.w_int_late is None or cfg.w_int_from is None or epoch < cfg.w_int_from:
        return cfg.weights
    return dataclasses.replace(cfg.weights, int=float(cfg.w_int_late))


def _batches(ds: MapDataset, cfg: TrainConfig, epoch: int, shuffle: bool,
             dist: Dist | None = None) -> Iterator[tuple[dict, int, bool]]:
    """(collated batch, garments in the whole batch, whether the batch holds this rank's
    garments) of `cfg.batch` garments (the epoch's order when `shuffle`), at most
    `cfg.max_steps` of them, on `dist`'s device. Distributed, a batch is this rank's
    share; an empty share (a last batch smaller than the world) is one garment that
    counts for nothing, since every rank takes every step."""
    dist = dist or Dist()
    n = len(ds)
    order = (torch.randperm(n, generator=epoch_generator(cfg.seed, epoch)).tolist()
             if shuffle else list(range(n)))
    for step, start in enumerate(range(0, n, cfg.batch)):
        if cfg.max_steps is not None and step >= cfg.max_steps:
            break
        chunk = order[start:start + cfg.batch]
        mine = dist.share(chunk)
        batch = collate_garments([ds[i] for i in (mine or chunk[:1])])
        if dist.device.type != "cpu":
            batch = {k: v.to(dist.device, non_blocking=True) for k, v in batch.items()}
        yield batch, len(chunk), bool(mine)


def batch_terms(model: torch.nn.Module, batch: dict, weights: LossWeights,
                low_precision: bool = False) -> dict[str, torch.Tensor]:
    """The NSM loss terms and `total` of D (or its DDP wrapper) on a collated batch;
    `low_precision`: D's convolutions under bfloat16 autocast (`TrainConfig.precision`)."""
    with torch.autocast(batch["gamma"].device.type, torch.bfloat16, enabled=low_precision):
        pred = model(batch["gamma"], batch["garment"], batch["slot"], batch.get("profile"))
    return nsm_losses(pred, batch, weights)


def _run_epoch(model: torch.nn.Module, ds: MapDataset, cfg: TrainConfig, epoch: int,
               opt: torch.optim.Optimizer | None, bar=None, dist: Dist | None = None
               ) -> dict[str, float]:
    """Mean loss terms over one pass (garment-weighted, over every rank); trains when
    `opt` is given. `model` is the DDP wrapper when training distributed, the plain
    decoder otherwise (evaluation needs no gradient sync)."""
    weights = epoch_weights(cfg, epoch)
    low = cfg.precision == "bf16" and opt is not None  # the test pass measures in fp32

    def step(item: tuple[dict, int, bool]) -> tuple[dict[str, torch.Tensor], int]:
        batch, n, own = item
        terms = batch_terms(model, batch, weights, low)
        if dist is not None and dist.active:
            counts = loss_counts(batch) if own else dict.fromkeys(TERMS[1:], 0.0)
            terms = dist.parts({k: terms[k] for k in TERMS[1:]}, counts)
            terms["total"] = weights.total(terms)
        return terms, n

    return run_pass(model, _batches(ds, cfg, epoch, opt is not None, dist), step, TERMS,
                    opt, cfg.grad_clip, bar, postfix=("total", "rec"), dist=dist)


def plot_history(history: list[dict], path: Path) -> None:
    """Loss curves (one panel per term, train and test, log scale) as a PNG, atomically."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure

    fig = Figure(figsize=(12, 2.8), dpi=80)
    fig.subplots_adjust(left=0.05, right=0.99, bottom=0.18, top=0.88, wspace=0.4)
    ep = [r["epoch"] + 1 for r in history]
    for i, t in enumerate(TERMS):
        ax = fig.add_subplot(1, len(TERMS), i + 1)
        for split, style in (("train", "-"), ("test", "--")):
            y = [r.get(f"{split}_{t}", math.nan) for r in history]
            if any(np.isfinite(y)):
                ax.plot(ep, y, style, marker=".", label=split)
        ax.set_title(t + (" (cm)" if t in ("rec", "inn", "int") else ""))
        ax.set_xlabel("epoch")
        vals = [v for r in history for s in ("train", "test")
                if np.isfinite(v := r.get(f"{s}_{t}", math.nan))]
        if vals and min(vals) > 0 and max(vals) / min(vals) > 20:  # log only when it helps
            ax.set_yscale("log")
        ax.grid(alpha=0.3)
    fig.axes[0].legend()  # (no tight_layout: it costs more than the rest of an epoch)
    tmp = path.with_name(f".{path.name}.tmp.png")
    fig.savefig(tmp)
    tmp.replace(path)


def _load_checkpoint(path: Path, cfg: TrainConfig, folders: list[str]) -> dict:
    """The checkpoint dict; ModelFileError when unreadable or made with other settings
    or on other dataset folders than `folders` (`folder_id`s)."""
    from ..data.dataset import folders_changed

    ck = read_model_file(path, CHECKPOINT_FORMAT)
    old = ck.get("train_config")
    if not isinstance(old, dict):
        raise ModelFileError(path, "no train_config in the checkpoint")
    new = cfg.to_dict()
    # A setting newer than the checkpoint (profile_input, say) had its default then.
    was = {f.name: f.default for f in fields(TrainConfig) if f.default is not MISSING}
    was.update(old)
    diff = [f"{k}={was.get(k)!r} (now {new[k]!r})" for k in _FIXED if was.get(k) != new[k]]
    if (changed := folders_changed(ck.get("data"), old.get("data"), folders)) is not None:
        diff.append(changed)
    if diff:
        raise ModelFileError(path, "the checkpoint was made with other settings: "
                                   + ", ".join(diff) + "; use another --out or --no-resume")
    check_slots(path, ck.get("slots"))
    return ck


def train(cfg: TrainConfig, progress: bool = True,
          log: Callable[[str], None] | None = None) -> dict:
    """Run (or resume) a training run; returns {"epochs", "history", "run", "rank"}.
    Progress lines go to `log` (default: this module's logger, INFO), from rank 0 only
    when torchrun started several processes."""
    with session(cfg.device) as dist:
        return _train(cfg, dist, progress and dist.main,
                      (log or logger.info) if dist.main else (lambda s: None))


def _train(cfg: TrainConfig, dist: Dist, progress: bool, say: Callable[[str], None]) -> dict:
    """`train` in one process of the run (`dist`: its rank, world and device)."""
    from ..data.dataset import folder_counts, open_datasets, select_records, write_folders

    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    run = Path(cfg.out)
    run.mkdir(parents=True, exist_ok=True)
    reg = load_registry()
    datasets = open_datasets(cfg.data)
    types = _resolve_types(cfg.types)
    # Each folder keeps its own split: the union of the train splits is the training set.
    splits = [(ds, select_records(ds, "train", types), select_records(ds, "test", types))
              for ds in datasets]
    counts = folder_counts(datasets, [tr for _, tr, _ in splits],
                           [te for _, _, te in splits], say)
    if not any(c["train"] for c in counts):
        raise ValueError(f"{cfg.data}: no accepted training garments")

    ck_path = run / "checkpoint.pt"
    ck = (_load_checkpoint(ck_path, cfg, [c["folder"] for c in counts])
          if cfg.resume and ck_path.is_file() else None)
    if dist.main:
        write_folders(run, counts)

    def train_patterns():
        # PCA sees the training split only: test outlines must be new to it.
        return (ds.load(r, with_box=False).pattern for ds, tr, _ in splits for r in tr)

    # Rank 0 decides what every rank reads (frames, encoder); the others wait for it.
    if dist.main:
        frames = _resolve_frames(cfg, run, train_patterns, ck is not None)
    dist.barrier()
    if not dist.main:
        frames = _read_frames(run / "uv_frames.json")
    ds_train = FolderMaps([MapDataset(ds, tr, cfg.res, frames, cfg.stitch_samples, reg)
                           for ds, tr, _ in splits])
    ds_test = FolderMaps([MapDataset(ds, te, cfg.res, frames, cfg.stitch_samples, reg)
                          for ds, _, te in splits])
    ds_train.keep_in_memory(cfg.ram_gb * 1e9)
    ds_test.keep_in_memory(cfg.ram_gb * 1e9)
    t0 = time.perf_counter()
    baked = (ds_train.build_cache(progress, dist.part(len(ds_train)))
             + ds_test.build_cache(progress, dist.part(len(ds_test))))
    baked = int(dist.all_sum([baked])[0])  # also waits until every part is baked
    if baked:
        say(f"baked {baked} garments at {cfg.res}² in {time.perf_counter() - t0:.0f} s")

    enc_path = run / "encoder.npz"
    if not dist.main:
        dist.barrier()
        encoder = PCAEncoder.load(enc_path, reg)
    elif ck is not None and enc_path.is_file():
        encoder = PCAEncoder.load(enc_path, reg)
    elif cfg.encoder:
        encoder = PCAEncoder.load(cfg.encoder, reg)
        encoder.save(enc_path)
    else:
        encoder = PCAEncoder(cfg.m, cfg.h, cfg.whiten, reg).fit(
            [ds_train.pattern(i) for i in range(len(ds_train))])
        encoder.save(enc_path)
    if dist.main:
        dist.barrier()
    ds_train.set_encoder(encoder)
    ds_test.set_encoder(encoder)

    torch.manual_seed(cfg.seed)
    np.random.seed(cfg.seed)
    profiles = run_profiles([ds for ds, _, _ in splits]) if cfg.profile_input else ()
    dcfg = DecoderConfig(gamma_dim=encoder.dim, n_slots=len(reg.slot_names), res=cfg.res,
                         slot_dim=cfg.slot_dim, hidden=cfg.hidden, base=cfg.base,
                         channels=cfg.channels, profiles=profiles,
                         default_profile="v2" if "v2" in profiles else "")
    if ck is not None:
        model = build_decoder(ck_path, decoder_config_from(ck_path, ck.get("decoder_config")),
                              ck.get("model"))
    elif cfg.init:
        model, from_res = init_decoder(cfg.init, dcfg)
        say(f"starting from the weights of {cfg.init}"
            + (f" ({from_res}² → {cfg.res}²)" if from_res != cfg.res else ""))
    else:
        model = Decoder(dcfg)
        if dist.main:  # DDP copies rank 0's buffers to the other ranks
            mean, scale = ds_train.normalisation()
            model.set_normalisation(torch.from_numpy(mean), scale)
    if model.config.profile_input:
        say(f"drape profiles: {', '.join(model.config.profiles)} "
            f"(default {model.config.default_profile})")
        ds_train.set_profiles(model.config.profiles)
        ds_test.set_profiles(model.config.profiles)
    model.to(dist.device)
    net = dist.wrap(model)
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr)
    history: list[dict] = []
    start = 0
    if ck is not None:
        try:
            opt.load_state_dict(ck["optimizer"])
        except (KeyError, ValueError, RuntimeError) as exc:
            raise ModelFileError(ck_path, f"optimizer state does not fit ({exc})") from None
        for g in opt.param_groups:
            g["lr"] = cfg.lr
        history = list(ck.get("history", []))
        start = int(ck["epoch"]) + 1
        say(f"resuming {run} after epoch {start}")

    def save(epoch: int, history: list[dict]) -> None:
        save_atomic({"format": CHECKPOINT_FORMAT, "version": VERSION, "epoch": epoch,
                     "model": model.state_dict(), "optimizer": opt.state_dict(),
                     "train_config": cfg.to_dict(), "decoder_config": model.config.to_dict(),
                     "history": history, "slots": reg.slot_names, "data": counts}, ck_path)
        save_decoder(model, run / "model.pt", reg.slot_names, epoch, encoder.digest())

    spec = Epochs(
        lr_at=lambda e: epoch_lr(cfg, e),
        train_pass=lambda e, bar: _run_epoch(net, ds_train, cfg, e, opt, bar, dist),
        test_pass=lambda e: _run_epoch(model, ds_test, cfg, e, None, dist=dist),
        save=save,
        describe=lambda r: (f"train {r['train_total']:.4f} (rec {r['train_rec']:.3f} cm) "
                            f"test {r['test_total']:.4f} (rec {r['test_rec']:.3f} cm)"),
        n_train=len(ds_train) if cfg.max_steps is None else min(len(ds_train),
                                                                cfg.max_steps * cfg.batch),
        terms=TERMS,
        after_epoch=lambda h: plot_history(h, run / "loss_curve.png"),
        stop_requested=lambda: dist.all_sum([float((run / STOP_FILE).exists())])[0] > 0)
    history = run_epochs(opt, spec, run, start, cfg.epochs, history, progress, say,
                         main=dist.main)
    if dist.main:
        atomic_write_text(run / "train_config.json",
                          json.dumps(cfg.to_dict(), indent=1) + "\n")
    dist.barrier()  # no rank leaves (and tears the group down) before rank 0 has written
    return {"epochs": len(history), "history": history, "run": str(run), "rank": dist.rank,
            "folders": counts}


def init_decoder(path: str | os.PathLike, dcfg: DecoderConfig) -> tuple[Decoder, int]:
    """(A D of `dcfg` that starts from the weights of the `model.pt` at `path`, the
    file's resolution).

    The same architecture: all of its weights. Another resolution and nothing else
    different (a 128² quality model from the 64² live one): every weight of the same name
    and shape (the trunk, the stem, the blocks up to the file's resolution, the head), its
    σ, and its mean maps μ_slot resized bilinearly, so the new D starts as the file's D
    seen through the blocks it adds (those start fresh: the seed's initial weights).
    Anything else different is refused (ModelFileError)."""
    src = load_decoder(path)
    a, b = src.config.to_dict(), dcfg.to_dict()
    if a == b:
        return src, src.config.res
    if {k for k in a if a[k] != b.get(k)} != {"res"}:
        raise ModelFileError(path, f"its decoder ({a}) is not the one this run trains ({b})")
    model = Decoder(dcfg)
    own = model.state_dict()
    kept = {k: v for k, v in src.state_dict().items()
            if k in own and k != "slot_mean" and own[k].shape == v.shape}
    model.load_state_dict(kept, strict=False)
    mean = torch.nn.functional.interpolate(src.slot_mean, size=(dcfg.res, dcfg.res),
                                           mode="bilinear", align_corners=False)
    model.set_normalisation(mean, float(src.pos_scale))
    return model, src.config.res


def load_run(run: str | os.PathLike) -> tuple[Decoder, PCAEncoder, dict[str, SlotFrame]]:
    """(D, encoder, frames) of a training run folder, for inference."""
    from .checkpoint import load_decoder

    run = Path(run)
    return (load_decoder(run / "model.pt"), PCAEncoder.load(run / "encoder.npz"),
            _read_frames(run / "uv_frames.json"))
