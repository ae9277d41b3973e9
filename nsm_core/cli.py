"""`nsm`: the command-line entry point; each area adds its own subcommands.

The library logs (a logger per module, `nsm_core.*`) and never prints; this is where the
log goes: to stderr, INFO and up by default, DEBUG with -v, warnings only with -q. A
command's own output (tables, JSON, "wrote …") stays on stdout.

Start-up is kept short (`benchmarks/cli_startup.py`: ≤ 0.5 s for `nsm --help` and `nsm
pattern validate`): the subcommand modules import their heavy dependencies (torch, warp,
trimesh) inside the commands, and `nsm_core.model` loads torch on first use.
"""

from __future__ import annotations

import argparse
import logging
import sys

LOG_FORMAT = "%(levelname)s %(name)s: %(message)s"


def build_parser() -> argparse.ArgumentParser:
    """The full `nsm` argument parser."""
    parser = argparse.ArgumentParser(prog="nsm", description="NSM Studio command line")
    level = parser.add_mutually_exclusive_group()
    level.add_argument("-v", "--verbose", action="store_true",
                       help="log debug messages too (to stderr)")
    level.add_argument("-q", "--quiet", action="store_true",
                       help="log warnings and errors only (to stderr)")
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


class _StderrHandler(logging.StreamHandler):
    """A handler that writes to whatever sys.stderr is when a record comes (tests swap it)."""

    def __init__(self) -> None:
        super().__init__(sys.stderr)
        self.setFormatter(logging.Formatter(LOG_FORMAT))

    @property
    def stream(self):
        return sys.stderr

    @stream.setter
    def stream(self, value) -> None:
        pass


def configure_logging(verbose: bool = False, quiet: bool = False) -> None:
    """Send nsm_core's log to stderr: DEBUG with `verbose`, WARNING with `quiet`, else INFO."""
    root = logging.getLogger("nsm_core")
    root.setLevel(logging.DEBUG if verbose else logging.WARNING if quiet else logging.INFO)
    if not any(isinstance(h, _StderrHandler) for h in root.handlers):
        root.addHandler(_StderrHandler())


def main(argv: list[str] | None = None) -> int:
    """Run `nsm` with `argv` (default: sys.argv); returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    configure_logging(args.verbose, args.quiet)
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
