"""`nsm export PATTERN --out FILE.obj|.glb|.svg`: the app's pattern → γ → mesh path, headless."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Register `nsm export`."""
    e = sub.add_parser("export", help="NSM mesh of a pattern as OBJ (UVs, a group per panel), "
                                      "GLB (a material per panel, stitch pairs in extras) or SVG")
    e.add_argument("pattern")
    e.add_argument("--out", required=True, help="FILE.obj, FILE.glb or FILE.svg")
    e.add_argument("--model", type=Path, help="model folder (default: assets/model)")
    e.add_argument("--masks", choices=("pattern", "pca"), default="pattern",
                   help="mask source: the pattern's outline (default) or PCA⁻¹(γ)")
    e.add_argument("--json", action="store_true", help="print timings and sizes as JSON")
    e.set_defaults(func=cmd_export)


def cmd_export(args: argparse.Namespace) -> int:
    """Mesh the pattern with the NSM model and write it; exit 1 on a typed error."""
    from .errors import NSMError
    from .export import export_mesh, export_svg
    from .pattern.io import load_pattern
    from .pipeline import MODEL_DIR, GarmentModel

    out = Path(args.out)
    suffix = out.suffix.lower()
    if suffix not in (".obj", ".glb", ".svg"):
        print(f"nsm export: --out must end in .obj, .glb or .svg, not '{suffix}'",
              file=sys.stderr)
        return 2
    try:
        pattern = load_pattern(args.pattern)
        if suffix == ".svg":
            export_svg(pattern, out)
            print(f"wrote {out}")
            return 0
        model = GarmentModel.from_run(args.model or MODEL_DIR)
        result = model.mesh(pattern, masks=args.masks)
    except (NSMError, ValueError) as exc:
        print(f"nsm export: {exc}", file=sys.stderr)
        return 1
    export_mesh(result.readout, out)
    info = {"out": str(out), "vertices": int(len(result.readout.mesh.vertices)),
            "faces": int(len(result.readout.mesh.faces)),
            **{k: round(v, 2) for k, v in result.timings.items()}}
    print(json.dumps(info) if args.json else
          f"wrote {out}: {info['vertices']} vertices, {info['faces']} faces "
          f"(total {info['total_ms']} ms)")
    return 0
