"""Decoder D speed on this CPU: ms per garment (6 panels) at 64² and 128², 1 and 2 threads.

    .venv/bin/python benchmarks/decoder_speed.py [--panels 6] [--repeats 30]

Prints figures only (tests never assert timings). Inference mode, batch of one garment,
the median of `repeats` runs after a warm-up. `cpu ms` is this process's CPU time per
garment (all threads): with 1 thread it is what the wall time would be on an idle machine,
so it is the figure to trust when other jobs share the cores (the load average is shown).
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import torch

from nsm_core.model.decoder import Decoder, DecoderConfig


def time_decoder(res: int, threads: int, panels: int, repeats: int
                 ) -> tuple[float, float, float]:
    """(median wall, min wall, median CPU) ms of one garment's forward pass."""
    torch.set_num_threads(threads)
    torch.manual_seed(0)
    model = Decoder(DecoderConfig(res=res)).eval()
    gamma = torch.randn(1, model.config.gamma_dim)
    garment = torch.zeros(panels, dtype=torch.long)
    slot = torch.arange(panels, dtype=torch.long)
    times, cpu = [], []
    with torch.inference_mode():
        for _ in range(5):
            model(gamma, garment, slot)
        for _ in range(repeats):
            t0, c0 = time.perf_counter(), time.process_time()
            model(gamma, garment, slot)
            times.append((time.perf_counter() - t0) * 1e3)
            cpu.append((time.process_time() - c0) * 1e3)
    return statistics.median(times), min(times), statistics.median(cpu)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--panels", type=int, default=6)
    ap.add_argument("--repeats", type=int, default=30)
    args = ap.parse_args()
    n_params = sum(p.numel() for p in Decoder(DecoderConfig(res=64)).parameters())
    print(f"decoder: {n_params / 1e6:.2f} M parameters; {args.panels} panels per garment; "
          f"torch {torch.__version__}")
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs")
    print(f"{'res':>5} {'threads':>8} {'median ms':>10} {'min ms':>8} {'cpu ms':>8}")
    for res in (64, 128):
        for threads in (1, 2):
            med, best, cpu = time_decoder(res, threads, args.panels, args.repeats)
            print(f"{res:>5} {threads:>8} {med:>10.1f} {best:>8.1f} {cpu:>8.1f}")


if __name__ == "__main__":
    main()
