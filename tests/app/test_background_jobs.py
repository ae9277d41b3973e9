"""Background jobs wait for every other pending job (app/jobs.py), and the live preview's
ghost outlines come as one after their mesh is on screen (app/session.py)."""

from __future__ import annotations

import threading
import time

from app.jobs import JobRunner, ManualPost
from app.session import EditorSession
from nsm_core.pattern import load_pattern
from nsm_core.pattern.edit import HandleKey, move_handle

from .conftest import TEE
from .fakes import FakeGarmentModel
from .test_session import pump


def test_a_background_job_runs_after_every_pending_foreground_job():
    post = ManualPost()
    runner = JobRunner(post)
    gate = threading.Event()
    ran: list[str] = []

    def job(name, wait=False):
        def run():
            if wait:
                gate.wait(5)
            ran.append(name)
            return name
        return run

    runner.start()
    try:
        runner.submit("block", job("block", wait=True))
        time.sleep(0.05)  # "block" runs; the rest queue behind it
        runner.submit("ghost", job("ghost"), background=True)
        runner.submit("mesh", job("mesh"))
        runner.submit("swap", job("swap"))
        gate.set()
        pump(post, runner.is_idle)
        assert ran == ["block", "mesh", "swap", "ghost"]  # submitted first, run last
    finally:
        runner.stop()


class GatedModel(FakeGarmentModel):
    """The fake model; its ghost calls note their thread and wait for `gate` when set."""

    def __init__(self, **kw):
        super().__init__(**kw)
        self.ghost_threads: list[str] = []
        self.gate: threading.Event | None = None

    def ghost_outlines(self, pattern, gamma=None):
        self.ghost_threads.append(threading.current_thread().name)
        if self.gate is not None:
            self.gate.wait(5)
        return super().ghost_outlines(pattern, gamma)


def test_the_ghost_follows_its_mesh_and_a_stale_one_is_dropped():
    post = ManualPost()
    model = GatedModel()
    s = EditorSession(load_pattern(TEE), TEE, post, model_factory=lambda: model)
    meshes, ghosts = [], []
    s.mesh_changed.connect(meshes.append)
    s.ghost_changed.connect(lambda g: ghosts.append((len(meshes), g)))
    s.start()
    try:
        pump(post, lambda: s.model_state == "ready" and s.jobs.is_idle())
        # one ghost, computed on the job thread, handed over after its mesh was shown
        assert meshes[-1].kind == "nsm"
        assert ghosts and ghosts[-1][0] == len(meshes)
        assert set(ghosts[-1][1]) <= set(s.doc.pattern.panels)
        assert set(model.ghost_threads) == {"nsm-jobs"}
        # a ghost whose mesh has been overtaken on screen meanwhile is not shown
        model.gate = threading.Event()
        n_meshes, n_ghosts, n_calls = len(meshes), len(ghosts), len(model.ghost_threads)
        name = next(iter(s.doc.slots))
        p = s.doc.pattern
        assert s.doc.edit(move_handle(p, HandleKey(name, 0),
                                      p.panels[name].vertices[0] + [0.5, 0.0]), "move")
        pump(post, lambda: len(meshes) > n_meshes and len(model.ghost_threads) > n_calls)
        s._shown_seq += 1  # a newer mesh reached the screen while the ghost was computed
        model.gate.set()
        pump(post, s.jobs.is_idle)
        assert len(ghosts) == n_ghosts
    finally:
        s.close()
