"""Korosteleva & Lee's parametrised templates (Garment-Pattern-Generator): apply and sample.

A template file holds a sewing pattern in its default state plus `parameters` that say how
its edges change, the order to apply them in (`parameter_order`) and `constraints` that
hold afterwards (`length_equality`). The semantics follow the annotated specification
(`template_spec_with_comments.json`); where it is silent, the generator's behaviour:

- An influenced *edge* is one edge id or a *meta-edge* (a list of consecutive edge ids,
  treated as one edge from the first start to the last end; its vertices are the first
  edge's start and every listed edge's end, as the generator takes them even where a
  list skips an edge of the loop, as jacket_hood's `wideness` does). Its extension line is
  `along` when given (sign does not matter), else its own start→end chord.
- The fixed point is the meta-edge's start (`direction: end`), its end (`start`) or the
  midpoint of both (`both`). Every vertex of the meta-edge moves along the line only:
  `length` (multiplicative, neutral 1) scales each vertex's projection on the line from
  the fixed point by the value; `additive_length` (neutral 0) moves each vertex by the
  value, away from the fixed point along the line (a vertex on the fixed point stays), so
  `both` lengthens the edge by twice the value.
- `curve` (neutral 1) scales the relative control point of quadratic edges: a scalar
  scales its y (the bulge), a pair scales (x, y).
- Parameters apply one by one in `parameter_order`, each influence and edge in file
  order; then every `length_equality` constraint (in `constraint_order`) rescales each of
  its (meta-)edges, multiplicatively as above, to the mean of their lengths, measured
  along their line (`along` or the chord).
- Sampling draws every value uniformly in its range (values within 0.01 of zero are
  pushed to ±0.01, as the generator does, so a design stays invertible) and redraws
  designs that fail validation.

Everything here is in cm: the loader converts vertices and translations from the file's
`units_in_meter`, and `additive_length` values and ranges are converted with them.

    >>> import numpy as np
    >>> t = load_template("tee.json")
    >>> pattern, values = sample(t, np.random.default_rng(0))
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeGuard

import numpy as np

from ..errors import NoValidDesignError, PatternError, TemplateError
from ..pattern.io import pattern_from_dict
from ..pattern.model import Edge, SewingPattern
from ..pattern.validate import find_problems

__all__ = ["PARAMETER_TYPES", "NEUTRAL", "EdgeInfluence", "GPGParameter", "GPGConstraint",
           "GPGTemplate", "load_template", "template_from_dict", "apply", "sample",
           "constrained_lengths", "reference_templates", "MIN_ABS_VALUE"]

PARAMETER_TYPES: tuple[str, ...] = ("length", "additive_length", "curve")
NEUTRAL: dict[str, float] = {"length": 1.0, "additive_length": 0.0, "curve": 1.0}
CONSTRAINT_TYPES: tuple[str, ...] = ("length_equality",)
DIRECTIONS: tuple[str, ...] = ("start", "end", "both")
MIN_ABS_VALUE = 1e-2  # the generator's floor on |value|: zero would not be invertible
_RANGE_SLACK = 1e-9
_EQUAL_RTOL = 1e-5  # a constrained edge this close to the mean is left as it is

Value = float | list[float]


@dataclass(frozen=True)
class EdgeInfluence:
    """One (meta-)edge a parameter or constraint moves, on panel `panel`.

    `ids`: edge ids in loop order (one id, or several for a meta-edge); `along`: unit
    extension line (2,), or None for the chord; `value`: a constraint's stored scaling
    factor (1 in templates), unused by parameters.
    """

    panel: str
    ids: tuple[int, ...]
    direction: str = "both"
    along: tuple[float, float] | None = None
    value: float = 1.0


@dataclass(frozen=True)
class GPGParameter:
    """A template parameter: its type, neutral value, range(s) and the edges it moves.

    `ranges` holds one (lo, hi) per value: one for `length`/`additive_length` and scalar
    `curve` parameters, two for (x, y) `curve` parameters. cm for `additive_length`.
    """

    name: str
    type: str
    ranges: tuple[tuple[float, float], ...]
    influence: tuple[EdgeInfluence, ...]
    vector: bool = False  # True: the value is a list (a 2-value curve)

    def neutral(self) -> Value:
        """The value that leaves the template unchanged."""
        v = NEUTRAL[self.type]
        return [v] * len(self.ranges) if self.vector else v


@dataclass(frozen=True)
class GPGConstraint:
    """A `length_equality` constraint: every listed (meta-)edge ends at their mean length."""

    name: str
    type: str
    influence: tuple[EdgeInfluence, ...]


@dataclass
class GPGTemplate:
    """A parametrised template: the default pattern (cm, the file's own 3D placement),
    its parameters in application order and its constraints.

    `source_values`: the parameter values the file carried (neutral for a template; a
    generator sample's own values, cm for additive lengths, when a sample was loaded).
    """

    name: str
    pattern: SewingPattern
    parameters: dict[str, GPGParameter]
    parameter_order: list[str]
    constraints: dict[str, GPGConstraint]
    constraint_order: list[str]
    path: Path | None = None
    source_values: dict[str, Value] = field(default_factory=dict)

    def defaults(self) -> dict[str, Value]:
        """Neutral value of every parameter (1, 0 cm, or [1, 1]), in application order."""
        return {k: self.parameters[k].neutral() for k in self.parameter_order}

    def ranges(self) -> dict[str, tuple[float, float] | list[tuple[float, float]]]:
        """(lo, hi) of every parameter, a list of them for 2-value curves; cm for additive."""
        out: dict[str, tuple[float, float] | list[tuple[float, float]]] = {}
        for k in self.parameter_order:
            p = self.parameters[k]
            out[k] = list(p.ranges) if p.vector else p.ranges[0]
        return out


# ---------------------------------------------------------------- reading


def _is_number(x: Any) -> TypeGuard[float]:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def _range_pair(r: Any, what: str) -> tuple[float, float]:
    if not (isinstance(r, (list, tuple)) and len(r) == 2 and all(map(_is_number, r))):
        raise TemplateError(f"{what}: a range must be [lo, hi], got {r!r}")
    lo, hi = float(r[0]), float(r[1])
    if lo > hi:
        raise TemplateError(f"{what}: range [{lo:g}, {hi:g}] is empty")
    return lo, hi


def _edge_ids(ids: Any, what: str) -> tuple[int, ...]:
    seq = ids if isinstance(ids, list) else [ids]
    if not seq or not all(isinstance(i, int) and not isinstance(i, bool) for i in seq):
        raise TemplateError(f"{what}: edge 'id' must be an integer or a list of them, got {ids!r}")
    return tuple(seq)


def _read_influences(infl: Any, what: str, pattern: SewingPattern, curve: bool
                     ) -> tuple[EdgeInfluence, ...]:
    if not isinstance(infl, list):
        raise TemplateError(f"{what}: 'influence' must be a list")
    out = []
    for item in infl:
        if not isinstance(item, dict) or not isinstance(item.get("panel"), str):
            raise TemplateError(f"{what}: each influence needs a 'panel' name")
        panel = pattern.panels.get(item["panel"])
        if panel is None:
            raise TemplateError(f"{what}: influence names missing panel '{item['panel']}'")
        edges = item.get("edge_list")
        if not isinstance(edges, list):
            raise TemplateError(f"{what}: influence on '{panel.name}' needs an 'edge_list'")
        for e in edges:
            if curve:  # curve parameters list bare edge ids
                ids = _edge_ids(e, what)
                if len(ids) != 1:
                    raise TemplateError(f"{what}: a curve parameter takes single edge ids")
                ei = EdgeInfluence(panel.name, ids)
            else:
                if not isinstance(e, dict):
                    raise TemplateError(f"{what}: each edge_list entry must be an object")
                ids = _edge_ids(e.get("id"), what)
                direction = e.get("direction", "both")
                if direction not in DIRECTIONS:
                    raise TemplateError(f"{what}: direction must be one of "
                                        f"{', '.join(DIRECTIONS)}, got {direction!r}")
                along = e.get("along")
                if along is not None:
                    if not (isinstance(along, list) and len(along) == 2
                            and all(map(_is_number, along))):
                        raise TemplateError(f"{what}: 'along' must be [x, y]")
                    n = math.hypot(*along)
                    if n == 0:
                        raise TemplateError(f"{what}: 'along' is the zero vector")
                    along = (along[0] / n, along[1] / n)
                value = e.get("value", 1.0)
                if not _is_number(value) or value == 0:
                    raise TemplateError(f"{what}: constraint value must be a non-zero number")
                ei = EdgeInfluence(panel.name, ids, direction, along, float(value))
            for i in ei.ids:
                if not 0 <= i < len(panel.edges):
                    raise TemplateError(f"{what}: panel '{panel.name}' has no edge {i}")
            if curve and panel.edges[ei.ids[0]].kind != "quadratic":
                raise TemplateError(f"{what}: curve parameter on edge {ei.ids[0]} of panel "
                                    f"'{panel.name}', which is not a quadratic curve")
            out.append(ei)
    return tuple(out)


def _read_parameter(name: str, d: Any, pattern: SewingPattern, scale: float
                    ) -> tuple[GPGParameter, Value]:
    what = f"parameter '{name}'"
    if not isinstance(d, dict):
        raise TemplateError(f"{what} must be an object")
    ptype = d.get("type")
    if ptype not in PARAMETER_TYPES:
        raise TemplateError(f"{what}: type must be one of {', '.join(PARAMETER_TYPES)}, "
                            f"got {ptype!r}")
    value, rng = d.get("value"), d.get("range")
    vector = isinstance(value, list)
    if isinstance(value, list):
        if ptype != "curve" or len(value) != 2 or not all(map(_is_number, value)):
            raise TemplateError(f"{what}: only a curve takes a list value, of two numbers")
        if not (isinstance(rng, list) and len(rng) == 2):
            raise TemplateError(f"{what}: a 2-value curve needs two ranges")
        ranges = tuple(_range_pair(r, what) for r in rng)
    else:
        if not _is_number(value):
            raise TemplateError(f"{what}: 'value' must be a number, got {value!r}")
        ranges = (_range_pair(rng, what),)
    # Additive values are lengths in the file's units; multiplicative ones are unitless.
    k = scale if ptype == "additive_length" else 1.0
    ranges = tuple((lo * k, hi * k) for lo, hi in ranges)
    current: Value = ([float(v) for v in value] if isinstance(value, list)
                      else float(value) * k)
    infl = _read_influences(d.get("influence"), what, pattern, curve=ptype == "curve")
    return GPGParameter(name, ptype, ranges, infl, vector), current


def _names_in_order(order: Any, known: Mapping[str, Any], what: str) -> list[str]:
    if order is None:
        return list(known)
    if not isinstance(order, list) or not all(isinstance(n, str) for n in order):
        raise TemplateError(f"'{what}' must be a list of names")
    missing = [n for n in order if n not in known]
    if missing:
        raise TemplateError(f"'{what}' names undefined {', '.join(missing)}")
    # The generator applies every defined item; ones left out of the order come last.
    return list(order) + [n for n in known if n not in order]


def template_from_dict(data: Any, name: str = "template", path: Path | None = None
                       ) -> GPGTemplate:
    """A template from its specification dict; restored to its neutral state if it is a
    sample (parameter values away from neutral are undone in reverse order)."""
    try:
        pattern = pattern_from_dict(data, name=name)
    except PatternError as exc:
        raise TemplateError(f"{name}: {exc}") from None
    props = data.get("properties", {})
    scale = 100.0 / float(props.get("units_in_meter", 100))
    if props.get("normalize_panel_translation") is True:
        # The spec's one-time recentring: each panel's vertex mean becomes its local origin
        # and its translation takes up the offset, so an unrotated panel stays in place.
        for panel in pattern.panels.values():
            offset = panel.vertices.mean(axis=0)
            panel.vertices -= offset
            panel.translation[:2] += offset
        pattern.properties["normalize_panel_translation"] = False
    params_d = data.get("parameters", {})
    if not isinstance(params_d, dict):
        raise TemplateError(f"{name}: 'parameters' must be an object")
    params: dict[str, GPGParameter] = {}
    current: dict[str, Value] = {}
    for pname, pd in params_d.items():
        params[pname], current[pname] = _read_parameter(pname, pd, pattern, scale)
    order = _names_in_order(data.get("parameter_order"), params, "parameter_order")
    cons_d = data.get("constraints", {}) or {}
    if not isinstance(cons_d, dict):
        raise TemplateError(f"{name}: 'constraints' must be an object")
    constraints = {}
    for cname, cd in cons_d.items():
        if not isinstance(cd, dict) or cd.get("type") not in CONSTRAINT_TYPES:
            raise TemplateError(f"constraint '{cname}': type must be one of "
                                + ", ".join(CONSTRAINT_TYPES))
        constraints[cname] = GPGConstraint(cname, cd["type"], _read_influences(
            cd.get("influence"), f"constraint '{cname}'", pattern, curve=False))
    corder = _names_in_order(data.get("constraint_order") or None, constraints,
                             "constraint_order")
    template = GPGTemplate(name=str(data.get("name", name)) if path is None else name,
                           pattern=pattern, parameters=params, parameter_order=order,
                           constraints=constraints, constraint_order=corder, path=path,
                           source_values={k: current[k] for k in order})
    if any(current[k] != params[k].neutral() for k in params) or any(
            ei.value != 1.0 for c in constraints.values() for ei in c.influence):
        _restore_neutral(template, current)
    return template


def load_template(path: str | os.PathLike) -> GPGTemplate:
    """Read a parametrised template (or a sample of one) from a JSON file; cm throughout."""
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise TemplateError(f"cannot read {path}: {exc}") from None
    except json.JSONDecodeError as exc:
        raise TemplateError(f"{path.name} is not valid JSON: {exc}") from None
    name = path.parent.name if path.stem == "specification" else path.stem
    if not isinstance(data, dict):
        raise TemplateError(f"{path.name}: the file is not a JSON object")
    return template_from_dict(data, name=name, path=path)


def reference_templates(root: str | os.PathLike) -> list[Path]:
    """Every template file (*.json, any depth) under `root`, sorted by path."""
    root = Path(root)
    if not root.is_dir():
        raise TemplateError(f"no template folder at {root}")
    return sorted(p for p in root.rglob("*.json") if p.is_file())


# ---------------------------------------------------------------- geometry


def _meta_edge(pattern: SewingPattern, ei: EdgeInfluence
               ) -> tuple[list[int], np.ndarray, np.ndarray]:
    """Vertex ids along the (meta-)edge, their (K, 2) cm positions and the unit line (2,)."""
    panel = pattern.panels[ei.panel]
    edges = [panel.edges[i] for i in ei.ids]
    vids = [edges[0].start] + [e.end for e in edges]
    pts = panel.vertices[vids]
    if ei.along is not None:
        line = np.asarray(ei.along, dtype=np.float64)
    else:
        chord = pts[-1] - pts[0]
        n = float(np.hypot(*chord))
        if n < 1e-12:
            raise TemplateError(f"panel '{ei.panel}': edge {list(ei.ids)} has zero length, "
                                "so it has no direction to extend along")
        line = chord / n
    return vids, pts, line


def _extend(pattern: SewingPattern, ei: EdgeInfluence, value: float, multiplicative: bool
            ) -> None:
    """Move the (meta-)edge's vertices along its line about its fixed point, in place."""
    vids, pts, line = _meta_edge(pattern, ei)
    if ei.direction == "end":
        fixed = pts[0]
    elif ei.direction == "start":
        fixed = pts[-1]
    else:
        fixed = (pts[0] + pts[-1]) / 2
    offset = (pts - fixed) @ line  # (K,) signed distance along the line
    if multiplicative:
        new = pts + ((value - 1.0) * offset)[:, None] * line
    else:
        # Each vertex moves by `value` away from the fixed point; one on it does not move.
        side = np.where(np.isclose(offset, 0.0, atol=1e-8), 0.0, np.sign(offset))
        new = pts + (value * side)[:, None] * line
    pattern.panels[ei.panel].vertices[vids] = new


def _curve(pattern: SewingPattern, ei: EdgeInfluence, value: Value) -> None:
    panel = pattern.panels[ei.panel]
    i = ei.ids[0]
    e = panel.edges[i]
    cx, cy = e.control[0]
    if isinstance(value, list):
        cx, cy = cx * value[0], cy * value[1]
    else:
        cy = cy * value
    panel.edges[i] = Edge(e.start, e.end, e.kind, ((float(cx), float(cy)),), e.label)


def _apply_parameter(pattern: SewingPattern, p: GPGParameter, value: Value,
                     reverse: bool = False) -> None:
    """Apply `value` of one parameter in place; `reverse` walks the edges backwards
    (to undo a value, pass its inverse)."""
    for ei in reversed(p.influence) if reverse else p.influence:
        if p.type == "curve":
            _curve(pattern, ei, value)
        else:
            _extend(pattern, ei, float(value), multiplicative=p.type == "length")  # type: ignore[arg-type]


def _line_length(pattern: SewingPattern, ei: EdgeInfluence) -> float:
    """Length of a (meta-)edge along its line (`along`, or the chord), cm."""
    _, pts, line = _meta_edge(pattern, ei)
    return abs(float((pts[-1] - pts[0]) @ line))


def constrained_lengths(pattern: SewingPattern, constraint: GPGConstraint) -> list[float]:
    """Lengths (cm) along their lines of a constraint's (meta-)edges, in file order."""
    return [_line_length(pattern, ei) for ei in constraint.influence]


def _apply_constraints(template: GPGTemplate, pattern: SewingPattern
                       ) -> dict[str, list[float]]:
    """Hold every constraint in place; returns the scaling applied to each (meta-)edge."""
    applied: dict[str, list[float]] = {}
    for cname in template.constraint_order:
        c = template.constraints[cname]
        lengths = constrained_lengths(pattern, c)
        if not lengths:
            continue
        if min(lengths) < 1e-9:
            raise TemplateError(f"constraint '{cname}': an edge has no length to scale")
        target = sum(lengths) / len(lengths)
        factors = []
        for ei, length in zip(c.influence, lengths, strict=True):
            f = target / length
            if abs(f - 1.0) <= _EQUAL_RTOL:
                f = 1.0
            else:
                _extend(pattern, ei, f, multiplicative=True)
            factors.append(f)
        applied[cname] = factors
    return applied


def _restore_neutral(template: GPGTemplate, current: Mapping[str, Value]) -> None:
    """Undo a sample's constraints, then its parameter values in reverse order, in place."""
    pattern = template.pattern
    for cname in reversed(template.constraint_order):
        for ei in reversed(template.constraints[cname].influence):
            if ei.value != 1.0:
                _extend(pattern, ei, 1.0 / ei.value, multiplicative=True)
    for pname in reversed(template.parameter_order):
        p = template.parameters[pname]
        v = current[pname]
        if v == p.neutral():
            continue
        if p.type == "additive_length":
            inv: Value = -float(v)  # type: ignore[arg-type]
        else:
            vals = v if isinstance(v, list) else [v]
            if any(abs(x) < 1e-12 for x in vals):
                raise TemplateError(f"parameter '{pname}' is 0, so the template it was drawn "
                                    "from cannot be restored")
            inv = [1.0 / x for x in vals] if isinstance(v, list) else 1.0 / float(v)
        _apply_parameter(pattern, p, inv, reverse=True)
    for cname, c in template.constraints.items():
        template.constraints[cname] = GPGConstraint(c.name, c.type, tuple(
            EdgeInfluence(ei.panel, ei.ids, ei.direction, ei.along, 1.0) for ei in c.influence))


# ---------------------------------------------------------------- applying and sampling


def _resolve(template: GPGTemplate, values: Mapping[str, Any]) -> dict[str, Value]:
    unknown = sorted(set(values) - set(template.parameters))
    if unknown:
        raise TemplateError(f"{template.name}: unknown parameter(s) {', '.join(unknown)}")
    out: dict[str, Value] = {}
    for k in template.parameter_order:
        p = template.parameters[k]
        v = values.get(k, p.neutral())
        vals = list(v) if isinstance(v, (list, tuple, np.ndarray)) else [v]
        try:
            vals = [float(x) for x in vals]
        except (TypeError, ValueError):
            vals = []
        if len(vals) != len(p.ranges) or not all(map(math.isfinite, vals)):
            raise TemplateError(f"{template.name}: {k} takes {len(p.ranges)} finite number(s), "
                                f"got {v!r}")
        neutral = NEUTRAL[p.type]
        for x, (lo, hi) in zip(vals, p.ranges, strict=True):
            # Some templates' ranges leave out their own neutral value (wb_jumpsuit's
            # pants_wideness is 1.2-1.7); the template itself must stay reachable.
            if not (lo - _RANGE_SLACK <= x <= hi + _RANGE_SLACK or x == neutral):
                raise TemplateError(f"{template.name}: {k} = {x:g} is outside [{lo:g}, {hi:g}]")
        out[k] = vals if p.vector else vals[0]
    return out


def _design_name(template: GPGTemplate, values: Mapping[str, Value]) -> str:
    if dict(values) == template.defaults():
        return template.name
    blob = json.dumps({k: values[k] for k in sorted(values)}, sort_keys=True)
    return f"{template.name}_{hashlib.sha1(blob.encode()).hexdigest()[:10]}"


def apply(template: GPGTemplate, values: Mapping[str, Any], constraints: bool = True
          ) -> SewingPattern:
    """The template's pattern (cm, its own 3D placement) with `values` applied.

    `values`: parameter → number, or [x, y] for 2-value curves (cm for additive lengths);
    a parameter left out keeps its neutral value. The result carries the values and each
    constraint's scaling factors in its `parameters` / `constraints`, as a generator sample
    does. Raises TemplateError for an unknown parameter, a value outside its range or a
    degenerate edge; the result is not validated (see `sample`).

    Constraints hold after any values, neutral ones included, so a template whose file
    breaks its own constraint (skirt_4_panels' side seams differ by 1.8 %) comes out
    constrained; `constraints=False` gives the parameters' effect alone.
    """
    vals = _resolve(template, values)
    pattern = template.pattern.copy()
    for k in template.parameter_order:
        _apply_parameter(pattern, template.parameters[k], vals[k])
    factors = _apply_constraints(template, pattern) if constraints else {}
    if not np.all([np.isfinite(p.vertices).all() for p in pattern.panels.values()]):
        raise TemplateError(f"{template.name}: the values give non-finite vertices")
    pattern.name = _design_name(template, vals)
    pattern.garment_type = pattern.garment_type or template.name
    pattern.properties = {**pattern.properties, "template": template.name}
    pattern.parameters = _parameters_record(template, vals)
    pattern.parameter_order = list(template.parameter_order)
    pattern.constraints = _constraints_record(template, factors)
    return pattern


def _parameters_record(template: GPGTemplate, vals: Mapping[str, Value]) -> dict[str, Any]:
    """The `parameters` section of a sample (cm), as the generator writes it."""
    out: dict[str, Any] = {}
    for k in template.parameter_order:
        p = template.parameters[k]
        infl: dict[str, list[Any]] = {}
        for ei in p.influence:
            if p.type == "curve":
                entry: Any = ei.ids[0]
            else:
                entry = {"id": list(ei.ids) if len(ei.ids) > 1 else ei.ids[0],
                         "direction": ei.direction}
                if ei.along is not None:
                    entry["along"] = list(ei.along)
            infl.setdefault(ei.panel, []).append(entry)
        out[k] = {"value": vals[k],
                  "range": [list(r) for r in p.ranges] if p.vector else list(p.ranges[0]),
                  "type": p.type,
                  "influence": [{"panel": n, "edge_list": e} for n, e in infl.items()]}
    return out


def _constraints_record(template: GPGTemplate, factors: Mapping[str, list[float]]
                        ) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for cname in template.constraint_order:
        c = template.constraints[cname]
        fs = factors.get(cname, [1.0] * len(c.influence))
        infl: dict[str, list[Any]] = {}
        for ei, f in zip(c.influence, fs, strict=True):
            entry: dict[str, Any] = {"id": list(ei.ids) if len(ei.ids) > 1 else ei.ids[0],
                                     "direction": ei.direction, "value": f}
            if ei.along is not None:
                entry["along"] = list(ei.along)
            infl.setdefault(ei.panel, []).append(entry)
        out[cname] = {"type": c.type,
                      "influence": [{"panel": n, "edge_list": e} for n, e in infl.items()]}
    return out


def _draw(rng: np.random.Generator, lo: float, hi: float) -> float:
    v = float(rng.uniform(lo, hi))
    if abs(v) < MIN_ABS_VALUE:
        v = math.copysign(MIN_ABS_VALUE, v)
    return v


def draw_values(template: GPGTemplate, rng: np.random.Generator) -> dict[str, Value]:
    """One uniform draw of every parameter (in application order) from `rng`."""
    out: dict[str, Value] = {}
    for k in template.parameter_order:
        p = template.parameters[k]
        vals = [_draw(rng, lo, hi) for lo, hi in p.ranges]
        out[k] = vals if p.vector else vals[0]
    return out


def sample(template: GPGTemplate, rng: np.random.Generator, max_tries: int = 50,
           reject_warnings: bool = False) -> tuple[SewingPattern, dict[str, Value]]:
    """A valid random design of the template and the values that made it.

    Values are drawn uniformly in their ranges from `rng` (deterministic per generator
    state); a design with a validation error (self-intersecting outline, zero-length
    edge, ...), or with `reject_warnings` any warning, is redrawn. Raises
    NoValidDesignError after `max_tries` invalid draws.
    """
    last = ""
    for _ in range(max_tries):
        values = draw_values(template, rng)
        try:
            pattern = apply(template, values)
        except TemplateError as exc:
            last = str(exc)
            continue
        errors, warnings = find_problems(pattern)
        if errors:
            last = str(errors[0])
        elif reject_warnings and warnings:
            last = str(warnings[0])
        else:
            return pattern, values
    raise NoValidDesignError(f"{template.name}: no valid design in {max_tries} tries "
                             f"(last: {last})")
