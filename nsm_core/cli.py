"""`nsm`: the command-line entry point; each area adds its own subcommands."""

from __future__ import annotations

import argparse
import sys


def build_parser() -> argparse.ArgumentParser:
    """The full `nsm` argument parser."""
    parser = argparse.ArgumentParser(prog="nsm", description="NSM Studio command line")
    sub = parser.add_subparsers(dest="command", required=True)
    from . import export_cli
    from .data import cli as data_cli
    from .drape import cli as drape_cli
    from .model import cli as model_cli
    from .model import eval_cli, recon_cli
    from .pattern import cli as pattern_cli

    pattern_cli.add_commands(sub)
    drape_cli.add_commands(sub)
    data_cli.add_commands(sub)
    model_cli.add_commands(sub)
    export_cli.add_commands(sub)
    eval_cli.add_commands(sub)
    recon_cli.add_commands(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run `nsm` with `argv` (default: sys.argv); returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
