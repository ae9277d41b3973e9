"""The editor's logic on `EditorSession`, without a display: jobs, live meshes during a
drag, undo merging, swaps and blends (app/session.py, app/jobs.py, app/commands.py)."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from app.jobs import JobRunner, ManualPost
from app.session import EditorSession, GarmentModelAPI, describe
from nsm_core.pattern import load_pattern
from nsm_core.pattern.edit import HandleKey, move_handle
from nsm_core.swap import SEAM_TOLERANCE, seam_lengths

from .conftest import TEE, TEE_B
from .fakes import FakeGarmentModel


def pump(post: ManualPost, until, timeout: float = 10.0) -> None:
    """Deliver job callbacks until `until()` holds."""
    t0 = time.perf_counter()
    while not until():
        post.drain()
        if time.perf_counter() - t0 > timeout:
            raise TimeoutError("condition not reached")
        time.sleep(0.002)
    post.drain()


@pytest.fixture
def session():
    """A started session on the fake model; stopped after the test."""
    made = []

    def make(model=None, path=TEE) -> tuple[EditorSession, ManualPost]:
        post = ManualPost()
        s = EditorSession(load_pattern(path), path, post,
                          model_factory=lambda: model or FakeGarmentModel())
        made.append(s)
        s.start()
        pump(post, lambda: s.model_state == "ready" and s.jobs.is_idle())
        return s, post

    yield make
    for s in made:
        s.close()


def test_the_fake_model_satisfies_the_model_protocol():
    assert isinstance(FakeGarmentModel(), GarmentModelAPI)


def test_runner_coalesces_to_the_latest_request_with_per_job_callbacks():
    post = ManualPost()
    runner = JobRunner(post)
    gate = threading.Event()
    ran, got = [], []

    def job(i):
        def run():
            if i == 0:
                gate.wait(5)
            ran.append(i)
            return i
        return run

    runner.start()
    try:
        runner.submit("mesh", job(0), got.append)
        time.sleep(0.05)  # job 0 is running and blocks
        seqs = [runner.submit("mesh", job(i), got.append) for i in range(1, 10)]
        gate.set()
        pump(post, lambda: 9 in got)
        assert ran == [0, 9]  # 1..8 were superseded before they started
        assert got == [0, 9]
        assert runner.is_current("mesh", seqs[-1]) and not runner.is_current("mesh", seqs[0])
    finally:
        runner.stop()


def test_runner_reports_failures_to_their_own_callback_and_keeps_going():
    post = ManualPost()
    runner = JobRunner(post)
    got = []
    runner.start()
    try:
        runner.submit("a", lambda: 1 / 0, lambda r: got.append(("ok", r)),
                      lambda e: got.append(("fail", type(e).__name__)))
        runner.submit("b", lambda: 42, lambda r: got.append(("ok", r)))
        pump(post, lambda: len(got) == 2)
        assert got == [("fail", "ZeroDivisionError"), ("ok", 42)]
    finally:
        runner.stop()


def test_a_drag_shows_intermediate_meshes_while_newer_edits_wait(session):
    s, post = session(FakeGarmentModel(delay_s=0.03))
    shown = []
    s.mesh_changed.connect(lambda r: shown.append(r.seq))
    key = HandleKey("front", 5)
    start = s.doc.pattern
    p0 = start.panels["front"].vertices[5].copy()
    for k in range(1, 41):  # a drag faster than the model: an edit every 5 ms
        s.doc.edit(move_handle(start, key, p0 + [0.1 * k, 0.0]), "Move", merge_key="d")
        post.drain()
        time.sleep(0.005)
    pump(post, s.jobs.is_idle)
    assert len(shown) >= 3  # meshes arrived during the drag, not only at its end
    assert shown == sorted(shown)  # never an older mesh after a newer one
    assert s.doc.undo_stack.count() == 1  # one drag, one undo step
    # The last mesh shown is the final position's.
    expect = s.host.model.mesh(s.doc.encodable).readout
    assert np.array_equal(s.last.readout.mesh.vertices, expect.mesh.vertices)


def test_an_older_result_never_replaces_a_newer_one(session):
    s, post = session()
    s.request_mesh()
    pump(post, s.jobs.is_idle)
    newest = s.last
    old = type(newest)("nsm", newest.readout, seq=newest.seq - 1)
    s._deliver_mesh(old)
    assert s.last is newest


def test_merged_drag_moves_the_revision_so_autosave_sees_every_step():
    from app.document import Document

    p = load_pattern(TEE)
    doc = Document(p)
    key = HandleKey("front", 5)
    v0 = p.panels["front"].vertices[5]
    revs = []
    for k in range(1, 4):
        doc.edit(move_handle(p, key, v0 + [k, 0.0]), "Move", merge_key="d")
        revs.append(doc.undo_stack.revision)
    assert doc.undo_stack.count() == 1 and revs == sorted(set(revs))
    doc.undo_stack.undo()
    assert doc.pattern is p and not doc.is_modified()
    doc.undo_stack.redo()
    assert doc.pattern.panels["front"].vertices[5][0] == pytest.approx(v0[0] + 3)


def test_timings_read_as_words_with_the_breakdown_in_the_tooltip(session):
    s, _ = session()
    text, tip = describe(s.last)
    assert text.startswith("Live preview") and text.endswith("ms")
    assert "network" in tip and "encode" not in text


def test_swaps_refuse_what_the_options_grey_out(session):
    s, post = session(path=TEE)
    opts = s.swap_options()
    assert opts["waistband"]["skirt_waistband"]  # a reason, not offered
    assert not s.swap_group("waistband", "skirt_waistband")
    assert "Cannot swap" in s.last_message
    assert s.swap_group("sleeves", "")
    pump(post, lambda: not s.swapping and s.jobs.is_idle())
    assert not {"lfsleeve", "rfsleeve"} & set(s.doc.pattern.panels)
    assert max((x.relative for x in seam_lengths(s.doc.pattern)), default=0) <= SEAM_TOLERANCE


def test_blend_runs_from_the_current_garment_at_zero(session):
    s, post = session()
    b = load_pattern(TEE_B)
    assert s.set_interpolation_b(b, "tee_variant")
    pump(post, lambda: s.gammas is not None)
    s.set_alpha(1.0)
    pump(post, lambda: s.jobs.is_idle() and s.last.kind == "interp")
    assert np.allclose(s.interp_preview.panels["front"].vertices, b.panels["front"].vertices,
                       atol=1e-4)
    assert s.apply_interpolation()
    assert np.allclose(s.doc.pattern.panels["front"].vertices, b.panels["front"].vertices,
                       atol=1e-4)


def test_the_session_imports_no_qt():
    import subprocess
    import sys

    code = ("import sys, app.session; bad = [m for m in sys.modules if m.split('.')[0] in "
            "('PySide6', 'shiboken6', 'pyvista', 'pyvistaqt')]; print(bad); sys.exit(bool(bad))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr[-500:]


def test_an_out_of_range_design_says_so_with_its_reason(session):
    s, _ = session()
    r = s.last
    r.in_range, r.range_reason = False, "sleeve length 2.1 σ beyond the training designs"
    text, tip = describe(r)
    assert "outside what the model has seen" in text
    assert "2.1 σ" in tip and "physics" in tip
