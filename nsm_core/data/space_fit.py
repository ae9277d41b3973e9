"""Fit design space v2's encoder and the coverage limits of both spaces.

    python -m nsm_core.data.space_fit --gpg-templates DIR

reads the v1 dataset's train split (its designs), the v2 dataset's when given, adds
`--per-type` designs per base type from the v2 parametric spaces `own` and `gpg` (drawn
with the dataset builder's seeds, so they are designs the v2 build drapes), fits a PCA
encoder on them (`assets/model/encoder_v2.npz`) and writes both spaces' shape-score
limits and coefficient ranges to `assets/model/coverage.json` (v1's measured with the
shipped encoder on v1's designs). `--limits-only` keeps both shipped encoders as they are
and rewrites only what coverage.json holds, from the same designs.

The `edits` space is left out of the fit on purpose: a random vertex move is a direction
no 12-component PCA holds, and fitting on them spends the components on noise (the
Korosteleva `pants_flare` template went from 0.65 to 1.6 cm outline error). Coverage then
measures what it should: how far an edit takes a design beyond the parametric space.
Each source (v1, own, each reference template's gpg designs) is weighted by the square
root of its size (`source_weights`), so that a template's own directions (few designs
each) are not drowned by our families' variance.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from ..assets import MODEL_DIR
from ..encoding.coverage import LIMITS_FILE, SPACE_FILES, fit_space, save_limits
from ..encoding.pca import PCAEncoder
from ..pattern.model import SewingPattern


def v2_training_patterns(per_type: int, seed: int, gpg_root: str | None,
                         types: list[str] | None = None, progress=None) -> list[SewingPattern]:
    """Designs of design space v2's parametric spaces for the base types: `per_type` from
    `own` and (with `gpg_root`) `gpg`, drawn with the dataset builder's seeds."""
    from .. import templates
    from ..templates.space import design_seed, sample_design

    spaces = ["own"] + (["gpg"] if gpg_root else [])
    out = []
    for t in types or list(templates.BASE_TYPES):
        for sp in spaces:
            for i in range(per_type):
                rng = np.random.default_rng(design_seed(seed, t, i, sp))
                d = sample_design(sp, t, rng, gpg_root=gpg_root)
                d.pattern.properties["design_source"] = d.source
                out.append(d.pattern)
                if progress:
                    progress()
    return out


def design_source_key(p: SewingPattern) -> str:
    """Which source a training design came from: 'v1', 'own', or 'gpg:<template file>'."""
    src = p.properties.get("design_source") or {"space": "v1"}
    sp = src.get("space", "v1")
    return f"gpg:{src.get('template', '')}" if sp == "gpg" else sp


def source_weights(patterns: list[SewingPattern]) -> np.ndarray:
    """(len(patterns),) weights 1/√n per design of a source with n designs: a source's total
    weight grows as √n, so a reference template with 75 designs is not drowned by our 2,500
    v1 designs, nor does it outweigh them (equal totals made half of our own pants and skirts
    fall outside the space)."""
    keys = [design_source_key(p) for p in patterns]
    count: dict[str, int] = {}
    for k in keys:
        count[k] = count.get(k, 0) + 1
    return np.array([1.0 / np.sqrt(count[k]) for k in keys])


def _main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m nsm_core.data.space_fit",
                                 description="fit the v2 design space (encoder + coverage "
                                             "limits) and the v1 limits of the shipped encoder")
    f = ap
    f.add_argument("--v1-data", default="data/garments", help="v1 dataset (its train split)")
    f.add_argument("--v2-data", default=None, help="v2 dataset (its train split designs)")
    f.add_argument("--per-type", type=int, default=150,
                   help="v2 designs sampled per base type and space (when --v2-data is short)")
    f.add_argument("--gpg-templates", default=None, metavar="DIR")
    f.add_argument("--seed", type=int, default=0)
    f.add_argument("--out", default=str(MODEL_DIR))
    f.add_argument("--limits-only", action="store_true",
                   help="keep the shipped encoder_v2.npz (no refit); rewrite only the limits "
                        "and coefficient ranges in coverage.json")
    args = ap.parse_args(argv)
    from tqdm import tqdm

    from .. import templates
    from ..pattern.io import pattern_from_dict
    from .dataset import GarmentDataset
    from .shards import read_arrays

    def train_patterns(root: str | None) -> list[SewingPattern]:
        if not root or not Path(root).is_dir():
            return []
        ds = GarmentDataset(root)
        recs = [r for r in ds.records("train", types=list(templates.BASE_TYPES))
                if r.space != "edits"]
        out = []
        for r in tqdm(recs, desc="reading", unit="garment"):
            p = pattern_from_dict(json.loads(read_arrays(ds.root / r.shard, r.index)[0]),
                                  name=r.id)
            p.properties["design_source"] = r.source or {"space": r.space}
            out.append(p)
        return out

    v1 = train_patterns(args.v1_data)
    v2 = train_patterns(args.v2_data)
    n = args.per_type * len(templates.BASE_TYPES) * (2 if args.gpg_templates else 1)
    with tqdm(total=n, desc="sampling v2", unit="design") as bar:
        v2 += v2_training_patterns(args.per_type, args.seed, args.gpg_templates,
                                   progress=bar.update)
    out = Path(args.out)
    shipped = PCAEncoder.load(out / SPACE_FILES["v1"])
    space_v1 = fit_space("v1", v1, encoder=shipped) if v1 else None
    pats = v1 + v2
    if args.limits_only:
        space_v2 = fit_space("v2", pats, encoder=PCAEncoder.load(out / SPACE_FILES["v2"]))
    else:
        space_v2 = fit_space("v2", pats, weights=source_weights(pats))
        space_v2.encoder.save(out / SPACE_FILES["v2"])
    save_limits([s for s in (space_v1, space_v2) if s is not None], out)
    print(f"v2 space: {len(v1) + len(v2)} designs ({len(v1)} v1 train + {len(v2)} v2) -> "
          f"{out / SPACE_FILES['v2']}, limits in {out / LIMITS_FILE}")
    return 0


if __name__ == "__main__":
    raise SystemExit(_main())
