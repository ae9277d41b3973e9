"""`nsm eval`: Table 3 (accuracy per garment category) and, with --ablation, Table 4."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

DEFAULT_ABLATION_EPOCHS = 3


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Register `nsm eval`."""
    p = sub.add_parser("eval", help="evaluate a model on the dataset's test split "
                                    "(the paper's Table 3; --ablation: Table 4)")
    p.add_argument("--split", default="test", choices=("train", "test"))
    p.add_argument("--json", action="store_true", help="print one JSON object instead of tables")
    p.add_argument("--model", default=None,
                   help="run folder with model.pt, encoder.npz, uv_frames.json "
                        "(default: the shipped assets/model)")
    p.add_argument("--data", default=None,
                   help="dataset folder (default: data/garments for v1, data/garments_v2 "
                        "for v2, both for all)")
    p.add_argument("--space", default=None, choices=("v1", "v2", "all"),
                   help="design space of the garments: v1 (dataset v1's sampler), v2 (own, "
                        "edits, gpg) or all; the report gives each space's All row too "
                        "(default: every garment of --data)")
    p.add_argument("--res", type=int, nargs="+", default=[], metavar="R",
                   help="also read out the ground-truth maps baked at R² (the readout's own "
                        "error, no decoder), e.g. --res 64 128")
    p.add_argument("--oracle-only", action="store_true",
                   help="no model: only the ground-truth readouts of --res (default 128), in "
                        "the UV frames of --model RUN when given (else the shipped ones)")
    p.add_argument("--limit", type=int, default=None, metavar="N",
                   help="at most N garments per type")
    p.add_argument("--types", nargs="+", default=None, help="only these garment types")
    p.add_argument("--threads", type=int, default=1, help="torch CPU threads (default 1)")
    p.add_argument("--seed", type=int, default=0, help="surface sampling / MGLE point seed")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--task", default="nsm", choices=("nsm", "image", "pointcloud"),
                   help="nsm: the decoder from the pattern (Table 3, default); image / "
                        "pointcloud: reconstruction from the front render / from points on "
                        "the drape (Table 1 layout, plus the group-presence accuracy)")
    a = p.add_argument_group("Table 4 (loss ablation)")
    a.add_argument("--ablation", action="store_true",
                   help="train the four loss settings briefly, then evaluate each")
    a.add_argument("--ablation-out", default=None,
                   help="folder for the four runs (rec, rec_inn, rec_inn_int, full); "
                        "finished runs are not trained again")
    a.add_argument("--ablation-epochs", type=int, default=DEFAULT_ABLATION_EPOCHS,
                   help=f"epochs per setting (default {DEFAULT_ABLATION_EPOCHS}: short)")
    a.add_argument("--ablation-res", type=int, default=64, choices=(32, 64, 128, 256))
    a.add_argument("--ablation-batch", type=int, default=8)
    a.add_argument("--ablation-lr", type=float, default=1e-3)
    a.add_argument("--ablation-max-steps", type=int, default=None,
                   help="cap steps per epoch (smoke runs)")
    for term, paper in (("inn", "1e-3"), ("int", "1e-4"), ("nor", "1e-2")):
        a.add_argument(f"--ablation-w-{term}", type=float, default=None, metavar="W",
                       help=f"weight of L_{term} once its row turns it on (default: the "
                            f"paper's {paper}; `nsm train --w-{term}`)")
    a.add_argument("--ablation-seeds", type=int, nargs="+", default=None, metavar="S",
                   help="train every row once per seed and report the spread (the seed "
                        "noise); runs of further seeds go to DIR/<row>_seed<S> "
                        "(default: --seed only)")
    p.set_defaults(func=cmd_eval)


def cmd_eval(args: argparse.Namespace) -> int:
    """Run the evaluation and print the tables (or one JSON object with --json)."""
    import torch

    from .. import evaluate as ev
    from ..data.shards import DatasetError
    from ..errors import NSMError

    torch.set_num_threads(max(1, args.threads))
    folders = _folders(args.data, args.space)
    data = ", ".join(folders)
    progress = not args.no_progress
    # Tables go to stdout; with --json, stdout holds only the JSON object.
    log = (lambda msg: print(msg, file=sys.stderr)) if args.json else print
    if args.space is not None and (args.ablation or args.task != "nsm"):
        print("nsm eval: --space applies to the decoder's Table 3 (no --ablation or --task)",
              file=sys.stderr)
        return 2
    try:
        if args.ablation:
            if not args.ablation_out:
                print("nsm eval: --ablation needs --ablation-out DIR", file=sys.stderr)
                return 2
            weights = ablation_weights(args)
            out = ev.run_ablation(data, args.ablation_out, args.ablation_epochs,
                                  args.ablation_res, args.ablation_batch, args.ablation_lr,
                                  args.seed, args.threads, args.ablation_max_steps,
                                  args.split, args.types, args.limit, progress, log,
                                  weights=weights, seeds=args.ablation_seeds)
            out["data"] = data
            if args.json:
                print(json.dumps(ev._clean(out), allow_nan=False))
            else:
                print(ev.format_ablation(out))
            return 0
        from ..data import GarmentDataset
        from ..pipeline import GarmentModel

        datasets = [GarmentDataset(f) for f in folders]
        dataset = datasets[0]
        if args.task != "nsm":
            return _eval_task(args, dataset, data)
        frames = None
        if args.oracle_only:
            model, model_dir = None, None
            oracle = args.res or [128]
            if args.model:  # the ground truth read out in that run's own frames
                from ..uv import load_frames

                frames = load_frames(str(Path(args.model) / "uv_frames.json"))
        else:
            model = (GarmentModel.from_run(args.model, threads=args.threads) if args.model
                     else GarmentModel.from_assets(threads=args.threads))
            model_dir = args.model or "assets/model"
            oracle = args.res
        report = ev.evaluate(model, datasets, args.split, args.types, args.limit, oracle,
                             progress, args.seed, frames=frames,
                             spaces=ev.SPACES.get(args.space) if args.space else None)
    except (NSMError, DatasetError, ValueError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    report["model"] = model_dir
    # Whose UV frames the maps were baked and read out in (the model's own, or with
    # --oracle-only the --model run's, else the shipped ones).
    report["frames"] = str(Path(args.model) / "uv_frames.json") if args.model else \
        "assets/uv_frames.json"
    report["data"] = data
    report["space"] = args.space or "all"
    if args.json:
        print(json.dumps(report, allow_nan=False))
    else:
        title = (f"Table 3 — {args.split} split"
                 + (f", design space {args.space}" if args.space else "")
                 + f", model {model_dir or '(none: ground-truth maps)'}"
                 + (f" ({report['res']}²)" if report["res"] else ""))
        print(ev.format_table(report, title))
    return 0


def ablation_weights(args: argparse.Namespace):
    """LossWeights of the --ablation-w-* options over the paper's defaults (None: none given)."""
    from .losses import LossWeights

    given = {"inn": args.ablation_w_inn, "int": args.ablation_w_int, "nor": args.ablation_w_nor}
    if all(v is None for v in given.values()):
        return None
    for term, w in given.items():
        if w is not None and w < 0:
            raise ValueError(f"--ablation-w-{term} must be ≥ 0")
    values = LossWeights().to_dict()
    values.update({k: float(w) for k, w in given.items() if w is not None})
    return LossWeights(**values)


def _folders(data: str | None, space: str | None) -> list[str]:
    """The dataset folders to read: --data, else the default folder(s) of the space."""
    from .. import evaluate as ev

    if data:
        return [data]
    if space == "v2":
        return [str(ev.DEFAULT_DATA_V2)]
    if space == "all":
        return [str(ev.DEFAULT_DATA), str(ev.DEFAULT_DATA_V2)]
    return [str(ev.DEFAULT_DATA)]


def _eval_task(args: argparse.Namespace, dataset, data: str) -> int:
    """`--task image|pointcloud`: Table 1 layout of a reconstruction task."""
    from ..pipeline import MODEL_DIR
    from ..reconstruct import Reconstructor, evaluate_reconstruction, format_reconstruction

    model_dir = args.model or "assets/model"
    rc = Reconstructor(folder=args.model or MODEL_DIR, threads=args.threads)
    report = evaluate_reconstruction(rc, dataset, args.task, args.split, args.types,
                                     args.limit, not args.no_progress, args.seed)
    report["model"] = model_dir
    # Whose UV frames the maps were baked and read out in (the model's own, or with
    # --oracle-only the --model run's, else the shipped ones).
    report["frames"] = str(Path(args.model) / "uv_frames.json") if args.model else \
        "assets/uv_frames.json"
    report["data"] = data
    if args.json:
        print(json.dumps(report, allow_nan=False))
    else:
        print(format_reconstruction(report, f"Table 1 — {args.task} → garment, {args.split} "
                                            f"split, model {model_dir}"))
    return 0
