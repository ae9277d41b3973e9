"""Live-edit latency: NSM edit → mesh vs Newton physics, per base garment type.

For one test-split garment of each of the 12 base types: 50 random small edits (a
vertex moved 0.5–2 cm), each timed through encode, the range check (coverage), decode,
masks and readout, at every
resolution a model exists for (a folder's 128² quality model, `model_128.pt`, too), with
torch on 2 threads and on 1; the off-screen pyvista
viewport update for the same mesh; a Newton drape from scratch of the same
pattern, giving physics ÷ NSM; and the fast physics refine from the NSM prediction
(`nsm drape --init`: prediction, transfer onto the cloth mesh, the short schedule), with
how far it ends from the from-scratch drape (p95 cm). Warm-up runs (5 per garment, and
one short drape before the first timed one) are excluded.

    python benchmarks/latency.py [--model DIR ...] [--data DIR] [--edits 50] [--json]
                                 [--types tee,...] [--no-physics] [--no-refine]
                                 [--no-quality]
"""

from __future__ import annotations

import argparse
import json
import resource
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

WARMUP = 5


def peak_rss_mb() -> float:
    """Peak resident set size of this process, MB."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def random_edits(pattern, n: int, seed: int):
    """n valid patterns, each the original with one vertex moved 0.5–2 cm."""
    from nsm_core.errors import PatternError
    from nsm_core.pattern import validate
    from nsm_core.pattern.edit import HandleKey, handle_position, move_handle

    rng = np.random.default_rng(seed)
    names = list(pattern.panels)
    out = []
    while len(out) < n:
        name = names[rng.integers(len(names))]
        key = HandleKey(name, int(rng.integers(len(pattern.panels[name].vertices))))
        step = rng.normal(size=2)
        step *= rng.uniform(0.5, 2.0) / np.linalg.norm(step)
        cand = move_handle(pattern, key, handle_position(pattern, key) + step)
        try:
            validate(cand)
        except PatternError:
            continue
        out.append(cand)
    return out


def pick_garments(data: Path | None) -> dict:
    """{type: pattern}: the first test garment of each base type (templates' defaults
    when there is no dataset)."""
    from nsm_core import templates

    out = {}
    if data is not None and data.is_dir():
        from nsm_core.data import GarmentDataset

        ds = GarmentDataset(data)
        for t in templates.BASE_TYPES:
            recs = ds.records(split="test", types=[t]) or ds.records(types=[t])
            if recs:
                out[t] = ds.load(recs[0], with_box=False).pattern
    for t in templates.BASE_TYPES:
        out.setdefault(t, templates.default_pattern(t))
    return out


def time_edits(model, edits) -> dict:
    """p50/p95 ms of each stage over the edits (warm-up excluded)."""
    for p in edits[:WARMUP]:
        model.mesh(p)
    rows = [model.mesh(p).timings for p in edits]
    keys = rows[0].keys()
    return {k: {"p50": round(float(np.percentile([r[k] for r in rows], 50)), 2),
                "p95": round(float(np.percentile([r[k] for r in rows], 95)), 2)} for k in keys}


def viewport_update_ms(mesh, repeats: int = 20) -> float:
    """Median ms to push new points into an existing off-screen pyvista mesh and render."""
    import pyvista as pv

    faces = np.hstack([np.full((len(mesh.faces), 1), 3), mesh.faces]).ravel()
    poly = pv.PolyData(np.asarray(mesh.vertices, dtype=np.float64), faces)
    pl = pv.Plotter(off_screen=True, window_size=(800, 800))
    pl.add_mesh(poly)
    pl.show(auto_close=False)  # pyvista skips render() until the window was shown once
    ts = []
    for i in range(repeats + 3):
        t0 = time.perf_counter()
        poly.points = np.asarray(mesh.vertices) + 0.01 * (i % 2)
        pl.ren_win.Render()
        ts.append((time.perf_counter() - t0) * 1e3)
    pl.close()
    return round(float(np.median(ts[3:])), 2)


def warm_physics() -> None:
    """One short drape, so that Warp's kernel loading is not in the first timed one."""
    from nsm_core import templates
    from nsm_core.drape import drape_pattern

    drape_pattern(templates.default_pattern("skirt_2_panels"), sim_seconds=0.05, check=False)


def physics_drape(pattern):
    """(wall seconds, DrapeResult) of a Newton drape from scratch (set-up + simulation)."""
    from nsm_core.drape import drape_pattern

    t0 = time.perf_counter()
    res = drape_pattern(pattern, check=False)
    return round(time.perf_counter() - t0, 2), res


def refine_figures(model, pattern, scratch) -> dict:
    """The refine from the NSM mesh: wall seconds of prediction + transfer + drape
    (`total_s`) and of the drape alone (`drape_s`), simulated seconds, whether it came to
    rest and passed the drape filter, and p95 distance (cm) from its vertices to the
    nearest vertex of the from-scratch drape (`scratch`, a DrapeResult) and, for scale,
    the NSM start's."""
    from scipy.spatial import cKDTree

    from nsm_core.drape import build_box_mesh
    from nsm_core.drape.refine import refine_config
    from nsm_core.drape.sim import drape_pattern
    from nsm_core.drape.transfer import init_from_readout

    t0 = time.perf_counter()
    start = init_from_readout(build_box_mesh(pattern), model.mesh(pattern).readout)
    t1 = time.perf_counter()
    res = drape_pattern(pattern, init_mesh=start, config=refine_config())
    t2 = time.perf_counter()
    tree = cKDTree(scratch.positions)
    return {"total_s": round(t2 - t0, 2), "drape_s": round(t2 - t1, 2),
            "sim_s": round(res.sim_seconds, 2), "settled": bool(res.settled),
            "accepted": bool(res.quality and res.quality.accepted),
            "p95_to_scratch_cm": round(float(np.percentile(tree.query(res.positions)[0], 95)), 2),
            "start_p95_to_scratch_cm": round(float(np.percentile(tree.query(start)[0], 95)), 2)}


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark; print a table, or one JSON object with --json."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", action="append", type=Path,
                    help="model folder(s) (default: assets/model)")
    ap.add_argument("--data", type=Path, default=REPO / "data" / "garments")
    ap.add_argument("--edits", type=int, default=50)
    ap.add_argument("--types", help="comma-separated subset of the base types")
    ap.add_argument("--no-physics", action="store_true")
    ap.add_argument("--no-refine", action="store_true", help="skip the refine from NSM")
    ap.add_argument("--no-viewport", action="store_true")
    ap.add_argument("--no-quality", action="store_true",
                    help="skip a folder's 128² quality model (model_128.pt; timed by default "
                         "where a folder has one)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    import torch

    from nsm_core.pipeline import MODEL_DIR, GarmentModel

    folders = args.model or [MODEL_DIR]
    garments = pick_garments(args.data)
    if args.types:
        garments = {t: p for t, p in garments.items() if t in args.types.split(",")}
    result: dict = {"warmup_excluded": WARMUP, "edits": args.edits, "models": {}, "types": {}}
    runs = []
    for folder in folders:
        live = GarmentModel.from_run(folder)
        runs.append((live, str(folder)))
        quality = None if args.no_quality else GarmentModel.quality_from_run(folder, live)
        if quality is not None:  # (the editor's pause mesh and exports)
            runs.append((quality, f"{folder}/model_128.pt"))
    for model, where in runs:
        res = model.res
        result["models"][str(res)] = where
        for t, pattern in garments.items():
            edits = random_edits(pattern, args.edits + WARMUP, seed=1)
            row = result["types"].setdefault(t, {})
            for threads in (2, 1):
                torch.set_num_threads(threads)
                row[f"{res}_t{threads}"] = time_edits(model, edits)
            if not args.no_viewport and "viewport_ms" not in row:
                row["viewport_ms"] = viewport_update_ms(model.mesh(pattern).readout.mesh)
    torch.set_num_threads(2)
    if not args.no_physics:
        warm_physics()
        for t, pattern in garments.items():
            row = result["types"][t]
            row["physics_s"], scratch = physics_drape(pattern)
            nsm = min(v["total_ms"]["p50"] for k, v in row.items() if k.endswith("_t2"))
            row["physics_over_nsm"] = round(row["physics_s"] * 1e3 / nsm, 1)
            if not args.no_refine:  # with the last model folder (the quality one, if given)
                row["refine"] = refine_figures(model, pattern, scratch)
    result["peak_rss_mb"] = round(peak_rss_mb(), 1)
    if args.json:
        print(json.dumps(result))
        return 0
    print(f"NSM edit → mesh, ms (p50 / p95), {args.edits} edits per type after {WARMUP} "
          f"warm-up runs; peak RSS {result['peak_rss_mb']} MB")
    cols = [k for k in next(iter(result["types"].values())) if "_t" in k]
    head = f"{'type':<22}" + "".join(f"{c + ' total':>18}{'decode':>9}{'readout':>9}"
                                     f"{'range p95':>10}" for c in cols)
    print(head + f"{'view':>7}{'physics s':>11}{'ratio':>8}{'refine s':>10}{'p95 cm':>8}")
    for t, row in result["types"].items():
        line = f"{t:<22}"
        for c in cols:
            v = row[c]
            line += (f"{v['total_ms']['p50']:>10.1f} /{v['total_ms']['p95']:>6.1f}"
                     f"{v['decode_ms']['p50']:>9.1f}{v['readout_ms']['p50']:>9.1f}"
                     f"{v.get('coverage_ms', {}).get('p95', float('nan')):>10.2f}")
        line += f"{row.get('viewport_ms', float('nan')):>7.1f}"
        line += f"{row.get('physics_s', float('nan')):>11.2f}{row.get('physics_over_nsm', 0):>8.0f}"
        if "refine" in row:
            r = row["refine"]
            line += (f"{r['total_s']:>10.2f}{r['p95_to_scratch_cm']:>8.2f}"
                     f"{'' if r['settled'] else ' (not at rest)'}"
                     f"{'' if r['accepted'] else ' (rejected)'}")
        print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main())
