"""Training on several processes: `torchrun` sets the environment, this module reads it.

`nsm train` runs unchanged under `torchrun --nproc_per_node N`: each process (rank) joins
one process group (gloo on CPU, NCCL on CUDA), trains a DistributedDataParallel copy of
the network on its share of every batch, and rank 0 alone writes checkpoints, model
files and logs. Without torchrun's variables the run is one process, as before, and none
of this costs anything.

`--batch` stays the global batch (garments per optimiser step over all ranks), so the
same command learns the same thing on 1 or N processes: every rank draws the epoch's
order from the same generator, cuts it into global batches and takes every N-th garment
of each (`Dist.share`). The losses are means over a batch's texels (stitch samples…), so
each rank turns its means into its part of the whole batch's mean (`Dist.parts`: weighed
by its share of the items averaged); the parts sum to the one-process loss, and DDP's
gradient mean times the world size is that loss's gradient. A step on N processes is
then the one-process step, up to float summation order.
"""

from __future__ import annotations

import datetime
import os
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field

import torch
from torch import nn

DEVICES = ("cpu", "cuda", "auto")
# Rank 0 fits the encoder and the normalisation while the others wait at a barrier: on a
# full dataset that outlasts the default 30 min process-group timeout.
_TIMEOUT = datetime.timedelta(hours=3)


def resolve_device(name: str, local_rank: int = 0) -> torch.device:
    """The torch device of `--device` cpu|cuda|auto (auto: CUDA when there is one); a
    rank on CUDA gets GPU `local_rank`. ValueError for cuda without a CUDA device."""
    if name not in DEVICES:
        raise ValueError(f"unknown device {name!r} (cpu, cuda or auto)")
    if name == "auto":
        name = "cuda" if torch.cuda.is_available() else "cpu"
    if name == "cpu":
        return torch.device("cpu")
    if not torch.cuda.is_available():
        raise ValueError("--device cuda: this torch build sees no CUDA device "
                         f"(torch {torch.__version__}); use --device cpu or auto")
    n = torch.cuda.device_count()
    if local_rank >= n:
        raise ValueError(f"rank with LOCAL_RANK={local_rank} has no GPU ({n} visible); "
                         "start at most one process per GPU")
    return torch.device("cuda", local_rank)


@dataclass(frozen=True)
class Dist:
    """Where this process stands: rank of world ranks, its device; world 1 is a plain run."""

    rank: int = 0
    world: int = 1
    device: torch.device = field(default_factory=lambda: torch.device("cpu"))

    @property
    def main(self) -> bool:
        """True on the rank that writes files and prints (rank 0)."""
        return self.rank == 0

    @property
    def active(self) -> bool:
        """True when several processes train together."""
        return self.world > 1

    def share(self, chunk: Sequence[int]) -> list[int]:
        """This rank's garments of one global batch `chunk`: every world-th one."""
        return list(chunk[self.rank::self.world])

    def part(self, n: int) -> range:
        """This rank's items of n (every world-th), e.g. the cache files it bakes."""
        return range(self.rank, n, self.world)

    def barrier(self) -> None:
        """Wait for every rank (a no-op in a plain run)."""
        if self.active:
            if self.device.type == "cuda":
                torch.distributed.barrier(device_ids=[self.device.index])
            else:
                torch.distributed.barrier()

    def all_sum(self, values: Sequence[float]) -> list[float]:
        """Element-wise sums of `values` over the ranks (float64; itself in a plain run)."""
        if not self.active:
            return [float(v) for v in values]
        t = torch.tensor([float(v) for v in values], dtype=torch.float64, device=self.device)
        torch.distributed.all_reduce(t)
        return t.tolist()

    def parts(self, means: dict[str, torch.Tensor], counts: dict[str, float]
              ) -> dict[str, torch.Tensor]:
        """This rank's parts of the global batch's means: each mean (over counts[k] items
        on this rank) times counts[k] / (its sum over the ranks). Summed over the ranks
        they are the means over every rank's items; the means themselves in a plain run."""
        if not self.active:
            return dict(means)
        keys = list(means)
        totals = self.all_sum([counts[k] for k in keys])
        return {k: means[k] * (counts[k] / c if c else 0.0)
                for k, c in zip(keys, totals, strict=True)}

    def wrap(self, model: nn.Module) -> nn.Module:
        """`model` as DDP on this rank's device (itself in a plain run). DDP copies rank
        0's weights and buffers to every rank once; the buffers (the decoder's mean maps)
        are fixed during training, so they are not broadcast again on every forward."""
        if not self.active:
            return model
        from torch.nn.parallel import DistributedDataParallel

        ids = [self.device.index] if self.device.type == "cuda" else None
        return DistributedDataParallel(model, device_ids=ids, forward_sync_buffers=False)


def env_world() -> tuple[int, int, int]:
    """(RANK, WORLD_SIZE, LOCAL_RANK) from torchrun's environment; (0, 1, 0) without it."""
    return (int(os.environ.get("RANK", 0)), int(os.environ.get("WORLD_SIZE", 1)),
            int(os.environ.get("LOCAL_RANK", 0)))


@contextmanager
def session(device: str = "cpu") -> Iterator[Dist]:
    """This process's Dist for a training run: joins torchrun's process group (gloo on
    CPU, NCCL on CUDA) when WORLD_SIZE > 1 and leaves it at the end."""
    rank, world, local = env_world()
    dev = resolve_device(device, local if world > 1 else 0)
    if world <= 1 or torch.distributed.is_initialized():
        if world > 1:  # a caller's group: use it, leave it to the caller
            yield Dist(torch.distributed.get_rank(), torch.distributed.get_world_size(), dev)
        else:
            yield Dist(0, 1, dev)
        return
    if dev.type == "cuda":
        torch.cuda.set_device(dev)
    backend = "nccl" if dev.type == "cuda" else "gloo"
    torch.distributed.init_process_group(backend, timeout=_TIMEOUT,
                                         device_id=dev if dev.type == "cuda" else None)
    try:
        yield Dist(rank, world, dev)
    finally:
        torch.distributed.destroy_process_group()
