"""Named drape settings: dataset v1's, and v2's (at rest, woven-cloth stretch, self-contact).

A profile is what a dataset build records in its `build.json`; every garment of the build
is draped with it, so the dataset is one dataset.
"""

from __future__ import annotations

import dataclasses

from .quality import V2_THRESHOLDS, QualityThresholds
from .sim import DrapeConfig

PROFILES: tuple[str, ...] = ("v1", "v2")
V2_MAX_SECONDS = 5.0  # simulated seconds a v2 drape may take to come to rest
# Woven cloth barely stretches: at v1's 1e2 a heavy skirt stretched its waist ~9 % and slid
# 5-14 cm down the hips, still creeping at 5 s; at 1e3 the same skirts rest by 2-3 s with
# stretch p99 ≈ 1.02 (session-4 probes, docs/dataset.md).
# Shear is woven cloth's soft direction (1e1, a hundredth of the weave's stretch): at 1e2 it
# held flared panels out as fans (session 6).
V2_STRETCH_KE = (1.0e3, 1.0e3, 1.0e1)
# One non-linear iteration with 40 PCG iterations instead of 4 × 10: the same matrix work,
# but smooth (whole-garment) motion converges ~10× further per step (a free fall: 22 % vs
# 2 % of the exact step), so drapes come to rest sooner — a 2-panel skirt in 2.8 s of
# simulated time instead of 4.1 s, 67 s of CPU instead of 140 s (session 6).
V2_ITERATIONS, V2_LINEAR_ITERATIONS = 1, 40
V2_PREDRAPE_SECONDS = 1.0  # coarse VBD pre-drape (`predrape`): folds instead of fans


def drape_settings(profile: str, sim_seconds: float | None = None
                   ) -> tuple[DrapeConfig, QualityThresholds]:
    """The simulation settings and acceptance rules of a named profile.

    v1: 2 s, no self-contact, v1's thresholds. v2: up to V2_MAX_SECONDS until fewer than
    1.5 % of vertices move (GarmentCodeData's rest rule), `V2_STRETCH_KE`, cloth self-contact
    on (without it 60-80 % of first drapes crossed themselves and kept sliding through
    their own folds, so nearly every garment needed the self-contact drape anyway),
    `V2_ITERATIONS` × `V2_LINEAR_ITERATIONS`, a `V2_PREDRAPE_SECONDS` coarse VBD
    pre-drape and `quality.V2_THRESHOLDS`.
    """
    if profile == "v1":
        cfg = DrapeConfig(sim_seconds=2.0 if sim_seconds is None else sim_seconds)
        return cfg, QualityThresholds()
    if profile != "v2":
        raise ValueError(f"unknown drape profile '{profile}'; choose from {', '.join(PROFILES)}")
    cfg = DrapeConfig(sim_seconds=V2_MAX_SECONDS if sim_seconds is None else sim_seconds,
                      settle_share=0.015, min_seconds=1.0, stretch_ke=V2_STRETCH_KE,
                      self_collision=True, iterations=V2_ITERATIONS,
                      linear_iterations=V2_LINEAR_ITERATIONS,
                      pre_seconds=V2_PREDRAPE_SECONDS)
    return cfg, dataclasses.replace(V2_THRESHOLDS)


def profile_record(profile: str) -> dict:
    """The settings of a profile that decide its drapes (JSON-able), for `build.json`: a
    build resumed after a profile's settings changed must not mix the two. Every simulation
    setting but `device` (where it runs, not what it computes) is recorded."""
    cfg, th = drape_settings(profile)
    c = dataclasses.asdict(cfg)
    c.pop("device")
    return {"name": profile, "sim": {k: (list(v) if isinstance(v, tuple) else v)
                                     for k, v in c.items()},
            "thresholds": dataclasses.asdict(th)}


__all__ = ["PROFILES", "V2_ITERATIONS", "V2_LINEAR_ITERATIONS", "V2_MAX_SECONDS",
           "V2_PREDRAPE_SECONDS", "V2_STRETCH_KE", "drape_settings", "profile_record"]
