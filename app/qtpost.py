"""The Qt side of `jobs.Post`: run a callback on the GUI thread through a queued signal;
`Coalesce`: hand only the newest of many values on, one event-loop turn later."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

from PySide6.QtCore import QObject, Qt, QTimer, Signal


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


class TurnQueue(QObject):
    """Heavy GUI-thread steps, one per event-loop turn, through a zero-interval QTimer.

    Qt delivers every posted event queued at the start of a pass, and then every timer
    already due, before it looks at input again: a mesh show, a drag edit and another
    mesh show queued together made one 150–300 ms pass. Here each turn runs one step and
    re-arms the timer, which Qt activates only on the next pass, after the input events
    and the timers that fell due meanwhile.
    """

    def __init__(self) -> None:
        super().__init__()
        self._steps: dict[tuple, tuple[Callable[[], None], float]] = {}  # FIFO by offer
        self._timer = QTimer(self)
        self._timer.setSingleShot(True)
        self._timer.timeout.connect(self._run_one)

    def put(self, key: tuple, step: Callable[[], None], not_before: float = 0.0,
            first: bool = False) -> None:
        """Run `step()` on a later turn, not before perf_counter() `not_before`; a step
        already waiting under `key` (group, name) is replaced and goes to the back of the
        queue, or with `first` ahead of the other groups' steps (behind its own group's)."""
        self._steps.pop(key, None)
        entry = (step, not_before)
        if first:
            own = {k: v for k, v in self._steps.items() if k[0] == key[0]}
            rest = {k: v for k, v in self._steps.items() if k[0] != key[0]}
            self._steps = {**own, key: entry, **rest}
        else:
            self._steps[key] = entry
        self._arm()

    def take(self, key: tuple) -> Callable[[], None] | None:
        """Remove and return the step waiting under `key` (None when none)."""
        entry = self._steps.pop(key, None)
        return entry[0] if entry is not None else None

    def waiting(self, key: tuple) -> bool:
        """True while a step waits under `key`."""
        return key in self._steps

    def _arm(self) -> None:
        if self._steps and not self._timer.isActive():
            now = time.perf_counter()
            wait = max(0.0, min(nb for _, nb in self._steps.values()) - now)
            self._timer.start(int(wait * 1e3 + 0.999))

    def _run_one(self) -> None:
        now = time.perf_counter()
        key = next((k for k, (_, nb) in self._steps.items() if nb <= now), None)
        if key is not None:
            step, _ = self._steps.pop(key)
            step()
        self._arm()


_QUEUE: list[TurnQueue] = []


def turn_queue() -> TurnQueue:
    """The GUI thread's one `TurnQueue` (created on first use)."""
    if not _QUEUE:
        _QUEUE.append(TurnQueue())
    return _QUEUE[0]


class Coalesce(QObject):
    """`offer(value)` many times; `fn(newest value)` runs once, on a later turn of the
    shared `TurnQueue`, at most every `min_interval_ms` (a drag's edits need not follow
    every mouse move: each costs ~10 ms of the GUI thread, and of the model job's GIL).
    With `key`, values coalesce per key (a physics drape does not replace a live preview
    waiting to be shown) and run in the order of their last offer; `first` puts them
    before the other steps waiting (a finished mesh before a drag edit: its pixels are
    what the user waits for)."""

    def __init__(self, fn: Callable[[Any], None], parent: QObject | None = None,
                 min_interval_ms: int = 0, key: Callable[[Any], object] | None = None,
                 first: bool = False):
        super().__init__(parent)
        self._fn = fn
        self._first = first
        self._key = key or (lambda _v: None)
        self._min_s = min_interval_ms / 1e3
        self._values: dict[object, Any] = {}
        self._last = 0.0
        self._queue = turn_queue()
        self.destroyed.connect(lambda *_: self.discard())

    def offer(self, value: Any) -> None:
        """Keep `value` (replacing one of its key not yet handed on), schedule the call."""
        k = self._key(value)
        self._values[k] = value
        self._queue.put((id(self), k), lambda: self._call(k), self._last + self._min_s,
                        self._first)

    def pending(self) -> bool:
        """True while a value waits for its call."""
        return bool(self._values)

    def flush(self) -> None:
        """Hand the waiting values on now, oldest offer first."""
        for k in list(self._values):
            if self._queue.take((id(self), k)) is not None:
                self._call(k)

    def discard(self, *keys: object) -> None:
        """Forget the waiting values (of `keys` only, when given)."""
        for k in [k for k in self._values if not keys or k in keys]:
            self._queue.take((id(self), k))
            del self._values[k]

    def _call(self, k: object) -> None:
        value = self._values.pop(k)
        self._last = time.perf_counter()
        self._fn(value)
