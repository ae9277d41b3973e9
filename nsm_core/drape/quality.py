"""Quality filter of a draped box mesh: accept it as training data, or say why not."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .boxmesh import BoxMesh
from .sdf import SignedDistance


@dataclass
class QualityThresholds:
    """Limits of the filter (cm, or ratios)."""

    max_top_drop: float = 10.0  # cm the top 5 % of the garment (hoods, sleeves aside) may sink
    top_share: float = 0.05  # share of vertices (highest at the start) that form the top
    penetration_depth: float = 0.5  # cm below the body surface that counts as inside
    max_penetrating_share: float = 0.02  # share of vertices allowed inside the body
    max_stretch_p99: float = 1.4  # p99 of edge length / 2D rest length
    max_seam_gap: float = 1.0  # cm, p99 of how much seam edges exceed their rest length
    max_displacement: float = 150.0  # cm any vertex may travel before we call it exploded
    max_self_intersections: int | None = None  # crossing triangle pairs; None: not counted
    require_settled: bool = False  # reject a drape still moving at the end of its time


V2_THRESHOLDS = QualityThresholds(max_stretch_p99=1.3, max_self_intersections=20,
                                  require_settled=True)
"""Dataset v2's acceptance rules (docs/dataset.md): at rest, stretch p99 ≤ 1.3, at most 20
crossing triangle pairs, and v1's rules for sliding, seams, penetration and explosions."""


@dataclass
class QualityReport:
    """Verdict: `accepted`, `reason` ("" when accepted) and the measured `figures`.

    figures: top_drop_cm, penetrating_share, stretch_p99, stretch_max, seam_gap_cm,
    max_displacement_cm, nonfinite (count) — whichever could be measured.
    """

    accepted: bool
    reason: str
    figures: dict[str, float] = field(default_factory=dict)

    def __bool__(self) -> bool:
        return self.accepted


_NOT_TOP = ("hood", "sleeve")  # panel names whose placement is no measure of a slide


def _top_vertices(box: BoxMesh, ref: np.ndarray, share: float) -> np.ndarray:
    """Indices of the `share` highest vertices of `ref` (N, 3) cm, hood and sleeve panels
    left out: a hood placed up settles 10-15 cm onto the head's crown, and wide sleeves
    placed rising along the arms drop their cuffs by as much, while the garment hangs
    where it should (9 of the first 60 hooded v2 drapes, and most gpg tops with bell
    sleeves, were rejected as slid)."""
    skip = np.array([any(w in n.lower() for w in _NOT_TOP) for n in box.panel_names],
                    dtype=bool)
    keep = np.flatnonzero(~skip[box.panel_id]) if len(skip) else np.arange(0)
    cand = keep if len(keep) else np.arange(len(ref))  # only hoods and sleeves: their top
    k = max(1, int(round(share * len(cand))))
    return cand[np.argsort(-ref[cand, 1], kind="stable")[:k]]


def edge_stretch(box: BoxMesh, positions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per unique edge: 3D length / 2D rest length (E,) and excess length (E,) cm."""
    e, rest = box.edges()
    length = np.linalg.norm(positions[e[:, 0]] - positions[e[:, 1]], axis=1)
    return length / np.maximum(rest, 1e-9), length - rest


def seam_gap(box: BoxMesh, positions: np.ndarray, q: float = 99.0) -> float:
    """How far seams are from closed, cm: the q-th percentile, over the edges that touch
    a seam vertex, of how much longer than their 2D rest length they are (0 when none)."""
    seam = box.seam_vertices
    if len(seam) == 0:
        return 0.0
    e, rest = box.edges()
    on = np.isin(e, seam).any(axis=1)
    if not on.any():
        return 0.0
    excess = np.linalg.norm(positions[e[on, 0]] - positions[e[on, 1]], axis=1) - rest[on]
    return float(max(np.percentile(excess, q), 0.0))


def check_drape(box: BoxMesh, positions: np.ndarray, reference: np.ndarray | None = None,
                signed_distance: SignedDistance | None = None,
                thresholds: QualityThresholds | None = None,
                settled: bool | None = None) -> QualityReport:
    """Filter a drape: positions (N, 3) cm vs `reference` (N, 3) cm (start, default the
    box placement), body `signed_distance(points (N, 3) cm) → (N,) cm` (< 0 inside);
    `settled` whether the simulation came to rest (checked when the thresholds say so)."""
    th = thresholds or QualityThresholds()
    pos = np.asarray(positions, dtype=np.float64)
    ref = box.vertices if reference is None else np.asarray(reference, dtype=np.float64)
    fig: dict[str, float] = {}
    bad = int((~np.isfinite(pos)).any(axis=1).sum()) if pos.size else 0
    fig["nonfinite"] = float(bad)
    if pos.shape != ref.shape:
        return QualityReport(False, f"shape {pos.shape} does not match the box mesh "
                                    f"{ref.shape}", fig)
    if bad:
        return QualityReport(False, f"non-finite positions at {bad} vertices", fig)

    disp = float(np.linalg.norm(pos - ref, axis=1).max()) if len(pos) else 0.0
    stretch, _ = edge_stretch(box, pos)
    fig["max_displacement_cm"] = disp
    fig["stretch_p99"] = float(np.percentile(stretch, 99)) if len(stretch) else 1.0
    fig["stretch_max"] = float(stretch.max()) if len(stretch) else 1.0
    fig["seam_gap_cm"] = seam_gap(box, pos)
    top = _top_vertices(box, ref, th.top_share)
    fig["top_drop_cm"] = float(np.mean(ref[top, 1] - pos[top, 1]))
    if signed_distance is not None:
        d = np.asarray(signed_distance(pos), dtype=np.float64).reshape(-1)
        fig["penetrating_share"] = float(np.mean(d < -th.penetration_depth))
        fig["min_signed_distance_cm"] = float(d.min())

    if th.max_self_intersections is not None:
        from .selfcheck import self_intersections

        fig["self_intersections"] = float(self_intersections(pos, box.faces))

    reasons = []
    if th.require_settled and settled is False:
        reasons.append("not at rest: still moving at the end of the simulated time")
    if fig.get("self_intersections", 0.0) > (th.max_self_intersections or 0):
        reasons.append(f"self-intersecting: {fig['self_intersections']:.0f} crossing triangle "
                       f"pairs (> {th.max_self_intersections})")
    if disp > th.max_displacement:
        reasons.append(f"exploded: a vertex moved {disp:.0f} cm (> {th.max_displacement:g})")
    if fig["stretch_p99"] > th.max_stretch_p99:
        reasons.append(f"over-stretched: p99 edge stretch {fig['stretch_p99']:.2f} "
                       f"(> {th.max_stretch_p99:g})")
    if fig["seam_gap_cm"] > th.max_seam_gap:
        reasons.append(f"seams open: p99 seam edge excess {fig['seam_gap_cm']:.2f} cm "
                       f"(> {th.max_seam_gap:g})")
    if fig.get("penetrating_share", 0.0) > th.max_penetrating_share:
        reasons.append(f"body penetration: {fig['penetrating_share']:.1%} of vertices "
                       f"inside (> {th.max_penetrating_share:.0%})")
    if fig["top_drop_cm"] > th.max_top_drop:
        reasons.append(f"slid down: top edge dropped {fig['top_drop_cm']:.1f} cm "
                       f"(> {th.max_top_drop:g})")
    return QualityReport(not reasons, "; ".join(reasons), fig)
