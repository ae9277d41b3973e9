"""Coverage: how far a pattern is from the design space a model was trained on.

Two numbers per basic panel group, both from the group's PCA (`PCAEncoder`):

- **outline error** (cm): how far the slot-edge samples are from their own PCA
  reconstruction (p95 over the group's points). A shape the PCA cannot represent is one
  the model never saw; inside the space it is a few millimetres.
- **shape score**: the Mahalanobis distance of the group's (whitened) coefficients from
  the training mean, √Σ cᵢ². The training designs' own scores set the limit (their
  99.5th percentile), so an outline the PCA represents well but with coefficients far past
  anything trained on is still flagged.

A pattern is inside a space when every present group has its outline p95 within the
group's limit (`OUTLINE_LIMIT_CM`, or the training designs' own 99.5th percentile where a
group's training shapes are themselves reconstructed less well) and a score within its
limit. A `DesignSpace` is an encoder plus those limits; spaces are
stored in `assets/model/` ("v1": the shipped model's encoder; "v2": refitted on design
space v2 by `python -m nsm_core.data.space_fit`).

A space also keeps each coefficient's training range (`coeff_ranges`): `GammaLimits` clips
the γ handed to the decoder to it (plus `RANGE_MARGIN`), because D extrapolates badly: a
near-degenerate component (std ~0.01 cm) whitens a few cm of shape into coefficients in
the hundreds. A pattern whose γ had to be limited is outside, and says so.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np

from ..assets import MODEL_DIR
from ..errors import ModelFileError
from ..fileio import atomic_write_bytes
from ..pattern.model import SewingPattern
from .pca import PCAEncoder

OUTLINE_LIMIT_CM = 1.0  # p95 outline reconstruction error a covered group may have
SCORE_QUANTILE = 99.5  # training quantile of the shape score that sets its limit
LIMITS_FILE = "coverage.json"  # per space: encoder file and per-group score limits
SPACE_FILES = {"v1": "encoder.npz", "v2": "encoder_v2.npz"}
# Whitened units (training std of each component): how far beyond the training's own
# extremes a coefficient may go before the decoder is given that bound instead. A fresh
# design of the same space passes its training range by up to 1.9 (p99 0.7) on its worst
# coefficient: with 1.0, 0.4 % of 480 v1 samples (0.2 % of v2's) are limited, with 0.25, 3 %.
RANGE_MARGIN = 1.0
# Whitened units: the limit of every coefficient where a space stores no training ranges
# (files written before them, or a model with no coverage limits at all). Whitened
# coefficients are ~N(0, 1) on the training set; the shipped ranges' larger end is 3.2
# (v1) / 3.8 (v2) at the median component, 9.5 / 5.7 at the 90th percentile.
FALLBACK_BOUND = 5.0


@dataclass
class GroupCoverage:
    """One group's figures: outline error (cm), shape score and its limit, verdict."""

    outline_p95_cm: float
    outline_max_cm: float
    score: float
    score_limit: float
    inside: bool
    reason: str = ""
    outline_limit_cm: float = OUTLINE_LIMIT_CM
    limited: int = 0  # coefficients given to the decoder at their training range instead


@dataclass
class Coverage:
    """A pattern against one design space: per-group figures and the overall verdict."""

    space: str
    groups: dict[str, GroupCoverage] = field(default_factory=dict)

    @property
    def inside(self) -> bool:
        """True when every present group is inside."""
        return all(g.inside for g in self.groups.values())

    @property
    def outline_p95_cm(self) -> float:
        """The worst group's outline p95 error, cm (0 without groups)."""
        return max((g.outline_p95_cm for g in self.groups.values()), default=0.0)

    @property
    def score(self) -> float:
        """The worst group's shape score relative to its limit (≤ 1 inside)."""
        return max((g.score / max(g.score_limit, 1e-9) for g in self.groups.values()),
                   default=0.0)

    @property
    def reason(self) -> str:
        """Why the pattern is outside ('' when inside): the groups and how far."""
        return "; ".join(f"{name}: {g.reason}" for name, g in self.groups.items() if g.reason)

    def to_dict(self) -> dict:
        """JSON-ready figures (the `nsm pattern coverage --json` layout)."""
        return {"inside": self.inside, "outline_p95_cm": round(self.outline_p95_cm, 4),
                "score": round(self.score, 4), "reason": self.reason,
                "groups": {k: {"outline_p95_cm": round(g.outline_p95_cm, 4),
                               "outline_max_cm": round(g.outline_max_cm, 4),
                               "score": round(g.score, 4), "score_limit": round(g.score_limit, 4),
                               "outline_limit_cm": round(g.outline_limit_cm, 4),
                               "limited": g.limited,
                               "inside": g.inside} for k, g in self.groups.items()}}

    def note_limited(self, limited: dict[str, int], words: dict[str, str]) -> None:
        """Mark the groups whose coefficients `GammaLimits.apply` limited (to `words[group]`,
        e.g. "the training range") as outside, and say so in their reason."""
        for name, n in limited.items():
            g = self.groups.get(name)
            if g is None:  # an absent group's coefficients (a hand-made γ): no figures
                continue
            g.limited = n
            g.inside = False
            g.reason = ", ".join(r for r in (g.reason, limited_reason(n, words[name])) if r)


def limited_reason(n: int, what: str) -> str:
    """The words for a group with `n` limited coefficients."""
    return f"shape limited to {what} on {n} component{'s' if n != 1 else ''}"


@dataclass
class DesignSpace:
    """An encoder and the shape-score limit of each of its groups."""

    name: str
    encoder: PCAEncoder
    score_limits: dict[str, float]
    outline_limit_cm: float = OUTLINE_LIMIT_CM
    outline_limits: dict[str, float] = field(default_factory=dict)  # per group, cm
    # Per group (2, h): the training designs' lowest and highest value of each γ coefficient
    # (γ units: whitened when the encoder whitens); empty when the file predates them.
    coeff_ranges: dict[str, np.ndarray] = field(default_factory=dict)

    def outline_limit(self, group: str) -> float:
        """The outline p95 error (cm) a covered group may have."""
        return max(self.outline_limit_cm, self.outline_limits.get(group, 0.0))

    def coverage_gamma(self, gamma: np.ndarray) -> Coverage:
        """Coverage of an embedding γ (e.g. an interpolation) with no outline behind it: the
        shape scores of its present groups only."""
        enc = self.encoder
        out = Coverage(self.name)
        for g in enc.present_groups(gamma):
            score, limit, why = self._score(gamma, g)
            out.groups[g] = GroupCoverage(0.0, 0.0, score, limit, not why, why)
        return out

    def _score(self, gamma: np.ndarray, group: str) -> tuple[float, float, str]:
        """(shape score, its limit, why it is beyond it or '') of one group of γ."""
        score = float(np.linalg.norm(np.asarray(gamma)[self.encoder.group_slice(group)]))
        limit = float(self.score_limits.get(group, np.inf))
        why = "" if score <= limit else (f"shape score {score:.1f} beyond the training's "
                                         f"{SCORE_QUANTILE:g} % ({limit:.1f})")
        return score, limit, why

    def coverage_raw(self, raw: dict[str, np.ndarray], gamma: np.ndarray | None = None
                     ) -> Coverage:
        """Coverage from per-group raw slot-edge samples (l, m−1, 2) cm (`encoder.raw`);
        `gamma` their embedding by this space's encoder when already computed."""
        enc = self.encoder
        if gamma is None:
            gamma = enc.encode_raw({g: x for g, x in raw.items() if g in enc.pca})
        out = Coverage(self.name)
        rec = enc.decode_raw(gamma, [g for g in raw if g in enc.pca])
        for g, x in raw.items():
            if g not in enc.pca:
                out.groups[g] = GroupCoverage(float("inf"), float("inf"), float("inf"), 0.0,
                                              False, "the space has no such group")
                continue
            d = np.linalg.norm(rec[g] - x, axis=-1).ravel()
            p95, mx = float(np.percentile(d, 95)), float(d.max())
            score, limit, score_why = self._score(gamma, g)
            why = []
            if p95 > self.outline_limit(g):
                why.append(f"outline {p95:.2f} cm off the space (limit "
                           f"{self.outline_limit(g):.2f} cm)")
            if score_why:
                why.append(score_why)
            out.groups[g] = GroupCoverage(p95, mx, score, limit, not why, ", ".join(why),
                                          self.outline_limit(g))
        return out

    def coverage(self, pattern: SewingPattern) -> Coverage:
        """Coverage of a pattern (raises UnsupportedPanelError when it maps onto no slots)."""
        return self.coverage_raw(self.encoder.raw(pattern))


@dataclass(frozen=True)
class GammaLimits:
    """What the decoder may be given: `lo`, `hi` (dim,) float32 per γ entry (γ units, ±inf on
    the presence flags); `groups` in γ order with `h` coefficients each; `words` per group
    for a reason ("the training range", or the fixed bound where no range is stored)."""

    lo: np.ndarray
    hi: np.ndarray
    groups: tuple[str, ...]
    h: int
    words: dict[str, str]

    def apply(self, gamma: np.ndarray) -> tuple[np.ndarray, dict[str, int]]:
        """(γ (dim,) float32 clipped to the limits, limited coefficients per group); γ itself
        (the same array) when nothing is beyond them, so in-range meshes are unchanged."""
        g = np.asarray(gamma, dtype=np.float32)
        beyond = (g < self.lo) | (g > self.hi)
        if not beyond.any():
            return g, {}
        n = beyond[:len(self.groups) * self.h].reshape(len(self.groups), self.h).sum(1)
        return (np.clip(g, self.lo, self.hi),
                {name: int(k) for name, k in zip(self.groups, n, strict=True) if k})

    def reason(self, limited: dict[str, int]) -> str:
        """`Coverage.reason`-style words for limited groups with no coverage figures."""
        return "; ".join(f"{g}: {limited_reason(n, self.words[g])}" for g, n in limited.items())


def gamma_limits(encoder: PCAEncoder, space: DesignSpace | None = None,
                 margin: float = RANGE_MARGIN, fallback: float = FALLBACK_BOUND) -> GammaLimits:
    """The decoder's γ limits for `encoder`: each coefficient's training range in `space`
    widened by `margin`, or ±`fallback` where the space (or its group) stores none; both in
    whitened units (scaled by the component's std for an encoder that does not whiten)."""
    lo = np.full(encoder.dim, -np.inf)
    hi = np.full(encoder.dim, np.inf)
    words = {}
    ranges = space.coeff_ranges if space is not None else {}
    for g in encoder.groups:
        pca = encoder.pca.get(g)
        unit = pca.std if (pca is not None and not encoder.whiten) else np.ones(encoder.h)
        sl = encoder.group_slice(g)
        if g in ranges:
            lo[sl], hi[sl] = ranges[g][0] - margin * unit, ranges[g][1] + margin * unit
            words[g] = "the training range"
        else:
            lo[sl], hi[sl] = -fallback * unit, fallback * unit
            words[g] = f"±{fallback:g} training std"
    return GammaLimits(lo.astype(np.float32), hi.astype(np.float32), tuple(encoder.groups),
                       encoder.h, words)


def fit_space(name: str, patterns: list[SewingPattern], encoder: PCAEncoder | None = None,
              weights: np.ndarray | None = None) -> DesignSpace:
    """A design space from training patterns: `encoder` as given (already fitted, e.g. a
    shipped model's) or a new one fitted on them (`weights` per pattern, see
    `PCAEncoder.fit`); limits from the patterns' own scores."""
    if encoder is None:
        encoder = PCAEncoder().fit(patterns, weights)
    scores: dict[str, list[float]] = {}
    errors: dict[str, list[float]] = {}
    coeffs: dict[str, list[np.ndarray]] = {}
    for p in patterns:
        raw = {g: x for g, x in encoder.raw(p).items() if g in encoder.pca}
        gamma = encoder.encode_raw(raw)
        rec = encoder.decode_raw(gamma, list(raw))
        for g, x in raw.items():
            c = gamma[encoder.group_slice(g)]
            coeffs.setdefault(g, []).append(c)
            scores.setdefault(g, []).append(float(np.linalg.norm(c)))
            errors.setdefault(g, []).append(float(np.percentile(
                np.linalg.norm(rec[g] - x, axis=-1), 95)))
    limits = {g: float(np.percentile(s, SCORE_QUANTILE)) for g, s in scores.items()}
    outline = {g: float(np.percentile(e, SCORE_QUANTILE)) for g, e in errors.items()}
    ranges = {g: np.stack([np.min(c, 0), np.max(c, 0)]).astype(np.float64)
              for g, c in coeffs.items()}
    return DesignSpace(name, encoder, limits, outline_limits=outline, coeff_ranges=ranges)


def _outward(r: np.ndarray, digits: int = 4) -> dict[str, list[float]]:
    """A (2, h) range as JSON lists, rounded outwards so it still holds every design."""
    k = 10.0 ** digits
    return {"lo": (np.floor(r[0] * k) / k).tolist(), "hi": (np.ceil(r[1] * k) / k).tolist()}


def save_limits(spaces: list[DesignSpace], model_dir: str | os.PathLike) -> None:
    """Write the spaces' limits to `model_dir/coverage.json` (kept entries for other spaces)."""
    path = Path(model_dir) / LIMITS_FILE
    data = json.loads(path.read_text()) if path.is_file() else {}
    for sp in spaces:
        data[sp.name] = {"encoder": SPACE_FILES[sp.name], "score_quantile": SCORE_QUANTILE,
                         "outline_limit_cm": sp.outline_limit_cm,
                         "outline_limits": {g: round(v, 5) for g, v in sp.outline_limits.items()},
                         "score_limits": {g: round(v, 5) for g, v in sp.score_limits.items()},
                         "coeff_ranges": {g: _outward(r) for g, r in sp.coeff_ranges.items()}}
    atomic_write_bytes(path, (json.dumps(data, indent=1) + "\n").encode())


def load_space(name: str, model_dir: str | os.PathLike | None = None) -> DesignSpace:
    """A stored design space ("v1", "v2"); ModelFileError when its files are missing."""
    d = Path(model_dir) if model_dir is not None else MODEL_DIR
    return _load_space(name, str(d))


@lru_cache(maxsize=8)
def _load_space(name: str, model_dir: str) -> DesignSpace:
    path = Path(model_dir) / LIMITS_FILE
    try:
        entry = json.loads(path.read_text())[name]
    except FileNotFoundError:
        raise ModelFileError(path, "no coverage limits (python -m nsm_core.data.space_fit)"
                             ) from None
    except (KeyError, ValueError) as exc:
        raise ModelFileError(path, f"no design space '{name}' ({exc})") from None
    enc = PCAEncoder.load(Path(model_dir) / entry["encoder"])
    ranges = {}
    for g, r in entry.get("coeff_ranges", {}).items():
        arr = np.array([r.get("lo"), r.get("hi")], dtype=np.float64)
        if arr.shape != (2, enc.h) or not np.isfinite(arr).all() or (arr[0] > arr[1]).any():
            raise ModelFileError(path, f"space '{name}': group '{g}' has a bad coefficient "
                                       f"range (need lo <= hi, {enc.h} values each)")
        ranges[g] = arr
    return DesignSpace(name, enc, {g: float(v) for g, v in entry["score_limits"].items()},
                       float(entry.get("outline_limit_cm", OUTLINE_LIMIT_CM)),
                       {g: float(v) for g, v in entry.get("outline_limits", {}).items()},
                       ranges)


def space_for_encoder(encoder_file: str, model_dir: str | os.PathLike) -> DesignSpace | None:
    """The stored space whose encoder is `model_dir/encoder_file` (the space a model trained
    with that encoder knows), or None when no limits are stored for it."""
    path = Path(model_dir) / LIMITS_FILE
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    for name, entry in data.items():
        if isinstance(entry, dict) and entry.get("encoder") == encoder_file:
            return load_space(name, model_dir)
    return None


def coverage_report(pattern: SewingPattern, spaces: tuple[str, ...] = ("v2", "v1"),
                    model_dir: str | os.PathLike | None = None) -> dict:
    """`nsm pattern coverage` figures of one pattern for each stored space; `inside` is the
    first space's verdict (v2, the one the model is trained on). A garment in another layout
    (GarmentCode's torso halves, numbered skirt panels) is measured as the slot pattern the
    model encodes, with `notes` on what that leaves out (darts); UnsupportedPanelError when
    no slot layout fits it."""
    from ..slots import match_slots

    view = match_slots(pattern)
    if not view.encodable:
        raise view.error()
    assert view.slot_pattern is not None  # an encodable view has one
    pattern = view.slot_pattern
    out: dict = {"layout": "direct" if view.direct else "merged into slot panels",
                 "spaces": {}}
    if view.notes:  # what the slot pattern leaves out (bridged darts)
        out["notes"] = list(view.notes)
    for name in spaces:
        try:
            sp = load_space(name, model_dir)
        except ModelFileError as exc:
            out["spaces"][name] = {"error": str(exc)}
            continue
        out["spaces"][name] = sp.coverage(pattern).to_dict()
    first = out["spaces"].get(spaces[0], {})
    out["inside"] = bool(first.get("inside", False))
    return out
