"""`nsm pattern sample | validate | info`."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ..cli import parse_types
from ..errors import PatternError, UnsupportedPanelError
from .geometry import edge_length
from .io import load_pattern, save_pattern
from .svg import save_svg
from .validate import find_problems


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Register `nsm pattern ...` on the top-level subparsers."""
    p = sub.add_parser("pattern", help="sewing patterns: sample, validate, inspect")
    ps = p.add_subparsers(dest="pattern_command", required=True)

    s = ps.add_parser("sample", help="sample garments from the template library (JSON + SVG)")
    s.add_argument("--type", required=True,
                   help="a template type, or 'base', 'unseen', 'all' for every type of the set")
    s.add_argument("--n", type=int, default=1, help="garments per type")
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--out", required=True, help="output folder")
    s.add_argument("--no-svg", action="store_true", help="write JSON only")
    s.set_defaults(func=cmd_sample)

    v = ps.add_parser("validate", help="check pattern files; exit 1 if any has errors")
    v.add_argument("files", nargs="+")
    v.set_defaults(func=cmd_validate)

    i = ps.add_parser("info", help="panels, edges, stitches, slots of a pattern file")
    i.add_argument("file")
    i.add_argument("--json", action="store_true", help="one JSON object on stdout")
    i.set_defaults(func=cmd_info)


def cmd_sample(args: argparse.Namespace) -> int:
    """Sample `--n` garments per type with a seeded generator; write JSON (+ SVG)."""
    import numpy as np
    from tqdm import tqdm

    from .. import templates

    types = parse_types(args.type, "nsm pattern sample")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(args.seed)
    written = []
    with tqdm(total=len(types) * args.n, desc="sampling", unit="garment") as bar:
        for t in types:
            for k in range(args.n):
                pattern = templates.sample(t, rng)
                pattern.name = f"{t}_{k:04d}"
                path = out / f"{pattern.name}.json"
                save_pattern(pattern, path)
                if not args.no_svg:
                    save_svg(pattern, path.with_suffix(".svg"))
                written.append(path)
                bar.update()
    print(f"wrote {len(written)} pattern(s) to {out}")
    return 0


def cmd_validate(args: argparse.Namespace) -> int:
    """One line per problem; exit 1 when any file has an error (warnings alone pass)."""
    bad = 0
    for f in args.files:
        try:
            pattern = load_pattern(f, validate=False)
        except PatternError as exc:
            print(f"{f}: error: {exc}")
            bad += 1
            continue
        errors, warnings = find_problems(pattern)
        for e in errors:
            print(f"{f}: error: {e}")
        for w in warnings:
            print(f"{f}: warning: {w}")
        if errors:
            bad += 1
        elif not warnings:
            print(f"{f}: ok")
    return 1 if bad else 0


def pattern_info(pattern) -> dict:
    """A JSON-ready summary: panels with edge lengths (cm), stitches, slots or unsupported panels."""
    from ..panels import load_registry, match_type, slots_of

    errors, warnings = find_problems(pattern)
    panels = []
    for name, p in pattern.panels.items():
        panels.append({
            "name": name,
            "n_vertices": int(len(p.vertices)),
            "edges": [{"index": i, "endpoints": [e.start, e.end], "kind": e.kind,
                       "length_cm": round(edge_length(p, e), 3) if not errors else None}
                      for i, e in enumerate(p.edges)],
        })
    info = {
        "name": pattern.name,
        "garment_type": pattern.garment_type or None,
        "panels": panels,
        "stitches": [[{"panel": s.a.panel, "edge": s.a.edge},
                      {"panel": s.b.panel, "edge": s.b.edge}] for s in pattern.stitches],
        "errors": [str(e) for e in errors],
        "warnings": [str(w) for w in warnings],
    }
    try:
        reg = load_registry()
        slots = slots_of(pattern, reg)
        info["registry_type"] = match_type(pattern, reg)
        info["slots"] = {p: {"slot": a.slot, "group": a.group} for p, a in slots.items()}
        info["groups"] = [g for g in reg.group_names if g in {a.group for a in slots.values()}]
        info["unsupported_panels"] = []
    except UnsupportedPanelError as exc:
        info["slots"] = {}
        info["groups"] = []
        info["unsupported_panels"] = exc.panels
        info["unsupported_reason"] = str(exc)
    return info


def cmd_info(args: argparse.Namespace) -> int:
    """Print the pattern summary as text or `--json`."""
    try:
        pattern = load_pattern(args.file, validate=False)
    except PatternError as exc:
        if args.json:
            print(json.dumps({"file": args.file, "errors": [str(exc)]}))
        else:
            print(f"{args.file}: error: {exc}", file=sys.stderr)
        return 1
    info = pattern_info(pattern)
    if args.json:
        print(json.dumps(info, indent=1))
        return 1 if info["errors"] else 0
    print(f"{info['name']}  type: {info.get('registry_type') or info['garment_type'] or '?'}")
    for p in info["panels"]:
        slot = info["slots"].get(p["name"])
        tag = f"{slot['slot']} ({slot['group']})" if slot else "— no slot"
        lens = ", ".join(f"{e['length_cm']:.1f}" if e["length_cm"] is not None else "?"
                         for e in p["edges"])
        print(f"  {p['name']:<14} {len(p['edges'])} edges  [{lens}] cm  → {tag}")
    print(f"  {len(info['stitches'])} stitches")
    for s in info["stitches"]:
        print(f"    {s[0]['panel']}.{s[0]['edge']} ↔ {s[1]['panel']}.{s[1]['edge']}")
    if info["groups"]:
        print("  groups: " + ", ".join(info["groups"]))
    if info["unsupported_panels"]:
        print("  unsupported: " + info["unsupported_reason"])
    for e in info["errors"]:
        print(f"  error: {e}")
    for w in info["warnings"]:
        print(f"  warning: {w}")
    return 1 if info["errors"] else 0
