"""`nsm dataset build | info | repair`."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ..cliopts import parse_types


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Register `nsm dataset ...`."""
    p = sub.add_parser("dataset", help="build and inspect the draped-garment dataset")
    ds = p.add_subparsers(dest="dataset_command", required=True)
    b = ds.add_parser("build", help="sample, drape and store garments (resumable)",
                      epilog="To stop without losing drapes in flight: create a file named "
                             "STOP in the --out folder; the build writes the shards it is "
                             "draping, removes the file and exits. The same command resumes.")
    b.add_argument("--out", required=True)
    b.add_argument("--per-type", type=int, required=True, help="accepted garments per type")
    b.add_argument("--types", default="base",
                   help="base | unseen | all | a comma-separated list of types")
    b.add_argument("--unseen-per-type", type=int, default=None,
                   help="accepted garments per unseen type (default --per-type), so one "
                        "--types all build fills both to their own targets")
    b.add_argument("--workers", type=int, default=2)
    b.add_argument("--seed", type=int, default=0)
    b.add_argument("--edge-length", type=float, default=1.5, help="box-mesh edge length, cm")
    b.add_argument("--sim-seconds", type=float, default=None,
                   help="simulated seconds (default: the profile's: v1 2 s; v2 up to 5 s, "
                        "stopping at rest)")
    b.add_argument("--shard-size", type=int, default=10, help="garments per shard file")
    b.add_argument("--space", default=None,
                   help="design space v2: own | edits | gpg | all | a comma-separated list "
                        "(default: dataset v1's sampler)")
    b.add_argument("--profile", default=None, choices=["v1", "v2"],
                   help="drape profile (default v2 with --space, else v1)")
    b.add_argument("--gpg-templates", default=None, metavar="DIR",
                   help="folder of the Korosteleva parametrised templates (for --space gpg)")
    b.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT",
                   help="run the drapes on this Dask distributed cluster instead of a local "
                        "process pool (same shards, seeds and resume)")
    b.set_defaults(func=cmd_build)
    i = ds.add_parser("info", help="counts, reject reasons, sim times, size")
    i.add_argument("dir")
    i.add_argument("--json", action="store_true")
    i.set_defaults(func=cmd_info)
    r = ds.add_parser("repair", help="drape again the garments whose box mesh no longer "
                                     "rebuilds (resumable; a STOP file ends it)",
                      epilog="Each accepted garment's box mesh is rebuilt from its pattern and "
                             "compared with the one it was draped on; those that differ are "
                             "draped again with the folder's own profile (build.json) and "
                             "acceptance rules, and their shard is rewritten in place.")
    r.add_argument("dir")
    r.add_argument("--workers", type=int, default=2)
    r.add_argument("--json", action="store_true", help="print the totals as one JSON object")
    r.set_defaults(func=cmd_repair)


def cmd_build(args: argparse.Namespace) -> int:
    """Run the build with a tqdm bar (ETA, accepted/rejected counts)."""
    from tqdm import tqdm

    from ..errors import NSMError
    from ..templates.space import resolve_spaces
    from .builder import STOP_FILE, BuildPlan, run_build

    try:
        spaces = resolve_spaces(args.space) if args.space else None
    except NSMError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if spaces and "gpg" in spaces and not args.gpg_templates:
        print("error: --space gpg needs --gpg-templates DIR (the Korosteleva parametrised "
              "template folder)", file=sys.stderr)
        return 2
    profile = args.profile or ("v2" if spaces else "v1")
    plan = BuildPlan(Path(args.out), parse_types(args.types, "nsm dataset build"),
                     args.per_type, args.seed,
                     args.workers, args.edge_length, args.sim_seconds, args.shard_size,
                     spaces=spaces, profile=profile, gpg_root=args.gpg_templates,
                     scheduler=args.scheduler, unseen_per_type=args.unseen_per_type)
    bar = tqdm(total=plan.target_total, desc="dataset", unit="garment")

    def progress(done: int, total: int, summary: str) -> None:
        bar.n = done
        bar.set_postfix_str(summary)
        bar.refresh()

    try:
        result = run_build(plan, progress)
    except NSMError as exc:
        bar.close()
        print(f"error: {exc}", file=sys.stderr)
        return 1
    bar.close()
    for kk, c in result.get("starved", {}).items():
        print(f"warning: {kk}: {c['accepted']} of {c['attempted']} drapes of this sampler "
              "revision accepted; the cell gets no more shards (fix its designs or drape "
              "settings first)", file=sys.stderr)
    if result.get("stopped"):
        print(f"stopped on request ({STOP_FILE} in {plan.out}) after the shards in flight; "
              "the same command goes on from here", file=sys.stderr)
    print(json.dumps(result))
    return 0


def cmd_repair(args: argparse.Namespace) -> int:
    """Re-drape the garments whose box mesh does not rebuild, with a tqdm bar per shard."""
    from tqdm import tqdm

    from .repair import repair_dataset
    from .shards import DatasetError

    bar = tqdm(desc="repair", unit="shard")

    def progress(done: int, total: int, totals: dict) -> None:
        bar.total = total
        bar.n = done
        bar.set_postfix_str(f"re-draped {totals['redraped']} of {totals['checked']} "
                            f"checked, {totals['still_accepted']} accepted")
        bar.refresh()

    try:
        totals = repair_dataset(args.dir, args.workers, progress)
    except DatasetError as exc:
        bar.close()
        print(f"error: {exc}", file=sys.stderr)
        return 1
    bar.close()
    for e in totals["errors"]:
        print(f"warning: {e}", file=sys.stderr)
    if totals["stopped"]:
        print(f"stopped on request (STOP in {args.dir}); the same command goes on from here",
              file=sys.stderr)
    if args.json:
        print(json.dumps(totals))
    else:
        lost = totals["redraped"] - totals["still_accepted"]
        print(f"{args.dir}: {totals['checked']} accepted garments checked, "
              f"{totals['redraped']} draped again ({totals['still_accepted']} accepted, "
              f"{lost} now rejected), {len(totals['rewritten'])} shard(s) rewritten")
    return 1 if totals["errors"] else 0


def cmd_info(args: argparse.Namespace) -> int:
    """Print the datasheet as a table or `--json`."""
    from .dataset import GarmentDataset
    from .shards import DatasetError

    try:
        info = GarmentDataset(args.dir).info()
    except DatasetError as exc:
        print(f"error: {exc}")
        return 1
    if args.json:
        print(json.dumps(info, indent=1))
        return 0
    g = info["garments"]
    print(f"{info['root']}: {g['accepted']} accepted of {g['attempted']} "
          f"(train {g['train']}, test {g['test']}), {info['shards']} shards, {info['size_mb']} MB")
    print(f"{'type':<26}{'accepted':>9}{'train':>7}{'test':>6}{'rejected':>9}")
    for t, c in info["types"].items():
        print(f"{t:<26}{c['accepted']:>9}{c['train']:>7}{c['test']:>6}{c['rejected']:>9}")
    if len(info.get("spaces", {})) > 1 or "v1" not in info.get("spaces", {"v1": 0}):
        print("per design space: " + ", ".join(
            f"{k} {v['accepted']}/{v['attempted']}" for k, v in info["spaces"].items()))
    if info["reject_reasons"]:
        print("rejected: " + ", ".join(f"{k} {v}" for k, v in info["reject_reasons"].items()))
    s = info["sim_seconds"]
    print(f"drape wall time per garment: median {s['median']} s, p95 {s['p95']} s; "
          f"vertices median {info['vertices']['median']}")
    return 0
