"""`nsm train`: fit the encoder and train decoder D on a built dataset.

The same command runs on several processes or GPUs under torchrun
(`torchrun --nproc_per_node N -m nsm_core.cli train ...`, see docs/model.md); `--batch`
is then the global batch and rank 0 writes the run folder and prints.
"""

from __future__ import annotations

import argparse

# distributed.DEVICES, spelt out: this module loads without torch (`nsm --help` stays fast).
DEVICES = ("cpu", "cuda", "auto")


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Register `nsm train`."""
    from ..cliopts import add_data_option

    p = sub.add_parser("train", help="train decoder D (resumes RUN when it has a checkpoint)")
    add_data_option(p)
    p.add_argument("--out", required=True, help="run folder: checkpoints, log, encoder")
    p.add_argument("--res", type=int, default=64, choices=(32, 64, 128, 256),
                   help="UV map resolution")
    p.add_argument("--epochs", type=int, default=40, help="total epochs, resumed ones included")
    p.add_argument("--batch", type=int, default=8, help="garments per batch")
    p.add_argument("--lr", type=float, default=1e-3)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=None, help="torch CPU threads")
    p.add_argument("--frames", default=None,
                   help="uv_frames.json to use (default: the shipped frames, else fitted)")
    p.add_argument("--w-rec", type=float, default=1.0)
    p.add_argument("--w-inn", type=float, default=1e-3)
    p.add_argument("--w-int", type=float, default=1e-4)
    p.add_argument("--w-nor", type=float, default=1e-2)
    p.add_argument("--w-int-late", type=float, default=None, metavar="W",
                   help="L_int's weight from epoch --w-int-from on (a step schedule: seams "
                        "pulled shut once L_rec has settled)")
    p.add_argument("--w-int-from", type=int, default=None, metavar="E",
                   help="the first epoch (0-based) of --w-int-late")
    p.add_argument("--max-steps", type=int, default=None, help="cap steps per epoch (smoke runs)")
    p.add_argument("--types", default="base",
                   help="garment types to train on: base (default: the unseen combinations "
                        "stay unseen), all, or a comma-separated list")
    p.add_argument("--resume", action=argparse.BooleanOptionalAction, default=True,
                   help="continue from RUN/checkpoint.pt when there is one (default)")
    p.add_argument("--encoder", default=None,
                   help="use this fitted PCA (encoder.npz) instead of fitting one on the "
                        "train split (keeps γ of other models trained on it valid)")
    p.add_argument("--init", default=None,
                   help="start from these decoder weights (model.pt) instead of a fresh net; "
                        "a model of another --res gives every weight that fits (a 128² "
                        "quality model from the 64² live one)")
    p.add_argument("--lr-schedule", choices=("constant", "cosine"), default="constant",
                   help="learning rate over the epochs (cosine: decays to 0 at the last)")
    p.add_argument("--device", choices=DEVICES, default="cpu",
                   help="where to train: cpu (default), cuda (under torchrun: one GPU per "
                        "process) or auto (cuda when there is one)")
    p.add_argument("--profile-input", action="store_true",
                   help="tell D each garment's drape profile (its folder's build.json: v1, "
                        "v2), so folders draped with other physics are learnt apart; the "
                        "app and `nsm export` then preview v2's")
    p.add_argument("--precision", choices=("fp32", "bf16"), default="fp32",
                   help="bf16: D's convolutions train under bfloat16 autocast (faster on "
                        "CPUs with AVX-512 BF16 and on GPUs; weights and losses stay fp32)")
    p.add_argument("--ram-gb", type=float, default=2.0,
                   help="GB of decompressed training items (and as much of test items) to "
                        "keep in memory instead of reading them again each epoch (0: none)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.set_defaults(func=cmd_train)


def cmd_train(args: argparse.Namespace) -> int:
    """Run the training; prints one line per epoch and a final summary."""
    from ..cliopts import data_option, run_training
    from .losses import LossWeights
    from .train import TrainConfig, train

    cfg = TrainConfig(data=data_option(args.data), out=args.out, res=args.res, epochs=args.epochs,
                      batch=args.batch, lr=args.lr, seed=args.seed, threads=args.threads,
                      frames=args.frames, resume=args.resume, max_steps=args.max_steps,
                      types=(args.types if args.types in ("base", "all")
                             else tuple(t.strip() for t in args.types.split(","))),
                      weights=LossWeights(args.w_rec, args.w_inn, args.w_int, args.w_nor),
                      encoder=args.encoder, init=args.init, lr_schedule=args.lr_schedule,
                      device=args.device, profile_input=args.profile_input,
                      w_int_late=args.w_int_late, w_int_from=args.w_int_from,
                      precision=args.precision, ram_gb=args.ram_gb)
    done = run_training("nsm train", train, cfg, args)
    if done is None:
        return 1
    out, last = done
    if out.get("rank", 0) != 0:
        return 0  # under torchrun, rank 0 speaks for the run
    print(f"{out['run']}: {out['epochs']} epochs; last train loss "
          f"{last.get('train_total', float('nan')):.4f}")
    return 0
