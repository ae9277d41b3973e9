"""Option helpers the subcommand modules share (kept out of `nsm_core.cli`, which imports them)."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path


def parse_types(spec: str, command: str) -> list[str]:
    """Template types for a `--types`/`--type` option; exits naming the command on a bad one."""
    from .templates import TemplateError, resolve_types

    try:
        return resolve_types(spec)
    except TemplateError as exc:
        raise SystemExit(f"{command}: {exc}") from None


def add_data_option(p: argparse.ArgumentParser) -> None:
    """`--data`, for the training commands: one dataset folder, repeatable, or a
    comma-separated list (nsm_core.data.dataset.data_folders reads it)."""
    p.add_argument("--data", required=True, action="append", metavar="DATA",
                   help="dataset folder (nsm dataset build --out); repeat it or give a "
                        "comma-separated list to train on the union of several folders' "
                        "train splits")


def data_option(values: list[str]) -> str | list[str]:
    """A training config's `data` from `--data`: one folder as the string it was given
    (what a run records, as before several folders), several as their list."""
    return values[0] if len(values) == 1 else list(values)


def run_training(command: str, train: Callable[..., dict], cfg: object,
                 args: argparse.Namespace) -> tuple[dict, dict] | None:
    """Run `train(cfg, progress=...)` for a training command: says first when --no-resume
    will overwrite RUN's checkpoint, prints a failure as one `error:` line and returns None;
    else (its result, the last history row or {})."""
    from .errors import NSMError

    if args.resume is False and (Path(args.out) / "checkpoint.pt").is_file():
        print(f"{command}: {args.out} has a checkpoint; --no-resume starts over and "
              "overwrites it", file=sys.stderr)
    try:
        out = train(cfg, progress=not args.no_progress)
    except (NSMError, ValueError) as exc:  # DatasetError and ModelFileError are NSMErrors
        print(f"error: {exc}", file=sys.stderr)
        return None
    return out, (out["history"][-1] if out["history"] else {})
