"""Option helpers the subcommand modules share (kept out of `nsm_core.cli`, which imports them)."""

from __future__ import annotations


def parse_types(spec: str, command: str) -> list[str]:
    """Template types for a `--types`/`--type` option; exits naming the command on a bad one."""
    from .templates import TemplateError, resolve_types

    try:
        return resolve_types(spec)
    except TemplateError as exc:
        raise SystemExit(f"{command}: {exc}") from None
