"""The one document model: the current sewing pattern, its file, its undo stack, signals.

Views never change the pattern themselves: they build a candidate pattern and call
`edit` / `replace`, which validate it *before* pushing an undo command. A refused edit
leaves the document untouched and emits `message`. Qt-free: its events are plain
callback lists (`commands.Event`), so the session and its tests need no display.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from nsm_core.errors import PatternError
from nsm_core.panels import SlotAssignment, load_registry, supported_panels
from nsm_core.pattern import load_pattern, validate
from nsm_core.pattern.model import SewingPattern

from .commands import DragHandleCommand, Event, NewDocumentCommand, SetPatternCommand, UndoStack

VARIANTS_KEY = "nsm_group_variants"  # pattern.properties entry: group → variant type name


def structure_key(pattern: SewingPattern) -> tuple:
    """What the views' item layout depends on: panels, their vertex/edge kinds, stitches."""
    panels = tuple((n, len(p.vertices), tuple((e.start, e.end, e.kind) for e in p.edges))
                   for n, p in pattern.panels.items())
    stitches = tuple((s.a, s.b) for s in pattern.stitches)
    return panels, stitches


def encodable_part(pattern: SewingPattern) -> tuple[SewingPattern | None, list[str]]:
    """The sub-pattern NSM can encode (unsupported panels and their stitches dropped) and
    the dropped panel names; (None, all names) when nothing is left.

    Dropping a panel can leave its group incomplete, so this repeats until stable.
    """
    dropped: list[str] = []
    current: SewingPattern | None = pattern
    reg = load_registry()
    while current is not None:
        _, bad = supported_panels(current, reg)
        if not bad:
            return current, dropped
        dropped += [b for b in bad if b not in dropped]
        current = without_panels(pattern, dropped)
    return None, dropped


def without_panels(pattern: SewingPattern, names: list[str]) -> SewingPattern | None:
    """A copy of `pattern` without the named panels and their stitches (None if empty)."""
    keep = {n: p.copy() for n, p in pattern.panels.items() if n not in names}
    if not keep:
        return None
    sub = pattern.copy()
    sub.panels = keep
    sub.stitches = [s.copy() for s in pattern.stitches
                    if s.a.panel in keep and s.b.panel in keep]
    return sub


class Document:
    """The edited garment. Events: pattern_changed(structural), path_changed(), message(str)."""

    def __init__(self, pattern: SewingPattern, path: str | Path | None = None):
        self.pattern_changed = Event()
        self.path_changed = Event()
        self.message = Event()
        self.undo_stack = UndoStack()
        self._pattern = pattern
        self._path = Path(path) if path else None
        self._analyse()

    # --- state -------------------------------------------------------------------
    @property
    def pattern(self) -> SewingPattern:
        """The current pattern (treat as read-only: edit through `edit`/`replace`)."""
        return self._pattern

    @property
    def path(self) -> Path | None:
        """The file the document was opened from / saved to (None: untitled)."""
        return self._path

    @property
    def title(self) -> str:
        """File name, or the pattern name for an untitled document."""
        return self._path.name if self._path else f"{self._pattern.name} (untitled)"

    @property
    def slots(self) -> dict[str, SlotAssignment]:
        """Slot assignment of every encodable panel."""
        return self._slots

    @property
    def unsupported(self) -> list[str]:
        """Panels NSM cannot encode (shown greyed)."""
        return self._unsupported

    @property
    def encodable(self) -> SewingPattern | None:
        """The part of the pattern the model can encode (the whole pattern when all fit)."""
        if not self._unsupported:
            return self._pattern
        return without_panels(self._pattern, self._unsupported)

    @property
    def variants(self) -> dict[str, str]:
        """Current variant (template type) of each basic panel group, where known."""
        v = self._pattern.properties.get(VARIANTS_KEY)
        return dict(v) if isinstance(v, dict) else {}

    def is_modified(self) -> bool:
        """True when there are changes since the last save/open."""
        return not self.undo_stack.isClean()

    # --- changes -----------------------------------------------------------------
    def load(self, pattern: SewingPattern, path: str | Path | None = None) -> None:
        """Make `pattern` the document (a new file: the undo history starts over)."""
        self.undo_stack.clear()
        self._pattern = pattern
        self._path = Path(path) if path else None
        self._analyse()
        self.undo_stack.setClean()
        self.path_changed.emit()
        self.pattern_changed.emit(True)

    def check(self, candidate: SewingPattern) -> str | None:
        """Why `candidate` would be refused (the validation error), else None."""
        try:
            validate(candidate)
        except PatternError as exc:
            return str(exc)
        return None

    def edit(self, candidate: SewingPattern, text: str, merge_key: Any = None) -> bool:
        """Push a handle edit (merging with earlier steps of the same drag); False if refused."""
        problem = self.check(self._changed_part(candidate))
        if problem is not None:
            self.message.emit(f"Edit refused: {problem}")
            return False
        self.undo_stack.push(DragHandleCommand(self, self._pattern, candidate, text, merge_key))
        return True

    def _changed_part(self, candidate: SewingPattern) -> SewingPattern:
        """The candidate's panels whose shape differs from the document's, when the
        structure is the same (a handle edit): only they can have become invalid."""
        if structure_key(candidate) != structure_key(self._pattern):
            return candidate
        cur = self._pattern.panels
        changed = {n: p for n, p in candidate.panels.items()
                   if p.geometry_key() != cur[n].geometry_key()}
        sub = candidate.copy()
        sub.panels, sub.stitches = changed or dict(candidate.panels), []
        return sub

    def replace(self, candidate: SewingPattern, text: str) -> bool:
        """Push a whole-pattern change (swap, apply interpolation); False if refused."""
        problem = self.check(candidate)
        if problem is not None:
            self.message.emit(f"{text} refused: {problem}")
            return False
        structural = structure_key(candidate) != structure_key(self._pattern)
        self.undo_stack.push(SetPatternCommand(self, self._pattern, candidate, text, structural))
        return True

    def open_new(self, candidate: SewingPattern, text: str) -> bool:
        """Make `candidate` a new, untitled document *undoably* (imports): Undo restores
        the previous pattern and its file. False (and a message) if refused."""
        problem = self.check(candidate)
        if problem is not None:
            self.message.emit(f"{text} refused: {problem}")
            return False
        self.undo_stack.push(NewDocumentCommand(self, self._pattern, self._path, candidate,
                                                text))
        return True

    def mark_saved(self, path: str | Path) -> None:
        """Record a save to `path`."""
        self._path = Path(path)
        self.undo_stack.setClean()
        self.path_changed.emit()

    def _set_path(self, path: Path | None) -> None:
        """Commands' entry point: the document's file changes (imports and their undo)."""
        self._path = Path(path) if path else None
        self.path_changed.emit()

    def _set_pattern(self, pattern: SewingPattern, structural: bool) -> None:
        """Commands' entry point: install a pattern and tell the views."""
        if not structural and structure_key(pattern) != structure_key(self._pattern):
            structural = True  # a safety net: views must rebuild if the layout changed
        self._pattern = pattern
        if structural:
            self._analyse()
        self.pattern_changed.emit(structural)

    def _analyse(self) -> None:
        """Recompute the slot assignment and the encodable part (structure only)."""
        encodable, self._unsupported = encodable_part(self._pattern)
        self._slots = {} if encodable is None else supported_panels(encodable)[0]


def load_any(path: str | Path) -> SewingPattern:
    """Load a pattern file (ours, Korosteleva templates/specifications, GarmentCode).

    Raises PatternError with a message fit for the status bar.
    """
    try:
        return load_pattern(path)
    except PatternError:
        raise
    except OSError as exc:  # a guard: load_pattern already maps read errors
        raise PatternError(f"cannot read {path}: {exc}") from None
