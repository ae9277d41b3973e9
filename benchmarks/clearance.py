"""The readout's safety net (issue 12, items 2–3): its cost per mesh and what it does to
accuracy against the physics drapes.

Per test-split garment of the committed dataset, the shipped model's mesh is read out
twice — without the safety net and with it — and each is compared with the garment's
Newton drape: Chamfer / P2S (cm), share of vertices inside the body, welded max-edge
ratio, self-crossing edges. Timings: CPU milliseconds of the body push alone
(`push_clear`) and of the whole net (spike repair + push + normals) on the same meshes,
medians over repeats; `--baseline` times another version's net interleaved with this one
(an A/B in one machine state).

    .venv/bin/python benchmarks/clearance.py [--limit N] [--types T ...] [--json]
        [--baseline OLD_CLEARANCE_PY]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from nsm_core import clearance, metrics
from nsm_core.evaluate import DEFAULT_DATA, select_records


def _cpu_ms(fn, repeats: int) -> float:
    """Median CPU milliseconds of fn() (process time: steadier than wall time on shared
    cores)."""
    fn()
    ts = []
    for _ in range(repeats):
        t0 = time.process_time()
        fn()
        ts.append(time.process_time() - t0)
    return float(np.median(ts) * 1e3)


def _edge_keys(mesh, edges: np.ndarray) -> set:
    """Welded edges (C, 2) as pairs of mesh vertex indices (the first of each welded
    vertex, as `metrics.welded` numbers them), comparable between meshes of the same
    faces."""
    _, first = np.unique(np.round(np.asarray(mesh.vertices), 6), axis=0, return_index=True)
    return {tuple(sorted(p)) for p in first[edges].tolist()}


def _panel_edges(ro) -> np.ndarray:
    f = np.asarray(ro.mesh.faces)
    e = np.unique(np.sort(f[:, [[0, 1], [1, 2], [2, 0]]].reshape(-1, 2), axis=1), axis=0)
    return e[ro.panel_id[e[:, 0]] == ro.panel_id[e[:, 1]]]


def _load_baseline(path: str | None):
    """Another `nsm_core/clearance.py` (e.g. `git show REV:nsm_core/clearance.py`) as a
    module of the package, or None."""
    if path is None:
        return None
    import importlib.util

    import nsm_core

    spec = importlib.util.spec_from_file_location("nsm_core._baseline_clearance", path)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    mod.__package__ = nsm_core.__name__
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod


def _cpu_ms_pair(fa, fb, repeats: int) -> tuple[float, float]:
    """Median CPU milliseconds of fa() and fb(), interleaved (the same machine state)."""
    fa(), fb()
    ta, tb = [], []
    for _ in range(repeats):
        for fn, ts in ((fa, ta), (fb, tb)):
            t0 = time.process_time()
            fn()
            ts.append(time.process_time() - t0)
    return float(np.median(ta) * 1e3), float(np.median(tb) * 1e3)


def run(limit: int, types: list[str] | None, repeats: int, crossings: bool,
        baseline: str | None = None) -> dict:
    """Per-garment rows and a summary (see the module docstring); with `baseline` (a path
    to another clearance.py) its whole net is timed too, interleaved with this one."""
    import torch

    from nsm_core.data import GarmentDataset
    from nsm_core.pipeline import GarmentModel
    from nsm_core.readout import readout
    from nsm_core.uv.garment import pattern_masks

    torch.set_num_threads(1)
    base = _load_baseline(baseline)
    model = GarmentModel.from_assets(threads=1)
    dataset = GarmentDataset(DEFAULT_DATA)
    rows = []
    for rec in select_records(dataset, "test", types, limit):
        g = dataset.load(rec)
        gt = g.box.to_trimesh(g.positions)
        maps = model.decode_maps(model.encode(g.pattern))
        masks = pattern_masks(g.pattern, model.res, model.frames)
        raw = readout(g.pattern, maps, masks, model.frames, safety=False)
        safe = readout(g.pattern, maps, masks, model.frames)
        row = {"id": rec.id, "type": rec.type, "vertices": len(safe.mesh.vertices)}
        crossing: dict[str, set] = {}
        for name, ro in (("raw", raw), ("safe", safe)):
            m = ro.mesh
            row[name] = {"chamfer": metrics.chamfer(m, gt), "p2s": metrics.point_to_surface(m, gt),
                         "inside": metrics.inside_share(m),
                         "min_distance": float(clearance.clearance_of(m.vertices).min()),
                         "max_edge_ratio": metrics.max_edge_ratio(m)}
            if crossings:
                _, edges = metrics.crossing_edges(m)
                row[name]["self_crossing"] = len(edges)
                crossing[name] = _edge_keys(m, edges)
        if crossings:  # edges that cross only after the net (the count can hide some)
            row["crossing_new"] = len(crossing["safe"] - crossing["raw"])
        v = np.asarray(raw.mesh.vertices)
        pe = _panel_edges(raw)
        row["push_ms"] = _cpu_ms(lambda v=v: clearance.push_clear(v), repeats)
        # the readout hands the net its edges' pattern lengths (memoised per panel)
        rest = np.linalg.norm(raw.uv[pe[:, 0]] - raw.uv[pe[:, 1]], axis=1)
        def net(mod, v=v, raw=raw, pe=pe, rest=rest):
            return lambda: mod.safety_net(v, raw.mesh.faces, raw.uv, pe, raw.seam_pairs,
                                          rest=rest)

        if base is None:
            row["net_ms"] = _cpu_ms(net(clearance), repeats)
        else:
            row["net_ms"], row["net_ms_baseline"] = _cpu_ms_pair(net(clearance), net(base),
                                                                 repeats)
        row["drape_inside"] = metrics.inside_share(gt)
        rows.append(row)
        print(f"{rec.type:24s} {rec.id:>12s} Chamfer {row['raw']['chamfer']:.3f} → "
              f"{row['safe']['chamfer']:.3f}  inside {row['raw']['inside']:.3f} → "
              f"{row['safe']['inside']:.3f}  push {row['push_ms']:.2f} ms", file=sys.stderr)
    summary = {}
    for name in ("raw", "safe"):
        keys = rows[0][name].keys() if rows else ()
        summary[name] = {k: float(np.mean([r[name][k] for r in rows])) for k in keys}
        summary[name]["inside_max"] = float(max((r[name]["inside"] for r in rows), default=0))
        summary[name]["max_edge_ratio_max"] = float(max((r[name]["max_edge_ratio"] for r in rows),
                                                        default=0))
    summary["chamfer_worse"] = int(sum(r["safe"]["chamfer"] > r["raw"]["chamfer"] + 1e-4
                                       for r in rows))
    if crossings and rows:
        added = [r["safe"]["self_crossing"] - r["raw"]["self_crossing"] for r in rows]
        summary["crossing_added_garments"] = int(sum(a > 0 for a in added))
        summary["crossing_added_max"] = int(max(added))
        summary["crossing_new_edges"] = int(sum(r["crossing_new"] for r in rows))
        summary["crossing_new_garments"] = int(sum(r["crossing_new"] > 0 for r in rows))
    summary["push_ms_median"] = float(np.median([r["push_ms"] for r in rows])) if rows else None
    summary["push_ms_max"] = float(max((r["push_ms"] for r in rows), default=0))
    summary["chamfer_worse_max"] = float(max((r["safe"]["chamfer"] - r["raw"]["chamfer"]
                                              for r in rows), default=0))
    summary["net_ms_median"] = float(np.median([r["net_ms"] for r in rows])) if rows else None
    summary["net_ms_max"] = float(max((r["net_ms"] for r in rows), default=0))
    if base is not None and rows:
        summary["net_ms_baseline_median"] = float(np.median([r["net_ms_baseline"]
                                                             for r in rows]))
        summary["net_ms_baseline_max"] = float(max(r["net_ms_baseline"] for r in rows))
    summary["n"] = len(rows)
    return {"units": "cm, ms (CPU)", "summary": summary, "garments": rows}


def main(argv: list[str] | None = None) -> int:
    """Command line: a text summary, or one JSON object with --json."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--limit", type=int, default=3, help="test garments per type (default 3)")
    ap.add_argument("--types", nargs="+", default=None, help="only these garment types")
    ap.add_argument("--repeats", type=int, default=20, help="timing repeats per mesh")
    ap.add_argument("--no-crossings", action="store_true", help="skip the self-crossing count")
    ap.add_argument("--baseline", default=None, metavar="CLEARANCE_PY",
                    help="also time this clearance.py's net, interleaved (e.g. from git show)")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    a = ap.parse_args(argv)
    out = run(a.limit, a.types, a.repeats, not a.no_crossings, a.baseline)
    if a.json:
        print(json.dumps(out))
        return 0
    s = out["summary"]
    print(f"{s['n']} test garments; mean over garments (cm), raw → with the safety net")
    for k in s["raw"]:
        print(f"  {k:<20s} {s['raw'][k]:8.4f} → {s['safe'][k]:8.4f}")
    print(f"  Chamfer worse on {s['chamfer_worse']} garment(s), by at most "
          f"{s['chamfer_worse_max']:.4f} cm")
    if "crossing_added_max" in s:
        print(f"  self-crossing edges added by the net on {s['crossing_added_garments']} "
              f"garment(s), at most {s['crossing_added_max']}; edges crossing only after "
              f"it: {s['crossing_new_edges']} on {s['crossing_new_garments']} garment(s)")
    print(f"  push_clear: median {s['push_ms_median']:.2f} ms, max {s['push_ms_max']:.2f} ms CPU "
          f"per mesh; whole net median {s['net_ms_median']:.2f} ms, max {s['net_ms_max']:.2f} ms")
    if "net_ms_baseline_median" in s:
        print(f"  baseline net (interleaved): median {s['net_ms_baseline_median']:.2f} ms, "
              f"max {s['net_ms_baseline_max']:.2f} ms")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
