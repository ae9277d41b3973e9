"""The Qt side of `jobs.Post`: run a callback on the GUI thread through a queued signal."""

from __future__ import annotations

from collections.abc import Callable

from PySide6.QtCore import QObject, Qt, Signal


class QtPost(QObject):
    """`post(fn)` from any thread; `fn()` runs on the thread that owns this object."""

    _call = Signal(object)

    def __init__(self, parent=None):
        super().__init__(parent)
        self._call.connect(self._run, Qt.ConnectionType.QueuedConnection)

    def __call__(self, fn: Callable[[], None]) -> None:
        """Queue `fn` for the owner's event loop."""
        self._call.emit(fn)

    def _run(self, fn: Callable[[], None]) -> None:
        fn()
