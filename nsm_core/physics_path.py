"""The physics path: a Newton drape for what the live model cannot show.

A pattern goes to physics when no registry layout covers it (cuffs, collars, a
one-panel sleeve, a 6-panel skirt: `slots.match_slots` says which part and why) or when
the model's mesh of it is not a plausible garment on the body (its γ far outside the
training space). The drape starts from the pattern's placement brought onto our body
(`pattern.placement`), and is cached by pattern digest, so reopening a file is instant.
Qt-free: the app runs `physics_mesh` in a job with its own `progress` / `cancel`.
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import NSMError
from .fileio import atomic_write_bytes
from .pattern.model import SewingPattern
from .pattern.placement import PlacementCorrection, normalise_placement
from .pipeline import MeshResult
from .readout import ReadoutMesh

# Bump when the drape set-up changes, so that old cache entries are not reused.
PHYSICS_VERSION = 1
CACHE_ENV = "NSM_PHYSICS_CACHE"
# A plausible garment on the body (the reference-file acceptance of issue 13).
BOUNDS_MARGIN_CM = 40.0
MAX_EDGE_RATIO = 8.0
MAX_INSIDE_SHARE = 0.02
# The safety net keeps every vertex outside the body, not every face: a panel D sank into
# the body comes out as a fold of long faces across it. A face whose centroid is more than
# CUT_DEPTH_CM inside cuts into the body. Measured on the live model (v1): at most 0.18 %
# of faces over 190 template defaults and v1/own samples of the 19 types (defaults: 0),
# 0.58 % for GarmentCode's shirt_mean and 0.67 % for js_mean_all decoded with unlimited γ.
CUT_DEPTH_CM = 0.5
MAX_CUT_IN_SHARE = 0.003


def default_cache_dir() -> Path:
    """`$NSM_PHYSICS_CACHE`, else `$XDG_CACHE_HOME/nsm-studio/physics` (~/.cache/…)."""
    env = os.environ.get(CACHE_ENV)
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "nsm-studio" / "physics"


@dataclass(frozen=True)
class Plausibility:
    """How a garment mesh sits on the body: `in_bounds` share of vertices within the
    body's bounding box widened by `BOUNDS_MARGIN_CM`, `edge_ratio` longest welded edge
    over the median, `inside` share of vertices inside the body (signed distance < 0),
    `cut_in` share of faces whose centroid is over `CUT_DEPTH_CM` inside it."""

    in_bounds: float
    edge_ratio: float
    inside: float
    cut_in: float = 0.0

    @property
    def ok(self) -> bool:
        """All four criteria met."""
        return self.shape_ok and self.inside < MAX_INSIDE_SHARE

    @property
    def shape_ok(self) -> bool:
        """Placed, unbroken (bounds and edges) and not sunk into the body (faces), whatever
        the vertices' clearance."""
        return self.in_bounds >= 1.0 and self.edge_ratio <= MAX_EDGE_RATIO and \
            self.cut_in <= MAX_CUT_IN_SHARE

    def describe(self) -> str:
        """One line: the four figures against their limits."""
        return (f"{self.in_bounds:.1%} of vertices within the body bounds + "
                f"{BOUNDS_MARGIN_CM:.0f} cm, longest welded edge {self.edge_ratio:.1f}× the "
                f"median (≤ {MAX_EDGE_RATIO:g}), {self.inside:.2%} inside the body "
                f"(< {MAX_INSIDE_SHARE:.0%}), {self.cut_in:.2%} of faces cut into it "
                f"(≤ {MAX_CUT_IN_SHARE:.1%})")


def plausibility(mesh) -> Plausibility:
    """Plausibility of a garment mesh (trimesh, cm, our body frame); seams welded first."""
    from .body import body_signed_distance, load_body

    v = np.asarray(mesh.vertices, dtype=np.float64)
    if len(v) == 0 or not np.isfinite(v).all():
        return Plausibility(0.0, float("inf"), 1.0, 1.0)
    lo, hi = load_body("display").bounds
    inb = float(np.all((v >= lo - BOUNDS_MARGIN_CM) & (v <= hi + BOUNDS_MARGIN_CM), axis=1).mean())
    inside = float((body_signed_distance(v) < 0).mean())
    faces = np.asarray(mesh.faces, dtype=np.int64)
    cut = float((body_signed_distance(v[faces].mean(1)) < -CUT_DEPTH_CM).mean()) \
        if len(faces) else 0.0
    if np.abs(v).max() > 1e6:  # kilometres off: exploded (welding would overflow int64)
        return Plausibility(inb, float("inf"), inside, cut)
    m = mesh.copy()
    m.merge_vertices()
    length = np.asarray(m.edges_unique_length)
    med = float(np.median(length)) if len(length) else 0.0
    ratio = float(length.max() / med) if med > 0 else float("inf")
    return Plausibility(inb, ratio, inside, cut)


@dataclass
class PhysicsMeshResult(MeshResult):
    """A `MeshResult` made by the cloth solver, not the model (`mask_source` "physics"):
    `correction` how the placement was brought onto the body, `cached` whether it came
    from the cache, `digest` its cache key, `accepted`/`quality_reason` the drape filter's
    verdict, `reason` why this pattern went to physics."""

    correction: PlacementCorrection | None = None
    cached: bool = False
    digest: str = ""
    accepted: bool = True
    quality_reason: str = ""
    reason: str = ""
    figures: dict[str, float] = field(default_factory=dict)


class _PhysicsError(NSMError):
    """The drape ran but produced no usable garment."""


def pattern_digest(pattern: SewingPattern, edge_length: float) -> str:
    """Cache key of a drape: the pattern's file form, the mesh density, the set-up version."""
    from .pattern.io import pattern_to_dict

    data = pattern_to_dict(pattern)
    data.pop("name", None)  # renaming a file does not change its drape
    blob = json.dumps([PHYSICS_VERSION, edge_length, data], sort_keys=True).encode()
    return hashlib.sha256(blob).hexdigest()[:32]


def _readout(vertices: np.ndarray, faces: np.ndarray, panel_id: np.ndarray, uv: np.ndarray,
             names: list[str]) -> ReadoutMesh:
    import trimesh

    mesh = trimesh.Trimesh(vertices, faces, process=False)
    return ReadoutMesh(mesh=mesh, panel_id=panel_id.astype(np.int64),
                       slot_id=np.full(len(vertices), -1, dtype=np.int64),
                       uv=uv.astype(np.float64), seam_pairs=np.zeros((0, 2), dtype=np.int64),
                       panel_names=list(names), normals=np.asarray(mesh.vertex_normals))


def physics_mesh(pattern: SewingPattern, *, progress=None, cancel=None,
                 cache_dir: str | os.PathLike | None = None, edge_length: float = 2.0,
                 sim_seconds: float | None = None, reason: str = "") -> PhysicsMeshResult:
    """The Newton drape of `pattern` on our body as a MeshResult (cm), cached by digest.

    `progress(fraction, message)` and `cancel() -> bool` are passed to the solver (cancel
    raises `drape.DrapeCancelled`, nothing is cached); `cache_dir` defaults to
    `default_cache_dir()`; `edge_length` cm is the cloth mesh density (2 cm: a few
    seconds per garment on one core). Raises PatternError for an invalid pattern and
    DrapeError when the solver cannot run it."""
    from .drape.sim import DrapeConfig, drape_pattern
    from .pattern.validate import validate

    t0 = time.perf_counter()
    validate(pattern)
    placed, correction = normalise_placement(pattern)
    key = pattern_digest(placed, edge_length)
    folder = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    path = folder / f"{key}.npz"
    if path.is_file():
        try:
            with np.load(path, allow_pickle=False) as z:
                ro = _readout(z["vertices"], z["faces"], z["panel_id"], z["uv"],
                              [str(n) for n in z["panel_names"]])
                meta = json.loads(str(z["meta"]))
            ms = (time.perf_counter() - t0) * 1e3
            if progress is not None:
                progress(1.0, "from the physics cache")
            return PhysicsMeshResult(ro, {"cache_ms": ms, "total_ms": ms}, placed,
                                     np.zeros(0, np.float32), "physics", correction=correction,
                                     cached=True, digest=key, accepted=meta["accepted"],
                                     quality_reason=meta["quality_reason"], reason=reason,
                                     figures=meta.get("figures", {}))
        except (OSError, ValueError, KeyError) as exc:  # a torn entry: drape again
            if progress is not None:
                progress(0.0, f"physics cache entry unreadable ({exc}); draping again")
    cfg = DrapeConfig()
    if sim_seconds is not None:
        cfg.sim_seconds = float(sim_seconds)
    res = drape_pattern(placed, config=cfg, edge_length=edge_length, progress=progress,
                        cancel=cancel)
    box = res.box
    if not np.isfinite(res.positions).all():
        raise _PhysicsError("the cloth simulation exploded (non-finite positions)")
    q = res.quality
    accepted = bool(q.accepted) if q is not None else True
    qreason = (q.reason or "") if q is not None else ""
    figures = {k: float(v) for k, v in (q.figures.items() if q is not None else ())}
    faces = np.asarray(box.faces, dtype=np.int64)
    ro = _readout(res.positions, faces, np.asarray(box.panel_id), np.asarray(box.uv),
                  list(box.panel_names))
    meta = {"accepted": accepted, "quality_reason": qreason, "figures": figures,
            "pattern": placed.name, "version": PHYSICS_VERSION}
    try:
        import io

        buf = io.BytesIO()
        np.savez_compressed(buf, vertices=res.positions.astype(np.float32), faces=faces,
                            panel_id=np.asarray(box.panel_id), uv=np.asarray(box.uv),
                            panel_names=np.array(box.panel_names), meta=np.array(json.dumps(meta)))
        folder.mkdir(parents=True, exist_ok=True)
        atomic_write_bytes(path, buf.getvalue())
    except OSError:
        pass  # an unwritable cache costs a re-drape next time, never the result
    ms = (time.perf_counter() - t0) * 1e3
    return PhysicsMeshResult(ro, {"drape_ms": res.wall_seconds * 1e3, "total_ms": ms}, placed,
                             np.zeros(0, np.float32), "physics", correction=correction,
                             cached=False, digest=key, accepted=accepted,
                             quality_reason=qreason, reason=reason, figures=figures)


def garment_mesh(pattern: SewingPattern, model, *, physics: str = "auto", progress=None,
                 cancel=None, cache_dir: str | os.PathLike | None = None) -> MeshResult:
    """The garment of a pattern: the live model's mesh, or the physics path's when the
    model cannot show it (`physics` "auto"), always ("always") or never ("never": the
    typed error or the implausible mesh is the answer). A physics answer is a
    PhysicsMeshResult with its `reason`."""
    from .errors import UnsupportedPanelError
    from .slots import match_slots

    if physics not in ("auto", "always", "never"):
        raise ValueError("physics must be 'auto', 'always' or 'never'")
    if physics == "always":
        return physics_mesh(pattern, progress=progress, cancel=cancel, cache_dir=cache_dir,
                            reason="physics asked for")
    match = match_slots(pattern)
    if not match.encodable:
        if physics == "never":
            raise match.error()
        return physics_mesh(pattern, progress=progress, cancel=cancel, cache_dir=cache_dir,
                            reason="no NSM slot layout: " + "; ".join(match.parts))
    try:
        got = model.mesh(pattern)
    except UnsupportedPanelError:
        if physics == "never":
            raise
        return physics_mesh(pattern, progress=progress, cancel=cancel, cache_dir=cache_dir,
                            reason="the model could not encode it")
    if physics == "never":
        return got
    p = plausibility(got.readout.mesh)
    if p.shape_ok:
        return got
    where = (f"outside its training space: {got.range_reason}" if not got.in_range
             else "probably outside its training space")
    return physics_mesh(pattern, progress=progress, cancel=cancel, cache_dir=cache_dir,
                        reason="the live model's mesh is not a plausible garment ("
                        + p.describe() + f"): the pattern is {where}")


__all__ = ["CUT_DEPTH_CM", "MAX_CUT_IN_SHARE", "PHYSICS_VERSION", "Plausibility",
           "PhysicsMeshResult", "default_cache_dir", "garment_mesh", "pattern_digest",
           "physics_mesh", "plausibility"]
