"""One background thread for everything that touches the model; requests coalesce.

Work is submitted on named channels ("mesh", "ghost", "swap", ...). Each channel holds
at most one pending job: a newer submission replaces the older one that has not started,
so a fast drag runs only the latest pattern. Jobs run one at a time, in the order their
channels were first submitted, on the worker thread; results come back as queued
signals on the GUI thread, tagged with the job's sequence number so that stale results
(superseded by a later submission) can be ignored.
"""

from __future__ import annotations

import threading
import time
import traceback
from collections import OrderedDict
from collections.abc import Callable
from typing import Any

from PySide6.QtCore import QThread, Signal


class CoalescingWorker(QThread):
    """Latest-request-wins job runner on its own thread.

    Signals: done(channel, seq, result, elapsed_ms), failed(channel, seq, exception).
    """

    done = Signal(str, int, object, float)
    failed = Signal(str, int, object)

    def __init__(self, parent=None):
        super().__init__(parent)
        self._cond = threading.Condition()
        self._pending: OrderedDict[str, tuple[int, Callable[[], Any]]] = OrderedDict()
        self._latest: dict[str, int] = {}
        self._seq = 0
        self._stopping = False
        self._running: str | None = None

    def submit(self, channel: str, job: Callable[[], Any]) -> int:
        """Queue `job()` on `channel`, replacing a pending one there; returns its seq."""
        with self._cond:
            self._seq += 1
            self._pending[channel] = (self._seq, job)
            self._latest[channel] = self._seq
            self._cond.notify()
            return self._seq

    def latest(self, channel: str) -> int:
        """The seq of the newest submission on `channel` (0 when none)."""
        with self._cond:
            return self._latest.get(channel, 0)

    def is_current(self, channel: str, seq: int) -> bool:
        """True when `seq` is the newest submission on `channel`."""
        return self.latest(channel) == seq

    def is_idle(self) -> bool:
        """True when nothing is pending or running."""
        with self._cond:
            return not self._pending and self._running is None

    def cancel(self, channel: str) -> None:
        """Drop the pending job of `channel` (a running one still finishes, as stale)."""
        with self._cond:
            self._pending.pop(channel, None)
            self._seq += 1
            self._latest[channel] = self._seq

    def stop(self, timeout_ms: int = 30000) -> None:
        """Finish the running job, drop the rest and end the thread."""
        with self._cond:
            self._stopping = True
            self._pending.clear()
            self._cond.notify()
        if self.isRunning():
            self.wait(timeout_ms)

    def run(self) -> None:
        """Thread loop: take the oldest pending channel's job, run it, report."""
        while True:
            with self._cond:
                while not self._pending and not self._stopping:
                    self._cond.wait()
                if self._stopping:
                    return
                channel, (seq, job) = self._pending.popitem(last=False)
                self._running = channel
            t0 = time.perf_counter()
            try:
                result = job()
            except Exception as exc:  # noqa: BLE001 - reported to the GUI, never fatal
                exc.__traceback_text__ = traceback.format_exc()  # type: ignore[attr-defined]
                with self._cond:
                    self._running = None
                self.failed.emit(channel, seq, exc)
                continue
            elapsed = (time.perf_counter() - t0) * 1000.0
            with self._cond:
                self._running = None
            self.done.emit(channel, seq, result, elapsed)
