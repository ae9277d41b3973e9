"""`nsm drape PATTERN.json --out FILE.obj [--init MESH.obj|nsm] [--profile v1|v2]`.

With `--init` the drape is the fast refine (`refine.py`): it starts from MESH (an earlier
drape in box-mesh vertex order, or an `nsm export` OBJ of the pattern) or, for `nsm`,
from the shipped model's prediction, and runs the short schedule, stopping at rest.
"""

from __future__ import annotations

import argparse
import json
import sys


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Register `nsm drape`."""
    d = sub.add_parser("drape", help="drape one pattern on the body with Newton (physics)")
    d.add_argument("pattern")
    d.add_argument("--out", required=True, help="draped mesh (.obj/.ply/.glb)")
    d.add_argument("--init", metavar="MESH|nsm",
                   help="refine from this mesh: an earlier drape (box-mesh vertex order), an "
                        "OBJ from `nsm export` of this pattern, or `nsm` for the shipped "
                        "model's prediction; runs the short refine schedule (<= 1.5 s at "
                        "30 fps, stopping at rest)")
    d.add_argument("--seconds", type=float,
                   help="simulated seconds (default 2, or at most 1.5 with --init)")
    d.add_argument("--edge-length", type=float, default=1.5, help="box-mesh edge length, cm")
    d.add_argument("--fps", type=float, default=None, help="frames per second (default 60, "
                                                            "or 30 with --init)")
    d.add_argument("--self-collision", action="store_true", help="cloth self-contact (~2x cost)")
    d.add_argument("--profile", choices=("v1", "v2"), default=None,
                   help="a dataset's drape profile: its cloth, schedule and acceptance rules "
                        "(v2: woven stretch, self-contact, a coarse pre-drape, up to 5 s until "
                        "at rest; the physics a model trained with --profile-input previews); "
                        "default: the plain drape (2 s)")
    d.add_argument("--json", action="store_true", help="print the figures as one JSON object")
    d.set_defaults(func=cmd_drape)


def drape_options(args: argparse.Namespace):
    """(DrapeConfig, QualityThresholds or None) of `nsm drape`'s flags: the profile's (or
    the plain drape's) cloth, on the refine schedule with --init, then --fps / --seconds."""
    from .profiles import drape_settings
    from .refine import refine_config
    from .sim import DrapeConfig

    thresholds = None
    if args.profile:
        base, thresholds = drape_settings(args.profile)
        base.self_collision = base.self_collision or args.self_collision
    else:
        base = DrapeConfig(self_collision=args.self_collision)
    cfg = refine_config(base) if args.init else base
    if args.fps is not None:
        cfg.fps = args.fps
    if args.seconds is not None:
        cfg.sim_seconds = args.seconds
    return cfg, thresholds


def _start(init: str, pattern, edge_length: float, profile: str | None = None):
    """Start positions (N, 3) cm of the refine: the model's prediction (of `profile`'s
    physics, for a model that tells them apart) for `nsm`, else the mesh file `init`."""
    from .boxmesh import build_box_mesh
    from .refine import start_from_file
    from .transfer import init_from_readout

    box = build_box_mesh(pattern, edge_length=edge_length)
    if init != "nsm":
        return start_from_file(init, box)
    from ..pipeline import GarmentModel

    return init_from_readout(box, GarmentModel.from_assets().mesh(pattern, profile=profile
                                                                   ).readout)


def cmd_drape(args: argparse.Namespace) -> int:
    """Drape, save, and print time and quality figures; exit 1 when the drape is rejected."""
    import time

    from tqdm import tqdm

    from ..errors import NSMError, PatternError
    from ..pattern.io import load_pattern
    from ..pattern.placement import normalise_placement
    from .sim import drape_pattern

    try:
        # Placed on our body as the app's physics does: a Korosteleva file, in her body's
        # frame, otherwise draped down at the feet and passed the filter there.
        pattern, placement = normalise_placement(load_pattern(args.pattern))
    except PatternError as exc:
        print(f"{args.pattern}: {exc}", file=sys.stderr)
        return 2
    cfg, thresholds = drape_options(args)
    t0 = time.perf_counter()
    start = None
    if args.init:
        try:
            start = _start(args.init, pattern, args.edge_length, args.profile)
        except NSMError as exc:
            print(f"drape --init {args.init}: {exc}", file=sys.stderr)
            return 2
    start_s = time.perf_counter() - t0
    bar = tqdm(total=100, desc="drape", unit="%", disable=args.json)

    def progress(fraction: float, message: str) -> None:
        bar.n = int(100 * fraction)
        bar.set_postfix_str(message)
        bar.refresh()

    try:
        res = drape_pattern(pattern, init_mesh=start, config=cfg,
                            edge_length=args.edge_length, progress=progress,
                            thresholds=thresholds)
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
               "init": args.init or None, "start_seconds": round(start_s, 3),
               "profile": args.profile,
               "accepted": bool(q.accepted), "reason": q.reason,
               **{k: round(float(v), 4) for k, v in q.figures.items()},
               "placement": placement.to_json()}
    if args.json:
        print(json.dumps(figures))
    else:
        for note in placement.notes:
            print(f"placement: {note}")
        print(f"{figures['vertices']} vertices, {figures['sim_seconds']} s simulated in "
              f"{figures['wall_seconds']} s (+{figures['setup_seconds']} s set-up)")
        print("accepted" if q.accepted else f"rejected: {q.reason}")
        print("  " + ", ".join(f"{k} {v:.3g}" for k, v in q.figures.items()))
    return 0 if q.accepted else 1
