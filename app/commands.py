"""Undo commands and the undo stack, Qt-free: every document change swaps whole patterns.

Patterns are small (a few kB), so a command keeps the pattern before and after; undo and
redo are exact, and consecutive steps of one handle drag merge into one command. The
stack counts a `revision` that moves on every change, merges included, so an autosave
can tell "the same command, later drag position" from "nothing new".
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from nsm_core.pattern.model import SewingPattern

if TYPE_CHECKING:
    from .document import Document


class Event:
    """A plain callback list (the Qt-free stand-in for a signal): connect, emit."""

    def __init__(self) -> None:
        self._slots: list[Callable[..., Any]] = []

    def connect(self, fn: Callable[..., Any]) -> None:
        """Call `fn(*args)` on every emit."""
        self._slots.append(fn)

    def disconnect(self, fn: Callable[..., Any]) -> None:
        """Stop calling `fn` (no error when it was not connected)."""
        if fn in self._slots:
            self._slots.remove(fn)

    def emit(self, *args: Any) -> None:
        """Call every connected function, in connection order."""
        for fn in list(self._slots):
            fn(*args)


class SetPatternCommand:
    """Replace the document's pattern (swap, interpolation apply, file-level edits)."""

    merge_key: Any = None

    def __init__(self, doc: Document, before: SewingPattern, after: SewingPattern, text: str,
                 structural: bool = True):
        self._doc = doc
        self.before = before
        self.after = after
        self.structural = structural
        self.text = text

    def redo(self) -> None:
        """Show the new pattern."""
        self._doc._set_pattern(self.after, self.structural)

    def undo(self) -> None:
        """Restore the exact previous pattern."""
        self._doc._set_pattern(self.before, self.structural)

    def merge(self, other: SetPatternCommand) -> bool:
        """Absorb `other` (a later step of the same drag); False when they do not merge."""
        return False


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

    def merge(self, other: SetPatternCommand) -> bool:
        """Keep our `before`, take the later step's `after`."""
        if not isinstance(other, DragHandleCommand) or other.merge_key != self.merge_key:
            return False
        self.after = other.after
        return True


class UndoStack:
    """Commands in order with a current index and a clean index (the saved state).

    Events: `changed()` after every push, merge, undo, redo, clear or setClean.
    Method names follow QUndoStack's so the views read naturally.
    """

    def __init__(self) -> None:
        self._commands: list[SetPatternCommand] = []
        self._index = 0
        self._clean: int | None = 0
        self.revision = 0  # moves on every change of the document's state
        self.changed = Event()

    def push(self, cmd: SetPatternCommand) -> None:
        """Run `cmd.redo()` and record it (merged into the top command when they merge)."""
        cmd.redo()
        del self._commands[self._index:]
        if self._clean is not None and self._clean > self._index:
            self._clean = None  # the saved state was undone and is now gone
        top = self._commands[-1] if self._commands else None
        if top is not None and cmd.merge_key is not None and self._clean != self._index \
                and top.merge(cmd):
            pass  # a later step of the same drag: the top command now ends here
        else:
            self._commands.append(cmd)
            self._index += 1
        self._bump()

    def undo(self) -> None:
        """Undo the command before the index (nothing when there is none)."""
        if self._index == 0:
            return
        self._index -= 1
        self._commands[self._index].undo()
        self._bump()

    def redo(self) -> None:
        """Redo the command at the index (nothing when there is none)."""
        if self._index >= len(self._commands):
            return
        self._commands[self._index].redo()
        self._index += 1
        self._bump()

    def clear(self) -> None:
        """Forget every command (a new file)."""
        self._commands, self._index, self._clean = [], 0, 0
        self._bump()

    def setClean(self) -> None:  # noqa: N802 - QUndoStack's name
        """The current state is the saved one."""
        self._clean = self._index
        self._bump()

    def isClean(self) -> bool:  # noqa: N802
        """True at the saved state."""
        return self._clean == self._index

    def count(self) -> int:
        """Number of commands."""
        return len(self._commands)

    def index(self) -> int:
        """Commands applied (0: none)."""
        return self._index

    def text(self, i: int) -> str:
        """Text of command `i`."""
        return self._commands[i].text

    def canUndo(self) -> bool:  # noqa: N802
        """True when there is something to undo."""
        return self._index > 0

    def canRedo(self) -> bool:  # noqa: N802
        """True when there is something to redo."""
        return self._index < len(self._commands)

    def undoText(self) -> str:  # noqa: N802
        """Text of the command Undo would undo ('' when none)."""
        return self._commands[self._index - 1].text if self._index > 0 else ""

    def redoText(self) -> str:  # noqa: N802
        """Text of the command Redo would redo ('' when none)."""
        return self._commands[self._index].text if self.canRedo() else ""

    def _bump(self) -> None:
        self.revision += 1
        self.changed.emit()
