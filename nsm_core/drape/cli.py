"""`nsm drape PATTERN.json --out FILE.obj [--init MESH.obj]`."""

from __future__ import annotations

import argparse
import json
import sys


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Register `nsm drape`."""
    d = sub.add_parser("drape", help="drape one pattern on the body with Newton (physics)")
    d.add_argument("pattern")
    d.add_argument("--out", required=True, help="draped mesh (.obj/.ply/.glb)")
    d.add_argument("--init", help="start from this mesh (same box-mesh vertex order), e.g. "
                                  "the NSM prediction; defaults to a 1 s refine")
    d.add_argument("--seconds", type=float, help="simulated seconds (default 2, or 1 with --init)")
    d.add_argument("--edge-length", type=float, default=1.5, help="box-mesh edge length, cm")
    d.add_argument("--fps", type=float, default=60.0)
    d.add_argument("--self-collision", action="store_true", help="cloth self-contact (~2x cost)")
    d.add_argument("--json", action="store_true", help="print the figures as one JSON object")
    d.set_defaults(func=cmd_drape)


def cmd_drape(args: argparse.Namespace) -> int:
    """Drape, save, and print time and quality figures; exit 1 when the drape is rejected."""
    from tqdm import tqdm

    from ..errors import NSMError, PatternError
    from ..pattern.io import load_pattern
    from .sim import DrapeConfig, drape_pattern

    try:
        pattern = load_pattern(args.pattern)
    except PatternError as exc:
        print(f"{args.pattern}: {exc}", file=sys.stderr)
        return 2
    cfg = DrapeConfig(fps=args.fps, self_collision=args.self_collision)
    if args.seconds is not None:
        cfg.sim_seconds = args.seconds
    elif args.init:
        cfg.sim_seconds = 1.0
    bar = tqdm(total=100, desc="drape", unit="%", disable=args.json)

    def progress(fraction: float, message: str) -> None:
        bar.n = int(100 * fraction)
        bar.set_postfix_str(message)
        bar.refresh()

    try:
        res = drape_pattern(pattern, init_mesh=args.init, config=cfg,
                            edge_length=args.edge_length, progress=progress)
    except NSMError as exc:
        bar.close()
        print(f"drape failed: {exc}", file=sys.stderr)
        return 2
    bar.close()
    res.save(args.out)
    q = res.quality
    assert q is not None  # drape_pattern always checks the drape
    figures = {"out": args.out, "vertices": res.box.n_vertices,
               "sim_seconds": round(res.sim_seconds, 3), "wall_seconds": round(res.wall_seconds, 3),
               "setup_seconds": round(res.setup_seconds, 3), "settled": res.settled,
               "accepted": bool(q.accepted), "reason": q.reason,
               **{k: round(float(v), 4) for k, v in q.figures.items()}}
    if args.json:
        print(json.dumps(figures))
    else:
        print(f"{figures['vertices']} vertices, {figures['sim_seconds']} s simulated in "
              f"{figures['wall_seconds']} s (+{figures['setup_seconds']} s set-up)")
        print("accepted" if q.accepted else f"rejected: {q.reason}")
        print("  " + ", ".join(f"{k} {v:.3g}" for k, v in q.figures.items()))
    return 0 if q.accepted else 1
