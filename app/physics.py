"""Physics drapes that never block the editor, Qt-free.

The real simulator runs in a long-lived child process (`DrapeServer`): the GUI process
keeps only a waiting thread, so no solver step or set-up stage holds its GIL, and the
body and its signed distance are built once per session. Progress is determinate from
the first second: the set-up stages (body, collision field, panel mesh) count as the first
15 %, the solver's set-up (seconds without a report) creeps through the next 20 %, the
simulated time takes 60 %, the quality check the rest. Cancel
asks the child to stop at its next frame and, if it has not answered within
`CANCEL_GRACE_S`, ends the child (the next drape starts a fresh one).

The same child runs the physics path (`nsm_core.physics_path.physics_mesh`) for patterns
the live model cannot show. Tests pass `drape_fn` (drape_pattern's signature) or
`physics_fn` (physics_mesh's), which then run on a thread here.
"""

from __future__ import annotations

import multiprocessing as mp
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from nsm_core.drape import DrapeCancelled, build_box_mesh
from nsm_core.drape.transfer import init_from_readout, readout_from_box
from nsm_core.errors import NSMError
from nsm_core.pattern.model import SewingPattern
from nsm_core.readout import ReadoutMesh

REFINE_SECONDS = 1.0  # simulated seconds for "Drape with physics" from the NSM mesh
SCRATCH_SECONDS = 2.0  # simulated seconds for "Simulate from scratch"
CANCEL_GRACE_S = 0.6  # after this, a cancel that the solver has not honoured ends the child
SETUP_SHARE, SOLVER_SHARE, SIM_SHARE = 0.15, 0.20, 0.60  # progress: set-up, solver set-up,
# then the simulated time (the quality check is the last 5 %)
SOLVER_TAU_S = 3.0  # the solver set-up's progress creeps towards its share with this pace


@dataclass
class DrapeOutcome:
    """A finished drape: the mesh and what the status bar says about it."""

    mesh: ReadoutMesh
    info: dict[str, Any] = field(default_factory=dict)


class _Reporter:
    """Progress from the child: monotonic, and creeping while the solver sets up (it
    reports nothing for seconds), so the bar moves from the first second on."""

    def __init__(self, conn):
        self.conn = conn
        self.sent = 0.0
        self.lock = threading.Lock()
        self.creep_from: float | None = None

    def send(self, fraction: float, message: str) -> None:
        with self.lock:
            self.creep_from = None
            if fraction >= self.sent:
                self.sent = fraction
                self.conn.send(("progress", fraction, message))

    def creep(self) -> None:
        """From now until the next report, advance through the solver set-up share."""
        with self.lock:
            self.creep_from = time.monotonic()

    def tick(self) -> None:
        with self.lock:
            if self.creep_from is None:
                return
            t = time.monotonic() - self.creep_from
            f = SETUP_SHARE + SOLVER_SHARE * (1.0 - float(np.exp(-t / SOLVER_TAU_S)))
            if f > self.sent + 1e-3:
                self.sent = f
                self.conn.send(("progress", f, "setting up the solver"))


def _child_main(conn, cancel_flag) -> None:
    """The drape server: body and collision field once, then one request at a time."""
    from nsm_core.body import load_body
    from nsm_core.drape import drape_pattern
    from nsm_core.drape.sdf import MeshSignedDistance

    rep = _Reporter(conn)

    def ticker() -> None:
        while True:
            time.sleep(0.25)
            rep.tick()

    threading.Thread(target=ticker, daemon=True).start()
    body = sdf = None
    while True:
        try:
            req = conn.recv()
        except EOFError:
            return
        if req is None:
            return
        kind, pattern, init, seconds = req
        rep.sent = 0.0

        def progress(f: float, m: str) -> None:
            rep.send(SETUP_SHARE + SOLVER_SHARE + SIM_SHARE * float(f), str(m))

        try:
            if kind == "physics":  # the physics path: a pattern the model cannot show
                from nsm_core.physics_path import physics_mesh

                rep.send(0.02, "placing the pieces on the body")
                rep.creep()
                res = physics_mesh(pattern, progress=progress, cancel=cancel_flag.is_set)
                rep.send(1.0, "done")
                conn.send(("physics", res.readout, {
                    "cached": res.cached, "accepted": res.accepted,
                    "quality_reason": res.quality_reason,
                    "total_ms": float(res.timings.get("total_ms", 0.0))}))
                continue
            if body is None:
                rep.send(0.02, "loading the body")
                body = load_body(kind="collision")
                rep.send(0.08, "building the collision field")
                sdf = MeshSignedDistance.from_trimesh(body)
            rep.send(0.12, "meshing the panels")
            start = None
            if init is not None:  # the live preview's mesh, mapped onto the cloth mesh
                start = init_from_readout(build_box_mesh(pattern), init)
            rep.send(SETUP_SHARE, "setting up the solver")
            rep.creep()
            res = drape_pattern(pattern, body=body, init_mesh=start, sim_seconds=seconds,
                                signed_distance=sdf, progress=progress,
                                cancel=cancel_flag.is_set)
            q = res.quality
            mesh = readout_from_box(res.box, res.positions)
            rep.send(1.0, "quality checked")
            conn.send(("done", mesh, float(res.wall_seconds), float(res.sim_seconds),
                       None if q is None else bool(q)))
        except DrapeCancelled:
            conn.send(("cancelled",))
        except Exception as exc:  # noqa: BLE001 - reported to the editor, never fatal
            conn.send(("failed", f"{type(exc).__name__}: {exc}"))


class DrapeServer:
    """The child process and its pipe; `run()` is called from one waiting thread."""

    def __init__(self) -> None:
        self._proc = None
        self._conn = None
        self._cancel = None
        self._lock = threading.Lock()

    def _ensure(self) -> None:
        if self._proc is not None and self._proc.is_alive():
            return
        ctx = mp.get_context("spawn")  # never fork a process that holds Qt and torch
        self._conn, child = ctx.Pipe()
        self._cancel = ctx.Event()
        self._proc = ctx.Process(target=_child_main, args=(child, self._cancel), daemon=True,
                                 name="nsm-drape")
        self._proc.start()
        child.close()

    def run(self, kind: str, pattern: SewingPattern, init: ReadoutMesh | None, seconds: float,
            progress: Callable[[float, str], None], cancelled: Callable[[], bool]) -> tuple:
        """Drape in the child (`kind` 'drape' from `init`, the live preview's ReadoutMesh or
        None, or 'physics' for the physics path); returns its ('done', ReadoutMesh, wall,
        sim, quality) or ('physics', ReadoutMesh, info) reply.
        Raises DrapeCancelled (within ~1 s of `cancelled()`) or NSMError."""
        with self._lock:
            self._ensure()
            self._cancel.clear()
            self._conn.send((kind, pattern, init, seconds))
            asked = None
            while True:
                if cancelled() and asked is None:
                    asked = time.monotonic()
                    self._cancel.set()
                if asked is not None and time.monotonic() - asked > CANCEL_GRACE_S:
                    self.close()  # the solver is in a set-up stage: end it, start afresh later
                    raise DrapeCancelled("drape cancelled")
                if not self._conn.poll(0.05):
                    if not self._proc.is_alive():
                        self.close()
                        raise NSMError("the physics process ended unexpectedly")
                    continue
                msg = self._conn.recv()
                if msg[0] == "progress":
                    progress(msg[1], msg[2])
                elif msg[0] == "cancelled":
                    raise DrapeCancelled("drape cancelled")
                elif msg[0] == "failed":
                    raise NSMError(msg[1])
                else:
                    return msg

    def close(self) -> None:
        """End the child process."""
        proc, self._proc = self._proc, None
        if proc is not None:
            proc.terminate()
            proc.join(2.0)
        if self._conn is not None:
            self._conn.close()
            self._conn = None


class DrapeJob:
    """One physics run: from scratch, or refining from an NSM mesh.

    Callbacks (run through `post`, on the owner's thread): progress(fraction, message),
    done(DrapeOutcome), failed(message), cancelled(), finished() after any of them.
    """

    def __init__(self, pattern: SewingPattern, post: Callable[[Callable[[], None]], None],
                 start: ReadoutMesh | None = None, sim_seconds: float | None = None,
                 drape_fn: Any = None, server: DrapeServer | None = None,
                 physics_path: bool = False, physics_fn: Any = None,
                 on_progress=None, on_done=None, on_failed=None, on_cancelled=None,
                 on_finished=None):
        self._pattern = pattern.copy()
        self._start = start
        self._seconds = sim_seconds if sim_seconds is not None else (
            REFINE_SECONDS if start is not None else SCRATCH_SECONDS)
        self._drape = drape_fn
        self._server = server
        self.physics_path = physics_path
        self._physics_fn = physics_fn  # tests: physics_mesh's signature, run on a thread
        self._post = post
        self._cb = {"progress": on_progress, "done": on_done, "failed": on_failed,
                    "cancelled": on_cancelled, "finished": on_finished}
        self._cancel = threading.Event()
        self._thread = threading.Thread(target=self._run, name="nsm-drape-wait", daemon=True)

    @property
    def from_scratch(self) -> bool:
        """True when the run starts from the box mesh at rest."""
        return self._start is None

    def start(self) -> None:
        """Begin (returns at once)."""
        self._thread.start()

    def cancel(self) -> None:
        """Ask the simulation to stop (within about a second)."""
        self._cancel.set()

    def wait(self, timeout_s: float = 60.0) -> None:
        """Block until the run has ended (closing the window)."""
        self._thread.join(timeout_s)

    def is_running(self) -> bool:
        """True until the run has ended."""
        return self._thread.is_alive()

    def _physics_path(self) -> DrapeOutcome:
        """The whole pattern through `nsm_core.physics_path` (cached by digest)."""
        t0 = time.perf_counter()
        progress = lambda f, m: self._emit("progress", float(f), str(m))  # noqa: E731
        if self._physics_fn is not None:
            res = self._physics_fn(self._pattern, progress=progress, cancel=self._cancel.is_set)
            mesh, info = res.readout, {"cached": getattr(res, "cached", False),
                                       "accepted": getattr(res, "accepted", True)}
        else:
            _, mesh, info = self._server.run("physics", self._pattern, None, 0.0, progress,
                                             self._cancel.is_set)
        info = {**info, "physics_path": True, "total_s": time.perf_counter() - t0}
        return DrapeOutcome(mesh, info)

    def _emit(self, name: str, *args: Any) -> None:
        cb = self._cb[name]
        if cb is not None:
            self._post(lambda: cb(*args))

    def _run(self) -> None:
        t0 = time.perf_counter()
        try:
            self._emit("progress", 0.01, "preparing")
            if self.physics_path:
                self._emit("done", self._physics_path())
                return
            if self._drape is not None:
                box = build_box_mesh(self._pattern)
                init = None if self._start is None else init_from_readout(box, self._start)
                res = self._drape(self._pattern, init_mesh=init, sim_seconds=self._seconds,
                                  progress=lambda f, m: self._emit("progress", float(f), str(m)),
                                  cancel=self._cancel.is_set)
                mesh = readout_from_box(res.box, res.positions)
                wall, sim = res.wall_seconds, res.sim_seconds
                quality = getattr(res, "quality", None)
            else:  # the child meshes, maps the start and reads out: no GIL work here
                _, mesh, wall, sim, quality = self._server.run(
                    "drape", self._pattern, self._start, self._seconds,
                    lambda f, m: self._emit("progress", f, m), self._cancel.is_set)
            info = {"wall_s": float(wall), "total_s": time.perf_counter() - t0,
                    "sim_s": float(sim), "quality": quality, "from_scratch": self.from_scratch}
            self._emit("done", DrapeOutcome(mesh, info))
        except DrapeCancelled:
            self._emit("cancelled")
        except (NSMError, ValueError, RuntimeError) as exc:
            self._emit("failed", f"physics drape failed: {exc}")
        except Exception as exc:  # noqa: BLE001 - a solver crash must not take the app down
            self._emit("failed", f"physics drape failed ({type(exc).__name__}): {exc}")
        finally:
            self._emit("finished")
