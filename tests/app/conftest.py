"""GUI fixtures: a main window on the fake model, closed after each test with a leak check."""

from __future__ import annotations

import contextlib
from pathlib import Path

import pytest

from app.files import DATA_DIR_ENV, EXAMPLES_DIR
from nsm_core.pattern import load_pattern

from .fakes import FakeDrape, FakeGarmentModel, FakePhysics

TEE = EXAMPLES_DIR / "tee.json"
TEE_B = EXAMPLES_DIR / "tee_variant.json"
DRESS = EXAMPLES_DIR / "dress.json"
MESH_TIMEOUT_MS = 30_000


@pytest.fixture(autouse=True)
def data_dir(tmp_path, monkeypatch) -> Path:
    """Settings, recent files and recovery files go to a temporary folder."""
    d = tmp_path / "nsm_data"
    monkeypatch.setenv(DATA_DIR_ENV, str(d))
    return d


def _live_top_levels(qapp) -> set[int]:
    return {id(w) for w in qapp.topLevelWidgets()}


@pytest.fixture
def make_window(qtbot, qapp):
    """Factory: make_window(path=TEE, model_factory=FakeGarmentModel, ...) → a shown
    MainWindow whose first mesh is on screen. Every window is closed at teardown, and no
    top-level widget may survive it."""
    from app.main_window import MainWindow, process_deferred_deletes

    before = _live_top_levels(qapp)
    windows = []

    def make(path: Path | None = TEE, model_factory=FakeGarmentModel, drape_fn=None,
             wait: bool = True, **kw) -> MainWindow:
        pattern = load_pattern(path) if path is not None else None
        kw.setdefault("physics_fn", FakePhysics())
        w = MainWindow(pattern, path, model_factory=model_factory,
                       drape_fn=drape_fn or FakeDrape(), **kw)
        windows.append(w)
        with qtbot.waitSignal(w.mesh_ready, timeout=MESH_TIMEOUT_MS, raising=wait):
            w.show()
        # The first mesh is the flat placement shown while the model loads; wait for the
        # model's verdict and its mesh, so each test starts from a settled window.
        if wait:
            qtbot.waitUntil(lambda: w.model_state != "loading", timeout=MESH_TIMEOUT_MS)
            settle(qtbot, w)
            qtbot.waitUntil(lambda: w.worker.is_idle() and (
                w.model_state != "ready" or w.current_kind in ("nsm", "quality")),
                timeout=MESH_TIMEOUT_MS)
        return w

    yield make
    for w in windows:
        with contextlib.suppress(RuntimeError):  # already deleted
            w.close()
    process_deferred_deletes()
    process_deferred_deletes()
    leaked = [w for w in qapp.topLevelWidgets() if id(w) not in before]
    leaked = [w for w in leaked if w.isVisible() or w.parent() is None]
    assert not leaked, f"widgets left after closing: {[type(w).__name__ for w in leaked]}"


def wait_mesh(qtbot, window, trigger=None, kind: str | None = None):
    """Run `trigger()` and wait for the next mesh shown (of `kind`, if given)."""
    def check(k: str) -> bool:
        return kind is None or k == kind

    with qtbot.waitSignal(window.mesh_ready, timeout=MESH_TIMEOUT_MS,
                          check_params_cb=check):
        if trigger is not None:
            trigger()
    settle(qtbot, window)
    return window.current_mesh


def settle(qtbot, window) -> None:
    """Wait until the worker has nothing left and its last results are delivered."""
    qtbot.waitUntil(window.worker.is_idle, timeout=MESH_TIMEOUT_MS)
    qtbot.wait(30)
