"""Edit fidelity (issue 12, item 6): does the live mesh follow an edit the way physics does?

A suite of edits, made through `nsm_core.pattern.edit` on fresh designs (seeds the
dataset never drew) of every base type and some unseen types. For each garment the
unedited pattern and every edit are draped with Newton (cached under
`runs/fidelity_cache/`, an ignored folder, keyed on the pattern and the drape settings)
and meshed by the shipped model. Per edit:

- **tracking**: NSM displacement of the edited region ÷ the physics displacement — the
  region's points (the moved pattern vertices and the midpoints of the edges they end)
  are located on each mesh by panel and 2D pattern position, before and after the edit;
  the ratio is Σ NSM move · physics move ÷ Σ |physics move|² over the points (the NSM
  moves projected on the physics ones; negative: the wrong way), None when physics moves
  the region < 1 cm (root mean square);
- **p95** distance, cm, from the edited drape's surface to the edited NSM mesh;
- **inside**: share of NSM vertices inside the body (and `inside_raw`, before the
  readout's safety net pushed them out);
- **crossing**: self-crossing edges of the NSM mesh; **max_edge**: welded max-edge ratio.

Edit kinds: `length` (hem 6 cm lower: in range), `beyond` (hem 20 cm lower: beyond the v1
range), `width` (hem corners 6 cm apart each: a flare), `asymmetric` (the right-hand hem
corners only, 8 cm lower), `corner` (one hem corner of one panel, 8 cm lower), `hem_shape`
(the hem's curve control 6 cm lower, where the hem is curved), `sleeve` (cuffs 8 cm
further out). A summary per kind gives the share of edits tracked within 80–120 %.

    .venv/bin/python benchmarks/fidelity.py [--quick] [--json] [--types T ...]
                                            [--model RUN] [--profile v1|v2]

A full run (14 garments, 95 drapes) is ~8 min of drapes at 5 s each; on the shared cores
under load (12–20 s a drape) ~29 min; with a warm cache ~75 s. `--quick`: 3 garments,
3 kinds.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from nsm_core import metrics, templates  # noqa: E402
from nsm_core.drape.profiles import PROFILES  # noqa: E402
from nsm_core.pattern.edit import HandleKey, handle_position, move_handle  # noqa: E402
from nsm_core.pattern.geometry import evaluate_edge, place_points, rotation_matrix  # noqa: E402
from nsm_core.pattern.model import EdgeRef, SewingPattern  # noqa: E402

CACHE = ROOT / "runs" / "fidelity_cache"
SEED = 20261215  # the suite's own seed: no dataset build draws from it
UNSEEN = ("tee_hood", "dress")  # a hood on a tee, sleeves on a dress
QUICK_TYPES = ("tee", "skirt_4_panels", "wb_pants_straight")
QUICK_KINDS = ("length", "width", "corner")
KINDS = ("length", "beyond", "width", "asymmetric", "corner", "hem_shape", "sleeve")
TRACK_BAND = (0.8, 1.2)
MIN_PHYSICS_MOVE_CM = 1.0
P95_SAMPLES = 4000
BASE_TRIES = 3  # designs tried per type until one drapes acceptably


# ---- edits ------------------------------------------------------------------------------

@dataclass
class Edit:
    """An edited pattern and the region to track: pattern points (panel, 2D before,
    2D after), cm."""

    kind: str
    pattern: SewingPattern
    region: list[tuple[str, np.ndarray, np.ndarray]] = field(default_factory=list)


def _local(pattern: SewingPattern, panel: str, world: np.ndarray) -> np.ndarray:
    """Panel-local 2D displacement (2,) cm of a world displacement (3,) cm."""
    r = rotation_matrix(pattern.panels[panel].rotation)
    return r[:, :2].T @ np.asarray(world, dtype=np.float64)


def _hems(pattern: SewingPattern) -> list[tuple[str, int]]:
    """(panel, edge) of every hem: a panel's lowest unstitched edge, on panels whose hems
    are within 10 cm of the garment's lowest."""
    stitched = pattern.stitched_edges()
    found = []
    for name, p in pattern.panels.items():
        world = place_points(p, p.vertices)
        best = None
        for i, e in enumerate(p.edges):
            if EdgeRef(name, i) in stitched:
                continue
            y = 0.5 * (world[e.start, 1] + world[e.end, 1])
            if best is None or y < best[0]:
                best = (y, i)
        if best is not None and best[0] <= world[:, 1].min() + 3.0:
            found.append((best[0], name, best[1]))
    if not found:
        return []
    low = min(f[0] for f in found)
    return [(name, i) for y, name, i in found if y <= low + 10.0]


def _cuffs(pattern: SewingPattern) -> list[tuple[str, int]]:
    """(panel, edge) of each sleeve cuff: the unstitched edge farthest from x = 0 on the
    panels of the `sleeves` group."""
    from nsm_core.panels import slots_of

    stitched = pattern.stitched_edges()
    out = []
    for name, a in slots_of(pattern).items():
        if a.group != "sleeves":
            continue
        p = pattern.panels[name]
        world = place_points(p, p.vertices)
        free = [(abs(0.5 * (world[e.start, 0] + world[e.end, 0])), i)
                for i, e in enumerate(p.edges) if EdgeRef(name, i) not in stitched]
        if free:
            out.append((name, max(free)[1]))
    return out


def _move_points(pattern: SewingPattern, moves: dict[tuple[str, int], np.ndarray],
                 kind: str, track_edges: list[tuple[str, int]]) -> Edit:
    """Apply vertex moves {(panel, vertex): world displacement (3,) cm} one handle at a
    time through `move_handle`; the region is the moved vertices plus the midpoints of
    `track_edges`."""
    out = pattern
    region = []
    for (panel, vi), world in moves.items():
        key = HandleKey(panel, vi)
        old = handle_position(out, key)
        new = old + _local(out, panel, world)
        out = move_handle(out, key, new)
        region.append((panel, pattern.panels[panel].vertices[vi].copy(), new))
    for panel, ei in track_edges:
        e0, e1 = pattern.panels[panel], out.panels[panel]
        region.append((panel, evaluate_edge(e0, e0.edges[ei], np.array([0.5]))[0],
                       evaluate_edge(e1, e1.edges[ei], np.array([0.5]))[0]))
    return Edit(kind, out, region)


def make_edit(pattern: SewingPattern, kind: str) -> Edit | None:
    """The edit of `kind` on this pattern, or None where it does not apply."""
    hems = _hems(pattern)
    down = np.array([0.0, -1.0, 0.0])
    if kind in ("length", "beyond", "width", "asymmetric", "corner") and not hems:
        return None
    if kind in ("length", "beyond"):
        cm = 6.0 if kind == "length" else 20.0
        moves = {}
        for panel, ei in hems:
            e = pattern.panels[panel].edges[ei]
            moves[(panel, e.start)] = moves[(panel, e.end)] = cm * down
        return _move_points(pattern, moves, kind, hems)
    if kind == "width":
        moves = {}
        for panel, ei in hems:
            p = pattern.panels[panel]
            e = p.edges[ei]
            w = place_points(p, p.vertices[[e.start, e.end]])
            out = (w[1] - w[0]) / max(np.linalg.norm(w[1] - w[0]), 1e-9)
            moves[(panel, e.start)] = -6.0 * out
            moves[(panel, e.end)] = 6.0 * out
        return _move_points(pattern, moves, kind, hems)
    if kind in ("asymmetric", "corner"):
        moves = {}
        for panel, ei in hems:
            p = pattern.panels[panel]
            e = p.edges[ei]
            w = place_points(p, p.vertices[[e.start, e.end]])
            right = e.start if w[0, 0] < w[1, 0] else e.end  # the wearer's right is −x
            if w[:, 0].max() < 0 or w[:, 0].min() > 0:
                # a panel on one side only (a trouser leg, a jacket half): its outer corner
                right = e.start if abs(w[0, 0]) > abs(w[1, 0]) else e.end
                if w[:, 0].mean() > 0:
                    continue  # the left-hand panels stay
            moves[(panel, right)] = 8.0 * down
            if kind == "corner":
                break
        return _move_points(pattern, moves, kind, []) if moves else None
    if kind == "hem_shape":
        for panel, ei in hems:
            e = pattern.panels[panel].edges[ei]
            if e.control:
                key = HandleKey(panel, 0, ei)
                old = handle_position(pattern, key)
                new = old + _local(pattern, panel, 6.0 * down)
                p0 = evaluate_edge(pattern.panels[panel], e, np.array([0.5]))[0]
                out = move_handle(pattern, key, new)
                p1 = evaluate_edge(out.panels[panel], out.panels[panel].edges[ei],
                                   np.array([0.5]))[0]
                return Edit(kind, out, [(panel, p0, p1)])
        return None
    if kind == "sleeve":
        cuffs = _cuffs(pattern)
        if not cuffs:
            return None
        moves = {}
        for panel, ei in cuffs:
            p = pattern.panels[panel]
            e = p.edges[ei]
            w = place_points(p, p.vertices[[e.start, e.end]])
            out = np.array([np.sign(w[:, 0].mean()), 0.0, 0.0])
            moves[(panel, e.start)] = moves[(panel, e.end)] = 8.0 * out
        return _move_points(pattern, moves, kind, cuffs)
    raise ValueError(f"unknown edit kind {kind!r}")


# ---- drapes (cached) --------------------------------------------------------------------

def drape_profile(profile: str):
    """(DrapeConfig, QualityThresholds or None, box-mesh edge cm) of the physics the
    edits are measured against: v1 the default drape (what the suite has always used),
    v2 dataset v2's profile at its build's 1.5 cm mesh (`drape.profiles`)."""
    from nsm_core.drape import DrapeConfig
    from nsm_core.drape.profiles import drape_settings

    if profile == "v1":
        return DrapeConfig(), None, 1.5
    cfg, thresholds = drape_settings(profile)
    return cfg, thresholds, 1.5


def _key(pattern: SewingPattern, profile: str = "v1") -> str:
    from nsm_core.pattern.io import pattern_to_dict

    cfg, thresholds, edge = drape_profile(profile)
    doc: dict = {"pattern": pattern_to_dict(pattern), "drape": asdict(cfg)}
    if profile != "v1":  # (v1's key is the one the cache has always had)
        doc.update(profile=profile, edge=edge, thresholds=asdict(thresholds))
    blob = json.dumps(doc, sort_keys=True, default=str)
    return hashlib.sha1(blob.encode()).hexdigest()[:20]


def drape(pattern: SewingPattern, cache: Path, sdf, profile: str = "v1"
          ) -> tuple[object, np.ndarray] | str:
    """(box mesh, draped positions (N, 3) cm) with the `profile`'s physics, or why the
    drape was not usable."""
    from nsm_core.drape import DrapeError, build_box_mesh, drape_pattern

    cfg, thresholds, edge = drape_profile(profile)
    path = cache / f"{_key(pattern, profile)}.npz"
    if path.is_file():
        with np.load(path) as z:
            reason = str(z["reason"])
            if reason:
                return reason
            return build_box_mesh(pattern, edge_length=edge), z["positions"]
    try:
        res = drape_pattern(pattern, config=cfg, edge_length=edge, signed_distance=sdf,
                            thresholds=thresholds)
        reason = "" if res.quality is None or res.quality.accepted else res.quality.reason
        pos, box = res.positions, res.box
    except DrapeError as exc:
        reason, pos, box = f"drape failed: {exc}", np.zeros((0, 3)), None
    cache.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp.npz")
    np.savez_compressed(tmp, positions=pos, reason=np.array(reason))
    tmp.replace(path)
    return reason if reason else (box, pos)


# ---- measuring --------------------------------------------------------------------------

def _locate(panel_of: np.ndarray, uv: np.ndarray, pos: np.ndarray, p: int, q: np.ndarray
            ) -> np.ndarray:
    """3D point (3,) cm at pattern point q (2,) of panel p: inverse-distance blend of the
    four nearest vertices of that panel in 2D."""
    on = np.nonzero(panel_of == p)[0]
    d = np.linalg.norm(uv[on] - q, axis=1)
    k = np.argsort(d)[:4]
    w = 1.0 / np.maximum(d[k], 1e-3)
    return (pos[on[k]] * w[:, None]).sum(0) / w.sum()


def _nsm_point(ro, panel: str, q: np.ndarray) -> np.ndarray:
    return _locate(ro.panel_id, ro.uv, np.asarray(ro.mesh.vertices), ro.panel_names.index(panel), q)


def _box_point(box, pos: np.ndarray, panel: str, q: np.ndarray) -> np.ndarray:
    return _locate(box.panel_vert_panel, box.panel_verts, pos[box.panel_vert_to_vertex],
                   box.panel_names.index(panel), q)


def measure(edit: Edit, before: tuple, after: tuple, nsm_before, nsm_after) -> dict:
    """One edit's row (module docstring)."""
    box0, pos0 = before
    box1, pos1 = after
    phys = np.array([_box_point(box1, pos1, pn, b) - _box_point(box0, pos0, pn, a)
                     for pn, a, b in edit.region])
    nsm = np.array([_nsm_point(nsm_after, pn, b) - _nsm_point(nsm_before, pn, a)
                    for pn, a, b in edit.region])
    # Per point, then pooled: a symmetric edit moves the two sides opposite ways, so a
    # mean vector would cancel out.
    size = float(np.sqrt(np.mean(np.einsum("ij,ij->i", phys, phys))))
    tracking = (float(np.einsum("ij,ij->", nsm, phys) / np.einsum("ij,ij->", phys, phys))
                if size >= MIN_PHYSICS_MOVE_CM else None)
    gt = box1.to_trimesh(pos1)
    mesh = nsm_after.mesh
    dist = metrics.surface_distances(gt, mesh, P95_SAMPLES)
    nv = len(mesh.vertices)
    return {"tracking": tracking, "physics_move_cm": size,
            "nsm_move_cm": float(np.sqrt(np.mean(np.einsum("ij,ij->i", nsm, nsm)))),
            "p95_cm": float(np.percentile(dist, 95)),
            "inside": metrics.inside_share(mesh),
            "inside_raw": (nsm_after.safety.inside_before / nv) if nsm_after.safety else None,
            "crossing": metrics.self_crossing_edges(mesh),
            "max_edge": metrics.max_edge_ratio(mesh)}


def summarise(rows: list[dict]) -> dict:
    """Per edit kind: n, share tracked within TRACK_BAND, median tracking, worst p95,
    worst inside share, crossings and max-edge ratio (max)."""
    out = {}
    for kind in KINDS + ("none",):
        mine = [r for r in rows if r["kind"] == kind and "error" not in r]
        if not mine:
            continue
        tr = [r["tracking"] for r in mine if r.get("tracking") is not None]
        lo, hi = TRACK_BAND
        out[kind] = {
            "n": len(mine), "n_tracked": len(tr),
            "tracked_share": (float(np.mean([lo <= t <= hi for t in tr])) if tr else None),
            "tracking_median": float(np.median(tr)) if tr else None,
            "p95_max_cm": max(r["p95_cm"] for r in mine),
            "p95_median_cm": float(np.median([r["p95_cm"] for r in mine])),
            "inside_max": max(r["inside"] for r in mine),
            "inside_raw_max": max((r["inside_raw"] or 0.0) for r in mine),
            "crossing_max": max(r["crossing"] for r in mine),
            "max_edge_max": max(r["max_edge"] for r in mine)}
    return out


def run(types: list[str], kinds: list[str], cache: Path, log=print,
        model_dir: Path | None = None, profile: str = "v1") -> dict:
    """Every garment × edit against `profile`'s physics, meshed by the model in
    `model_dir` (default the shipped one; a model with profile input previews `profile`):
    the rows and the per-kind summary."""
    import torch

    from nsm_core.body import load_body
    from nsm_core.drape import MeshSignedDistance
    from nsm_core.pipeline import GarmentModel

    torch.set_num_threads(1)
    model = (GarmentModel.from_run(model_dir, threads=1) if model_dir
             else GarmentModel.from_assets(threads=1))

    def nsm(pattern: SewingPattern):
        return model.mesh(pattern, profile=profile).readout

    sdf = MeshSignedDistance.from_trimesh(load_body(kind="collision"))
    rows = []
    t_start = time.perf_counter()
    for t in types:
        ti = templates.TEMPLATE_TYPES.index(t)
        for k in range(BASE_TRIES):
            # the next design of the type when the drape filter rejects this one
            base = templates.sample(t, np.random.default_rng([SEED, ti] + [k] * (k > 0)))
            before = drape(base, cache, sdf, profile)
            if not isinstance(before, str):
                break
            log(f"{t}: base drape {k} unusable ({before})")
        if isinstance(before, str):
            rows.append({"type": t, "kind": "none", "error": before})
            continue
        nsm_before = nsm(base)
        # the unedited garment itself: how close the model is before anything moves
        rows.append({"type": t, "kind": "none",
                     "p95_cm": float(np.percentile(metrics.surface_distances(
                         before[0].to_trimesh(before[1]), nsm_before.mesh, P95_SAMPLES), 95)),
                     "inside": metrics.inside_share(nsm_before.mesh),
                     "inside_raw": nsm_before.safety.inside_before / len(nsm_before.mesh.vertices),
                     "crossing": metrics.self_crossing_edges(nsm_before.mesh),
                     "max_edge": metrics.max_edge_ratio(nsm_before.mesh), "tracking": None})
        for kind in kinds:
            try:
                edit = make_edit(base, kind)
            except Exception as exc:  # noqa: BLE001 — an edit the pattern refuses: a row
                rows.append({"type": t, "kind": kind, "error": f"edit: {exc}"})
                continue
            if edit is None:
                continue
            after = drape(edit.pattern, cache, sdf, profile)
            if isinstance(after, str):
                rows.append({"type": t, "kind": kind, "error": after})
                log(f"{t} {kind}: drape unusable ({after})")
                continue
            try:
                row = measure(edit, before, after, nsm_before, nsm(edit.pattern))
            except Exception as exc:  # noqa: BLE001 — report, keep going
                rows.append({"type": t, "kind": kind, "error": f"{type(exc).__name__}: {exc}"})
                continue
            row.update({"type": t, "kind": kind})
            rows.append(row)
            tr = "—" if row["tracking"] is None else f"{row['tracking']:.2f}"
            log(f"{t:24s} {kind:10s} tracking {tr:>5s} (physics {row['physics_move_cm']:.1f} cm)"
                f"  p95 {row['p95_cm']:.2f} cm  inside {row['inside']:.3f} "
                f"(raw {row['inside_raw']:.3f})  crossing {row['crossing']}  "
                f"max edge {row['max_edge']:.1f}  [{time.perf_counter() - t_start:.0f} s]")
    return {"units": "cm; tracking is a ratio", "seed": SEED, "types": types, "kinds": kinds,
            "model": str(model_dir or "assets/model"), "profile": profile,
            "track_band": TRACK_BAND, "rows": rows, "summary": summarise(rows),
            "seconds": round(time.perf_counter() - t_start, 1)}


def format_summary(report: dict) -> str:
    """The per-kind table (as in docs/model.md)."""
    head = (f"{'kind':<11} {'n':>3} {'in 80–120 %':>11} {'median':>7} {'p95 max':>8} "
            f"{'inside':>7} {'raw':>6} {'cross':>6} {'edge':>5}")
    lines = [head]
    for kind, s in report["summary"].items():
        share = "—" if s["tracked_share"] is None else f"{s['tracked_share'] * 100:.0f} %"
        med = "—" if s["tracking_median"] is None else f"{s['tracking_median']:.2f}"
        lines.append(f"{kind:<11} {s['n']:>3} {share:>11} {med:>7} {s['p95_max_cm']:>8.2f} "
                     f"{s['inside_max']:>7.3f} {s['inside_raw_max']:>6.3f} "
                     f"{s['crossing_max']:>6d} {s['max_edge_max']:>5.1f}")
    errors = [r for r in report["rows"] if "error" in r]
    if errors:
        lines.append(f"{len(errors)} edit(s) not measured: "
                     + "; ".join(f"{r['type']} {r['kind']}: {r['error']}" for r in errors[:4]))
    lines.append(f"{report['seconds']} s")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Command line: the per-edit log on stderr, the summary table (or --json) on stdout."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true",
                    help=f"{len(QUICK_TYPES)} garments, kinds {', '.join(QUICK_KINDS)}")
    ap.add_argument("--types", nargs="+", default=None, help="only these garment types")
    ap.add_argument("--kinds", nargs="+", default=None, choices=KINDS, help="only these edits")
    ap.add_argument("--cache", default=str(CACHE), help=f"drape cache (default {CACHE})")
    ap.add_argument("--model", type=Path, default=None,
                    help="model folder (default: the shipped assets/model)")
    ap.add_argument("--profile", choices=PROFILES, default="v1",
                    help="physics to measure against: v1 (default, the drape the suite has "
                         "always used) or v2 (dataset v2's: at rest, self-contact, pre-drape)")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    a = ap.parse_args(argv)
    types = a.types or list(QUICK_TYPES if a.quick else templates.BASE_TYPES + UNSEEN)
    kinds = a.kinds or list(QUICK_KINDS if a.quick else KINDS)
    report = run(types, kinds, Path(a.cache), log=lambda m: print(m, file=sys.stderr),
                 model_dir=a.model, profile=a.profile)
    if a.json:
        print(json.dumps(report))
    else:
        print(format_summary(report))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
