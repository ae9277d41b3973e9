"""Design space v2: what the dataset samples, and a record of how each design was made.

Three spaces (`DESIGN_SPACES`):

- ``own``: our parametric families with their ranges widened to what designers make
  (`garments.WIDE`), drawn uniformly;
- ``edits``: a design of ``own`` plus 1–4 editor-style moves (`nsm_core.pattern.edit`):
  a vertex or a curve handle moved by up to ±10 cm, symmetric or not, and hem shapes
  (curved, one corner lower), keeping only valid patterns;
- ``gpg``: the parameter space of the Korosteleva reference template of the same name
  (`templates.gpg`), placed on our body (`pattern.placement`). It needs the folder of those
  template files (the package ships none of them).

`sample_design` returns the pattern and a JSON-able `source` dict saying which space and
which parameters (or moves) produced it; the dataset stores it with each garment.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import PatternError
from ..pattern.edit import HandleKey, handle_position, move_handle, vertex_correspondence
from ..pattern.geometry import edge_length, rotation_matrix
from ..pattern.model import SewingPattern
from ..pattern.validate import find_problems

DESIGN_SPACES: tuple[str, ...] = ("own", "edits", "gpg")
MAX_MOVE_CM = 10.0  # largest editor move of a perturbation, per axis
MAX_SEAM_MISMATCH = 0.2  # relative stitch-length difference an edit may leave (eased seams)
EDIT_KINDS: tuple[str, ...] = ("vertex", "handle", "hem_curve", "hem_corner")


@dataclass
class Design:
    """A sampled design: the pattern (cm, on our body) and how it was made (JSON-able)."""

    pattern: SewingPattern
    source: dict[str, Any] = field(default_factory=dict)


def resolve_spaces(spec: str) -> list[str]:
    """Spaces named by 'all' or a comma-separated list of `DESIGN_SPACES`."""
    from . import TemplateError

    if spec == "all":
        return list(DESIGN_SPACES)
    spaces = [s.strip() for s in spec.split(",") if s.strip()]
    bad = [s for s in spaces if s not in DESIGN_SPACES]
    if bad or not spaces:
        raise TemplateError(f"unknown design space(s) {', '.join(bad) or repr(spec)}; choose "
                            f"from {', '.join(DESIGN_SPACES)} or all")
    return spaces


# What the samplers draw changed at each revision (records without one are revision 1):
# 2 — gpg designs graded to our body at the waist (`grading`); 3 — hooded designs of the
# own space without deep V or narrow necks (`garments.NARROW_HOODED`); 4 — own trousers
# with heavy legs get a snug waist (`garments.coupled`); 5 — hoods of the own space tall
# enough to go over the head (`garments.NARROW_HOODED`, hood_height from 34 cm).
SAMPLER_REVISION = 5


def sample_design(space: str, garment_type: str, rng: np.random.Generator,
                  gpg_root: str | Path | None = None, max_tries: int = 50) -> Design:
    """A valid design of `garment_type` drawn from `space` with `rng` (deterministic per state).

    Its `source` names the space, what produced it and the `SAMPLER_REVISION`. Raises
    TemplateError for an unknown space or type, for ``gpg`` without `gpg_root`, or when no
    valid design turns up in `max_tries` draws.
    """
    from . import TemplateError, sample

    if space == "own":
        p = sample(garment_type, rng, max_tries=max_tries, space="own")
        design = Design(p, {"space": "own", "params": _values(p)})
    elif space == "edits":
        design = _sample_edits(garment_type, rng, max_tries)
    elif space == "gpg":
        design = _sample_gpg(garment_type, rng, gpg_root, max_tries)
    else:
        raise TemplateError(f"unknown design space '{space}'; choose from "
                            + ", ".join(DESIGN_SPACES))
    design.source["revision"] = SAMPLER_REVISION
    return design


def _values(p: SewingPattern) -> dict[str, float]:
    return {k: round(float(v["value"]), 6) for k, v in p.parameters.items()
            if isinstance(v, dict) and "value" in v}


# ---- the gpg space -------------------------------------------------------------------


def gpg_template_paths(gpg_root: str | Path, garment_type: str) -> list[Path]:
    """The reference template files under `gpg_root` (any depth) whose garment has the same
    basic panel groups as `garment_type` (e.g. `pants_flare.json` for pants_straight_sides,
    `skirt_2_panels_smaller_front.json` for skirt_2_panels). Files for another body pose
    (`*_TA_pose*`) are left out: our body is in the T-pose."""
    from . import TemplateError

    root = Path(gpg_root)
    found = [Path(p) for p in _templates_by_groups(str(root.resolve())).get(
        _group_key(garment_type), [])] if root.is_dir() else []
    if not found:
        raise TemplateError(f"no template for '{garment_type}' under {root} (the gpg space "
                            f"needs the Korosteleva template folder: --gpg-templates DIR)")
    return found


def gpg_template_path(gpg_root: str | Path, garment_type: str) -> Path:
    """The reference template named like the type, else the first of `gpg_template_paths`."""
    paths = gpg_template_paths(gpg_root, garment_type)
    named = [p for p in paths if p.stem == garment_type]
    return (named or paths)[0]


def _group_key(registry_type: str) -> tuple[str, ...]:
    from ..panels import load_registry

    reg = load_registry()
    t = reg.resolve_type(registry_type)
    return tuple(reg.type_groups(t)) if t else ()


@lru_cache(maxsize=4)
def _templates_by_groups(root: str) -> dict[tuple[str, ...], list[str]]:
    from ..panels import match_type
    from . import gpg

    out: dict[tuple[str, ...], list[str]] = {}
    for path in gpg.reference_templates(root):
        if "_TA_pose" in path.stem:
            continue
        t = match_type(gpg.load_template(path).pattern)
        if t is not None:
            out.setdefault(_group_key(t), []).append(str(path))
    return {k: sorted(v) for k, v in out.items()}


def _sample_gpg(garment_type: str, rng: np.random.Generator, gpg_root, max_tries: int
                ) -> Design:
    from . import TemplateError

    if gpg_root is None:
        raise TemplateError("the gpg design space needs the folder of the Korosteleva "
                            "parametrised templates (--gpg-templates DIR)")
    from ..pattern.placement import normalise_placement
    from . import gpg
    from .grading import grade_to_body

    paths = gpg_template_paths(gpg_root, garment_type)
    path = paths[int(rng.integers(len(paths)))] if len(paths) > 1 else paths[0]
    template = gpg.load_template(path)
    pattern, values = gpg.sample(template, rng, max_tries=max_tries)
    placed, correction = normalise_placement(pattern)
    placed, graded = grade_to_body(placed, garment_type)
    # The template's own registry type maps its panels onto the slots (pants_flare's edge runs
    # are not pants_straight_sides'); only a template the registry does not know is named
    # after the family it was drawn for.
    from ..panels import load_registry

    if load_registry().resolve_type(placed.garment_type or path.stem) is None:
        placed.garment_type = garment_type
    source = {"space": "gpg", "template": path.name, "params": _jsonable(values),
              "placement": _jsonable(getattr(correction, "__dict__", {}))}
    if graded:
        source["graded"] = _jsonable(graded)
    return Design(placed, source)


def _jsonable(x):
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, (np.floating, float)):
        return round(float(x), 6)
    if isinstance(x, (np.integer, int, bool, str)) or x is None:
        return x.item() if isinstance(x, np.generic) else x
    return str(x)


# ---- the edits space -----------------------------------------------------------------


def _sample_edits(garment_type: str, rng: np.random.Generator, max_tries: int) -> Design:
    from . import TemplateError, sample, sliver_reason

    last = ""
    for _ in range(max_tries):
        base = sample(garment_type, rng, max_tries=max_tries, space="own")
        n = int(rng.integers(1, 5))
        pattern, moves = base, []
        for _ in range(n):
            step = random_move(pattern, rng)
            if step is None:
                continue
            pattern, move = step
            moves.append(move)
        if not moves:
            last = "no move applied"
            continue
        reason = edit_rejection(pattern) or sliver_reason(pattern)
        if reason is None:
            pattern.name = base.name + "_e" + str(len(moves))
            return Design(pattern, {"space": "edits", "base": {"space": "own",
                                                               "params": _values(base)},
                                    "moves": moves})
        last = reason
    raise TemplateError(f"{garment_type}: no valid edited design in {max_tries} tries "
                        f"(last: {last})")


def edit_rejection(pattern: SewingPattern) -> str | None:
    """Why an edited pattern is not a valid design: a validation error, or a seam whose two
    lengths differ by more than MAX_SEAM_MISMATCH; None when it is fine."""
    errors, _ = find_problems(pattern)
    if errors:
        return f"error: {errors[0]}"
    for k, s in enumerate(pattern.stitches):
        la = edge_length(pattern.panels[s.a.panel], pattern.panels[s.a.panel].edges[s.a.edge])
        lb = edge_length(pattern.panels[s.b.panel], pattern.panels[s.b.panel].edges[s.b.edge])
        if abs(la - lb) / max(la, lb, 1e-9) > MAX_SEAM_MISMATCH:
            return f"stitch {k}: seam lengths differ by {abs(la - lb) / max(la, lb):.0%}"
    return None


def random_move(pattern: SewingPattern, rng: np.random.Generator
                ) -> tuple[SewingPattern, dict] | None:
    """One editor-style move of a random kind (EDIT_KINDS); None when none applies."""
    kind = EDIT_KINDS[int(rng.integers(len(EDIT_KINDS)))]
    if kind == "vertex":
        return _vertex_move(pattern, rng)
    if kind == "handle":
        return _handle_move(pattern, rng)
    return _hem_move(pattern, rng, curve=(kind == "hem_curve"))


def _mirror_for(pattern: SewingPattern, panel: str, rng: np.random.Generator):
    """(partner, correspondence) for a symmetric move half the time, else None."""
    if rng.random() < 0.5:
        return None
    from ..panels import UnsupportedPanelError, load_registry, slots_of
    from ..pattern.edit import mirror_partner

    try:
        slots = slots_of(pattern)
    except (UnsupportedPanelError, PatternError):
        return None
    partner = mirror_partner(pattern, slots, load_registry(), panel) or panel
    match = vertex_correspondence(pattern, panel, partner)
    return None if match is None else (partner, match)


def _vertex_move(pattern: SewingPattern, rng: np.random.Generator):
    names = sorted(pattern.panels)
    panel = names[int(rng.integers(len(names)))]
    index = int(rng.integers(len(pattern.panels[panel].vertices)))
    key = HandleKey(panel, index)
    delta = rng.uniform(-MAX_MOVE_CM, MAX_MOVE_CM, 2)
    mirror = _mirror_for(pattern, panel, rng)
    out = move_handle(pattern, key, handle_position(pattern, key) + delta, mirror=mirror)
    return out, {"kind": "vertex", "panel": panel, "index": index,
                 "delta": [round(float(d), 4) for d in delta], "mirror": mirror is not None}


def _handle_move(pattern: SewingPattern, rng: np.random.Generator):
    curved = [(name, j) for name in sorted(pattern.panels)
              for j, e in enumerate(pattern.panels[name].edges)
              if e.kind in ("quadratic", "cubic")]
    if not curved:
        return _vertex_move(pattern, rng)
    panel, j = curved[int(rng.integers(len(curved)))]
    edge = pattern.panels[panel].edges[j]
    index = int(rng.integers(len(edge.control)))
    key = HandleKey(panel, index, j)
    # A handle move is bounded by the edge's own size too: ±10 cm on a 6 cm neckline curve
    # turns it inside out, which no designer means.
    reach = min(MAX_MOVE_CM, 0.5 * edge_length(pattern.panels[panel], edge))
    delta = rng.uniform(-reach, reach, 2)
    mirror = _mirror_for(pattern, panel, rng)
    out = move_handle(pattern, key, handle_position(pattern, key) + delta, mirror=mirror)
    return out, {"kind": "handle", "panel": panel, "edge": j, "index": index,
                 "delta": [round(float(d), 4) for d in delta], "mirror": mirror is not None}


def hem_edges(pattern: SewingPattern) -> list[tuple[str, int]]:
    """Unstitched edges that form a hem: per panel, the free edge lowest in 3D whose
    midpoint lies within 3 cm of the panel's lowest point (and runs mostly sideways)."""
    stitched = {(side.panel, side.edge) for s in pattern.stitches for side in s.sides()}
    out = []
    for name in sorted(pattern.panels):
        p = pattern.panels[name]
        r = rotation_matrix(p.rotation)[:, :2]
        world = p.vertices @ r.T + p.translation
        low = world[:, 1].min()
        best = None
        for j, e in enumerate(p.edges):
            if (name, j) in stitched:
                continue
            a, b = world[e.start], world[e.end]
            mid_y = 0.5 * (a[1] + b[1])
            run = np.linalg.norm(b - a)
            if run < 1e-6 or abs(b[1] - a[1]) > 0.7 * run or mid_y > low + 3.0:
                continue
            if best is None or mid_y < best[0]:
                best = (mid_y, j)
        if best is not None:
            out.append((name, best[1]))
    return out


def _down_local(pattern: SewingPattern, panel: str) -> np.ndarray:
    """Panel-local unit direction (2,) whose 3D image points most downwards (−y)."""
    r = rotation_matrix(pattern.panels[panel].rotation)[:, :2]
    d = r.T @ np.array([0.0, -1.0, 0.0])
    n = np.linalg.norm(d)
    return d / n if n > 1e-9 else np.array([0.0, -1.0])


def _hem_move(pattern: SewingPattern, rng: np.random.Generator, curve: bool):
    hems = hem_edges(pattern)
    if not hems:
        return _vertex_move(pattern, rng)
    panel, j = hems[int(rng.integers(len(hems)))]
    out = pattern.copy()
    edge = out.panels[panel].edges[j]
    if curve:
        # A curved hem: the control point's offset across the edge, ± up to a quarter of its
        # length (negative bulges the other way); applied to the partner hem for symmetry.
        bulge = float(rng.uniform(-0.25, 0.25))
        edge.kind, edge.control = "quadratic", ((0.5, bulge),)
        return out, {"kind": "hem_curve", "panel": panel, "edge": j, "bulge": round(bulge, 4)}
    # One hem corner lower (or higher): an asymmetric hem.
    corner = edge.start if rng.random() < 0.5 else edge.end
    drop = float(rng.uniform(-MAX_MOVE_CM, MAX_MOVE_CM))
    key = HandleKey(panel, int(corner))
    moved = move_handle(pattern, key, handle_position(pattern, key)
                        + drop * _down_local(pattern, panel))
    return moved, {"kind": "hem_corner", "panel": panel, "edge": j, "vertex": int(corner),
                   "drop_cm": round(drop, 4)}


def design_seed(seed: int, garment_type: str, index: int, space: str = "v1") -> list[int]:
    """The generator seed of design `index` of a type: v1 [seed, type, index]; the v2 spaces
    add theirs, so each space draws its own stream. The dataset builder, `nsm pattern
    sample` and the space fit all draw with it."""
    from . import TEMPLATE_TYPES

    type_no = TEMPLATE_TYPES.index(garment_type)
    if space == "v1":
        return [int(seed), type_no, int(index)]
    return [int(seed), type_no, 1 + DESIGN_SPACES.index(space), int(index)]


__all__ = ["DESIGN_SPACES", "EDIT_KINDS", "MAX_MOVE_CM", "SAMPLER_REVISION", "Design",
           "sample_design", "resolve_spaces", "random_move", "hem_edges", "edit_rejection",
           "gpg_template_path", "gpg_template_paths", "design_seed"]
