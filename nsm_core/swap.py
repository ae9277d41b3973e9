"""Panel-group swaps, the choices they offer, and seam fitting (no Qt).

`swap_group` replaces one basic panel group (sleeves on/off, hood on/off, 2/4/8-panel
skirt, skirt ↔ pants, waistband) and returns a valid, stitched pattern. `swap_options`
says, for the current garment, which variants a swap can produce and why the others
cannot (so an editor offers only what works). `fit_seams` re-lengthens stitched edges
so that the two sides of every seam agree within a tolerance (a sleeve cap to its
armhole after a swap or an edit).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from .encoding import PCAEncoder
from .errors import PatternError
from .panels import Registry, load_registry, slots_of
from .pattern.geometry import edge_length, signed_area
from .pattern.model import Edge, Panel, SewingPattern
from .pattern.validate import find_problems, validate

SEAM_TOLERANCE = 0.02  # relative length difference a fitted seam may keep
_FIT_TARGET = 0.005  # what fitting aims for, well inside the tolerance
REMOVE = ""  # the variant that removes a group


@lru_cache(maxsize=64)
def _default_template(garment_type: str) -> SewingPattern:
    from . import templates

    return templates.default_pattern(garment_type)


def template_for_groups(groups: list[str], reg: Registry | None = None) -> str:
    """The template type whose basic panel groups are exactly `groups`."""
    from . import templates

    reg = reg or load_registry()
    want = set(groups)
    for t in templates.TEMPLATE_TYPES:
        if set(reg.type_groups(t)) == want:
            return t
    raise PatternError("no garment type combines the groups " + ", ".join(sorted(want)))


def group_variants(group: str, reg: Registry | None = None) -> list[str]:
    """Template types that contain panels of `group` (the choices for a swap)."""
    from . import templates

    reg = reg or load_registry()
    out = []
    for t in templates.TEMPLATE_TYPES:
        r = reg.resolve_type(t)
        if r is not None and group in reg.type_groups(r):
            out.append(t)
    return out


def swapped_groups(current: list[str], group: str, variant: str | None,
                   reg: Registry | None = None) -> list[str]:
    """The basic panel groups after replacing `group` by `variant`'s (None: removing it)."""
    reg = reg or load_registry()
    region = reg.group_regions[group]
    new = [g for g in current if g != group]
    if variant:
        vgroups = [g for g in reg.type_groups(variant) if reg.group_regions[g] == region]
        if not vgroups:
            raise PatternError(f"'{variant}' has no {region} panels to put in place of "
                               f"'{group}'")
        new = [g for g in new if reg.group_regions[g] != region] + vgroups
    return [g for g in reg.group_names if g in set(new)]


def _titles(groups: list[str], reg: Registry) -> str:
    names = [reg.group_titles.get(g, g).lower() for g in groups]
    return ", ".join(names[:-1]) + " and " + names[-1] if len(names) > 1 else names[0]


def swap_options(pattern: SewingPattern, reg: Registry | None = None
                 ) -> dict[str, dict[str, str]]:
    """{group: {variant or REMOVE: reason it cannot be done, '' when it can}} for every
    basic panel group of the registry, given the groups `pattern` has now."""
    reg = reg or load_registry()
    current = sorted({a.group for a in slots_of(pattern, reg).values()},
                     key=reg.group_names.index)
    out: dict[str, dict[str, str]] = {}
    for group in reg.group_names:
        choices: dict[str, str] = {}
        for variant in [REMOVE, *group_variants(group, reg)]:
            if variant == REMOVE and group not in current:
                continue
            try:
                new = swapped_groups(current, group, variant or None, reg)
            except PatternError as exc:
                choices[variant] = str(exc)
                continue
            if not new:
                choices[variant] = "a garment needs at least one group of pieces"
                continue
            try:
                template_for_groups(new, reg)
                choices[variant] = ""
            except PatternError:
                choices[variant] = (f"no garment the model knows has {_titles(new, reg)} "
                                    "together")
        out[group] = choices
    return out


def swap_group(encoder: PCAEncoder, pattern: SewingPattern, group: str, variant: str | None
               ) -> SewingPattern:
    """Replace one basic panel group: `variant` is a template type whose group of the
    same region (torso, sleeves, hood, lower, waistband) takes `group`'s place — or
    adds it when absent; None removes the group. Panels whose structure survives keep
    their exact geometry; the rest come from PCA⁻¹ of the new embedding."""
    reg = encoder.registry
    if group not in reg.groups:
        raise PatternError(f"unknown panel group '{group}'")
    current = [a.group for a in slots_of(pattern, reg).values()]
    groups = [g for g in reg.group_names if g in set(current)]
    new = swapped_groups(groups, group, variant, reg)
    donor_gamma = encoder.encode(_default_template(variant)) if variant else None
    target_type = template_for_groups(new, reg)
    template = _default_template(target_type)
    gamma = encoder.encode(pattern)
    target_gamma = encoder.encode(template)
    out_gamma = np.zeros_like(gamma)
    pres = encoder.presence_slice()
    for g in new:
        sl = encoder.group_slice(g)
        if g in groups:
            out_gamma[sl] = gamma[sl]
        elif donor_gamma is not None and encoder.is_present(
                donor_gamma[pres][reg.group_names.index(g)]):
            out_gamma[sl] = donor_gamma[sl]
        else:
            out_gamma[sl] = target_gamma[sl]
        out_gamma[pres.start + reg.group_names.index(g)] = 1.0
    result = encoder.to_pattern(out_gamma, template)
    # Keep the user's exact panels where the slot and its vertex layout did not change.
    src = {a.slot: name for name, a in slots_of(pattern, reg).items()}
    for name, a in slots_of(result, reg).items():
        old = src.get(a.slot)
        if old is None or reg.slots[a.slot].group not in groups:
            continue
        po, pn = pattern.panels[old], result.panels[name]
        if len(po.vertices) == len(pn.vertices) and \
                [(e.start, e.end) for e in po.edges] == [(e.start, e.end) for e in pn.edges]:
            pn.vertices = po.vertices.copy()
            pn.edges = [e.copy() for e in po.edges]
    result.garment_type = target_type
    result.name = f"{pattern.name}_{target_type}" if pattern.name else target_type
    try:
        validate(result)
    except PatternError:
        # The kept panels and the new ones disagree (e.g. a hand-edited armhole that the
        # new sleeves cannot follow): fall back to the all-PCA pattern, which is coherent.
        result = encoder.to_pattern(out_gamma, template)
        result.garment_type = target_type
        validate(result)
    return result


# --- seams ---------------------------------------------------------------------------------

@dataclass
class SeamLength:
    """One stitch: both sides' lengths (cm) and how far apart they are."""

    index: int
    a: tuple[str, int]
    b: tuple[str, int]
    length_a: float
    length_b: float

    @property
    def difference(self) -> float:
        """length_a − length_b, cm."""
        return self.length_a - self.length_b

    @property
    def relative(self) -> float:
        """|difference| / the longer side (0 for two empty edges)."""
        m = max(self.length_a, self.length_b)
        return abs(self.difference) / m if m > 0 else 0.0


def seam_lengths(pattern: SewingPattern) -> list[SeamLength]:
    """Both sides of every stitch, in stitch order."""
    out = []
    for k, s in enumerate(pattern.stitches):
        pa, pb = pattern.panels[s.a.panel], pattern.panels[s.b.panel]
        out.append(SeamLength(k, (s.a.panel, s.a.edge), (s.b.panel, s.b.edge),
                              edge_length(pa, pa.edges[s.a.edge]),
                              edge_length(pb, pb.edges[s.b.edge])))
    return out


def _with_bulge(edge: Edge, panel: Panel, s: float) -> Edge:
    """The edge with its perpendicular control offsets scaled by `s` (a straight edge
    becomes a quadratic bulging by s, relative to its chord)."""
    if edge.kind == "straight":
        return Edge(edge.start, edge.end, "quadratic", ((0.5, s),), edge.label)
    return Edge(edge.start, edge.end, edge.kind,
                tuple((cx, cy * s) for cx, cy in edge.control), edge.label)


def _fit_curve(panel: Panel, i: int, target: float) -> bool:
    """Change the bulge of edge i so that its length is `target`; False when even a
    straight edge is too long or the bulge needed is implausible."""
    e = panel.edges[i]
    if e.kind not in ("straight", "quadratic", "cubic"):
        return False
    chord = float(np.linalg.norm(panel.vertices[e.end] - panel.vertices[e.start]))
    if chord >= target or chord == 0.0:
        return False
    if e.kind == "straight" or not any(abs(cy) > 1e-9 for _, cy in e.control):
        base = Edge(e.start, e.end, "quadratic", ((0.5, 1.0),), e.label)
        lo, hi, make = 0.0, _outward(panel) * 1.5, (lambda s: _with_bulge(base, panel, s))
    else:
        lo, hi, make = 0.0, 1.0, (lambda s: _with_bulge(e, panel, s))
        while edge_length(panel, make(hi)) < target and abs(hi) < 64:
            hi *= 2.0
    if edge_length(panel, make(hi)) < target:
        return False
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        if edge_length(panel, make(mid)) < target:
            lo = mid
        else:
            hi = mid
    panel.edges[i] = make(0.5 * (lo + hi))
    return True


def _outward(panel: Panel) -> float:
    """Sign of the perpendicular offset that bulges an edge out of the panel: the
    inside is on the left of the edges of a counter-clockwise loop."""
    return -1.0 if signed_area(panel.vertices) > 0 else 1.0


def _move_end(panel: Panel, i: int, target: float) -> None:
    """Slide edge i's end vertex along the chord so that the chord length scales to fit."""
    e = panel.edges[i]
    length = edge_length(panel, e)
    if length <= 0:
        return
    p0 = panel.vertices[e.start]
    panel.vertices[e.end] = p0 + (panel.vertices[e.end] - p0) * (target / length)


def _panel_ok(pattern: SewingPattern, name: str) -> bool:
    sub = SewingPattern(name=name, panels={name: pattern.panels[name]}, stitches=[])
    return not find_problems(sub)[0]


def _refit_side(pattern: SewingPattern, name: str, i: int, target: float) -> bool:
    """Re-lengthen edge i of panel `name` to `target` cm, keeping the panel valid:
    its curvature first (vertices stay, so other seams keep their lengths), else its
    end vertex. False (and the panel untouched) when neither works."""
    panel = pattern.panels[name]
    for change in (_fit_curve, _move_end):
        vertices, edges = panel.vertices.copy(), [e.copy() for e in panel.edges]
        if change(panel, i, target) is not False and _panel_ok(pattern, name):
            return True
        panel.vertices, panel.edges = vertices, edges
    return False


def fit_seams(pattern: SewingPattern, movable: set[str] | None = None,
              tolerance: float = SEAM_TOLERANCE) -> SewingPattern:
    """A copy of `pattern` whose stitched edges agree within `tolerance` (relative):
    each mismatched stitch gets one side re-lengthened to the other — a `movable`
    panel's side first, then the smaller panel's — by its curvature where it can, else
    by sliding its end vertex, never leaving a panel invalid. Returns the input
    unchanged when the fitted pattern would not validate."""
    out = pattern.copy()
    area = {n: abs(signed_area(p.vertices)) for n, p in out.panels.items()}
    for _ in range(4):
        worst = 0.0
        for seam in seam_lengths(out):
            if seam.relative <= _FIT_TARGET:
                continue
            worst = max(worst, seam.relative)
            sides = sorted([(seam.a, seam.length_b), (seam.b, seam.length_a)],
                           key=lambda s: (movable is not None and s[0][0] not in movable,
                                          area[s[0][0]]))
            for (name, i), target in sides:
                if _refit_side(out, name, i, target):
                    break
        if worst <= _FIT_TARGET:
            break
    if find_problems(out)[0] or max((s.relative for s in seam_lengths(out)), default=0.0) \
            > max(tolerance, max((s.relative for s in seam_lengths(pattern)), default=0.0)):
        return pattern
    return out
