"""Read and write sewing patterns: Korosteleva & Lee specification and GarmentCode's variant.

Readers check every JSON type on the way in, so that a bad file raises only
`PatternFormatError` (or another `PatternError`), never a bare KeyError/TypeError.
We write the same specification in cm (`units_in_meter: 100`), atomically.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import PatternError, PatternFormatError
from ..fileio import atomic_write_text
from .model import Edge, EdgeKind, EdgeRef, Panel, SewingPattern, Stitch

_NUM = (int, float)


def _fail(msg: str, panel: str | None = None, edge: int | None = None) -> PatternFormatError:
    return PatternFormatError(msg, panel, edge)


def _number(x: Any, what: str, panel: str | None = None, edge: int | None = None) -> float:
    if isinstance(x, bool) or not isinstance(x, _NUM):
        raise _fail(f"{what} must be a number, got {type(x).__name__}", panel, edge)
    return float(x)


def _vec(x: Any, n: int, what: str, panel: str | None = None, edge: int | None = None
         ) -> list[float]:
    if not isinstance(x, (list, tuple)) or len(x) != n:
        raise _fail(f"{what} must be a list of {n} numbers", panel, edge)
    return [_number(v, what, panel, edge) for v in x]


def _int(x: Any, what: str, panel: str | None = None, edge: int | None = None) -> int:
    if isinstance(x, bool) or not isinstance(x, int):
        if isinstance(x, float) and x.is_integer():
            return int(x)
        raise _fail(f"{what} must be an integer, got {x!r}", panel, edge)
    return x


def _read_curvature(c: Any, scale: float, panel: str, ei: int) -> tuple[EdgeKind, tuple]:
    if c is None:
        return "straight", ()
    if isinstance(c, (list, tuple)):  # GPG: one relative quadratic control point
        return "quadratic", (tuple(_vec(c, 2, "curvature", panel, ei)),)
    if not isinstance(c, dict):
        raise _fail("curvature must be [cx, cy] or {type, params}", panel, ei)
    kind = c.get("type")
    params = c.get("params")
    if not isinstance(params, list):
        raise _fail("curvature params must be a list", panel, ei)
    if kind == "quadratic":
        if len(params) != 1:
            raise _fail("quadratic curvature needs one control point", panel, ei)
        return "quadratic", (tuple(_vec(params[0], 2, "control point", panel, ei)),)
    if kind == "cubic":
        if len(params) != 2:
            raise _fail("cubic curvature needs two control points", panel, ei)
        return "cubic", tuple(tuple(_vec(p, 2, "control point", panel, ei)) for p in params)
    if kind == "circle":
        if len(params) != 3:
            raise _fail("circle curvature needs [radius, large_arc, right]", panel, ei)
        r = _number(params[0], "circle radius", panel, ei) * scale
        return "circle", (r, bool(params[1]), bool(params[2]))
    raise _fail(f"unknown curvature type {kind!r}", panel, ei)


def _read_panel(name: str, d: Any, scale: float) -> Panel:
    if not isinstance(d, dict):
        raise _fail("panel must be an object", name)
    verts = d.get("vertices")
    if not isinstance(verts, list):
        raise _fail("missing 'vertices' list", name)
    vertices = np.array([_vec(v, 2, "vertex", name) for v in verts], dtype=np.float64)
    vertices = vertices.reshape(-1, 2) * scale
    edges_d = d.get("edges")
    if not isinstance(edges_d, list):
        raise _fail("missing 'edges' list", name)
    edges = []
    for ei, e in enumerate(edges_d):
        if not isinstance(e, dict):
            raise _fail("edge must be an object", name, ei)
        ends = e.get("endpoints")
        if not isinstance(ends, list) or len(ends) != 2:
            raise _fail("edge needs 'endpoints': [i, j]", name, ei)
        i, j = (_int(v, "endpoint", name, ei) for v in ends)
        kind, control = _read_curvature(e.get("curvature"), scale, name, ei)
        label = e.get("label", "")
        edges.append(Edge(i, j, kind, control, label if isinstance(label, str) else str(label)))
    t = _vec(d.get("translation", [0, 0, 0]), 3, "translation", name)
    r = _vec(d.get("rotation", [0, 0, 0]), 3, "rotation", name)
    label = d.get("label", "")
    return Panel(name, vertices, edges, np.array(t) * scale, np.array(r),
                 label if isinstance(label, str) else str(label))


def _read_side(s: Any, k: int) -> EdgeRef:
    if not isinstance(s, dict) or not isinstance(s.get("panel"), str):
        raise PatternFormatError(f"stitch {k}: each side needs {{'panel': name, 'edge': i}}")
    return EdgeRef(s["panel"], _int(s.get("edge"), f"stitch {k} edge", s["panel"]))


def pattern_from_dict(data: Any, name: str = "pattern") -> SewingPattern:
    """Parse a specification dict (GPG template, dataset sample, GarmentCode, ours) into cm."""
    if not isinstance(data, dict):
        raise PatternFormatError("the file is not a JSON object")
    props = data.get("properties", {})
    if not isinstance(props, dict):
        raise PatternFormatError("'properties' must be an object")
    pat = data.get("pattern")
    if not isinstance(pat, dict):
        raise PatternFormatError("missing 'pattern' object")
    source: dict[str, Any] = {"units_in_meter": None, "units_inferred": False, "notes": []}
    if "units_in_meter" in props:
        units = _number(props["units_in_meter"], "units_in_meter")
        if not math.isfinite(units) or units <= 0:
            raise PatternFormatError(f"units_in_meter must be positive, got {units}")
    else:
        # Early generator files (2020) and hand-written ones carry no unit: a wrong guess
        # explodes or shrinks the garment, so infer from sizes and say so, or refuse.
        units, why = infer_units(data)
        source["units_inferred"] = True
        source["notes"].append(f"no properties.units_in_meter: {why}")
    source["units_in_meter"] = units
    if props.get("curvature_coords", "relative") != "relative":
        raise PatternFormatError("only 'relative' curvature_coords are supported")
    scale = 100.0 / units
    panels_d = pat.get("panels")
    if not isinstance(panels_d, dict):
        raise PatternFormatError("'pattern.panels' must be an object")
    order = pat.get("panel_order")
    if order is None:
        order = list(panels_d)
    if not isinstance(order, list) or not all(isinstance(n, str) for n in order):
        raise PatternFormatError("'panel_order' must be a list of panel names")
    missing = [n for n in order if n not in panels_d]
    if missing:
        raise PatternFormatError(f"panel_order names missing panels: {', '.join(missing)}")
    order = order + [n for n in panels_d if n not in order]
    panels = {n: _read_panel(n, panels_d[n], scale) for n in order}
    stitches = []
    st = pat.get("stitches", [])
    if not isinstance(st, list):
        raise PatternFormatError("'pattern.stitches' must be a list")
    for k, s in enumerate(st):
        if not isinstance(s, list) or len(s) not in (2, 3):
            raise PatternFormatError(f"stitch {k} must be [side, side] or [side, side, tag]")
        rw = len(s) == 3 and s[2] == "right_wrong"
        stitches.append(Stitch(_read_side(s[0], k), _read_side(s[1], k), rw))
    params = data.get("parameters", {})
    porder = data.get("parameter_order", [])
    cons = data.get("constraints", {})
    gtype = props.get("garment_type", "")
    return SewingPattern(
        name=str(data.get("name", name)),
        panels=panels,
        stitches=stitches,
        parameters=params if isinstance(params, dict) else {},
        parameter_order=porder if isinstance(porder, list) else [],
        constraints=cons if isinstance(cons, dict) else {},
        properties={**{k: v for k, v in props.items() if k not in ("units_in_meter", SOURCE_KEY)},
                    SOURCE_KEY: source},
        garment_type=gtype if isinstance(gtype, str) else "",
    )


SOURCE_KEY = "nsm_source"
"""`pattern.properties[SOURCE_KEY]`: how the file was read — `units_in_meter` (as read or
inferred), `units_inferred`, `notes` (one line each, shown as load warnings). Never saved."""

# Candidate file units (units per metre), most likely first: cm, Maya ×3 (the generator's
# 2020 body was SMPL ×300), mm, m, inch.
_UNIT_CANDIDATES = ((100.0, "cm"), (300.0, "Maya ×300 units (1/3 cm)"), (1000.0, "mm"),
                    (1.0, "m"), (100.0 / 2.54, "inches"))
# A garment for an adult, in cm: the placed pattern spans at most this (x: arms out in a
# T-pose plus slack; y: floor to above the head; z: front to back), and its largest
# panel is at least a hand and at most a floor-length skirt across.
_MAX_SPAN_CM = np.array([215.0, 215.0, 160.0])
_PANEL_EXTENT_CM = (8.0, 200.0)


def infer_units(data: dict) -> tuple[float, str]:
    """(units_in_meter, why) of a specification dict without `units_in_meter`, from the sizes
    of its panels and of their 3D placement; PatternFormatError when no usual unit fits."""
    from .geometry import rotation_matrix

    pat = data.get("pattern")
    panels = pat.get("panels") if isinstance(pat, dict) else None
    placed, extents = [], []
    for name, d in (panels.items() if isinstance(panels, dict) else ()):
        try:
            v = np.array([_vec(x, 2, "vertex", name) for x in d["vertices"]]).reshape(-1, 2)
            t = np.array(_vec(d.get("translation", [0, 0, 0]), 3, "translation", name))
            r = rotation_matrix(np.array(_vec(d.get("rotation", [0, 0, 0]), 3, "rotation", name)))
        except (PatternFormatError, KeyError, TypeError, AttributeError):
            continue  # the panel reader names what is wrong with it
        if len(v) and np.isfinite(v).all() and np.isfinite(t).all():
            placed.append(v @ r[:, :2].T + t)
            extents.append(float(np.max(np.ptp(v, axis=0))))
    if not placed or max(extents) <= 0:
        # Nothing to measure: the reader goes on in cm and reports the real problem.
        return 100.0, "no readable panel to infer the unit from; read as cm"
    span = np.ptp(np.concatenate(placed), axis=0)
    largest = max(extents)
    for units, label in _UNIT_CANDIDATES:
        k = 100.0 / units
        lo, hi = _PANEL_EXTENT_CM
        if np.all(span * k <= _MAX_SPAN_CM) and lo <= largest * k <= hi:
            size = " × ".join(f"{v:.0f}" for v in span * k)
            return units, (f"read as {label} (units_in_meter {units:g}), the first usual unit "
                           f"in which it fits an adult body: {size} cm, largest panel "
                           f"{largest * k:.0f} cm")
    raise PatternFormatError(
        "missing properties.units_in_meter, and the panel sizes fit no usual unit "
        f"(cm, Maya ×300, mm, m, inch; placed size {span[0]:.4g} × {span[1]:.4g} × "
        f"{span[2]:.4g} file units): add units_in_meter to the file's properties")


def load_notes(pattern: SewingPattern) -> list[str]:
    """One line per thing the reader had to decide for this file (e.g. inferred units)."""
    src = pattern.properties.get(SOURCE_KEY)
    return list(src.get("notes", [])) if isinstance(src, dict) else []


def load_pattern(path: str | os.PathLike, validate: bool = True) -> SewingPattern:
    """Read a pattern file into cm; with `validate`, raise the first PatternError found."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise PatternFormatError(f"cannot read {path}: {exc}") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise PatternFormatError(f"{path.name} is not valid JSON: {exc}") from None
    name = path.stem
    if name == "specification":
        name = path.parent.name
    try:
        pattern = pattern_from_dict(data, name=name)
    except PatternError:
        raise
    except (KeyError, IndexError, TypeError, ValueError, AttributeError) as exc:
        # A guard against reader gaps: the caller only ever sees the typed error.
        raise PatternFormatError(f"{path.name}: malformed pattern ({exc})") from None
    if validate:
        from .validate import validate as _validate

        _validate(pattern)
    return pattern


def _write_curvature(e: Edge) -> Any:
    if e.kind == "straight":
        return None
    if e.kind == "quadratic":
        return [float(v) for v in e.control[0]]
    if e.kind == "cubic":
        return {"type": "cubic", "params": [[float(v) for v in c] for c in e.control]}
    r, large, right = e.control
    return {"type": "circle", "params": [float(r), bool(large), bool(right)]}


def pattern_to_dict(pattern: SewingPattern) -> dict[str, Any]:
    """The specification dict of a pattern, in cm with `units_in_meter: 100`."""
    panels = {}
    for name, p in pattern.panels.items():
        edges = []
        for e in p.edges:
            ed: dict[str, Any] = {"endpoints": [int(e.start), int(e.end)]}
            c = _write_curvature(e)
            if c is not None:
                ed["curvature"] = c
            if e.label:
                ed["label"] = e.label
            edges.append(ed)
        pd: dict[str, Any] = {
            "vertices": [[float(x), float(y)] for x, y in p.vertices],
            "edges": edges,
            "translation": [float(v) for v in p.translation],
            "rotation": [float(v) for v in p.rotation],
        }
        if p.label:
            pd["label"] = p.label
        panels[name] = pd
    stitches = []
    for s in pattern.stitches:
        row: list[Any] = [{"panel": s.a.panel, "edge": int(s.a.edge)},
                          {"panel": s.b.panel, "edge": int(s.b.edge)}]
        if s.right_wrong:
            row.append("right_wrong")
        stitches.append(row)
    props = {k: v for k, v in pattern.properties.items() if k != SOURCE_KEY}
    props.update({"curvature_coords": "relative", "units_in_meter": 100})
    props.setdefault("normalize_panel_translation", False)
    if pattern.garment_type:
        props["garment_type"] = pattern.garment_type
    out: dict[str, Any] = {
        "name": pattern.name,
        "pattern": {"panels": panels, "stitches": stitches, "panel_order": pattern.panel_order},
        "properties": props,
    }
    if pattern.parameters:
        out["parameters"] = pattern.parameters
        out["parameter_order"] = pattern.parameter_order
    if pattern.constraints:
        out["constraints"] = pattern.constraints
    return out


def save_pattern(pattern: SewingPattern, path: str | os.PathLike) -> None:
    """Write the pattern as specification JSON in cm, atomically."""
    atomic_write_text(path, json.dumps(pattern_to_dict(pattern), indent=1) + "\n")
