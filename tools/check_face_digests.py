"""Check that today's box mesh rebuilds every committed drape's mesh, face for face.

Each accepted garment in a shard records the vertex count and the SHA-1 of the faces of
the box mesh it was draped on. The mesh depends on the stitch rules (pairing direction,
samples per stitched edge, in `nsm_core/pattern/stitching.py`): when they change, the
drapes no longer line up with their meshes. This rebuilds every (or every `--stride`-th)
garment's box mesh and compares.

    python -m tools.check_face_digests [--data data/garments] [--stride 1] [--json]

Exit 0 when every checked garment matches, 1 with one line per mismatch.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from nsm_core.data import GarmentDataset
from nsm_core.data.repair import box_matches
from nsm_core.data.shards import faces_digest

REPO = Path(__file__).resolve().parents[1]


def check(root: Path, stride: int = 1) -> dict:
    """Rebuild the box meshes of every `stride`-th accepted garment of each shard; the
    mismatches, counts, and how many seams pair forward (a[i] with b[i])."""
    from nsm_core.drape import build_box_mesh

    ds = GarmentDataset(root)
    by_shard: dict[str, list] = {}
    for r in ds.records():
        by_shard.setdefault(r.shard, []).append(r)
    checked, seams, forward, bad = 0, 0, 0, []
    t0 = time.perf_counter()
    for shard in sorted(by_shard):
        for r in by_shard[shard][::stride]:
            g = ds.load(r, with_box=False)
            box = build_box_mesh(g.pattern, edge_length=r.edge_length)
            checked += 1
            seams += len(box.stitch_reversed)
            forward += sum(not v for v in box.stitch_reversed)
            if not box_matches(box, r):
                bad.append(f"{r.id} ({shard}): rebuilt {box.n_vertices} vertices, "
                           f"faces {faces_digest(box.faces)[:12]}; recorded {r.n_vertices}, "
                           f"{r.faces_sha1[:12]}")
    return {"shards": len(by_shard), "garments": checked, "seams": seams,
            "forward_seams": forward, "mismatches": bad,
            "seconds": round(time.perf_counter() - t0, 1)}


def main(argv: list[str] | None = None) -> int:
    """Command line: check the face digests of a dataset folder."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", type=Path, default=REPO / "data" / "garments")
    ap.add_argument("--stride", type=int, default=1, help="check every k-th garment per shard")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    rep = check(args.data, args.stride)
    if args.json:
        print(json.dumps(rep, indent=2))
    else:
        for line in rep["mismatches"]:
            print(line)
        print(f"{rep['garments']} garments in {rep['shards']} shards, {rep['seams']} seams "
              f"({rep['forward_seams']} forward): {len(rep['mismatches'])} mismatches, "
              f"{rep['seconds']} s")
    return 1 if rep["mismatches"] else 0


if __name__ == "__main__":
    sys.exit(main())
