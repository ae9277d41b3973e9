"""Training speed of D: ms per step (forward, the four NSM losses, backward, Adam).

    .venv/bin/python benchmarks/train_speed.py [--res 64 128] [--precision fp32 bf16]
        [--device cpu|cuda] [--threads 1] [--batch 8] [--steps 12] [--garments 10000] [--json]

Prints figures only (tests never assert timings). Each step is the one `nsm train` takes
(`train.batch_terms`, `loop.run_pass`: autocast as `--precision` says, gradient clipping,
Adam) on a synthetic batch shaped like dataset v1's: `--batch` garments of 4 panels each,
70 % of every map's texels inside its mask, 10 stitches per garment of 16 samples. The
figures are the median over `--steps` steps after two warm-up steps; `cpu ms` is this
process's CPU time per step (all threads: with 1 thread, the wall time on an idle machine),
and `epoch min` what one epoch over `--garments` training garments would take at the
median. The same script times a GPU (`--device cuda`, synchronised around each step).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time

import numpy as np
import torch

from nsm_core.model.data import collate_garments
from nsm_core.model.decoder import Decoder, DecoderConfig
from nsm_core.model.loop import run_pass
from nsm_core.model.losses import LossWeights
from nsm_core.model.train import TERMS, batch_terms

PANELS, STITCHES, SAMPLES = 4, 10, 16


def synthetic_batch(res: int, garments: int, gamma_dim: int, n_slots: int,
                    seed: int = 0) -> dict[str, torch.Tensor]:
    """A collated batch of `garments` made-up garments (positions cm, unit normals)."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:res, 0:res] / (res - 1) * 2.0 - 1.0
    mask = (xx / 0.95) ** 2 + (yy / 0.95) ** 2 <= 1.0  # ~70 % of the texels
    items = []
    for b in range(garments):
        slots = rng.choice(n_slots, PANELS, replace=False)
        normal = rng.normal(size=(PANELS, res, res, 3))
        pairs = rng.integers(0, PANELS, size=(STITCHES, 2))
        pairs[:, 1] = (pairs[:, 0] + 1 + pairs[:, 1] % (PANELS - 1)) % PANELS
        items.append({
            "gamma": rng.normal(size=gamma_dim).astype(np.float32),
            "slots": slots.astype(np.int64),
            "mask": np.repeat(mask[None], PANELS, 0),
            "position": (rng.normal(size=(PANELS, res, res, 3)) * 10.0).astype(np.float32),
            "normal": (normal / np.linalg.norm(normal, axis=-1, keepdims=True)
                       ).astype(np.float32),
            "texel_cm": np.full(PANELS, 60.0 / res, dtype=np.float32),
            "stitch_slots": slots[pairs],
            "stitch_uv": rng.uniform(-0.9, 0.9, size=(STITCHES, 2, SAMPLES, 2)
                                     ).astype(np.float32),
            "index": b})
    return collate_garments(items)


def time_steps(res: int, precision: str, device: str, batch: int, steps: int
               ) -> dict[str, float]:
    """Median and min wall ms, median CPU ms of one training step."""
    torch.manual_seed(0)
    dev = torch.device(device)
    model = Decoder(DecoderConfig(res=res)).to(dev)
    cfg = model.config
    data = {k: v.to(dev) for k, v in
            synthetic_batch(res, batch, cfg.gamma_dim, cfg.n_slots).items()}
    opt = torch.optim.Adam(model.parameters(), lr=1e-4)
    weights = LossWeights(1.0, 0.3, 0.3, 1.0)
    low = precision == "bf16"

    def step(b):
        return batch_terms(model, b, weights, low), batch

    def sync():
        if dev.type == "cuda":
            torch.cuda.synchronize()

    wall, cpu = [], []
    for i in range(steps + 2):
        sync()
        t0, c0 = time.perf_counter(), time.process_time()
        run_pass(model, [data], step, TERMS, opt, grad_clip=10.0)
        sync()
        if i >= 2:
            wall.append((time.perf_counter() - t0) * 1e3)
            cpu.append((time.process_time() - c0) * 1e3)
    return {"median_ms": statistics.median(wall), "min_ms": min(wall),
            "cpu_ms": statistics.median(cpu)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--res", type=int, nargs="+", default=[64, 128])
    ap.add_argument("--precision", nargs="+", choices=("fp32", "bf16"),
                    default=["fp32", "bf16"])
    ap.add_argument("--device", default="cpu", choices=("cpu", "cuda"))
    ap.add_argument("--threads", type=int, default=1, help="torch CPU threads")
    ap.add_argument("--batch", type=int, default=8, help="garments per step")
    ap.add_argument("--steps", type=int, default=12)
    ap.add_argument("--garments", type=int, default=10_000,
                    help="training garments an epoch estimate is for")
    ap.add_argument("--json", action="store_true", help="one JSON object instead of a table")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    where = (torch.cuda.get_device_name(0) if args.device == "cuda"
             else f"{os.cpu_count()} CPUs, {args.threads} thread(s)")
    rows = []
    for res in args.res:
        for prec in args.precision:
            r = time_steps(res, prec, args.device, args.batch, args.steps)
            r.update(res=res, precision=prec, epoch_min=r["median_ms"] / 1e3
                     * args.garments / args.batch / 60.0)
            rows.append(r)
    if args.json:
        print(json.dumps({"device": where, "torch": torch.__version__, "batch": args.batch,
                          "garments": args.garments, "load_average": os.getloadavg()[0],
                          "rows": rows}, indent=1))
        return
    print(f"D training step: {args.batch} garments × {PANELS} panels, {where}, torch "
          f"{torch.__version__}; load average {os.getloadavg()[0]:.2f}")
    print(f"{'res':>5} {'precision':>9} {'median ms':>10} {'min ms':>8} {'cpu ms':>8} "
          f"{'epoch min':>10}  (epoch of {args.garments:,} garments)")
    for r in rows:
        print(f"{r['res']:>5} {r['precision']:>9} {r['median_ms']:>10.1f} {r['min_ms']:>8.1f} "
              f"{r['cpu_ms']:>8.1f} {r['epoch_min']:>10.1f}")


if __name__ == "__main__":
    main()
