"""The unified sewing-pattern encoder: PCA per basic panel group → embedding γ.

Layout of γ (float32, length n_groups·h + n_groups = 130 for the shipped registry):
`[coeffs(group 0) (h,), …, coeffs(group 9) (h,), presence (n_groups,)]`, groups in
registry order, zeros for the coefficients of an absent group. Coefficients are whitened
by default (divided by the training standard deviation of their component), so each is
about N(0, 1) on the training set: a scale the decoder network and γ-space editing both
like, and zero (the group's mean shape) is the natural value for "absent".
"""

from __future__ import annotations

import io
import json
import os
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import EncodingError, ModelFileError
from ..fileio import atomic_write_bytes, open_npz
from ..panels import Registry, load_registry
from ..pattern.model import SewingPattern
from ..uv.frames import SlotFrame, fitted_frames, load_frames
from ..uv.maps import rasterize_mask
from .sampling import group_samples

FORMAT = "nsm-pca-encoder"
VERSION = 1
DEFAULT_M = 16  # samples per slot edge, both endpoints included
DEFAULT_H = 12  # PCA components per group (the paper's h)
# A group is present where its γ flag (1/0), or a network's presence probability, is above this.
PRESENCE_THRESHOLD = 0.5
# cm: a component whose coefficient varies less than this moves the outline by less than
# MIN_COMPONENT_STD/√(points) cm per point on the training set; it is left out.
MIN_COMPONENT_STD = 0.1


@dataclass
class GroupPCA:
    """PCA of one group: mean (d,), components (h, d) rows orthonormal (zero rows when the
    training data had rank < h), std (h,) cm of each coefficient on the training set."""

    mean: np.ndarray
    components: np.ndarray
    std: np.ndarray
    n_train: int


class PCAEncoder:
    """Pattern ↔ γ: per-group PCA of slot-edge samples (m per slot edge, cm, canonical)."""

    def __init__(self, m: int = DEFAULT_M, h: int = DEFAULT_H, whiten: bool = True,
                 registry: Registry | None = None):
        if m < 2 or h < 1:
            raise ValueError("need m >= 2 samples per slot edge and h >= 1 components")
        self.m = int(m)
        self.h = int(h)
        self.whiten = bool(whiten)
        self.registry = registry or load_registry()
        self.groups: list[str] = self.registry.group_names
        self.pca: dict[str, GroupPCA] = {}

    # ---- layout ------------------------------------------------------------------------

    @property
    def dim(self) -> int:
        """Length of γ: n_groups·h coefficients + n_groups presence flags."""
        return len(self.groups) * (self.h + 1)

    def group_slice(self, group: str) -> slice:
        """Where a group's coefficients sit in γ."""
        g = self.groups.index(group)
        return slice(g * self.h, (g + 1) * self.h)

    def presence_slice(self) -> slice:
        """Where the group-presence vector sits in γ."""
        return slice(len(self.groups) * self.h, self.dim)

    def slot_edges(self, group: str) -> list[tuple[str, int]]:
        """(slot, number of slot edges) of a group, in layout order."""
        return [(s, self.registry.slots[s].n_edges) for s in self.registry.groups[group]]

    def group_points(self, group: str) -> int:
        """Points per group sample: l·(m−1)."""
        return sum(n for _, n in self.slot_edges(group)) * (self.m - 1)

    @property
    def fitted_groups(self) -> list[str]:
        """Groups that had training data, in registry order."""
        return [g for g in self.groups if g in self.pca]

    # ---- fitting -----------------------------------------------------------------------

    def raw(self, pattern: SewingPattern) -> dict[str, np.ndarray]:
        """Per present group: the raw (l, m−1, 2) cm slot-edge samples (see group_samples)."""
        return group_samples(pattern, self.m, self.registry)

    def fit(self, patterns: list[SewingPattern], weights: np.ndarray | None = None
            ) -> PCAEncoder:
        """Fit mean and h components of every group present in some pattern; returns self.

        `weights` (len(patterns),) ≥ 0 weight each pattern in the means and covariances
        (default all 1), e.g. to balance design sources of very different sizes; the stored
        std is then the weighted one. Raises UnsupportedPanelError for a pattern that does
        not map onto the slots.
        """
        w_all = np.ones(len(patterns)) if weights is None else np.asarray(weights, float)
        if w_all.shape != (len(patterns),) or (w_all < 0).any():
            raise ValueError("weights must be (len(patterns),) and non-negative")
        data: dict[str, list[np.ndarray]] = {}
        wts: dict[str, list[float]] = {}
        for p, wp in zip(patterns, w_all, strict=True):
            for g, x in self.raw(p).items():
                data.setdefault(g, []).append(x.reshape(-1))
                wts.setdefault(g, []).append(float(wp))
        if not data:
            raise EncodingError("no patterns to fit the encoder on")
        self.pca = {}
        for g in self.groups:
            if g not in data:
                continue
            x = np.stack(data[g])
            w = np.asarray(wts[g])
            w = w / w.sum() * len(w)  # mean weight 1: unweighted fits are unchanged
            mean = (w[:, None] * x).sum(0) / w.sum()
            d = x.shape[1]
            comps = np.zeros((self.h, d))
            std = np.ones(self.h)
            if len(x) > 1:
                _, s, vt = np.linalg.svd(np.sqrt(w)[:, None] * (x - mean), full_matrices=False)
                sd = s / np.sqrt(len(x) - 1)
                # Directions with (almost) no spread carry noise only; whitening would blow
                # that noise up into large γ entries for unseen patterns: leave them zero.
                k = int(min(self.h, np.sum(sd > MIN_COMPONENT_STD)))
                comps[:k] = vt[:k]
                std[:k] = sd[:k]
                # A deterministic sign per component, so refits on the same data agree.
                flip = np.sign(comps[np.arange(self.h), np.abs(comps).argmax(1)])
                comps *= np.where(flip == 0, 1.0, flip)[:, None]
            self.pca[g] = GroupPCA(mean, comps, std, len(x))
        return self

    def _require(self, group: str) -> GroupPCA:
        if group not in self.pca:
            raise EncodingError(f"the encoder was not fitted on any pattern with the "
                                f"'{group}' group")
        return self.pca[group]

    # ---- pattern → γ → outlines --------------------------------------------------------

    def encode_raw(self, raw: dict[str, np.ndarray]) -> np.ndarray:
        """γ (dim,) float32 from per-group raw samples (l, m−1, 2) cm."""
        gamma = np.zeros(self.dim, dtype=np.float64)
        pres = gamma[self.presence_slice()]
        for g, x in raw.items():
            pca = self._require(g)
            c = pca.components @ (x.reshape(-1) - pca.mean)
            if self.whiten:
                c = c / pca.std
            gamma[self.group_slice(g)] = c
            pres[self.groups.index(g)] = 1.0
        return gamma.astype(np.float32)

    def encode(self, pattern: SewingPattern) -> np.ndarray:
        """γ (dim,) float32 of a pattern: whitened PCA coefficients per group + presence."""
        return self.encode_raw(self.raw(pattern))

    def _check_gamma(self, gamma: np.ndarray) -> np.ndarray:
        g = np.asarray(gamma, dtype=np.float64).reshape(-1)
        if g.shape != (self.dim,):
            raise EncodingError(f"γ has length {g.size}, this encoder uses {self.dim}")
        if not np.all(np.isfinite(g)):
            raise EncodingError("γ has non-finite entries")
        return g

    @staticmethod
    def is_present(flags: np.ndarray) -> np.ndarray:
        """Which groups count as present: bool (..., G) of γ flags or predicted presence
        probabilities (..., G) in registry group order (above PRESENCE_THRESHOLD)."""
        return np.asarray(flags) > PRESENCE_THRESHOLD

    def present_groups(self, gamma: np.ndarray) -> list[str]:
        """Groups whose presence flag in γ marks them present (`is_present`), in registry order."""
        g = self._check_gamma(gamma)
        on = self.is_present(g[self.presence_slice()])
        return [name for name, p in zip(self.groups, on, strict=True) if p]

    def decode_raw(self, gamma: np.ndarray, groups: list[str] | None = None
                   ) -> dict[str, np.ndarray]:
        """Per group (default: the present ones): reconstructed (l, m−1, 2) cm samples."""
        g = self._check_gamma(gamma)
        out = {}
        for name in (self.present_groups(g) if groups is None else groups):
            pca = self._require(name)
            c = g[self.group_slice(name)]
            if self.whiten:
                c = c * pca.std
            out[name] = (pca.mean + c @ pca.components).reshape(-1, self.m - 1, 2)
        return out

    def decode_slot_edges(self, gamma: np.ndarray) -> dict[str, np.ndarray]:
        """Per present slot: (l, m, 2) cm slot-edge samples, each with its end corner."""
        out = {}
        for group, x in self.decode_raw(gamma).items():
            k = 0
            for slot, n in self.slot_edges(group):
                e = x[k:k + n]
                nxt = np.roll(e[:, 0], -1, axis=0)[:, None]  # the next edge's start corner
                out[slot] = np.concatenate([e, nxt], axis=1)
                k += n
        return out

    def decode_outlines(self, gamma: np.ndarray) -> dict[str, np.ndarray]:
        """Per present slot: closed outline (K, 2) cm, K = l·(m−1), canonical layout.

        The polygon is implicitly closed (the last point joins the first); it runs
        counter-clockwise slot edge by slot edge, starting at slot edge 0's first corner.
        """
        out = {}
        for group, x in self.decode_raw(gamma).items():
            k = 0
            for slot, n in self.slot_edges(group):
                out[slot] = x[k:k + n].reshape(-1, 2).copy()
                k += n
        return out

    def masks(self, gamma: np.ndarray, res: int, frames: dict[str, SlotFrame] | None = None
              ) -> dict[str, np.ndarray]:
        """Per present slot: (res, res) bool mask of the decoded outline in the slot's UV frame
        (for PanelFrames: in the frame fitted to that outline, unless `frames` are already
        a garment's own, `uv.garment.pattern_frames`)."""
        outlines = self.decode_outlines(gamma)
        frames = fitted_frames(frames if frames is not None else load_frames(), outlines)
        out = {}
        for slot, poly in outlines.items():
            if slot not in frames:
                raise EncodingError(f"no UV frame for slot '{slot}'")
            out[slot] = rasterize_mask(frames[slot].to_texel(poly, res), res)
        return out

    def to_pattern(self, gamma: np.ndarray, template: SewingPattern) -> SewingPattern:
        """A copy of `template` (same structure) whose panels take the outlines γ decodes."""
        from .refit import pattern_from_slot_edges

        present = set(self.present_groups(gamma))
        return pattern_from_slot_edges(self.decode_slot_edges(gamma), template, present,
                                       self.registry)

    def reconstruction_error(self, patterns: list[SewingPattern]) -> dict[str, dict]:
        """Per group: mean / p95 / max point distance (cm) of encode → decode, and pattern count.

        Distances are between the raw slot-edge samples and their reconstruction from the
        float32 γ, over every sample point of every pattern holding the group.
        """
        dists: dict[str, list[np.ndarray]] = {}
        for p in patterns:
            raw = self.raw(p)
            rec = self.decode_raw(self.encode_raw(raw), list(raw))
            for g, x in raw.items():
                dists.setdefault(g, []).append(np.linalg.norm(rec[g] - x, axis=-1).ravel())
        out = {}
        for g in self.groups:
            if g in dists:
                d = np.concatenate(dists[g])
                out[g] = {"mean": float(d.mean()), "p95": float(np.percentile(d, 95)),
                          "max": float(d.max()), "n": len(dists[g])}
        return out

    # ---- files -------------------------------------------------------------------------

    def digest(self) -> str:
        """SHA-1 of what decides γ (m, h, whitening, groups and every fitted group's
        mean, components and spread, as float64): the same for an encoder and its saved
        and reloaded file (the .npz bytes are not: the zip holds timestamps), so a model
        file can record which encoder its decoder was trained against."""
        import hashlib

        h = hashlib.sha1(json.dumps({"m": self.m, "h": self.h, "whiten": self.whiten,
                                     "groups": self.groups,
                                     "fitted": self.fitted_groups}).encode())
        for g in self.fitted_groups:
            for a in (self.pca[g].mean, self.pca[g].components, self.pca[g].std):
                h.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())
        return h.hexdigest()

    def _config(self) -> dict:
        return {"format": FORMAT, "version": VERSION, "m": self.m, "h": self.h,
                "whiten": self.whiten, "groups": self.groups,
                "slots": {g: self.slot_edges(g) for g in self.groups},
                "fitted": self.fitted_groups,
                "n_train": {g: self.pca[g].n_train for g in self.fitted_groups}}

    def save(self, path: str | os.PathLike) -> None:
        """Write the fitted encoder as .npz (config JSON + arrays), atomically."""
        path = Path(path)
        arrays: dict[str, Any] = {  # (Any: np.savez types **arrays as its own options)
            "config": np.frombuffer(json.dumps(self._config()).encode(), np.uint8)}
        for g, pca in self.pca.items():
            arrays[f"{g}.mean"] = pca.mean
            arrays[f"{g}.components"] = pca.components
            arrays[f"{g}.std"] = pca.std
        buf = io.BytesIO()
        np.savez(buf, **arrays)
        atomic_write_bytes(path, buf.getvalue())

    @classmethod
    def load(cls, path: str | os.PathLike, registry: Registry | None = None) -> PCAEncoder:
        """Read an encoder written by `save`; ModelFileError says what is wrong with the file."""
        path = Path(path)
        if not path.is_file():
            raise ModelFileError(path, "no such encoder file")
        try:
            with open_npz(path) as z:
                arrays = {k: z[k] for k in z.files}
        except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
            raise ModelFileError(path, f"truncated or not an encoder .npz ({exc})") from None
        try:
            cfg = json.loads(arrays.pop("config").tobytes().decode())
        except (KeyError, ValueError, UnicodeDecodeError) as exc:
            raise ModelFileError(path, f"no readable config in the encoder file ({exc})"
                                 ) from None
        if not isinstance(cfg, dict) or cfg.get("format") != FORMAT:
            raise ModelFileError(path, "not an NSM PCA encoder file")
        if cfg.get("version") != VERSION:
            raise ModelFileError(path, f"encoder format version {cfg.get('version')}, "
                                       f"this code reads {VERSION}")
        try:
            enc = cls(int(cfg["m"]), int(cfg["h"]), bool(cfg["whiten"]), registry)
        except (KeyError, TypeError, ValueError) as exc:
            raise ModelFileError(path, f"bad encoder config ({exc})") from None
        if cfg.get("groups") != enc.groups:
            raise ModelFileError(path, f"encoder groups {cfg.get('groups')} do not match the "
                                       f"registry's {enc.groups}")
        for g in enc.groups:
            if [list(x) for x in enc.slot_edges(g)] != cfg.get("slots", {}).get(g):
                raise ModelFileError(path, f"group '{g}': the file's slots "
                                           f"{cfg.get('slots', {}).get(g)} do not match the "
                                           f"registry's {enc.slot_edges(g)}")
        for g in cfg.get("fitted", []):
            d = enc.group_points(g) * 2
            try:
                mean, comps, std = (arrays[f"{g}.{k}"] for k in ("mean", "components", "std"))
            except KeyError as exc:
                raise ModelFileError(path, f"group '{g}' lacks array {exc}") from None
            if mean.shape != (d,) or comps.shape != (enc.h, d) or std.shape != (enc.h,):
                raise ModelFileError(path, f"group '{g}': array shapes {mean.shape}, "
                                           f"{comps.shape}, {std.shape} do not match "
                                           f"m={enc.m}, h={enc.h} (expected ({d},), "
                                           f"({enc.h}, {d}), ({enc.h},))")
            if not (np.all(np.isfinite(mean)) and np.all(np.isfinite(comps))
                    and np.all(np.isfinite(std)) and np.all(std > 0)):
                raise ModelFileError(path, f"group '{g}': non-finite or zero arrays")
            enc.pca[g] = GroupPCA(mean.astype(np.float64), comps.astype(np.float64),
                                  std.astype(np.float64),
                                  int(cfg.get("n_train", {}).get(g, 0)))
        return enc
