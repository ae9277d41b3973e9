"""`nsm train-image`, `nsm train-pointnet`, `nsm reconstruct`: single-view and point-cloud
reconstruction into the NSM embedding space."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def _common(p: argparse.ArgumentParser, epochs: int, lr: float) -> None:
    from ..cliopts import add_data_option

    add_data_option(p)
    p.add_argument("--out", required=True, help="run folder: checkpoint, model.pt, log.csv")
    p.add_argument("--epochs", type=int, default=epochs,
                   help=f"total epochs, resumed ones included (default {epochs})")
    p.add_argument("--batch", type=int, default=32, help="garments per batch")
    p.add_argument("--lr", type=float, default=lr, help="peak learning rate (cosine decay)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=None, help="torch CPU threads")
    p.add_argument("--types", default="base",
                   help="garment types to train on: base (default), all, or a list")
    p.add_argument("--limit", type=int, default=None, help="at most N garments per type")
    p.add_argument("--max-steps", type=int, default=None, help="cap steps per epoch (smoke)")
    p.add_argument("--model", default=None,
                   help="NSM model folder whose encoder gives the γ targets "
                        "(default: assets/model)")
    p.add_argument("--resume", action=argparse.BooleanOptionalAction, default=True,
                   help="continue from RUN/checkpoint.pt when there is one (default)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Register the three commands."""
    p = sub.add_parser("train-image", help="train networks E and H (image → γ) on the "
                                           "dataset's rendered training images")
    _common(p, 30, 1e-3)
    p.add_argument("--res", type=int, default=128, choices=(64, 96, 128, 192, 256),
                   help="input image size (the renders are 256²)")
    p.set_defaults(func=cmd_train_image)

    p = sub.add_parser("train-pointnet", help="train the PointNet (3D garment → γ) on "
                                              "(draped mesh, γ) pairs")
    _common(p, 40, 1e-3)
    p.add_argument("--points", type=int, default=1024, help="points per garment and step")
    p.set_defaults(func=cmd_train_pointnet)

    p = sub.add_parser("reconstruct", help="image or 3D garment → NSM mesh or sewing pattern")
    p.add_argument("input", help="an image (.png, .jpg) or a mesh (.obj, .ply, .glb)")
    p.add_argument("--out", required=True, help="FILE.obj or FILE.glb (the mesh) or "
                                                "FILE.json (the predicted sewing pattern)")
    p.add_argument("--model", default=None,
                   help="model folder with model.pt, encoder.npz, uv_frames.json, image.pt, "
                        "pointnet.pt (default: assets/model)")
    p.add_argument("--no-align", action="store_true",
                   help="use a mesh's coordinates as they are (cm, our body frame)")
    p.add_argument("--threads", type=int, default=1, help="torch CPU threads (default 1)")
    p.add_argument("--json", action="store_true", help="print a JSON summary")
    p.set_defaults(func=cmd_reconstruct)


def _train(args, run, cfg_cls, **extra) -> int:
    from ..cliopts import data_option, run_training

    cfg = cfg_cls(data=data_option(args.data), out=args.out, epochs=args.epochs, batch=args.batch,
                  lr=args.lr, seed=args.seed, threads=args.threads, resume=args.resume,
                  max_steps=args.max_steps, limit=args.limit, types=args.types,
                  model=args.model, **extra)
    done = run_training(f"nsm {args.command}", run, cfg, args)
    if done is None:
        return 1
    out, last = done
    print(f"{out['run']}: {out['epochs']} epochs on {out['n_train']} garments; last test "
          f"L1 {last.get('test_l1', float('nan')):.4f}, presence "
          f"{last.get('test_presence_acc', float('nan')):.3f}")
    return 0


def cmd_train_image(args: argparse.Namespace) -> int:
    """Train E and H."""
    from .image import ImageTrainConfig, train_image

    return _train(args, train_image, ImageTrainConfig, res=args.res)


def cmd_train_pointnet(args: argparse.Namespace) -> int:
    """Train the PointNet."""
    from .pointnet import PointNetTrainConfig, train_pointnet

    return _train(args, train_pointnet, PointNetTrainConfig, points=args.points)


def cmd_reconstruct(args: argparse.Namespace) -> int:
    """Reconstruct and write the mesh or pattern; exit 1 on a typed error."""
    from ..errors import NSMError
    from ..pipeline import MODEL_DIR
    from ..reconstruct import Reconstructor, write_output

    out = Path(args.out)
    if out.suffix.lower() not in (".obj", ".glb", ".json"):
        print(f"nsm reconstruct: --out must end in .obj, .glb or .json, not "
              f"'{out.suffix}'", file=sys.stderr)
        return 2
    try:
        rc = Reconstructor(folder=args.model or MODEL_DIR, threads=args.threads)
        rec = rc.from_file(args.input, align=not args.no_align)
        write_output(rec, out)
    except (NSMError, ValueError, OSError) as exc:
        print(f"nsm reconstruct: {exc}", file=sys.stderr)
        return 1
    info = {"input": args.input, "out": str(out), **rec.summary()}
    if args.json:
        print(json.dumps(info))
    else:
        err = (f"; Chamfer to the input {info['chamfer_cm']:.2f} cm"
               if info["chamfer_cm"] is not None else "")
        print(f"wrote {out}: {info['garment_type']} ({', '.join(info['groups'])}), "
              f"{info['vertices']} vertices{err}")
    return 0
