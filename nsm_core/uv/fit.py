"""`python -m nsm_core.uv.fit`: fit the slot frames to a design space and store them.

The frames must hold every panel the model will ever see of a slot, so they are fitted
to a large seeded sample of every template type (the dataset is a subset of the same
distribution), plus the default designs, with a margin. `--space v1` (default) samples
dataset v1's families and rewrites the shipped `assets/uv_frames.json`; `--space all` (or
own, edits, gpg) samples design space v2 (`templates.space`), for a model trained on
dataset v2 — write those with `--out RUN/uv_frames.json` so `nsm train --frames` uses them.
`--check FRAMES` reports, instead, how much of the sampled panels falls outside given frames.
`--per-panel` writes panel frames (`frames.PanelFrames`): the fitted slot windows stay in
the file as the slots' design space, but each panel is baked, decoded and read out in a
window fitted to its own outline.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from ..panels import slots_of
from ..pattern.geometry import panel_outline
from .frames import (
    FRAMES_PATH,
    MARGIN,
    PanelFrames,
    SlotFrame,
    fit_frames,
    panel_points_in_frame,
    save_frames,
)


def _designs(t: str, ti: int, per_type: int, seed: int, space: str,
             gpg_root: str | None) -> list:
    """The default design and `per_type` seeded samples of type `t` from `space`."""
    from .. import templates

    patterns = [templates.default_pattern(t)]
    rng = np.random.default_rng([seed, ti])
    if space == "v1":
        return patterns + [templates.sample(t, rng) for _ in range(per_type)]
    from ..templates.space import resolve_spaces, sample_design

    spaces = resolve_spaces(space)
    if "gpg" in spaces and gpg_root is None:
        spaces.remove("gpg")  # the template files are not shipped; say so in the CLI
    for k in range(per_type):
        sp = spaces[k % len(spaces)]
        try:
            patterns.append(sample_design(sp, t, rng, gpg_root=gpg_root).pattern)
        except templates.TemplateError:
            continue  # a type without a gpg template, or no valid draw: nothing to hold
    return patterns


def collect_outlines(per_type: int, seed: int, space: str = "v1",
                     gpg_root: str | None = None, types: tuple[str, ...] | None = None
                     ) -> dict[str, list[np.ndarray]]:
    """Canonical outlines (K, 2) cm per slot of `per_type` samples of every template type
    drawn from `space` ("v1", or a design space v2 spec such as "all")."""
    from .. import templates

    out: dict[str, list[np.ndarray]] = {}
    for ti, t in enumerate(templates.TEMPLATE_TYPES):
        if types is not None and t not in types:
            continue
        for p in _designs(t, ti, per_type, seed, space, gpg_root):
            for name, a in slots_of(p).items():
                panel = p.panels[name]
                out.setdefault(a.slot, []).append(
                    panel_points_in_frame(panel, panel_outline(panel, 12)))
    return out


def overflow(frames: dict[str, SlotFrame], outlines: dict[str, list[np.ndarray]]
             ) -> dict[str, dict[str, float]]:
    """Per slot: the share of sampled panels with any outline point outside its frame, and
    the farthest such point beyond the frame's edge (cm)."""
    res = {}
    for slot, polys in outlines.items():
        f = frames.get(slot)
        if f is None:
            res[slot] = {"panels_outside": 1.0, "max_beyond_cm": float("inf")}
            continue
        lo = np.asarray(f.origin)
        beyond = [float(np.max(np.maximum(lo - q, q - (lo + f.extent)))) for q in polys]
        res[slot] = {"panels_outside": float(np.mean(np.asarray(beyond) > 0)),
                     "max_beyond_cm": max(0.0, max(beyond))}
    return res


def main(argv: list[str] | None = None) -> None:
    """Fit and write frames (default `assets/uv_frames.json`), printing each slot's extent
    and 64²/128² texel size; or, with --check, print how the samples overflow given frames."""
    from ..templates.space import resolve_spaces
    from .frames import load_frames

    ap = argparse.ArgumentParser(prog="python -m nsm_core.uv.fit", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--per-type", type=int, default=300)
    ap.add_argument("--seed", type=int, default=12345)
    ap.add_argument("--margin", type=float, default=MARGIN)
    ap.add_argument("--space", default="v1", help="v1, or a v2 design space: all, own, "
                                                  "edits, gpg or a comma list (default v1)")
    ap.add_argument("--gpg-templates", default=None,
                    help="folder of Korosteleva templates, for the gpg space")
    ap.add_argument("--out", type=Path, default=FRAMES_PATH)
    ap.add_argument("--check", type=Path, default=None, metavar="FRAMES",
                    help="report overflow of these frames instead of fitting new ones")
    ap.add_argument("--per-panel", action="store_true",
                    help="write panel frames (mode 'panel'): each panel is baked, decoded "
                         "and read out in a window fitted to its own outline; the fitted "
                         "slot windows are kept as the slots' design space")
    args = ap.parse_args(argv)
    if (args.space != "v1" and args.gpg_templates is None
            and "gpg" in resolve_spaces(args.space)):
        print("note: no --gpg-templates, the gpg space is left out", file=sys.stderr)
    outlines = collect_outlines(args.per_type, args.seed, args.space, args.gpg_templates)
    if args.check is not None:
        checked = load_frames(str(args.check))
        if isinstance(checked, PanelFrames):
            print(f"{args.check}: panel frames, fitted to each panel: nothing overflows")
            return
        for s, o in sorted(overflow(checked, outlines).items()):
            print(f"{s:22s} {o['panels_outside']:6.1%} of {len(outlines[s]):5d} panels "
                  f"outside, up to {o['max_beyond_cm']:5.1f} cm beyond")
        return
    frames = fit_frames(outlines, args.margin)
    save_frames(PanelFrames(frames, args.margin) if args.per_panel else frames, args.out)
    for s, f in frames.items():
        own = np.median([np.ptp(q, axis=0).max() for q in outlines[s]]) * (1 + 2 * args.margin)
        print(f"{s:22s} extent {f.extent:6.1f} cm  s = {f.cm_per_texel(64):.2f} cm @64², "
              f"{f.cm_per_texel(128):.2f} cm @128²; a median panel's own window "
              f"{own:6.1f} cm, s = {own / 64:.2f} cm @64²")
    print(f"wrote {args.out}" + (" (panel frames)" if args.per_panel else ""))


if __name__ == "__main__":
    main()
