"""Where the app keeps its own files: settings, recent files and the autosave recovery file.

Everything lives in one folder: Qt's AppDataLocation, or `$NSM_STUDIO_DATA_DIR` (tests
point it at a temporary folder so they never touch the user's settings).
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

from PySide6.QtCore import QObject, QSettings, QStandardPaths, QTimer, Signal

from nsm_core.assets import EXAMPLES_DIR
from nsm_core.pattern import load_pattern, save_pattern
from nsm_core.pattern.io import atomic_write_text
from nsm_core.pattern.model import SewingPattern

from .document import Document, load_any  # noqa: F401 - load_any: the app's file entry

DATA_DIR_ENV = "NSM_STUDIO_DATA_DIR"
AUTOSAVE_MS = 60_000
MAX_RECENT = 8


def data_dir() -> Path:
    """The app's data folder (created on first use)."""
    env = os.environ.get(DATA_DIR_ENV)
    if env:
        d = Path(env)
    else:
        loc = QStandardPaths.writableLocation(QStandardPaths.StandardLocation.AppDataLocation)
        d = Path(loc) if loc else Path.home() / ".nsm_studio"
    d.mkdir(parents=True, exist_ok=True)
    return d


def settings() -> QSettings:
    """The app's settings, as an INI file in `data_dir()`."""
    return QSettings(str(data_dir() / "settings.ini"), QSettings.Format.IniFormat)


def example_files() -> list[Path]:
    """The bundled example patterns."""
    return sorted(EXAMPLES_DIR.glob("*.json"))


def default_example() -> Path:
    """The example opened when no file is given."""
    tee = EXAMPLES_DIR / "tee.json"
    return tee if tee.is_file() else example_files()[0]


class RecentFiles:
    """Most-recently-used pattern files, newest first, kept in the settings."""

    KEY = "recent_files"

    def paths(self) -> list[Path]:
        """Recent files that still exist."""
        raw = settings().value(self.KEY, []) or []
        if isinstance(raw, str):
            raw = [raw]
        return [Path(p) for p in raw if Path(p).is_file()]

    def add(self, path: str | Path) -> None:
        """Put `path` first."""
        p = str(Path(path).resolve())
        items = [p] + [str(q) for q in self.paths() if str(q) != p]
        settings().setValue(self.KEY, items[:MAX_RECENT])

    def clear(self) -> None:
        """Forget every recent file."""
        settings().setValue(self.KEY, [])


class Autosaver(QObject):
    """Writes the document to a recovery file every `interval_ms` while it has unsaved
    changes; a clean exit deletes it, so a file found at start-up means a crash.

    "Unsaved changes not yet autosaved" is judged by the undo stack's revision, which
    moves when a drag's later steps merge into its command too: the file always holds
    the document's latest state (the pattern file first, then its note, each atomic).

    Signal `saved(path)` after each write.
    """

    saved = Signal(str)

    def __init__(self, doc: Document, interval_ms: int = AUTOSAVE_MS, parent=None):
        super().__init__(parent)
        self.doc = doc
        self.timer = QTimer(self)
        self.timer.setInterval(int(interval_ms))
        self.timer.timeout.connect(self.save_now)
        self._saved_revision: int | None = None

    @property
    def recovery_path(self) -> Path:
        """The recovery pattern file."""
        return data_dir() / "recovery.json"

    @property
    def meta_path(self) -> Path:
        """Where the recovery file records which document it belongs to."""
        return data_dir() / "recovery.meta.json"

    def start(self) -> None:
        """Begin periodic autosaves."""
        self.timer.start()

    def stop(self) -> None:
        """Stop periodic autosaves."""
        self.timer.stop()

    def save_now(self) -> bool:
        """Write the recovery file if there are unsaved changes not yet autosaved."""
        stack = self.doc.undo_stack
        if not self.doc.is_modified():
            self._drop_files()  # back at the saved state: nothing to recover
            self._saved_revision = None
            return False
        if self._saved_revision == stack.revision:
            return False
        save_pattern(self.doc.pattern, self.recovery_path)
        meta = {"path": str(self.doc.path) if self.doc.path else None, "time": time.time()}
        atomic_write_text(self.meta_path, json.dumps(meta))
        self._saved_revision = stack.revision
        self.saved.emit(str(self.recovery_path))
        return True

    def has_recovery(self) -> bool:
        """True when a recovery file from an earlier session is there."""
        return self.recovery_path.is_file()

    def load_recovery(self) -> tuple[SewingPattern, Path | None]:
        """The recovered pattern and the file it was edited from (None: untitled).

        Raises PatternError when the recovery file is unreadable.
        """
        pattern = load_pattern(self.recovery_path)
        original = None
        try:
            meta = json.loads(self.meta_path.read_text(encoding="utf-8"))
            original = Path(meta["path"]) if meta.get("path") else None
        except (OSError, ValueError, KeyError, TypeError):
            pass
        return pattern, original

    def discard(self) -> None:
        """Delete the recovery file (clean exit, or the user declined recovery)."""
        self._drop_files()
        self._saved_revision = None

    def _drop_files(self) -> None:
        for p in (self.recovery_path, self.meta_path):
            p.unlink(missing_ok=True)
