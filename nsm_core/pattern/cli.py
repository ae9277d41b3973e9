"""`nsm pattern sample | validate | info`."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ..cliopts import parse_types
from ..errors import NSMError, PatternError, UnsupportedPanelError
from .geometry import edge_length
from .io import load_pattern, save_pattern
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
    s.add_argument("--space", default="all",
                   help="design space: own (our widened families), edits (own + 1-4 editor "
                        "moves), gpg (the Korosteleva templates' parameters), all, a "
                        "comma-separated list, or v1 (dataset v1's ranges)")
    s.add_argument("--gpg-templates", default=None, metavar="DIR",
                   help="folder of the Korosteleva parametrised templates (for the gpg space)")
    s.set_defaults(func=cmd_sample)

    c = ps.add_parser("coverage", help="how far patterns are from the model's design space")
    c.add_argument("files", nargs="+")
    c.add_argument("--json", action="store_true", help="one JSON object on stdout")
    c.set_defaults(func=cmd_coverage)

    v = ps.add_parser("validate", help="check pattern files; exit 1 if any has errors")
    v.add_argument("files", nargs="+")
    v.set_defaults(func=cmd_validate)

    i = ps.add_parser("info", help="panels, edges, stitches, slots of a pattern file")
    i.add_argument("file")
    i.add_argument("--json", action="store_true", help="one JSON object on stdout")
    i.set_defaults(func=cmd_info)


def cmd_sample(args: argparse.Namespace) -> int:
    """Sample `--n` garments per type and space with seeded generators; write JSON (+ SVG).

    Garment k of type t in space s is drawn from `default_rng([seed, t, s, k])`, so a file
    does not depend on which other types or spaces were asked for. Each JSON records in
    `properties.design_source` which space and which parameters (or moves) made it.
    """
    import numpy as np
    from tqdm import tqdm

    from .. import templates
    from ..templates.space import design_seed, resolve_spaces, sample_design

    types = parse_types(args.type, "nsm pattern sample")
    try:
        spaces = ["v1"] if args.space == "v1" else resolve_spaces(args.space)
    except NSMError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if "gpg" in spaces and args.gpg_templates is None:
        if args.space == "gpg":
            print("error: --space gpg needs --gpg-templates DIR (the Korosteleva "
                  "parametrised template folder)", file=sys.stderr)
            return 2
        spaces.remove("gpg")
        print("note: no --gpg-templates DIR given; sampling without the gpg space",
              file=sys.stderr)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    with tqdm(total=len(types) * len(spaces) * args.n, desc="sampling", unit="garment") as bar:
        for t in types:
            for sp in spaces:
                for k in range(args.n):
                    rng = np.random.default_rng(design_seed(args.seed, t, k, sp))
                    if sp == "v1":
                        pattern, source = templates.sample(t, rng), {"space": "v1"}
                        pattern.name = f"{t}_{k:04d}"
                    else:
                        try:
                            design = sample_design(sp, t, rng, gpg_root=args.gpg_templates)
                        except NSMError as exc:
                            print(f"error: {exc}", file=sys.stderr)
                            return 1
                        pattern, source = design.pattern, design.source
                        pattern.name = f"{sp}_{t}_{k:04d}"
                    pattern.properties["design_source"] = source
                    path = out / f"{pattern.name}.json"
                    save_pattern(pattern, path)
                    if not args.no_svg:
                        from .svg import save_svg  # (its xml import costs `validate` 0.1 s)

                        save_svg(pattern, path.with_suffix(".svg"))
                    written.append(path)
                    bar.update()
    print(f"wrote {len(written)} pattern(s) to {out}")
    return 0


def cmd_coverage(args: argparse.Namespace) -> int:
    """Coverage of each file by the design space (`encoding.coverage`); exit 1 on a bad file."""
    from ..encoding.coverage import coverage_report

    results, bad = [], 0
    for f in args.files:
        try:
            pattern = load_pattern(f, validate=False)
            results.append({"file": str(f), **coverage_report(pattern)})
        except (PatternError, UnsupportedPanelError) as exc:
            results.append({"file": str(f), "error": str(exc)})
            bad += 1
    if args.json:
        print(json.dumps({"patterns": results}, indent=1))
    else:
        for r in results:
            if "error" in r:
                print(f"{r['file']}: error: {r['error']}")
                continue
            for sp, c in r["spaces"].items():
                worst = max(c["groups"].items(), key=lambda kv: kv[1]["outline_p95_cm"],
                            default=None)
                where = (f"; worst group {worst[0]} {worst[1]['outline_p95_cm']:.2f} cm"
                         if worst else "")
                print(f"{r['file']}: {sp}: {'inside' if c['inside'] else 'OUTSIDE'} "
                      f"(outline p95 {c['outline_p95_cm']:.2f} cm, score {c['score']:.2f}"
                      f"{where})")
    return 1 if bad else 0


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
        from .io import load_notes

        errors, warnings = find_problems(pattern)
        notes = [*load_notes(pattern), *map(str, warnings)]
        for e in errors:
            print(f"{f}: error: {e}")
        for w in notes:
            print(f"{f}: warning: {w}")
        if errors:
            bad += 1
        elif not notes:
            print(f"{f}: ok")
    return 1 if bad else 0


def pattern_info(pattern) -> dict:
    """A JSON-ready summary: panels with edge lengths (cm), each panel's slot (or why none),
    stitches, the placement correction onto our body, slots or unsupported panels."""
    from ..errors import ModelFileError
    from ..panels import load_registry
    from ..slots import match_slots, panel_roles
    from .io import load_notes
    from .placement import normalise_placement

    errors, warnings = find_problems(pattern)
    notes = [*load_notes(pattern), *map(str, warnings)]
    reg = load_registry()
    match = match_slots(pattern, reg) if not errors else None
    roles = panel_roles(pattern) if not errors else {}
    into = {o: slot_panel for slot_panel, origin in (match.merged.items() if match else ())
            for o in origin}
    panels = []
    for name, p in pattern.panels.items():
        slot = match.slots.get(name) if match else None
        why = None
        if slot is None:
            why = (match.reasons.get(name) or "; ".join(match.parts) if match
                   else "the pattern has errors")
        panels.append({
            "name": name,
            "n_vertices": len(p.vertices),
            "edges": [{"index": i, "endpoints": [e.start, e.end], "kind": e.kind,
                       "length_cm": round(edge_length(p, e), 3) if not errors else None,
                       **({"label": e.label} if e.label else {})}
                      for i, e in enumerate(p.edges)],
            "role": roles[name].role or None if name in roles else None,
            "slot": slot,
            "group": reg.slots[slot].group if slot else None,
            "slot_panel": into.get(name) if slot else None,
            "slot_reason": why,
        })
    info = {
        "name": pattern.name,
        "garment_type": pattern.garment_type or None,
        "panels": panels,
        "stitches": [[{"panel": s.a.panel, "edge": s.a.edge},
                      {"panel": s.b.panel, "edge": s.b.edge}] for s in pattern.stitches],
        "errors": [str(e) for e in errors],
        "warnings": notes,
    }
    try:
        info["placement"] = normalise_placement(pattern)[1].to_json() if not errors else None
    except ModelFileError as exc:  # no body asset: everything else still reports
        info["placement"] = None
        info["warnings"].append(f"placement not checked: {exc}")
    if match is not None and match.encodable:
        info["registry_type"] = match.registry_type
        info["slot_layout"] = "direct" if match.direct else "merged"
        info["slots"] = {p: {"slot": s, "group": reg.slots[s].group}
                         for p, s in match.slots.items()}
        info["groups"] = [g for g in reg.group_names
                          if g in {reg.slots[s].group for s in match.slots.values()}]
        info["merged"] = {k: v for k, v in match.merged.items() if len(v) > 1}
        info["unsupported_panels"] = []
    else:
        err = match.error() if match is not None else UnsupportedPanelError(
            list(pattern.panels), "the pattern has errors")
        info["registry_type"] = None
        info["slots"] = {}
        info["groups"] = []
        info["unsupported_panels"] = err.panels
        info["unsupported_reason"] = str(err)
        info["parts_without_slot"] = list(match.parts) if match is not None else []
        info["physics"] = True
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
        tag = f"{slot['slot']} ({slot['group']})" if slot else f"— no slot: {p['slot_reason']}"
        lens = ", ".join(f"{e['length_cm']:.1f}" if e["length_cm"] is not None else "?"
                         for e in p["edges"])
        print(f"  {p['name']:<14} {len(p['edges'])} edges  [{lens}] cm  → {tag}")
    print(f"  {len(info['stitches'])} stitches")
    for s in info["stitches"]:
        print(f"    {s[0]['panel']}.{s[0]['edge']} ↔ {s[1]['panel']}.{s[1]['edge']}")
    if info["groups"]:
        print("  groups: " + ", ".join(info["groups"]))
    if info.get("merged"):
        print("  merged: " + ", ".join(f"{k} = {' + '.join(v)}" for k, v in info["merged"].items()))
    if info["unsupported_panels"]:
        print("  unsupported: " + info["unsupported_reason"] + " → physics path")
    if info.get("placement") and info["placement"]["notes"]:
        print("  placement: " + "; ".join(info["placement"]["notes"]))
    for e in info["errors"]:
        print(f"  error: {e}")
    for w in info["warnings"]:
        print(f"  warning: {w}")
    return 1 if info["errors"] else 0
