"""Background jobs, Qt-free: one thread runs everything that touches the model.

Work is submitted on named channels ("mesh", "swap", "import", …), each submission with
its own `done(result)` / `failed(exc)` callbacks. A channel holds at most one pending job:
a newer submission replaces the older one that has not started, so a fast drag runs
only the newest pattern (latest wins). Callbacks never run on the worker thread: they
go through `post`, which hands them to the owner's thread (Qt: a queued signal, see
`app/qtpost.py`; headless: `ManualPost`, drained by the test).
"""

from __future__ import annotations

import threading
import time
import traceback
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

Post = Callable[[Callable[[], None]], None]


@dataclass
class Job:
    """One submission: what to run and whom to tell."""

    channel: str
    seq: int
    fn: Callable[[], Any]
    done: Callable[[Any], None] | None
    failed: Callable[[Exception], None] | None
    submitted: float


class ManualPost:
    """A `post` for code without an event loop: callbacks queue until `drain()`."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._queue: list[Callable[[], None]] = []

    def __call__(self, fn: Callable[[], None]) -> None:
        """Queue `fn` (any thread)."""
        with self._lock:
            self._queue.append(fn)

    def drain(self) -> int:
        """Run every queued callback on this thread; returns how many ran."""
        with self._lock:
            queue, self._queue = self._queue, []
        for fn in queue:
            fn()
        return len(queue)


class JobRunner:
    """Latest-request-wins job runner on its own daemon thread."""

    def __init__(self, post: Post):
        self._post = post
        self._cond = threading.Condition()
        self._pending: OrderedDict[str, Job] = OrderedDict()
        self._latest: dict[str, int] = {}
        self._seq = 0
        self._stopping = False
        self._running: str | None = None
        self._undelivered = 0  # results posted but not yet handed to their callback
        self._thread: threading.Thread | None = None

    def start(self) -> None:
        """Start the thread (once)."""
        if self._thread is None:
            self._thread = threading.Thread(target=self._run, name="nsm-jobs", daemon=True)
            self._thread.start()

    def submit(self, channel: str, fn: Callable[[], Any],
               done: Callable[[Any], None] | None = None,
               failed: Callable[[Exception], None] | None = None) -> int:
        """Queue `fn()` on `channel`, replacing a pending one there; returns its seq."""
        with self._cond:
            self._seq += 1
            self._pending[channel] = Job(channel, self._seq, fn, done, failed,
                                         time.perf_counter())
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
        """True when nothing is pending, running or waiting to be delivered."""
        with self._cond:
            return not self._pending and self._running is None and not self._undelivered

    def cancel(self, channel: str) -> None:
        """Drop the pending job of `channel` (a running one still finishes, as stale)."""
        with self._cond:
            self._pending.pop(channel, None)
            self._seq += 1
            self._latest[channel] = self._seq

    def stop(self, timeout_s: float = 30.0) -> None:
        """Finish the running job, drop the rest and end the thread."""
        with self._cond:
            self._stopping = True
            self._pending.clear()
            self._cond.notify()
        if self._thread is not None:
            self._thread.join(timeout_s)

    def _deliver(self, cb: Callable[[Any], None] | None, value: Any) -> None:
        def call() -> None:
            with self._cond:
                self._undelivered -= 1
            if cb is not None and not self._stopping:
                cb(value)

        with self._cond:
            self._undelivered += 1
        self._post(call)

    def _run(self) -> None:
        while True:
            with self._cond:
                while not self._pending and not self._stopping:
                    self._cond.wait()
                if self._stopping:
                    return
                _, job = self._pending.popitem(last=False)
                self._running = job.channel
            try:
                result = job.fn()
            except Exception as exc:  # noqa: BLE001 - reported to the owner, never fatal
                exc.__traceback_text__ = traceback.format_exc()  # type: ignore[attr-defined]
                self._deliver(job.failed, exc)
            else:
                self._deliver(job.done, result)
            with self._cond:
                self._running = None
