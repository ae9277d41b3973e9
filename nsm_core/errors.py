"""Typed errors raised where bad input enters nsm_core; the GUI shows their message."""

from __future__ import annotations

import os
from pathlib import Path


class NSMError(Exception):
    """Base of every error nsm_core raises on purpose."""


class PatternError(NSMError, ValueError):
    """A sewing pattern (file or edit) is invalid; names the panel and edge when known."""

    def __init__(self, message: str, panel: str | None = None, edge: int | None = None):
        where = ""
        if panel is not None:
            where = f"panel '{panel}'"
            if edge is not None:
                where += f", edge {edge}"
            where += ": "
        super().__init__(where + message)
        self.panel = panel
        self.edge = edge
        self.detail = message


class PatternFormatError(PatternError):
    """The file is not a readable pattern: bad JSON, missing keys, wrong JSON types."""


class EmptyPatternError(PatternError):
    """The pattern has no panels."""


class LoopError(PatternError):
    """A panel's edges do not form one closed loop, or index a missing vertex."""


class GeometryError(PatternError):
    """Non-finite coordinates, a zero-length edge or a self-intersecting outline."""


class StitchError(PatternError):
    """A stitch names a missing panel or edge, or an edge is stitched twice."""


class TemplateError(NSMError, ValueError):
    """Unknown template type or parameter, a value out of range, or no valid sample."""


class NoValidDesignError(TemplateError):
    """A template's sampler drew no valid design within its tries."""


class UnsupportedPanelError(NSMError):
    """Some panels fit no slot of the registry; NSM encoding refuses the pattern."""

    def __init__(self, panels: list[str], reason: str = ""):
        msg = "no NSM slot for panel(s): " + ", ".join(panels)
        if reason:
            msg += f" ({reason})"
        super().__init__(msg)
        self.panels = list(panels)
        self.reason = reason


class ModelFileError(NSMError):
    """A model/asset file is missing, truncated or does not match the expected architecture."""

    def __init__(self, path: object, problem: str):
        super().__init__(f"{path}: {problem}")
        self.path = path
        self.problem = problem


class EncodingError(NSMError):
    """A pattern or embedding the encoder cannot handle (unfitted group, wrong length)."""


class DatasetError(NSMError):
    """A dataset folder or shard is missing, corrupt or inconsistent."""


class DrapeError(NSMError):
    """The drape could not be set up or run (bad initial mesh, solver failure)."""


class DrapeCancelled(NSMError):  # noqa: N818 (a cancellation, not an error)
    """The caller's cancel() returned True; no result."""


class InputFileError(NSMError):
    """An image or mesh to reconstruct from cannot be read or has nothing in it."""

    def __init__(self, path: str | os.PathLike, problem: str):
        super().__init__(f"{path}: {problem}")
        self.path = Path(path)
        self.problem = problem
