"""Parametric garment templates (the paper's 12 base types and 7 unseen combinations).

Every type builds a `SewingPattern` in cm, laid around our T-pose body frame
(`body_frame`), with exactly the panel names, vertex ids, edge loops and stitches of the
reference template of the same name, so that the slot registry applies unchanged.
Parameters and their ranges are ours; `sample` draws a valid design from a seeded
generator.

    >>> import numpy as np
    >>> from nsm_core import templates
    >>> p = templates.sample("tee", np.random.default_rng(0))
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping

import numpy as np

from ..errors import PatternError, TemplateError
from ..pattern.geometry import panel_outline, signed_area
from ..pattern.model import SewingPattern
from ..pattern.validate import find_problems
from ._build import stitch_all
from .garments import GARMENT_TYPES, PARAM_DOCS, coupled

BASE_TYPES: tuple[str, ...] = (
    "tee", "tee_sleeveless", "jacket", "jacket_hood", "dress_sleeveless",
    "wb_dress_sleeveless", "jumpsuit_sleeveless", "pants_straight_sides", "wb_pants_straight",
    "skirt_2_panels", "skirt_4_panels", "skirt_8_panels")
UNSEEN_TYPES: tuple[str, ...] = (
    "tee_hood", "jacket_sleeveless", "jacket_hood_sleeveless", "dress", "jumpsuit",
    "wb_jumpsuit_sleeveless", "skirt_waistband")
TEMPLATE_TYPES: tuple[str, ...] = BASE_TYPES + UNSEEN_TYPES

MIN_PANEL_THICKNESS = 1.5  # cm: 2·area/perimeter below this counts as a sliver
_RANGE_SLACK = 1e-9

__all__ = ["SPACES", "TEMPLATE_TYPES", "BASE_TYPES", "UNSEEN_TYPES", "TemplateError", "param_space",
           "param_doc", "build", "default_pattern", "sample", "rejection_reason", "sliver_reason",
           "MIN_PANEL_THICKNESS", "TYPE_SETS", "resolve_types"]


TYPE_SETS: dict[str, tuple[str, ...]] = {"base": BASE_TYPES, "unseen": UNSEEN_TYPES,
                                         "all": TEMPLATE_TYPES}


def resolve_types(spec: str) -> list[str]:
    """Template types named by 'base', 'unseen', 'all', or a comma-separated list."""
    if spec in TYPE_SETS:
        return list(TYPE_SETS[spec])
    types = [t.strip() for t in spec.split(",") if t.strip()]
    bad = [t for t in types if t not in TEMPLATE_TYPES]
    if bad or not types:
        raise TemplateError(f"unknown type(s) {', '.join(bad) or repr(spec)}; choose from "
                            + ", ".join(TEMPLATE_TYPES) + ", or base, unseen, all")
    return types


def _type(garment_type: str):
    try:
        return GARMENT_TYPES[garment_type]
    except KeyError:
        raise TemplateError(f"unknown garment type '{garment_type}'; choose from "
                            + ", ".join(TEMPLATE_TYPES)) from None


SPACES: tuple[str, ...] = ("v1", "own")
"""Parameter ranges of our own families: "v1" (dataset v1's) and "own" (design space v2)."""


def param_space(garment_type: str, space: str = "v1") -> dict[str, tuple[float, float, float]]:
    """Parameters of a type: name → (lo, hi, default); lengths in cm, ratios unitless.

    `space` "v1" gives dataset v1's ranges, "own" the v2 sampling ranges (widened, but a
    skirt's waist narrower: see `garments.NARROW_BY_TYPE`).
    """
    gt = _type(garment_type)
    if space not in SPACES:
        raise TemplateError(f"unknown parameter space '{space}'; choose from "
                            + ", ".join(SPACES))
    return dict(gt.params if space == "v1" else gt.wide)


def param_doc(name: str) -> str:
    """One-line description of a parameter, with its unit."""
    return PARAM_DOCS.get(name, "")


def _resolve(garment_type: str, params: Mapping[str, float] | None) -> dict[str, float]:
    gt = _type(garment_type)
    space = {k: (*gt.valid[k], d) for k, (_, _, d) in gt.params.items()}
    params = dict(params or {})
    unknown = sorted(set(params) - set(space))
    if unknown:
        raise TemplateError(f"{garment_type}: unknown parameter(s) {', '.join(unknown)}")
    out = {}
    for name, (lo, hi, default) in space.items():
        v = float(params.get(name, default))
        if not (lo - _RANGE_SLACK <= v <= hi + _RANGE_SLACK):
            raise TemplateError(f"{garment_type}: {name} = {v:g} is outside [{lo:g}, {hi:g}]")
        out[name] = v
    return out


def _name(garment_type: str, values: dict[str, float]) -> str:
    defaults = {k: d for k, (_, _, d) in GARMENT_TYPES[garment_type].params.items()}
    if values == defaults:
        return f"{garment_type}_default"
    blob = json.dumps({k: round(v, 6) for k, v in sorted(values.items())})
    return f"{garment_type}_{hashlib.sha1(blob.encode()).hexdigest()[:10]}"


def build(garment_type: str, params: Mapping[str, float] | None = None) -> SewingPattern:
    """The pattern (cm, placed in our body frame) of a type; missing params take defaults.

    Raises TemplateError for an unknown type or parameter or an out-of-range value. The
    result is not validated; `sample` only returns valid designs.
    """
    gt = _type(garment_type)
    values = _resolve(garment_type, params)
    pieces, seams = gt.build(values)
    by_name = {pc.panel.name: pc for pc in pieces}
    return SewingPattern(
        name=_name(garment_type, values),
        panels={pc.panel.name: pc.panel for pc in pieces},
        stitches=stitch_all(by_name, seams),
        parameters={k: {"value": v, "range": list(gt.valid[k])}
                    for k, v in values.items()},
        parameter_order=list(values),
        properties={"template": garment_type, "body_frame": "nsm_tpose_cm_yup_zfront"},
        garment_type=garment_type,
    )


def default_pattern(garment_type: str) -> SewingPattern:
    """The type built with every parameter at its default."""
    return build(garment_type)


def rejection_reason(pattern: SewingPattern) -> str | None:
    """Why `sample` would reject this design (error, warning, sliver panel), or None."""
    errors, warnings = find_problems(pattern)
    if errors:
        return f"error: {errors[0]}"
    if warnings:
        return f"warning: {warnings[0]}"
    return sliver_reason(pattern)


def sliver_reason(pattern: SewingPattern) -> str | None:
    """Which panel is a sliver (2·area/perimeter < MIN_PANEL_THICKNESS), or None."""
    for panel in pattern.panels.values():
        outline = panel_outline(panel, 16)
        per = float(np.linalg.norm(np.diff(np.vstack([outline, outline[:1]]), axis=0),
                                   axis=1).sum())
        thick = 2 * abs(signed_area(outline)) / max(per, 1e-9)
        if thick < MIN_PANEL_THICKNESS:
            return f"panel '{panel.name}' is too thin ({thick:.2f} cm)"
    return None


def sample(garment_type: str, rng: np.random.Generator, max_tries: int = 50,
           space: str = "v1") -> SewingPattern:
    """A random valid design: parameters drawn uniformly in their `space`'s ranges from `rng`.

    Invalid draws (any validation error or warning, a sliver panel) are redrawn up to
    `max_tries` times; the result is deterministic for a given generator state.
    """
    ranges = param_space(garment_type, space)
    last = ""
    for _ in range(max_tries):
        values = {k: float(rng.uniform(lo, hi)) for k, (lo, hi, _) in ranges.items()}
        if space == "own":
            values = coupled(garment_type, values, ranges)
        try:
            pattern = build(garment_type, values)
        except (PatternError, ValueError, ArithmeticError) as exc:
            last = f"build failed: {exc}"
            continue
        reason = rejection_reason(pattern)
        if reason is None:
            return pattern
        last = reason
    raise TemplateError(f"{garment_type}: no valid design in {max_tries} tries (last: {last})")
