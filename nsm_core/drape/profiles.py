"""Named drape settings: dataset v1's, and v2's (at rest, self-contact where folds cross).

A profile is what a dataset build records in its `build.json`; every garment of the build
is draped with it, so the dataset is one dataset.
"""

from __future__ import annotations

import dataclasses

from .quality import V2_THRESHOLDS, QualityThresholds
from .sim import DrapeConfig

PROFILES: tuple[str, ...] = ("v1", "v2")
V2_MAX_SECONDS = 5.0  # simulated seconds a v2 drape may take to come to rest


def needs_self_contact_retry(quality) -> bool:
    """True when a drape without self-contact was rejected only for crossing itself: the
    folds can cross there, so the garment is draped again with cloth self-contact on
    (about 3× the cost, paid only where it matters)."""
    if quality is None or quality.accepted:
        return False
    reasons = [r.strip() for r in quality.reason.split(";")]
    return bool(reasons) and all(r.startswith("self-intersecting") for r in reasons)


def drape_settings(profile: str, sim_seconds: float | None = None
                   ) -> tuple[DrapeConfig, QualityThresholds]:
    """The simulation settings and acceptance rules of a named profile.

    v1: 2 s, no self-contact, v1's thresholds. v2: up to V2_MAX_SECONDS until fewer than
    1.5 % of vertices move (GarmentCodeData's rest rule) and `quality.V2_THRESHOLDS`;
    self-contact is off here and turned on by the builder for a second try where the first
    drape crossed itself (`needs_self_contact_retry`).
    """
    if profile == "v1":
        cfg = DrapeConfig(sim_seconds=2.0 if sim_seconds is None else sim_seconds)
        return cfg, QualityThresholds()
    if profile != "v2":
        raise ValueError(f"unknown drape profile '{profile}'; choose from {', '.join(PROFILES)}")
    cfg = DrapeConfig(sim_seconds=V2_MAX_SECONDS if sim_seconds is None else sim_seconds,
                      settle_share=0.015, min_seconds=1.0)
    return cfg, dataclasses.replace(V2_THRESHOLDS)


__all__ = ["PROFILES", "V2_MAX_SECONDS", "drape_settings", "needs_self_contact_retry"]
