"""Undo commands: every document change is one QUndoCommand that swaps whole patterns.

Patterns are small (a few kB), so a command keeps the pattern before and after; undo and
redo are exact, and consecutive steps of one handle drag merge into one command.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from PySide6.QtGui import QUndoCommand

from nsm_core.pattern.model import SewingPattern

if TYPE_CHECKING:
    from .document import Document

DRAG_ID = 1001  # QUndoCommand.id() of mergeable handle drags


class SetPatternCommand(QUndoCommand):
    """Replace the document's pattern (swap, interpolation apply, file-level edits)."""

    def __init__(self, doc: Document, before: SewingPattern, after: SewingPattern, text: str,
                 structural: bool = True):
        super().__init__(text)
        self._doc = doc
        self.before = before
        self.after = after
        self.structural = structural

    def redo(self) -> None:
        """Show the new pattern."""
        self._doc._set_pattern(self.after, self.structural)

    def undo(self) -> None:
        """Restore the exact previous pattern."""
        self._doc._set_pattern(self.before, self.structural)


class NewDocumentCommand(SetPatternCommand):
    """Put a pattern in as a new, untitled document (an import): undo brings back the
    previous pattern together with its file, so nothing is lost and Save never writes
    the import over the previous file."""

    def __init__(self, doc: Document, before: SewingPattern, before_path, after: SewingPattern,
                 text: str):
        super().__init__(doc, before, after, text, structural=True)
        self.before_path = before_path

    def redo(self) -> None:
        """Show the imported pattern, untitled."""
        self._doc._set_path(None)
        super().redo()

    def undo(self) -> None:
        """Restore the previous pattern and its file."""
        self._doc._set_path(self.before_path)
        super().undo()


class DragHandleCommand(SetPatternCommand):
    """One handle drag; later steps of the same drag (same `merge_key`) merge into it."""

    def __init__(self, doc: Document, before: SewingPattern, after: SewingPattern, text: str,
                 merge_key: Any):
        super().__init__(doc, before, after, text, structural=False)
        self.merge_key = merge_key

    def id(self) -> int:  # noqa: A003 - Qt's name
        """Commands with this id may merge (see mergeWith)."""
        return DRAG_ID

    def mergeWith(self, other: QUndoCommand) -> bool:  # noqa: N802 - Qt's name
        """Absorb a later step of the same drag: keep our `before`, take its `after`."""
        if not isinstance(other, DragHandleCommand) or other.merge_key != self.merge_key:
            return False
        self.after = other.after
        return True
