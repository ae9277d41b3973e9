"""Evaluation in the paper's layout: Table 3 (accuracy per garment category) and Table 4
(the loss ablation), on a built dataset's test split.

For every test garment the model meshes the pattern twice — with masks rasterised from
the pattern's own outlines and with the PCA⁻¹ masks of its embedding — and each mesh is
compared with the ground truth, the draped box mesh (`box.to_trimesh(positions)`, its
panel ids and pattern UVs). All distances are in cm.

- **Chamfer**: mean of the two directed point-to-surface distances (5000 surface samples
  each way). `metrics.chamfer_points` (point cloud to point cloud, 20 000 samples each) is
  reported as `chamfer_points`: it reads 0.3–0.45 cm even for two identical garments, because two
  independent samplings of one surface are that far apart, which would swamp the
  differences we want to see.
- **P2S**: mean distance from points sampled on the prediction to the true surface.
- **MGLE**: `metrics.mgle`, 20 corresponding points (same panel, nearest pattern point).
- **Normal error** (`normal_deg`): `metrics.normal_error`, the mean angle between the
  vertex normals of 2000 corresponding points, degrees: folds and creases in the wrong
  place show here long before they move the distances.
- **Readout checks**: seam closure (distance between the two vertices of every stitched
  pair), the same before the readout closed the seams (`seam_raw_*`: how far apart the
  decoder's maps put the two sides), vertices with NaN coordinates, and whether
  per-vertex pattern UVs are present.

Design spaces (`--space`): "v1" is dataset v1's sampler (`data/garments/`), "v2" the
design-space v2 records (own, edits, gpg: `data/garments_v2/`); a report covers the
records of the spaces asked for and gives the rows of each (`by_space`).

Categories group our 19 types as the paper's dataset does: every `tee*` is a t-shirt,
`wb_dress*` a dress, `skirt_waistband` a skirt, `wb_jumpsuit*` a jumpsuit, `wb_pants*`
pants. Category rows and "All" cover the base types; "unseen" covers `UNSEEN_TYPES`.
"""

from __future__ import annotations

import json
import logging
import math
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import trimesh

from . import metrics
from .data.dataset import select_records
from .readout import ReadoutMesh, readout
from .templates import BASE_TYPES, TEMPLATE_TYPES, UNSEEN_TYPES
from .templates.space import DESIGN_SPACES

if TYPE_CHECKING:
    from .model.losses import LossWeights

CATEGORIES: tuple[str, ...] = ("t-shirt", "jacket", "dress", "skirt", "jumpsuit", "pants")
logger = logging.getLogger(__name__)

ALL_ROW = "All"
UNSEEN_ROW = "unseen"
MASK_SOURCES: tuple[str, ...] = ("pattern", "pca")
METRICS: tuple[str, ...] = ("chamfer", "p2s", "mgle")
# Beside the paper's three: the point-cloud Chamfer and the normal error (degrees).
SHAPE_EXTRAS: tuple[str, ...] = ("chamfer_points", "normal_deg")
# Surface checks of the read-out mesh itself: share of vertices inside the body (signed
# distance < 0; `_raw`: before the readout's safety net pushed them out) and the welded
# max-edge ratio (spikes, tears).
SURFACE_CHECKS: tuple[str, ...] = ("body_contact", "body_contact_raw", "max_edge_ratio")
SURFACE_SAMPLES = 5000  # per direction, for P2S and the surface Chamfer
DEFAULT_DATA = Path(__file__).resolve().parents[1] / "data" / "garments"
DEFAULT_DATA_V2 = DEFAULT_DATA.with_name("garments_v2")
# `nsm eval --space`: the record spaces of each (all: every record).
SPACES: dict[str, tuple[str, ...]] = {"v1": ("v1",), "v2": DESIGN_SPACES}


def space_group(space: str) -> str:
    """'v1' or 'v2' for a record's design space ('v1', 'own', 'edits', 'gpg')."""
    return next((g for g, members in SPACES.items() if space in members), space)

# Type-name prefixes of each category, checked in this order ("wb_" types first, so that
# e.g. wb_pants_straight is pants, not matched by any other rule).
_PREFIXES: tuple[tuple[str, str], ...] = (
    ("wb_dress", "dress"), ("wb_jumpsuit", "jumpsuit"), ("wb_pants", "pants"),
    ("tee", "t-shirt"), ("jacket", "jacket"), ("dress", "dress"), ("skirt", "skirt"),
    ("jumpsuit", "jumpsuit"), ("pants", "pants"),
)


def category_of(garment_type: str) -> str:
    """The paper's garment category (one of CATEGORIES) of one of our template types."""
    for prefix, cat in _PREFIXES:
        if garment_type.startswith(prefix):
            return cat
    raise ValueError(f"garment type '{garment_type}' is in no category")


def category_types(types: Iterable[str] = TEMPLATE_TYPES) -> dict[str, list[str]]:
    """{category: the given types in it}, every category present (possibly empty)."""
    out: dict[str, list[str]] = {c: [] for c in CATEGORIES}
    for t in types:
        out[category_of(t)].append(t)
    return out


def row_types() -> dict[str, list[str]]:
    """Table 3's rows → the types they average over: categories and All over the base
    types, `unseen` over UNSEEN_TYPES."""
    rows = category_types(BASE_TYPES)
    rows[ALL_ROW] = list(BASE_TYPES)
    rows[UNSEEN_ROW] = list(UNSEEN_TYPES)
    return rows


# ---- one mesh against the ground truth -------------------------------------------------

def seam_gaps(ro: ReadoutMesh) -> np.ndarray:
    """(K,) distance, cm, between the two vertices of every stitched pair of a readout."""
    if len(ro.seam_pairs) == 0:
        return np.zeros(0)
    v = np.asarray(ro.mesh.vertices)
    return np.linalg.norm(v[ro.seam_pairs[:, 0]] - v[ro.seam_pairs[:, 1]], axis=1)


def raw_seam_gaps(ro: ReadoutMesh) -> np.ndarray:
    """(K,) cm: each stitched pair's distance before the readout closed the seams."""
    return ro.raw_seam_gaps if ro.raw_seam_gaps is not None else seam_gaps(ro)


def uv_present(ro: ReadoutMesh) -> bool:
    """True when every vertex carries a finite pattern UV (V, 2) and they are not all equal."""
    uv = None if ro.uv is None else np.asarray(ro.uv)
    return bool(uv is not None and uv.shape == (len(ro.mesh.vertices), 2)
                and np.isfinite(uv).all() and np.ptp(uv) > 0)


def score_mesh(pred: trimesh.Trimesh, pred_panel: np.ndarray, pred_uv: np.ndarray,
               gt: trimesh.Trimesh, gt_panel: np.ndarray, gt_uv: np.ndarray,
               seed: int = 0, n: int = SURFACE_SAMPLES) -> dict[str, float]:
    """Chamfer (surface, symmetric), P2S, MGLE and the point-cloud Chamfer, cm; the
    normal error, degrees."""
    p2s = metrics.point_to_surface(pred, gt, n, seed)
    back = metrics.point_to_surface(gt, pred, n, seed + 1)
    return {"chamfer": 0.5 * (p2s + back), "p2s": p2s,
            "mgle": metrics.mgle(pred, pred_panel, pred_uv, gt, gt_panel, gt_uv, seed=seed),
            "chamfer_points": metrics.chamfer_points(pred, gt, seed=seed),
            "normal_deg": metrics.normal_error(pred, pred_panel, pred_uv, gt, gt_panel, gt_uv,
                                               seed=seed)}


def score_readout(ro: ReadoutMesh, gt: trimesh.Trimesh, gt_panel: np.ndarray,
                  gt_uv: np.ndarray, seed: int = 0) -> tuple[dict, np.ndarray]:
    """(scores, seam gaps (K,) cm) of one read-out mesh; NaN metrics when it has NaNs."""
    v = np.asarray(ro.mesh.vertices)
    nan = int((~np.isfinite(v)).any(axis=1).sum())
    out: dict = {"nan_vertices": nan, "uv_present": uv_present(ro),
                 "vertices": len(v), "faces": len(ro.mesh.faces)}
    if nan:  # the metrics would be NaN or fail; count the garment, do not score it
        out.update(dict.fromkeys(METRICS + SHAPE_EXTRAS + SURFACE_CHECKS, math.nan))
    else:
        out.update(score_mesh(ro.mesh, ro.panel_id, ro.uv, gt, gt_panel, gt_uv, seed))
        out["body_contact"] = metrics.inside_share(ro.mesh)
        out["body_contact_raw"] = (ro.safety.inside_before / len(v) if ro.safety is not None
                                   else out["body_contact"])
        out["max_edge_ratio"] = metrics.max_edge_ratio(ro.mesh)
    gaps = seam_gaps(ro)
    out["seam_median"] = float(np.median(gaps)) if len(gaps) else 0.0
    out["seam_p95"] = float(np.percentile(gaps, 95)) if len(gaps) else 0.0
    return out, gaps


# ---- garments and the whole split ------------------------------------------------------

@dataclass
class GarmentScore:
    """One garment's scores per mask source ('pattern', 'pca', 'oracle@R'), cm."""

    id: str
    type: str
    scores: dict[str, dict] = field(default_factory=dict)
    space: str = "v1"  # the record's design space
    profile: str = "v1"  # the drape profile of the record's folder (what it is scored on)
    gaps: dict[str, np.ndarray] = field(default_factory=dict)
    raw_gaps: dict[str, np.ndarray] = field(default_factory=dict)
    mask_iou: float | None = None
    readout_ms: dict[str, float] = field(default_factory=dict)
    error: str | None = None

    @property
    def category(self) -> str:
        """The garment's Table 3 category."""
        return category_of(self.type)

    def to_dict(self) -> dict:
        """JSON-friendly summary (no per-pair arrays)."""
        return _clean({"id": self.id, "type": self.type, "space": self.space,
                       "profile": self.profile, "category": self.category,
                       "unseen": self.type in UNSEEN_TYPES, "mask_iou": self.mask_iou,
                       "readout_ms": self.readout_ms, "error": self.error, **self.scores})


def evaluate_garment(model, garment, sources: Sequence[str] = MASK_SOURCES,
                     oracle_res: Sequence[int] = (), frames=None, seed: int = 0,
                     profile: str | None = None) -> GarmentScore:
    """Scores of one dataset garment: the model's mesh per mask source (model may be None)
    as draped with `profile` (the garment's folder's: a model with profile input is scored
    on the physics the garment was draped with) and, per R in `oracle_res`, the readout of
    its ground-truth maps baked at R²."""
    from .pipeline import mask_agreement
    from .uv import bake_garment

    rec = garment.record
    res = GarmentScore(rec.id, rec.type)
    box, pos = garment.box, garment.positions
    gt = box.to_trimesh(pos)
    try:
        if model is not None:
            for src in sources:
                r = model.mesh(garment.pattern, masks=src, profile=profile)
                res.scores[src], res.gaps[src] = score_readout(r.readout, gt, box.panel_id,
                                                               box.uv, seed)
                res.raw_gaps[src] = raw_seam_gaps(r.readout)
                res.readout_ms[src] = r.timings["readout_ms"]
            iou = mask_agreement(garment.pattern, model.encoder, model.res, model.frames)
            res.mask_iou = float(np.mean(list(iou.values()))) if iou else None
        for R in oracle_res:
            baked = bake_garment(garment.pattern, box, pos, int(R), frames, normals=False)
            t0 = time.perf_counter()
            ro = readout(garment.pattern, {s: m.position for s, m in baked.items()},
                         {s: m.mask for s, m in baked.items()}, frames)
            key = f"oracle@{int(R)}"
            res.readout_ms[key] = (time.perf_counter() - t0) * 1e3
            res.scores[key], res.gaps[key] = score_readout(ro, gt, box.panel_id, box.uv, seed)
            res.raw_gaps[key] = raw_seam_gaps(ro)
    except Exception as exc:  # noqa: BLE001 — one bad garment must not end the table
        res.error = f"{type(exc).__name__}: {exc}"
    return res


def _nanmean(values: list[float | None]) -> float | None:
    a = np.asarray([v for v in values if v is not None], dtype=np.float64)
    a = a[np.isfinite(a)]
    return float(a.mean()) if len(a) else None


def aggregate(scores: list[GarmentScore], source: str) -> dict:
    """A row's numbers for one source: mean Chamfer/P2S/MGLE and surface checks (mean,
    max; garments with a welded edge > 4× the median) over its garments, seam gaps
    pooled over every stitched pair (median, p95), NaN vertices summed, UVs on all."""
    have = [s for s in scores if source in s.scores]
    out: dict = {"n": len(have)}
    for k in METRICS + SHAPE_EXTRAS + SURFACE_CHECKS:
        out[k] = _nanmean([s.scores[source].get(k) for s in have])
    for k in SURFACE_CHECKS:
        vals = [x for s in have if (x := s.scores[source].get(k)) is not None
                and math.isfinite(x)]
        out[k + "_max"] = float(max(vals)) if vals else None
    edges = [s.scores[source].get("max_edge_ratio") for s in have]
    out["max_edge_over_4"] = int(sum(1 for x in edges if x is not None and x > 4.0))
    gaps = np.concatenate([s.gaps[source] for s in have]) if have else np.zeros(0)
    out["seam_median"] = float(np.median(gaps)) if len(gaps) else None
    out["seam_p95"] = float(np.percentile(gaps, 95)) if len(gaps) else None
    raw_each = [s.raw_gaps.get(source, s.gaps[source]) for s in have]
    raw = np.concatenate(raw_each) if raw_each else np.zeros(0)
    out["seam_raw_median"] = float(np.median(raw)) if len(raw) else None
    out["seam_raw_p95"] = float(np.percentile(raw, 95)) if len(raw) else None
    out["nan_vertices"] = int(sum(s.scores[source]["nan_vertices"] for s in have))
    out["uv_present"] = bool(have) and all(s.scores[source]["uv_present"] for s in have)
    ms = [s.readout_ms[source] for s in have if source in s.readout_ms]
    out["readout_ms_median"] = float(np.median(ms)) if ms else None
    return out


def _row(scores: list[GarmentScore], types: list[str], sources: Sequence[str]) -> dict:
    mine = [s for s in scores if s.type in set(types)]
    ious = [s.mask_iou for s in mine if s.mask_iou is not None]
    row = {"n": len(mine), "types": sorted({s.type for s in mine})}
    for src in sources:
        row[src] = aggregate(mine, src)
    row["mask_iou"] = float(np.mean(ious)) if ious else None
    row["mask_iou_min"] = float(np.min(ious)) if ious else None
    return row


def build_report(scores: list[GarmentScore], sources: Sequence[str]) -> dict:
    """Table 3 rows, unseen-by-category rows and the overall readout block from scores."""
    ok = [s for s in scores if s.error is None]
    rows = {name: _row(ok, types, sources) for name, types in row_types().items()}
    unseen = {c: _row(ok, ts, sources) for c, ts in category_types(UNSEEN_TYPES).items() if ts}
    overall = {}
    for src in sources:
        a = aggregate(ok, src)
        overall[src] = {"seam_median": a["seam_median"], "seam_p95": a["seam_p95"],
                        "seam_raw_median": a["seam_raw_median"],
                        "seam_raw_p95": a["seam_raw_p95"],
                        "nan_vertices": a["nan_vertices"], "uv_present": a["uv_present"],
                        "readout_ms_median": a["readout_ms_median"],
                        **{k: a[k] for k in ("body_contact", "body_contact_raw",
                                             "body_contact_max", "body_contact_raw_max",
                                             "max_edge_ratio", "max_edge_ratio_max",
                                             "max_edge_over_4")}}
    return {"rows": rows, "unseen_by_category": unseen, "readout": overall,
            "failures": [{"id": s.id, "type": s.type, "error": s.error}
                         for s in scores if s.error is not None]}


def evaluate(model, dataset, split: str = "test", types: Sequence[str] | None = None,
             limit: int | None = None, oracle_res: Sequence[int] = (), progress: bool = True,
             seed: int = 0, frames=None, spaces: Sequence[str] | None = None) -> dict:
    """The whole Table 3 report (a JSON-friendly dict) of `model` (a GarmentModel, or None
    for ground-truth readouts only) on a GarmentDataset split (or several datasets': a
    list), of the records in design `spaces` (default all); `by_space` holds the rows
    (categories, All, unseen) of each space group (v1, v2) the records come from."""
    from tqdm import tqdm

    from .uv import load_frames

    t0 = time.perf_counter()
    frames = frames or (model.frames if model is not None else load_frames())
    sources = (list(MASK_SOURCES) if model is not None else []) + \
        [f"oracle@{int(r)}" for r in oracle_res]
    datasets = list(dataset) if isinstance(dataset, (list, tuple)) else [dataset]
    recs = [(ds, r) for ds in datasets for r in select_records(ds, split, types, limit, spaces)]
    scores = []
    for ds, rec in tqdm(recs, desc=f"eval {split}", unit="garment", disable=not progress):
        try:
            g = ds.load(rec)
        except Exception as exc:  # noqa: BLE001 — a garment whose box mesh changed, say
            scores.append(GarmentScore(rec.id, rec.type, space=rec.space,
                                       profile=ds.profile,
                                       error=f"{type(exc).__name__}: {exc}"))
            continue
        scores.append(evaluate_garment(model, g, MASK_SOURCES, oracle_res, frames, seed,
                                       ds.profile))
        scores[-1].space, scores[-1].profile = rec.space, ds.profile
    report = build_report(scores, sources)
    groups = sorted({space_group(s.space) for s in scores})
    report["by_space"] = {
        g: build_report([s for s in scores if space_group(s.space) == g], sources)["rows"]
        for g in groups}
    report.update({
        "split": split, "res": None if model is None else int(model.res),
        # The drape profiles D tells apart ([] for one learnt physics): each garment is
        # meshed in its own folder's profile.
        "model_profiles": list(getattr(model, "profiles", ())),
        "sources": sources, "units": "cm", "n_garments": len(recs),
        "n_scored": sum(s.error is None for s in scores), "limit_per_type": limit,
        "categories": category_types(TEMPLATE_TYPES), "row_types": row_types(),
        "garments": [s.to_dict() for s in scores],
        "seconds": round(time.perf_counter() - t0, 1),
    })
    return _clean(report)


def _clean(obj):
    """NaN/inf → None and numpy scalars → Python, recursively (strict JSON)."""
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if isinstance(obj, (np.floating, float)):
        f = float(obj)
        return f if math.isfinite(f) else None
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


# ---- text tables ------------------------------------------------------------------------

def _f(v, width: int = 7, digits: int = 3) -> str:
    return f"{'—':>{width}}" if v is None else f"{v:{width}.{digits}f}"


def format_table(report: dict, title: str = "") -> str:
    """Table 3 as text: one line per row, Chamfer/P2S/MGLE per source (cm), normal error
    (degrees), share of vertices inside the body (%), worst welded max-edge ratio, mask IoU."""
    sources = report["sources"]
    head = f"{'category':<10} {'n':>4}"
    sub = f"{'':<10} {'':>4}"
    for src in sources:
        label = {"pattern": "pattern masks", "pca": "PCA⁻¹ masks"}.get(src, src)
        head += f" | {label:^46}"
        sub += (f" | {'Chamfer':>7} {'P2S':>7} {'MGLE':>7} {'normal°':>7} {'inside%':>7} "
                f"{'edge×':>6}")
    if "pca" in sources:
        head += f" | {'mask':>6}"
        sub += f" | {'IoU':>6}"
    lines = [title] if title else []
    lines += [head, sub, "-" * len(sub)]
    for name, row in report["rows"].items():
        if name == UNSEEN_ROW:
            lines.append("-" * len(sub))
        line = f"{name:<10} {row['n']:>4}"
        for src in sources:
            a = row[src]
            contact = None if a.get("body_contact") is None else 100 * a["body_contact"]
            line += " | " + " ".join(_f(a[k]) for k in METRICS) + " " \
                + _f(a.get("normal_deg"), 7, 2) + " " + _f(contact, 7, 2) \
                + " " + _f(a.get("max_edge_ratio_max"), 6, 1)
        if "pca" in sources:
            line += " | " + _f(row["mask_iou"], 6)
        lines.append(line)
    lines.append("")
    lines.append("readout (all scored garments): seam closure median / p95 cm (before the "
                 "readout closed them), NaN vertices, pattern UVs, readout ms (median)")
    for src, a in report["readout"].items():
        lines.append(f"  {src:<12} {_f(a['seam_median'], 6)} / {_f(a['seam_p95'], 6)} "
                     f"({_f(a.get('seam_raw_median'), 0)} / {_f(a.get('seam_raw_p95'), 0)})   "
                     f"NaN {a['nan_vertices']}   UVs {'yes' if a['uv_present'] else 'NO'}   "
                     f"{_f(a['readout_ms_median'], 6, 1)} ms")
        if a.get("body_contact") is not None:
            lines.append(f"  {'':<12} inside the body: mean {100 * a['body_contact']:.2f} %, "
                         f"max {100 * a['body_contact_max']:.2f} % (before the safety net "
                         f"{100 * a['body_contact_raw']:.2f} % / "
                         f"{100 * a['body_contact_raw_max']:.2f} %); welded max edge ÷ "
                         f"median: max {a['max_edge_ratio_max']:.1f}, "
                         f"{a['max_edge_over_4']} garment(s) over 4")
    if report.get("unseen_by_category"):
        parts = []
        for c, row in report["unseen_by_category"].items():
            a = row[sources[0]] if sources else {}
            parts.append(f"{c} (n={row['n']}): {_f(a.get('chamfer'), 0)}")
        lines.append(f"unseen by category, Chamfer ({sources[0]}): " + "; ".join(parts))
    if len(report.get("by_space", {})) > 1 and sources:
        for g, rows in report["by_space"].items():
            row = rows[ALL_ROW]
            a = row[sources[0]]
            contact = None if a.get("body_contact") is None else 100 * a["body_contact"]
            edge = _f(a.get("max_edge_ratio_max"), 0, 1)
            lines.append(f"design space {g} (n={row['n']}, {sources[0]}): Chamfer / P2S / "
                         f"MGLE {' / '.join(_f(a[k], 0) for k in METRICS)} cm, inside "
                         f"{_f(contact, 0, 2)} %, max edge× {edge}")
    if report["failures"]:
        lines.append(f"{len(report['failures'])} garment(s) failed: "
                     + "; ".join(f"{f['id']}: {f['error']}" for f in report["failures"][:5]))
    lines.append(f"{report['n_scored']}/{report['n_garments']} garments of the "
                 f"{report['split']} split, distances in cm (Chamfer: symmetric surface "
                 f"distance; P2S: prediction → truth), {report['seconds']} s")
    return "\n".join(lines)


# ---- Table 4: the loss ablation --------------------------------------------------------

def ablation_rows(weights: LossWeights | None = None) -> list[tuple[str, str, LossWeights]]:
    """(folder, label, LossWeights) of Table 4's four rows: L_rec; + L_inn; + L_int; + L_nor,
    each term at its weight in `weights` once it is on (default: the paper's)."""
    from .model.losses import LossWeights

    d = weights or LossWeights()
    return [("rec", "L_rec", LossWeights(d.rec, 0.0, 0.0, 0.0)),
            ("rec_inn", "+ L_inn", LossWeights(d.rec, d.inn, 0.0, 0.0)),
            ("rec_inn_int", "+ L_int", LossWeights(d.rec, d.inn, d.int, 0.0)),
            ("full", "+ L_nor (full)", LossWeights(d.rec, d.inn, d.int, d.nor))]


def ablation_run_dir(out: Path, folder: str, seed: int, seeds: Sequence[int]) -> Path:
    """`out/<row>` for the first training seed, `out/<row>_seed<k>` for each further one."""
    return out / folder if seed == seeds[0] else out / f"{folder}_seed{seed}"


# Table 4's figures per row (All row unless `unseen_`), which `ablation_summary` spreads.
ABLATION_FIGURES: tuple[str, ...] = ("chamfer", "p2s", "mgle", "normal_deg", "seam_raw_median",
                                     "seam_raw_p95", "max_edge_ratio", "unseen_chamfer")


def _ablation_figures(rep: dict) -> dict[str, float | None]:
    a = rep["rows"][ALL_ROW]["pattern"]
    u = rep["rows"][UNSEEN_ROW]["pattern"]
    out = {k: a.get(k) for k in ABLATION_FIGURES if not k.startswith("unseen_")}
    out["unseen_chamfer"] = u.get("chamfer")
    return out


def ablation_summary(by_seed: dict[int, dict]) -> dict[str, dict]:
    """{figure: {mean, min, max, values}} over one row's per-seed reports: the spread
    over training seeds is the noise a row-to-row difference must beat."""
    figs = [_ablation_figures(rep) for rep in by_seed.values()]
    out = {}
    for k in ABLATION_FIGURES:
        vals = [float(v) for f in figs if (v := f[k]) is not None]
        out[k] = {"mean": float(np.mean(vals)) if vals else None,
                  "min": float(min(vals)) if vals else None,
                  "max": float(max(vals)) if vals else None, "values": vals}
    return out


def ablation_noise(summary: dict[str, dict]) -> dict[str, float | None]:
    """Per figure, the largest half-range over seeds of any row (the seed noise)."""
    out: dict[str, float | None] = {}
    for k in ABLATION_FIGURES:
        spreads = [0.5 * (r[k]["max"] - r[k]["min"]) for r in summary.values()
                   if len(r[k]["values"]) > 1]
        out[k] = float(max(spreads)) if spreads else None
    return out


def training_finished(run: Path, epochs: int, weights, res: int) -> bool:
    """True when `run` holds a finished training of ≥ `epochs` epochs with these weights
    and resolution (train() writes train_config.json after its last epoch)."""
    cfg_path, model_path = run / "train_config.json", run / "model.pt"
    if not (cfg_path.is_file() and model_path.is_file()):
        return False
    try:
        cfg = json.loads(cfg_path.read_text())
    except (OSError, ValueError):
        return False
    return (int(cfg.get("epochs", -1)) >= epochs and int(cfg.get("res", -1)) == res
            and cfg.get("weights") == weights.to_dict())


def run_ablation(data: str | Path, out: str | Path, epochs: int = 3, res: int = 64,
                 batch: int = 8, lr: float = 1e-3, seed: int = 0, threads: int | None = 1,
                 max_steps: int | None = None, split: str = "test",
                 types: Sequence[str] | None = None, limit: int | None = None,
                 progress: bool = True, log: Callable[[str], None] | None = None,
                 weights: LossWeights | None = None, seeds: Sequence[int] | None = None
                 ) -> dict:
    """Train the four loss settings briefly (once per training seed in `seeds`, default
    [seed]) into `out/<row>` (`ablation_run_dir`; finished runs are skipped, interrupted
    ones resume) and evaluate each with evaluation seed `seed`; returns {"rows": {label:
    report of the first seed}, "summary": {label: figures over seeds}, "noise", ...}."""
    from .data import GarmentDataset
    from .model import train as train_mod
    from .pipeline import GarmentModel

    log = log or logger.info
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    seeds = list(seeds) if seeds else [seed]
    dataset = GarmentDataset(data)
    reports, trained, summary = {}, {}, {}
    for folder, label, w in ablation_rows(weights):
        by_seed = {}
        for s in seeds:
            run = ablation_run_dir(out, folder, s, seeds)
            key = label if len(seeds) == 1 else f"{label} (seed {s})"
            if training_finished(run, epochs, w, res):
                log(f"{key}: {run} already trained for {epochs} epochs; evaluating it")
                trained[key] = False
            else:
                log(f"{key}: training {epochs} epoch(s) into {run}")
                train_mod.train(train_mod.TrainConfig(
                    data=str(data), out=str(run), res=res, epochs=epochs, batch=batch, lr=lr,
                    seed=s, threads=threads, weights=w, max_steps=max_steps),
                    progress=progress, log=log)
                trained[key] = True
            model = GarmentModel.from_run(run, threads=threads)
            rep = evaluate(model, dataset, split, types, limit, progress=progress, seed=seed)
            rep["run"] = str(run)
            rep["weights"] = w.to_dict()
            rep["train_seed"] = s
            by_seed[s] = rep
        reports[label] = by_seed[seeds[0]]
        summary[label] = ablation_summary(by_seed)
    return {"epochs": epochs, "res": res, "max_steps": max_steps, "out": str(out),
            "seeds": seeds, "trained_now": trained, "rows": reports, "summary": summary,
            "noise": ablation_noise(summary),
            "weights": (weights.to_dict() if weights is not None else None)}


def format_ablation(ab: dict) -> str:
    """Table 4 as text: per loss setting, All-row Chamfer/P2S/MGLE, normal error and the
    raw seam gap (mean over training seeds), and the seed noise under them."""
    steps = f", at most {ab['max_steps']} steps per epoch" if ab.get("max_steps") else ""
    seeds = ab.get("seeds") or [0]
    lines = [(f"Table 4 (loss ablation): each model trained {ab['epochs']} epoch(s) at "
              f"{ab['res']}²{steps}, training seed(s) {', '.join(map(str, seeds))} — not the "
              f"paper's schedule; compare rows, not absolute values with the paper")]
    if ab.get("weights"):
        lines.append("term weights once on: " + ", ".join(f"{k} {v:g}"
                                                        for k, v in ab["weights"].items()))
    lines.append(f"{'losses':<16} | {'Chamfer':>7} {'P2S':>7} {'MGLE':>7} {'normal°':>7} | "
                 f"{'raw seam':>8} {'p95':>6} | {'edge×':>6} | {'unseen Ch.':>10}")
    lines.append("-" * len(lines[-1]))

    def row(label: str, fig: dict) -> str:
        return (f"{label:<16} | {_f(fig['chamfer'])} {_f(fig['p2s'])} {_f(fig['mgle'])} "
                f"{_f(fig['normal_deg'], 7, 2)} | {_f(fig['seam_raw_median'], 8)} "
                f"{_f(fig['seam_raw_p95'], 6)} | {_f(fig['max_edge_ratio'], 6, 2)} | "
                f"{_f(fig['unseen_chamfer'], 10)}")

    for label, rep in ab["rows"].items():
        summ = ab.get("summary", {}).get(label)
        fig = ({k: v["mean"] for k, v in summ.items()} if summ
               else _ablation_figures(rep))
        lines.append(row(label, fig))
    noise = ab.get("noise") or {}
    if any(v is not None for v in noise.values()):
        lines.append(row("± seed noise", noise))
    lines.append("All row (base types), pattern masks, test split; distances in cm, normal "
                 "error in degrees; raw seam: stitched-pair gap median before the readout "
                 "closes seams (after: 0); edge×: mean welded max edge ÷ median edge; rows "
                 "are means over the training seeds, the noise is the largest half-range "
                 "over seeds of any row")
    return "\n".join(lines)


__all__ = ["CATEGORIES", "ALL_ROW", "UNSEEN_ROW", "MASK_SOURCES", "category_of",
           "category_types", "row_types", "seam_gaps", "raw_seam_gaps", "uv_present", "score_mesh",
           "score_readout", "GarmentScore", "evaluate_garment", "aggregate", "build_report",
           "select_records", "evaluate", "format_table", "ablation_rows", "ablation_run_dir",
           "ablation_summary", "ablation_noise", "training_finished", "run_ablation",
           "format_ablation", "SHAPE_EXTRAS", "ABLATION_FIGURES"]
