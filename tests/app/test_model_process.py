"""The live preview's model in a child process (app/model_process.py): the same meshes as
in-process, the model's errors with their text, and a crash that says so and recovers."""

from __future__ import annotations

import os
import signal
import time

import numpy as np
import pytest

from app.jobs import ManualPost
from app.model_process import ModelProcess, ModelProcessError, model_process_enabled
from app.session import EditorSession, compute_mesh
from nsm_core.errors import NSMError
from nsm_core.pattern import load_pattern

from .conftest import TEE
from .fakes import FakeGarmentModel


def broken_factory() -> FakeGarmentModel:
    """A model that cannot load (module level: the child imports it by name)."""
    raise NSMError("no weights here")


def wait_until(cond, timeout: float = 60.0) -> None:
    """Poll `cond()` until it holds."""
    t0 = time.perf_counter()
    while not cond():
        if time.perf_counter() - t0 > timeout:
            raise TimeoutError("condition not reached")
        time.sleep(0.02)


@pytest.fixture
def proc():
    """A started model process on the fake model, ready; closed after the test."""
    p = ModelProcess(FakeGarmentModel.from_assets)
    p.start()
    wait_until(lambda: p.ready)
    yield p
    p.close()


def test_the_child_meshes_what_the_job_thread_would(proc):
    pattern = load_pattern(TEE)
    res = proc.mesh(pattern, pattern)
    here = compute_mesh(FakeGarmentModel(), pattern, pattern)
    assert res.kind == "nsm"
    np.testing.assert_allclose(res.readout.mesh.vertices, here.readout.mesh.vertices)
    np.testing.assert_array_equal(res.readout.mesh.faces, here.readout.mesh.faces)
    assert res.readout.panel_names == here.readout.panel_names
    assert res.timings["handover_ms"] >= 0.0


def test_a_model_error_in_the_child_reaches_the_editor_with_its_text(proc):
    pattern = load_pattern(TEE)
    bad = pattern.copy()
    bad.panels[next(iter(bad.panels))].vertices[:] = np.nan
    with pytest.raises(Exception) as info:
        FakeGarmentModel().mesh(bad)
    with pytest.raises(type(info.value)) as err:
        proc.mesh(bad, bad)
    assert str(err.value) == str(info.value)
    assert proc.mesh(pattern, pattern) is not None  # the child carries on


def test_a_crashed_child_says_so_and_is_restarted(proc):
    pattern = load_pattern(TEE)
    os.kill(proc.pid(), signal.SIGKILL)
    with pytest.raises(ModelProcessError, match=r"stopped unexpectedly.*restarting"):
        proc.mesh(pattern, pattern)
    assert proc.mesh(pattern, pattern) is None or proc.ready  # loading again: not waited for
    wait_until(lambda: proc.ready)
    assert proc.mesh(pattern, pattern).kind == "nsm"
    assert proc.restarts == 1


def test_a_model_that_cannot_load_leaves_the_preview_in_process():
    p = ModelProcess(broken_factory)
    p.start()
    try:
        wait_until(lambda: bool(p.failed) or p.ready)
        assert "no weights here" in p.failed and not p.ready
        pattern = load_pattern(TEE)
        assert p.mesh(pattern, pattern) is None
    finally:
        p.close()


def test_the_session_keeps_the_final_edit_when_the_child_crashes():
    post = ManualPost()
    s = EditorSession(load_pattern(TEE), TEE, post, model_factory=FakeGarmentModel,
                      process_factory=FakeGarmentModel.from_assets)
    said, shown = [], []
    s.message.connect(lambda text, ms: said.append(text))
    s.mesh_changed.connect(shown.append)
    s.start()
    try:
        def pump(until) -> None:
            t0 = time.perf_counter()
            while not until():
                post.drain()
                assert time.perf_counter() - t0 < 60, "condition not reached"
                time.sleep(0.005)
            post.drain()

        pump(lambda: s.model_state == "ready" and s.mesh_process.ready and s.jobs.is_idle())
        s.request_mesh()
        pump(s.jobs.is_idle)
        assert "handover_ms" in shown[-1].timings  # meshed in the child
        os.kill(s.mesh_process.pid(), signal.SIGKILL)
        time.sleep(0.1)
        seq = s.request_mesh()
        pump(s.jobs.is_idle)
        assert shown[-1].seq == seq and shown[-1].kind == "nsm"  # meshed here instead
        assert any("stopped unexpectedly" in t for t in said)
    finally:
        s.close()
    assert s.mesh_process.pid() is None


def test_the_switch_reads_the_environment(monkeypatch):
    monkeypatch.setenv("NSM_MODEL_PROCESS", "0")
    assert not model_process_enabled()
    monkeypatch.setenv("NSM_MODEL_PROCESS", "1")
    assert model_process_enabled()
    s = EditorSession(load_pattern(TEE), TEE, ManualPost(), model_factory=FakeGarmentModel)
    assert s.mesh_process is None  # a test's own model stays in-process
