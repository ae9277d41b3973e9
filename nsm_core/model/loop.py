"""The one training loop: decoder D (`train.py`), networks E/H and the PointNet (`heads.py`).

What every run shares lives here: the per-epoch generator (a resumed run draws the same
batches as an unbroken one), the learning-rate schedules, a garment-weighted pass over
batches with gradient clipping and a progress bar, and the epoch loop that after every
epoch appends a history row, lets the caller write its checkpoint and model file, and
rewrites `log.csv` atomically (so a resume never duplicates rows). What differs per
network (the batches, the loss terms, what a checkpoint holds) comes in as callables.
Under torchrun (`distributed.py`) a pass sums its means over the ranks and only rank 0
saves, logs and writes the CSV.
"""

from __future__ import annotations

import csv
import io
import logging
import math
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from torch import nn

from ..fileio import atomic_write_text
from .distributed import Dist

logger = logging.getLogger(__name__)

# A batch's loss terms (scalar tensors or floats; "total" is the one minimised) and its
# number of garments, which weighs it in the epoch means.
StepResult = tuple[dict[str, Any], int]


STOP_FILE = "STOP"
"""A file of this name in a run folder stops the run once the epoch in progress is saved
(nothing learnt is lost; the same command resumes); the run removes it."""


def epoch_generator(seed: int, epoch: int) -> torch.Generator:
    """The generator of epoch `epoch` of a run seeded `seed`."""
    return torch.Generator().manual_seed(int(seed) * 1_000_003 + int(epoch))


def cosine_lr(lr: float, epoch: int, epochs: int, floor: float = 0.0) -> float:
    """Learning rate of `epoch` (0-based) on a cosine from `lr` at epoch 0 towards
    `floor`·lr at `epochs`: lr·(floor + (1 − floor)·½(1 + cos(π·epoch/epochs)))."""
    return lr * (floor + (1.0 - floor) * 0.5 * (1.0 + math.cos(math.pi * epoch
                                                               / max(epochs, 1))))


def run_pass(model: nn.Module, batches: Iterable, step: Callable[[Any], StepResult],
             terms: Sequence[str], opt: torch.optim.Optimizer | None = None,
             grad_clip: float | None = None, bar: Any = None,
             postfix: Sequence[str] = (), dist: Dist | None = None) -> dict[str, float]:
    """Garment-weighted means of `terms` over one pass of `batches`; trains (backward
    of "total", clipped to `grad_clip`, optimiser step) when `opt` is given. NaN for
    every term when there was no batch. With an active `dist` every rank takes every
    step on its share of the batch; `step` returns this rank's parts of the batch's
    terms (`Dist.parts`: they sum over the ranks to the batch's values) and n, the
    garments of the whole batch; the means are then summed over the ranks."""
    sums = dict.fromkeys(terms, 0.0)
    seen = 0
    model.train(opt is not None)
    for batch in batches:
        with torch.set_grad_enabled(opt is not None):
            out, n = step(batch)
            if opt is not None:
                opt.zero_grad(set_to_none=True)
                if dist is not None and dist.active:
                    # DDP averages the ranks' gradients: the parts' gradients must add up.
                    (out["total"] * dist.world).backward()
                else:
                    out["total"].backward()
                if grad_clip:
                    torch.nn.utils.clip_grad_norm_(model.parameters(), grad_clip)
                opt.step()
        values = {k: float(v.detach()) if torch.is_tensor(v) else float(v)
                  for k, v in out.items()}
        for k in terms:
            sums[k] += values[k] * n
        seen += n
        if bar is not None:
            bar.update(n)
            bar.set_postfix({k: f"{values[k]:.3f}" for k in postfix})
    if dist is not None and dist.active:  # (n was the whole batch's: seen is too)
        sums = dict(zip(sums, dist.all_sum(list(sums.values())), strict=True))
    return {k: (v / seen if seen else math.nan) for k, v in sums.items()}


def write_log(history: list[dict], path: Path, terms: Sequence[str]) -> None:
    """The whole history as CSV: epoch, seconds, lr, then train_/test_ of every term
    (NaN, e.g. no test set, as an empty cell); rewritten atomically."""
    cols = ["epoch", "seconds", "lr"] + [f"{s}_{t}" for s in ("train", "test") for t in terms]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols, extrasaction="ignore")
    w.writeheader()
    for row in history:
        w.writerow({k: ("" if isinstance(v, float) and math.isnan(v) else v)
                    for k, v in row.items()})
    atomic_write_text(path, buf.getvalue())


@dataclass
class Epochs:
    """How a run's epochs go: `lr_at(epoch)` the schedule; `train_pass(epoch, bar)` and
    `test_pass(epoch)` the two passes (dicts of term means, `run_pass`); `save(epoch,
    history)` writes the checkpoint and model file; `describe(row)` the one-line summary
    logged after each epoch; `n_train` garments per train pass (the bar's length)."""

    lr_at: Callable[[int], float]
    train_pass: Callable[[int, Any], dict[str, float]]
    test_pass: Callable[[int], dict[str, float]]
    save: Callable[[int, list[dict]], None]
    describe: Callable[[dict], str]
    n_train: int
    terms: Sequence[str]
    after_epoch: Callable[[list[dict]], None] | None = None
    # Whether RUN/STOP asks the run to stop now; every rank of a distributed run must get
    # the same answer (train.py sums it over the ranks). None: look for the file here.
    stop_requested: Callable[[], bool] | None = None


def run_epochs(opt: torch.optim.Optimizer, spec: Epochs, run: Path, start: int, epochs: int,
               history: list[dict] | None = None, progress: bool = True,
               log: Callable[[str], None] | None = None, main: bool = True) -> list[dict]:
    """Epochs `start`..`epochs`−1: set the lr, train, test, append a history row
    {epoch, seconds, lr, train_<term>, test_<term>} (6 decimals), then `spec.save`,
    RUN/log.csv and `spec.after_epoch`. Returns the whole history. Only the `main`
    process (rank 0 of a distributed run) saves, writes and logs. A `STOP_FILE` in `run`
    ends the run after the epoch in progress has been saved."""
    from tqdm import tqdm

    say = log or logger.info
    history = list(history or [])
    for epoch in range(start, epochs):
        lr = spec.lr_at(epoch)
        for g in opt.param_groups:
            g["lr"] = lr
        t0 = time.perf_counter()
        with tqdm(total=spec.n_train, desc=f"epoch {epoch + 1}/{epochs}", unit="garment",
                  disable=not progress, leave=False) as bar:
            tr = spec.train_pass(epoch, bar)
        with torch.no_grad():
            te = spec.test_pass(epoch)
        row: dict[str, Any] = {"epoch": epoch, "seconds": round(time.perf_counter() - t0, 2),
                               "lr": round(lr, 8)}
        row.update({f"train_{k}": round(v, 6) for k, v in tr.items()})
        row.update({f"test_{k}": round(v, 6) for k, v in te.items()})  # NaN: no test set
        history.append(row)
        if main:
            spec.save(epoch, history)
            write_log(history, run / "log.csv", spec.terms)
            if spec.after_epoch is not None:
                spec.after_epoch(history)
            say(f"epoch {epoch + 1}/{epochs}: {spec.describe(row)} {row['seconds']:.0f} s")
        stop = (spec.stop_requested or (run / STOP_FILE).exists)()
        if stop and epoch + 1 < epochs:
            if main:
                say(f"stopped on request ({STOP_FILE} in {run}) after epoch {epoch + 1} of "
                    f"{epochs}; the same command goes on from here")
            break
    if main:  # also when the run ended on its own after a late STOP: the next must not stop
        (run / STOP_FILE).unlink(missing_ok=True)
    return history
