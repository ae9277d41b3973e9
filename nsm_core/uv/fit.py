"""`python -m nsm_core.uv.fit`: fit the slot frames to the template library and store them.

The frames must hold every panel the model will ever see of a slot, so they are fitted
to a large seeded sample of every template type (the dataset is a subset of the same
distribution), plus the default designs, with a margin.
"""

from __future__ import annotations

import argparse

import numpy as np

from ..panels import slots_of
from ..pattern.geometry import panel_outline
from .frames import FRAMES_PATH, MARGIN, fit_frames, panel_points_in_frame, save_frames


def collect_outlines(per_type: int, seed: int) -> dict[str, list[np.ndarray]]:
    """Canonical outlines (K, 2) cm per slot of `per_type` samples of every template type."""
    from .. import templates

    out: dict[str, list[np.ndarray]] = {}
    for ti, t in enumerate(templates.TEMPLATE_TYPES):
        rng = np.random.default_rng([seed, ti])
        patterns = [templates.default_pattern(t)]
        patterns += [templates.sample(t, rng) for _ in range(per_type)]
        for p in patterns:
            for name, a in slots_of(p).items():
                panel = p.panels[name]
                out.setdefault(a.slot, []).append(
                    panel_points_in_frame(panel, panel_outline(panel, 12)))
    return out


def main(argv: list[str] | None = None) -> None:
    """Fit and write `assets/uv_frames.json`; print each slot's extent and 64²/128² texel size."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--per-type", type=int, default=300)
    ap.add_argument("--seed", type=int, default=12345)
    ap.add_argument("--margin", type=float, default=MARGIN)
    args = ap.parse_args(argv)
    frames = fit_frames(collect_outlines(args.per_type, args.seed), args.margin)
    save_frames(frames)
    for s, f in frames.items():
        print(f"{s:22s} extent {f.extent:6.1f} cm  s = {f.cm_per_texel(64):.2f} cm @64², "
              f"{f.cm_per_texel(128):.2f} cm @128²")
    print(f"wrote {FRAMES_PATH}")


if __name__ == "__main__":
    main()
