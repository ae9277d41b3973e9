"""Resolution floor of the UV frames: how far a drape baked into maps and read back lies.

    .venv/bin/python benchmarks/frames_floor.py [--data data/garments_v2] [--frames FILE]
                                                [--res 64 128] [--every 2] [--json]

No network is involved: each test garment's drape is baked into its maps at each
resolution and read back at the drape's own vertices with the readout's lookup (the
map extended past its mask), once in the slot frames (`--frames`, default the shipped
ones) and once in panel frames (each panel's own window, `uv.frames.PanelFrames`). The
per-vertex distance (cm) is what no decoder at that resolution can do better than on
average. Prints figures only (docs/model.md, "Slot frames or panel frames").
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict

import numpy as np

from nsm_core.data.dataset import open_datasets, select_records
from nsm_core.panels import slots_of
from nsm_core.readout import lookup_operator
from nsm_core.uv import PanelFrames, bake_garment, load_frames, pattern_frames
from nsm_core.uv.frames import panel_points_in_frame


def readback_errors(garment, frames, res: int) -> np.ndarray:
    """Per-vertex distances (N,) cm between a drape and its own maps read back."""
    own = pattern_frames(garment.pattern, frames)
    maps = bake_garment(garment.pattern, garment.box, garment.positions, res, own,
                        normals=False)
    out = []
    for name, a in slots_of(garment.pattern).items():
        pos3, uv2, _ = garment.box.panel_mesh(name, garment.positions)
        tex = own[a.slot].to_texel(panel_points_in_frame(garment.pattern.panels[name], uv2), res)
        m = maps[a.slot]
        back = lookup_operator(tex, m.mask) @ m.position.reshape(-1, 3).astype(np.float64)
        out.append(np.linalg.norm(back - pos3, axis=1))
    return np.concatenate(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", default="data/garments_v2")
    ap.add_argument("--frames", default=None, help="slot frames file (default: shipped)")
    ap.add_argument("--res", type=int, nargs="+", default=[64, 128])
    ap.add_argument("--every", type=int, default=2, help="every N-th test garment")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    slot = load_frames(args.frames)
    schemes = {"slot": dict(slot), "panel": PanelFrames(slot)}
    ds = open_datasets([args.data])[0]
    recs = select_records(ds, "test", None)[::args.every]
    err: dict[tuple[str, int], dict[str, list]] = defaultdict(lambda: defaultdict(list))
    for r in recs:
        g = ds.load(r)
        for res in args.res:
            for name, frames in schemes.items():
                err[(name, res)][r.type].append(readback_errors(g, frames, res))
    table: dict[str, dict[str, list[float]]] = {}
    types = sorted({t for v in err.values() for t in v})
    for t in [*types, "all"]:
        table[t] = {}
        for (name, res), by_type in err.items():
            v = np.concatenate([x for tt, xs in by_type.items() if t in (tt, "all") for x in xs])
            table[t][f"{name}@{res}"] = [round(float(v.mean()), 4),
                                         round(float(np.percentile(v, 95)), 4)]
    if args.json:
        print(json.dumps({"data": args.data, "garments": len(recs), "cm": table}, indent=1))
        return
    cols = list(table["all"])
    print(f"{args.data}: {len(recs)} test garments; drape → its own maps read back, "
          f"cm per vertex (mean / p95)")
    print(f"{'type':24s}" + "".join(f"{c:>16s}" for c in cols))
    for t, row in table.items():
        print(f"{t:24s}" + "".join(f"{row[c][0]:8.3f} /{row[c][1]:6.2f}" for c in cols))


if __name__ == "__main__":
    main()
