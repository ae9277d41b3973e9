"""`GarmentModel`: pattern → γ → UV-position maps → mesh in one call, with stage timings.

This is the API the app and the command line use: encode a pattern with the PCA
encoder, decode γ with D into one map per present slot, read the maps out into one
stitched mesh. Interpolation mixes embeddings; `swap_group` replaces a basic panel group
(sleeves on/off, hood on/off, 2/4/8-panel skirt, skirt ↔ pants) and returns a valid,
stitched pattern.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from .assets import MODEL_DIR
from .encoding import PCAEncoder
from .encoding.coverage import (
    Coverage,
    DesignSpace,
    GammaLimits,
    gamma_limits,
    space_for_encoder,
)
from .errors import ModelFileError
from .memory import Trimmer
from .model.decoder import Decoder
from .panels import slots_of
from .pattern.model import SewingPattern
from .readout import ReadoutMesh, readout
from .swap import _default_template, swap_group, template_for_groups
from .uv.frames import SlotFrame, is_mirrored, load_frames
from .uv.garment import pattern_frames, pattern_masks

MASK_SOURCES = ("pattern", "pca")
# A model folder's quality decoder (128² maps, for a paused edit and exports) beside its
# live `model.pt`: the same encoder, frames and design space, another resolution.
QUALITY_FILE = "model_128.pt"
QUALITY_CHOICES = ("auto", "always", "never")


@dataclass
class MeshResult:
    """One `mesh()` answer: the read-out garment, per-stage milliseconds, the pattern whose
    outlines and stitches were used, γ, and where the masks came from ('pattern'/'pca')."""

    readout: ReadoutMesh
    timings: dict[str, float]
    pattern: SewingPattern
    gamma: np.ndarray
    mask_source: str
    maps: dict[str, np.ndarray] = field(default_factory=dict)
    # How far the pattern (or γ) is from what this model was trained on; None when the
    # model ships no coverage limits.
    coverage: Coverage | None = None
    # Per group: how many of γ's coefficients D was given at the training range's edge
    # instead (`GammaLimits`); `gamma` above is the unlimited one.
    limited: dict[str, int] = field(default_factory=dict)
    limit_reason: str = ""  # the words for `limited` when there is no `coverage` to hold them

    @property
    def in_range(self) -> bool:
        """False when the design is outside the model's training space (see `range_reason`)."""
        return (self.coverage is None or self.coverage.inside) and not self.limited

    @property
    def range_reason(self) -> str:
        """Which groups are out of range and how far ('' in range)."""
        return self.limit_reason if self.coverage is None else self.coverage.reason


class GarmentModel:
    """The Neural Sewing Machine at inference: PCA encoder + decoder D + readout.

    D is only ever given coefficients within their training range (`gamma_limits`: the
    space's stored ranges plus a margin, or a fixed bound without them); `limit=False`
    hands it γ as it is."""

    def __init__(self, decoder: Decoder, encoder: PCAEncoder, frames: dict[str, SlotFrame],
                 threads: int | None = None, space: DesignSpace | None = None,
                 limit: bool = True):
        self.decoder = decoder.eval()
        self.encoder = encoder
        # The design space the model knows: its own encoder with the training's limits.
        self.space = None if space is None else DesignSpace(space.name, encoder,
                                                            space.score_limits,
                                                            space.outline_limit_cm,
                                                            space.outline_limits,
                                                            space.coeff_ranges)
        self.gamma_limits: GammaLimits | None = (gamma_limits(encoder, self.space) if limit
                                                 else None)
        self.frames = frames
        self.registry = encoder.registry
        self.res = decoder.config.res
        self._slot_index = {s: i for i, s in enumerate(self.registry.slot_names)}
        if threads is not None:
            torch.set_num_threads(threads)
        self._trimmer = Trimmer()

    @classmethod
    def from_run(cls, folder: str | Path, threads: int | None = None) -> GarmentModel:
        """Load `model.pt`, `encoder.npz` and `uv_frames.json` of a run (or assets) folder."""
        from .model.checkpoint import load_decoder

        folder = Path(folder)
        if not (folder / "model.pt").exists():
            raise ModelFileError(folder / "model.pt", "no trained model here (train one with "
                                 "`nsm train`, or copy a run's files to assets/model/)")
        return cls(load_decoder(folder / "model.pt"), PCAEncoder.load(folder / "encoder.npz"),
                   load_frames(str(folder / "uv_frames.json")), threads,
                   space_for_encoder("encoder.npz", folder))

    @classmethod
    def from_assets(cls, threads: int | None = None) -> GarmentModel:
        """The shipped model in `assets/model/` (raises ModelFileError when it is missing)."""
        return cls.from_run(MODEL_DIR, threads)

    @staticmethod
    def has_quality(folder: str | Path) -> bool:
        """Whether a model folder holds a quality decoder (`QUALITY_FILE`)."""
        return (Path(folder) / QUALITY_FILE).is_file()

    @classmethod
    def quality_from_run(cls, folder: str | Path, live: GarmentModel | None = None,
                         threads: int | None = None) -> GarmentModel | None:
        """The quality model of a model folder: its `QUALITY_FILE` decoder on the folder's
        encoder, frames and design space (those of `live`, the folder's live model, when
        given: nothing is read twice), or None when the folder has none. ModelFileError
        when the file is unreadable, or its decoder was trained against another encoder
        than the folder's (its γ would mean something else to it)."""
        from .model.checkpoint import read_decoder

        folder = Path(folder)
        path = folder / QUALITY_FILE
        if not path.is_file():
            return None
        decoder, meta = read_decoder(path)
        if live is None:
            live = cls.from_run(folder, threads)
        want = live.encoder.digest()
        got = meta.get("encoder_digest")
        if got is None:
            raise ModelFileError(path, "the file does not say which encoder its decoder was "
                                       "trained against, so it cannot be used with "
                                       f"{folder / 'encoder.npz'}; retrain it with "
                                       "`nsm train --encoder` on that encoder")
        if got != want:
            raise ModelFileError(path, f"its decoder was trained against another encoder "
                                       f"({got[:12]}) than {folder / 'encoder.npz'} "
                                       f"({want[:12]}); train it with `nsm train --encoder "
                                       f"{folder / 'encoder.npz'}`")
        if decoder.config.gamma_dim != live.encoder.dim:
            raise ModelFileError(path, f"its decoder takes γ of {decoder.config.gamma_dim} "
                                       f"values, the encoder gives {live.encoder.dim}")
        return cls(decoder, live.encoder, live.frames, threads, live.space,
                   limit=live.gamma_limits is not None)

    @classmethod
    def for_export(cls, folder: str | Path, quality: str = "auto",
                   threads: int | None = None) -> GarmentModel:
        """The model an export meshes with: the folder's quality model when it has one
        (`quality` auto), must have one (always: ModelFileError when not), or the live
        model (never)."""
        if quality not in QUALITY_CHOICES:
            raise ValueError(f"quality must be one of {', '.join(QUALITY_CHOICES)}")
        live = cls.from_run(folder, threads)
        if quality == "never":
            return live
        q = cls.quality_from_run(folder, live, threads)
        if q is None and quality == "always":
            raise ModelFileError(Path(folder) / QUALITY_FILE,
                                 "no quality model in this folder (train one at --res 128 "
                                 "on its encoder and frames, see docs/model.md)")
        return q or live

    # ---- the three stages ----------------------------------------------------------------

    def encode(self, pattern: SewingPattern) -> np.ndarray:
        """γ (130,) float32 of a pattern; raises UnsupportedPanelError for unknown panels."""
        return self.encoder.encode(pattern).astype(np.float32)

    def _present_slots(self, gamma: np.ndarray) -> list[str]:
        return [s for g in self.encoder.present_groups(gamma) for s in self.registry.groups[g]]

    def limit_gamma(self, gamma: np.ndarray) -> tuple[np.ndarray, dict[str, int]]:
        """(the γ (dim,) float32 D is given, limited coefficients per group): γ clipped to
        the training range; γ itself when it is inside (or the model has no limit)."""
        if self.gamma_limits is None:
            return np.asarray(gamma, dtype=np.float32), {}
        return self.gamma_limits.apply(gamma)

    def decode_maps(self, gamma: np.ndarray, slots: list[str] | None = None,
                    profile: str | None = None) -> dict[str, np.ndarray]:
        """(R, R, 3) float32 cm UV-position map per slot (default: every present slot), of
        γ limited to the training range (`limit_gamma`), as draped with `profile`."""
        return self._decode_limited(self.limit_gamma(gamma)[0], slots, profile)

    @property
    def profiles(self) -> tuple[str, ...]:
        """The drape profiles D tells apart (() when it takes none: it learnt one)."""
        return self.decoder.config.profiles

    def _profile_row(self, profile: str | None) -> torch.Tensor | None:
        """D's profile input for one garment: None for a D without one (it knows a single
        physics, so any profile gets that), else the row of `profile` (None: D's
        default); ValueError for a profile D does not know."""
        cfg = self.decoder.config
        if not cfg.profile_input:
            return None
        return torch.tensor([cfg.profile_index(profile)])

    @torch.inference_mode()
    def _decode_limited(self, gamma: np.ndarray, slots: list[str] | None = None,
                        profile: str | None = None) -> dict[str, np.ndarray]:
        # γ here is already the limited one (`mesh` limits it once, for D and the report).
        slots = self._present_slots(gamma) if slots is None else slots
        if not slots:
            return {}
        g = torch.as_tensor(np.asarray(gamma, dtype=np.float32))[None]
        idx = torch.tensor([self._slot_index[s] for s in slots])
        out = self.decoder(g, torch.zeros(len(slots), dtype=torch.long), idx,
                           self._profile_row(profile))
        arr = out.permute(0, 2, 3, 1).numpy()
        return {s: arr[i] for i, s in enumerate(slots)}

    def decode(self, gamma: np.ndarray) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
        """(maps, masks): position maps (R, R, 3) cm and PCA⁻¹ masks (R, R) bool per slot."""
        return self.decode_maps(gamma), self.encoder.masks(gamma, self.res, self.frames)

    def mesh(self, source: SewingPattern | np.ndarray, template: SewingPattern | None = None,
             masks: str | None = None, profile: str | None = None) -> MeshResult:
        """Mesh of a pattern (masks from its real outlines by default) or of γ (PCA⁻¹
        outlines on `template`'s structure, default the type with γ's groups). `profile`:
        the drape profile to preview (default D's own default, v2 for a model with
        profile input; ignored by a model without one)."""
        t0 = time.perf_counter()
        self._profile_row(profile)  # an unknown profile fails before any work
        if isinstance(source, SewingPattern):
            from .slots import match_slots

            # A garment in another layout (GarmentCode's torso halves, numbered skirt
            # panels) is meshed as its slot pattern, and the mesh split back into its panels.
            view = match_slots(source, self.registry)
            if not view.encodable:
                raise view.error()
            if not view.direct:
                assert view.slot_pattern is not None  # an encodable view has one
                res = self.mesh(view.slot_pattern, template, masks, profile)
                res.readout = view.split_back(res.readout)
                res.pattern = source
                return res
            pattern = source
            raw = self.encoder.raw(pattern)
            gamma = self.encoder.encode_raw(raw)
            tc = time.perf_counter()
            cov = None if self.space is None else self.space.coverage_raw(raw, gamma)
            masks = masks or "pattern"
        else:
            gamma = np.asarray(source, dtype=np.float32)
            tc = time.perf_counter()
            cov = None if self.space is None else self.space.coverage_gamma(gamma)
            masks = masks or "pca"
            pattern = None
        coverage_ms = (time.perf_counter() - tc) * 1e3  # the range check, of every edit
        # D extrapolates badly (a near-degenerate component whitens a few cm into hundreds),
        # so it gets the limited γ; the verdict above and the PCA⁻¹ outlines below keep the
        # raw one: PCA⁻¹ is linear, so its outline is the shape asked for, and limiting
        # it would move the panel away from the pattern the user drew.
        gamma_d, limited = self.limit_gamma(gamma)
        if cov is not None and limited:
            assert self.gamma_limits is not None  # nothing is limited without limits
            cov.note_limited(limited, self.gamma_limits.words)
        t1 = time.perf_counter()
        maps = self._decode_limited(gamma_d, profile=profile)
        t2 = time.perf_counter()
        use_pca = pattern is None or masks == "pca"
        if not use_pca and masks != "pattern":
            raise ValueError(f"masks must be one of {MASK_SOURCES}")
        if pattern is None:
            pattern = self.pattern_from_gamma(gamma, template)
        # One set of frames for masks and readout (with panel frames: the pattern's own).
        frames = pattern_frames(pattern, self.frames)
        if use_pca:
            mask_maps = self.encoder.masks(gamma, self.res, frames)
        else:
            mask_maps = pattern_masks(pattern, self.res, frames)
        t3 = time.perf_counter()
        ro = readout(pattern, maps, mask_maps, frames)
        t4 = time.perf_counter()
        self._trimmer.tick()
        ms = {"encode_ms": (t1 - t0) * 1e3 - coverage_ms, "coverage_ms": coverage_ms,
              "decode_ms": (t2 - t1) * 1e3,
              "masks_ms": (t3 - t2) * 1e3, "readout_ms": (t4 - t3) * 1e3,
              "total_ms": (t4 - t0) * 1e3}
        why = "" if not limited or self.gamma_limits is None else \
            self.gamma_limits.reason(limited)
        return MeshResult(ro, ms, pattern, gamma, masks, maps, cov, limited, why)

    # ---- pattern-space helpers -------------------------------------------------------------

    def pattern_from_gamma(self, gamma: np.ndarray, template: SewingPattern | None = None
                           ) -> SewingPattern:
        """A valid pattern with γ's PCA⁻¹ outlines on `template`'s structure (default: the
        template type of γ's groups)."""
        if template is None:
            template = _default_template(template_for_groups(
                self.encoder.present_groups(gamma), self.registry))
        return self.encoder.to_pattern(np.asarray(gamma, dtype=np.float64), template)

    def ghost_outlines(self, pattern: SewingPattern, gamma: np.ndarray | None = None
                       ) -> dict[str, np.ndarray]:
        """The pattern as the model sees it: each panel's outline decoded from γ (the PCA
        reconstruction its masks use), (K, 2) panel-local cm, so the editor can show when
        an edit leaves the known space. `gamma`: the pattern's γ when already known.
        (Not refitted into curves: that took ~100 ms a call, the decode ~2 ms.)"""
        g = self.encode(pattern) if gamma is None else np.asarray(gamma, dtype=np.float32)
        outlines = self.encoder.decode_outlines(g)
        out = {}
        for name, a in slots_of(pattern, self.registry).items():
            poly = outlines.get(a.slot)
            if poly is not None:
                mirrored = is_mirrored(pattern.panels[name])
                out[name] = poly * np.array([-1.0, 1.0]) if mirrored else poly
        return out

    @staticmethod
    def interpolate(gamma_a: np.ndarray, gamma_b: np.ndarray, alpha: float) -> np.ndarray:
        """γ = α·γ_A + (1 − α)·γ_B, as the paper mixes garments."""
        a = float(alpha)
        return (a * np.asarray(gamma_a, np.float32)
                + (1 - a) * np.asarray(gamma_b, np.float32)).astype(np.float32)

    def swap_group(self, pattern: SewingPattern, group: str, variant: str | None
                   ) -> SewingPattern:
        """Replace one basic panel group: `variant` is a template type whose group of the
        same region (torso, sleeves, hood, lower, waistband) takes `group`'s place — or
        adds it when absent; None removes the group. Panels whose structure survives keep
        their exact geometry; the rest come from PCA⁻¹ of the new embedding."""
        return swap_group(self.encoder, pattern, group, variant)


def mask_agreement(pattern: SewingPattern, encoder: PCAEncoder, res: int,
                   frames: dict[str, SlotFrame]) -> dict[str, float]:
    """Per slot, IoU of the PCA⁻¹ mask with the mask of the pattern's real outline (1 = same)."""
    frames = pattern_frames(pattern, frames)
    real = pattern_masks(pattern, res, frames)
    pca = encoder.masks(encoder.encode(pattern), res, frames)
    out = {}
    for s, m in real.items():
        p = pca.get(s)
        if p is None:
            continue
        inter = np.logical_and(m, p).sum()
        union = np.logical_or(m, p).sum()
        out[s] = float(inter / union) if union else 1.0
    return out


__all__ = ["GarmentModel", "MeshResult", "MODEL_DIR", "QUALITY_CHOICES", "QUALITY_FILE",
           "swap_group", "template_for_groups", "mask_agreement"]
