"""The drapes' own noise floor: how much a stored drape changes when simulated longer or finer.

    python -m nsm_core.data.floor --data data/garments_v2 --per-type 2 [--json]

For accepted garments of a dataset (the first `per-type` test garments of each type), the
pattern is draped again (a) for 50 % more simulated time than its stored drape took, without
stopping at rest, and (b) on a finer box mesh (`--fine-edge`, default 1.0 cm instead of the
build's 1.5). The Chamfer distance (cm) from the stored drape to each is the floor under
every accuracy figure measured against these drapes.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys

import numpy as np


def floor_of(ds, record, fine_edge: float = 1.0) -> dict:
    """{"longer_cm", "finer_cm"} Chamfer from one stored drape to its two re-drapes."""
    from ..drape import drape_pattern
    from ..drape.profiles import drape_settings
    from ..metrics import chamfer

    g = ds.load(record)
    stored = g.box.to_trimesh(g.positions)
    profile = "v1" if record.space == "v1" else "v2"
    cfg, _ = drape_settings(profile)
    cfg = dataclasses.replace(cfg, self_collision=bool(record.stats.get("self_contact", False)))
    longer_s = 1.5 * float(record.stats.get("sim_seconds", cfg.sim_seconds))
    longer = drape_pattern(g.pattern, config=dataclasses.replace(
        cfg, sim_seconds=longer_s, min_seconds=longer_s), edge_length=record.edge_length,
        check=False)
    finer = drape_pattern(g.pattern, config=cfg, edge_length=fine_edge, check=False)
    return {"longer_cm": float(chamfer(stored, longer.box.to_trimesh(longer.positions))),
            "finer_cm": float(chamfer(stored, finer.box.to_trimesh(finer.positions))),
            "longer_s": longer_s}


def measure_floor(root, per_type: int = 2, fine_edge: float = 1.0, types=None,
                  progress=None) -> dict:
    """Per type: the floor figures of its first `per_type` test garments and their medians."""
    from .dataset import GarmentDataset

    ds = GarmentDataset(root)
    out: dict = {}
    recs = ds.records("test", types=types) or ds.records(types=types)
    by_type: dict[str, list] = {}
    for r in recs:
        by_type.setdefault(r.type, []).append(r)
    for t, rs in sorted(by_type.items()):
        figs = []
        for r in rs[:per_type]:
            figs.append({"id": r.id, **floor_of(ds, r, fine_edge)})
            if progress:
                progress()
        out[t] = {"garments": figs,
                  "longer_median_cm": float(np.median([f["longer_cm"] for f in figs])),
                  "finer_median_cm": float(np.median([f["finer_cm"] for f in figs]))}
    return out


def main(argv: list[str] | None = None) -> int:
    """CLI: print the floor per type (or JSON)."""
    ap = argparse.ArgumentParser(prog="python -m nsm_core.data.floor", description=__doc__)
    ap.add_argument("--data", required=True)
    ap.add_argument("--per-type", type=int, default=2)
    ap.add_argument("--fine-edge", type=float, default=1.0, help="cm")
    ap.add_argument("--types", default=None, help="comma-separated types (default all)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    from tqdm import tqdm

    types = args.types.split(",") if args.types else None
    with tqdm(desc="floor", unit="garment", file=sys.stderr) as bar:
        res = measure_floor(args.data, args.per_type, args.fine_edge, types, bar.update)
    if args.json:
        print(json.dumps(res, indent=1))
    else:
        for t, r in res.items():
            print(f"{t:<26} longer {r['longer_median_cm']:.3f} cm  finer "
                  f"{r['finer_median_cm']:.3f} cm  ({len(r['garments'])} garments)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
