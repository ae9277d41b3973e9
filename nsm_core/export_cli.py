"""`nsm export PATTERN --out FILE.obj|.glb|.svg`: the app's pattern → γ → mesh path, headless."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Register `nsm export`."""
    e = sub.add_parser("export", help="NSM mesh of a pattern as OBJ (UVs, a group per panel), "
                                      "GLB (a material per panel, stitch pairs in extras) or SVG")
    e.add_argument("pattern")
    e.add_argument("--out", required=True, help="FILE.obj, FILE.glb, FILE.svg or FILE.dxf "
                                                "(DXF-AAMA pattern pieces, mm)")
    e.add_argument("--model", type=Path, help="model folder (default: assets/model)")
    e.add_argument("--masks", choices=("pattern", "pca"), default="pattern",
                   help="mask source: the pattern's outline (default) or PCA⁻¹(γ)")
    e.add_argument("--physics", choices=("auto", "always", "never"), default="auto",
                   help="drape with Newton when the live model cannot show the pattern (auto, "
                        "default), always, or never (then such a pattern is an error)")
    e.add_argument("--cache", type=Path, help="physics cache folder (default: "
                                              "$NSM_PHYSICS_CACHE or ~/.cache/nsm-studio/physics)")
    e.add_argument("--quality", choices=("auto", "always", "never"), default="auto",
                   help="mesh with the model folder's 128² quality model (model_128.pt) when "
                        "it has one (auto, default), always (an error without one), or never "
                        "(the 64² live model)")
    e.add_argument("--json", action="store_true", help="print timings and sizes as JSON")
    e.set_defaults(func=cmd_export)


def cmd_export(args: argparse.Namespace) -> int:
    """Mesh the pattern (live model, or physics where the model cannot show it) and write
    it; exit 1 on a typed error, 130 when a drape is interrupted (nothing written)."""
    from .drape.sim import DrapeCancelled
    from .errors import NSMError
    from .export import export_dxf, export_mesh, export_svg
    from .pattern.io import load_notes, load_pattern
    from .physics_path import PhysicsMeshResult, garment_mesh
    from .pipeline import MODEL_DIR, GarmentModel

    out = Path(args.out)
    suffix = out.suffix.lower()
    if suffix not in (".obj", ".glb", ".svg", ".dxf"):
        print(f"nsm export: --out must end in .obj, .glb, .svg or .dxf, not '{suffix}'",
              file=sys.stderr)
        return 2
    bar = None

    def progress(fraction: float, message: str) -> None:
        nonlocal bar
        if bar is None:
            from tqdm import tqdm

            bar = tqdm(total=100, desc="physics drape", unit="%", file=sys.stderr,
                       disable=args.json)
        bar.set_postfix_str(message, refresh=False)
        bar.update(max(0, int(100 * fraction) - bar.n))

    try:
        pattern = load_pattern(args.pattern)
        for note in load_notes(pattern):
            print(f"nsm export: note: {note}", file=sys.stderr)
        if suffix in (".svg", ".dxf"):
            (export_svg if suffix == ".svg" else export_dxf)(pattern, out)
            print(f"wrote {out}")
            return 0
        model = GarmentModel.for_export(args.model or MODEL_DIR, args.quality)
        if args.masks != "pattern":
            result = model.mesh(pattern, masks=args.masks)
        else:
            result = garment_mesh(pattern, model, physics=args.physics, progress=progress,
                                  cache_dir=args.cache)
    except (KeyboardInterrupt, DrapeCancelled):
        print("\nnsm export: physics drape interrupted; nothing written", file=sys.stderr)
        return 130
    except (NSMError, ValueError) as exc:
        print(f"nsm export: {exc}", file=sys.stderr)
        return 1
    finally:
        if bar is not None:
            bar.close()
    export_mesh(result.readout, out)
    physics = isinstance(result, PhysicsMeshResult)
    info: dict[str, Any] = {"out": str(out), "vertices": len(result.readout.mesh.vertices),
            "faces": len(result.readout.mesh.faces),
            "source": "physics" if physics else "model",
            **{k: round(v, 2) for k, v in result.timings.items()}}
    if not physics:
        info["res"] = int(model.res)  # the UV maps' resolution: 128 from a quality model
        info["in_range"] = bool(result.in_range)
        if not result.in_range:
            info["range_reason"] = result.range_reason
            print("nsm export: warning: the design is outside what the model was trained on, "
                  f"so this mesh is a guess ({result.range_reason}); `--physics always` "
                  "drapes it with Newton instead", file=sys.stderr)
    if isinstance(result, PhysicsMeshResult):
        info.update({"physics_reason": result.reason, "cached": result.cached,
                     "drape_accepted": result.accepted,
                     "drape_quality": result.quality_reason or None,
                     "placement": result.correction.to_json() if result.correction else None})
        print(f"nsm export: physics (Newton drape), not the live model: {result.reason}"
              + (" [from cache]" if result.cached else ""), file=sys.stderr)
    print(json.dumps(info) if args.json else
          f"wrote {out}: {info['vertices']} vertices, {info['faces']} faces "
          f"({'physics' if physics else 'NSM model'}, total {info['total_ms']} ms)")
    return 0
