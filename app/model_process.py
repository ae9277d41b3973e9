"""The live preview's model in a child process of its own, Qt-free.

During a drag the GUI thread holds the GIL ~43 % of the time (mesh shows, drag edits,
ghosts, measurements), and the model's mesh job on a thread of the GUI process waited
for it at every Python step: ~80 ms a dress mesh during a drag against ~30 ms alone,
about half of it waiting with a core free (docs/performance.md, session 6). Here the
mesh runs in a spawned child with its own interpreter and GIL; the job thread only sends
the (small) pattern down a pipe and waits on it with the GIL released. The reply is the
whole `MeshJobResult` pickled (protocol 5): a dress's is ~0.86 MB, 0.8 ms to pickle and
0.3 ms to unpickle, so no shared-memory buffer is needed.

The child loads its own copy of the model (the editor's in-process model stays, for
swaps, blends and imports). Until the child has loaded, after it fails to load, or while
it restarts after a crash, `mesh` answers None and the caller meshes in-process, so the
preview never waits for the child; a crash mid-mesh raises `ModelProcessError` with a
message for the status bar and the child is restarted in the background (at most
`MAX_RESTARTS` times a session).
"""

from __future__ import annotations

import contextlib
import gc
import multiprocessing as mp
import os
import pickle
import threading
import time
from collections.abc import Callable
from typing import Any

from nsm_core.errors import NSMError
from nsm_core.pattern.model import SewingPattern

MODEL_PROCESS_ENV = "NSM_MODEL_PROCESS"  # "0": the live preview's model stays in-process
MAX_RESTARTS = 3
POLL_S = 0.05  # how often a waiting job thread checks that the child is still alive


class ModelProcessError(NSMError):
    """The model process ended or broke mid-mesh (the message is for the status bar)."""


def model_process_enabled() -> bool:
    """False when $NSM_MODEL_PROCESS is 0 / false / no / off."""
    return os.environ.get(MODEL_PROCESS_ENV, "1").strip().lower() not in (
        "0", "false", "no", "off")


def _child_main(conn: Any, factory: Callable[[], Any]) -> None:
    """Load the model once, then mesh one request at a time until told to stop."""
    from .session import compute_mesh  # the same job code as the in-process path

    try:
        model = factory()
        gc.collect()  # the start-up heap out of later collections (see EditorSession.start)
        gc.freeze()
    except Exception as exc:  # noqa: BLE001 - reported to the editor, which meshes in-process
        conn.send(("failed", f"{type(exc).__name__}: {exc}"))
        return
    conn.send(("ready",))
    while True:
        try:
            req = conn.recv()
        except (EOFError, OSError):
            return  # the editor has gone
        if req[0] == "stop":
            return
        _, pattern, encodable = req
        try:
            t0 = time.perf_counter()
            result = compute_mesh(model, pattern, encodable)
            reply: tuple = ("done", result, (time.perf_counter() - t0) * 1e3)
        except Exception as exc:  # noqa: BLE001 - the editor keeps its last mesh
            reply = ("error", _portable(exc))
        try:
            conn.send(reply)
        except Exception as exc:  # noqa: BLE001 - a result that does not pickle
            conn.send(("error", NSMError(f"{type(exc).__name__}: {exc}")))


def _portable(exc: Exception) -> Exception:
    """`exc` if it survives a pickle round trip (typed errors keep their type for the
    editor's message), else an NSMError with its text."""
    try:
        back = pickle.loads(pickle.dumps(exc))
    except Exception:  # noqa: BLE001 - e.g. an __init__ with other arguments than .args
        return NSMError(f"{type(exc).__name__}: {exc}")
    return back if str(back) == str(exc) else NSMError(str(exc))


class ModelProcess:
    """The child and its pipe; `mesh()` is called from the one job thread."""

    def __init__(self, factory: Callable[[], Any]):
        self._factory = factory  # a module-level callable: spawn pickles it by name
        self._proc: Any = None
        self._conn: Any = None
        self._ready = False
        self.failed = ""  # why the child could not load its model ('' while it can)
        self.restarts = 0
        self._lock = threading.Lock()

    @property
    def ready(self) -> bool:
        """True once the child has its model (checks a waiting 'ready' without blocking)."""
        with self._lock:
            self._poll_ready()
            return self._ready

    def start(self) -> None:
        """Spawn the child (returns at once; it loads the model in the background)."""
        with self._lock:
            self._spawn()

    def _spawn(self) -> None:
        ctx = mp.get_context("spawn")  # never fork a process that holds Qt and torch
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(target=_child_main, args=(child, self._factory),
                                 daemon=True, name="nsm-model")
        self._proc.start()
        child.close()
        self._ready = False

    def _poll_ready(self) -> None:
        if self._ready or self._conn is None or self.failed:
            return
        try:
            if not self._conn.poll(0):
                if not self._proc.is_alive():
                    self._gone("the model process ended while loading")
                return
            msg = self._conn.recv()
        except (EOFError, OSError):
            self._gone("the model process ended while loading")
            return
        if msg[0] == "ready":
            self._ready = True
        else:
            self.failed = msg[1]
            self._end()

    def mesh(self, pattern: SewingPattern, encodable: SewingPattern | None) -> Any:
        """The child's `compute_mesh(model, pattern, encodable)` (a MeshJobResult), or None
        when the child is not ready (mesh in-process then). Raises the model's own error,
        or ModelProcessError when the child ends mid-mesh (it restarts in the background)."""
        with self._lock:
            self._poll_ready()
            if not self._ready:
                return None
            t0 = time.perf_counter()
            msg = self._ask(("mesh", pattern, encodable))
            if msg is None:
                code = self._proc.exitcode if self._proc is not None else None
                self._gone()
                raise ModelProcessError(
                    "The live preview's model process stopped unexpectedly"
                    + (f" (exit code {code})" if code is not None else "")
                    + ("; restarting it, meanwhile the preview is computed in the editor"
                       if self._proc is not None else
                       "; the preview is computed in the editor from now on"))
            if msg[0] == "error":
                raise msg[1]
            result, child_ms = msg[1], msg[2]
            # the pipe both ways and the pickling: the round trip less the child's job
            result.timings["handover_ms"] = max((time.perf_counter() - t0) * 1e3 - child_ms,
                                                0.0)
            return result

    def _ask(self, request: tuple) -> tuple | None:
        """Send `request`, wait (GIL released) for the reply; None when the child died."""
        try:
            self._conn.send(request)
            while not self._conn.poll(POLL_S):
                if not self._proc.is_alive():
                    return None
            return self._conn.recv()
        except (EOFError, OSError):
            return None

    def _gone(self, why: str = "") -> None:
        """The child died: restart it in the background unless it died too often."""
        self._end()
        if self.restarts < MAX_RESTARTS:
            self.restarts += 1
            self._spawn()
        elif why:
            self.failed = why

    def _end(self) -> None:
        proc, self._proc, self._ready = self._proc, None, False
        if proc is not None and proc.is_alive():
            proc.kill()
        if proc is not None:
            proc.join(2.0)
        if self._conn is not None:
            self._conn.close()
            self._conn = None

    def pid(self) -> int | None:
        """The child's process id (None when none runs)."""
        return self._proc.pid if self._proc is not None else None

    def close(self) -> None:
        """Ask the child to stop, end it if it does not within a second."""
        with self._lock:
            if self._conn is not None:
                with contextlib.suppress(OSError):
                    self._conn.send(("stop",))
            proc = self._proc
            if proc is not None:
                proc.join(1.0)
            self._end()
