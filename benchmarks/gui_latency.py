"""How live the editor feels: real mouse drags on the real window, a heartbeat for stalls.

Under Xvfb (re-run through `xvfb-run` when there is no display), with the shipped model
(torch on `NSM_TORCH_THREADS`, default 1) and software GL:

- continuous drags: a hem corner dragged back and forth for `--seconds` (5) with QTest
  mouse moves every 16 ms, on a tee, a dress and a jacket; meshes shown per second;
- rapid short drags: 20 drags of 4 moves each, 60 ms apart; the final mesh must be the
  final pattern's;
- idle: the window left alone for 3 s;
- physics (unless --no-physics): a drape from the live preview in the background, its
  first determinate progress, the stalls while it runs, and how long a cancel takes.

A heartbeat QTimer ticks every 10 ms on the GUI thread; a stall is a gap between ticks
beyond the interval. "Edit → pixels" runs from the mouse event whose position an edit
applied to the end of the render that shows that edit's mesh.

    python benchmarks/gui_latency.py [--json] [--seconds 5] [--no-physics]

JSON keys (contract): drag_updates_per_s (the minimum over garments), drag_stall_max_ms,
idle_stall_max_ms, edit_to_pixels_p50_ms; and per-garment and physics details (per
garment: the model's mesh time in the app, p50, and — where the OS reports per-thread
usage — the job thread's own CPU time and voluntary context switches per mesh: wall −
CPU is time spent waiting, mostly for the GIL; with the model in its own process
(`app/model_process.py`, the default; NSM_MODEL_PROCESS=0 turns it off) the child's
main thread's, and `handover_ms_p50` the pipe and pickling per mesh).
"""

from __future__ import annotations

import argparse
import bisect
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
os.environ.setdefault("PYVISTA_MULTI_SAMPLES", "0")

HEARTBEAT_MS = 10
MOVE_MS = 16


class Heartbeat:
    """A 10 ms GUI-thread timer; `stalls()` the gaps beyond the interval since `reset()`."""

    def __init__(self):
        from PySide6.QtCore import QTimer

        self.timer = QTimer()
        self.timer.setInterval(HEARTBEAT_MS)
        self.timer.timeout.connect(self._tick)
        self.ticks: list[float] = []

    def start(self) -> None:
        """Begin ticking."""
        self.reset()
        self.timer.start()

    def reset(self) -> None:
        """Forget earlier ticks."""
        self.ticks = [time.perf_counter()]

    def _tick(self) -> None:
        self.ticks.append(time.perf_counter())

    def stall_max_ms(self) -> float:
        """The longest gap beyond the interval, ms."""
        gaps = np.diff(self.ticks) * 1e3 - HEARTBEAT_MS
        return float(max(gaps.max(), 0.0)) if len(gaps) else 0.0


def run_loop(app, seconds: float, step=None, every_ms: int = MOVE_MS) -> None:
    """Run the event loop for `seconds`, calling `step(k)` every `every_ms`."""
    from PySide6.QtCore import QEventLoop, QTimer

    loop = QEventLoop()
    k = {"n": 0}
    timer = QTimer()
    timer.setInterval(every_ms)
    if step is not None:
        def tick() -> None:
            k["n"] += 1
            step(k["n"])
        timer.timeout.connect(tick)
        timer.start()
    QTimer.singleShot(int(seconds * 1000), loop.quit)
    loop.exec()
    timer.stop()


def settled(window) -> bool:
    """No model job pending or running, and no finished mesh waiting for the screen."""
    return window.worker.is_idle() and not window.shows.pending()


def wait_for(app, cond, timeout: float = 60.0) -> bool:
    """Process events until `cond()` or the timeout."""
    t0 = time.perf_counter()
    while not cond():
        app.processEvents()
        time.sleep(0.002)
        if time.perf_counter() - t0 > timeout:
            return False
    return True


def hem_corner(window):
    """A hem corner handle of the current pattern (the lowest vertex of the largest piece
    the model knows: a front, back or skirt panel) and its view position."""
    from nsm_core.pattern.edit import HandleKey
    from nsm_core.pattern.geometry import signed_area

    doc = window.doc
    name = max((n for n in doc.pattern.panels if n in doc.slots),
               key=lambda n: abs(signed_area(doc.pattern.panels[n].vertices)))
    v = doc.pattern.panels[name].vertices
    key = HandleKey(name, int(np.argmin(v[:, 1] + 1e-3 * v[:, 0])))
    view = window.pattern_view
    view.centerOn(view.handle_item(key).scenePos())
    return key, view.mapFromScene(view.handle_item(key).scenePos())


def continuous_drag(app, window, beat: Heartbeat, seconds: float) -> dict:
    """Drag a hem corner ±4 cm sideways for `seconds`; meshes shown, stalls, latency."""
    from PySide6.QtCore import QPoint, Qt
    from PySide6.QtTest import QTest

    _key, p0 = hem_corner(window)
    vp = window.pattern_view.viewport()
    px = window.pattern_view.transform().m11()
    shown, model_ms, model_cpu, model_waits, handover = [], [], [], [], []
    window.mesh_ready.connect(lambda kind: shown.append(time.perf_counter()))

    stages: dict[float, tuple] = {}  # edit → (job start, end, delivered, the result)

    def on_mesh(r) -> None:
        if r.started:
            stages[r.submitted] = (r.started, r.finished, time.perf_counter(), r)
        model_ms.append(r.timings.get("total_ms", 0.0))
        if "handover_ms" in r.timings:
            handover.append(r.timings["handover_ms"])
        if r.job_cpu_ms is not None:
            model_cpu.append(r.job_cpu_ms)
            model_waits.append(r.job_waits)

    window.session.mesh_changed.connect(on_mesh)
    window.frames.clear()
    QTest.mousePress(vp, Qt.MouseButton.LeftButton, Qt.KeyboardModifier.NoModifier, p0)
    beat.reset()
    t0 = time.perf_counter()

    moves: list[float] = []

    def move(k: int) -> None:
        dx = 4.0 * px * np.sin(k * MOVE_MS / 1000.0 * np.pi)  # one sweep a second
        moves.append(time.perf_counter())
        QTest.mouseMove(vp, p0 + QPoint(int(dx), 0))

    run_loop(app, seconds, move)
    t1 = time.perf_counter()
    QTest.mouseRelease(vp, Qt.MouseButton.LeftButton, Qt.KeyboardModifier.NoModifier,
                       p0 + QPoint(int(4.0 * px), 0))
    stall = beat.stall_max_ms()
    # From the mouse event whose position the edit applied (the newest one before the
    # edit: the view applies the latest position, at most every DRAG_EDIT_MS) to the end
    # of the render that showed that edit's mesh.
    lat = [(shown_at - moves[i]) * 1e3 for edit_at, shown_at in window.frames
           if (i := bisect.bisect_right(moves, edit_at) - 1) >= 0]
    from_edit = [(shown_at - edit_at) * 1e3 for edit_at, shown_at in window.frames
                 if edit_at >= t0]
    # Where an edit's time to the screen goes, per shown mesh (s): the mouse event to the
    # edit, the edit to the job's start (the running job's rest), the job, the job's end
    # to its delivery on the GUI thread, the delivery to the start of its show (its turn
    # of the GUI thread), the show (point update + render).
    parts = []
    for edit_at, shown_at in window.frames:
        i = bisect.bisect_right(moves, edit_at) - 1
        if i >= 0 and edit_at in stages:
            started, finished, delivered, r = stages[edit_at]
            show = r.timings.get("show_ms", 0.0) / 1e3
            parts.append([edit_at - moves[i], started - edit_at, finished - started,
                          delivered - finished, shown_at - delivered - show, show])
    during = [s for s in shown if t0 <= s <= t1]
    wait_for(app, lambda: settled(window))
    return {"updates": len(during), "updates_per_s": len(during) / (t1 - t0),
            "stall_max_ms": stall, "edit_to_pixels_ms": lat, "from_edit_ms": from_edit,
            "show_ms": window.viewport.last_show_ms, "undo_steps": window.doc.undo_stack.count(),
            "model_ms_p50": float(np.median(model_ms)) if model_ms else None,
            "model_cpu_ms_p50": float(np.median(model_cpu)) if model_cpu else None,
            "model_waits_p50": float(np.median(model_waits)) if model_waits else None,
            "handover_ms_p50": float(np.median(handover)) if handover else None,
            "parts": parts}


def rapid_drags(app, window, beat: Heartbeat, n: int = 20) -> dict:
    """n short drags (press, 4 moves, release) 60 ms apart; is the last mesh the last edit's?"""
    from PySide6.QtCore import QPoint, Qt
    from PySide6.QtTest import QTest

    _key, p0 = hem_corner(window)
    vp = window.pattern_view.viewport()
    px = window.pattern_view.transform().m11()
    shown = []
    window.mesh_ready.connect(lambda kind: shown.append(kind))
    beat.reset()
    pos = p0
    for i in range(n):
        QTest.mousePress(vp, Qt.MouseButton.LeftButton, Qt.KeyboardModifier.NoModifier, pos)
        for k in range(1, 5):
            QTest.mouseMove(vp, pos + QPoint(int(k * 0.1 * px * (1 if i % 2 else -1)), 0))
            run_loop(app, 0.005)
        pos = pos + QPoint(int(0.4 * px * (1 if i % 2 else -1)), 0)
        QTest.mouseRelease(vp, Qt.MouseButton.LeftButton, Qt.KeyboardModifier.NoModifier, pos)
        run_loop(app, 0.06)
    stall = beat.stall_max_ms()
    wait_for(app, lambda: settled(window))
    run_loop(app, 0.1)
    final = window.session.model.mesh(window.doc.encodable).readout.mesh.vertices
    return {"drags": n, "updates": len(shown), "stall_max_ms": stall,
            "final_mesh_is_final_edit": bool(np.allclose(
                window.current_mesh.mesh.vertices, final, atol=1e-4))}


def physics_run(app, window, beat: Heartbeat, cancel_after_s: float = 4.0) -> dict:
    """A drape in the background: first progress, stalls while it runs, cancel latency."""
    progress: list[tuple[float, float]] = []
    window.session.physics_progress.connect(
        lambda f, m: progress.append((time.perf_counter(), f)))
    beat.reset()
    t0 = time.perf_counter()
    window.session.drape()
    run_loop(app, cancel_after_s)
    stall = beat.stall_max_ms()
    tc = time.perf_counter()
    window.session.cancel_drape()
    ended = wait_for(app, lambda: window.session.drape_job is None, 30.0)
    tend = time.perf_counter()
    first = next((t - t0 for t, f in progress if f > 0), None)
    return {"first_progress_s": first, "progress_events": len(progress),
            "last_fraction": progress[-1][1] if progress else 0.0, "stall_max_ms": stall,
            "cancel_ms": (tend - tc) * 1e3 if ended else None}


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark; print a table or JSON."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print the results as JSON")
    ap.add_argument("--seconds", type=float, default=5.0, help="length of each drag")
    ap.add_argument("--no-physics", action="store_true", help="skip the physics run")
    args = ap.parse_args(argv)
    if not os.environ.get("DISPLAY") and shutil.which("xvfb-run"):
        cmd = ["xvfb-run", "-a", "-s", "-screen 0 1920x1200x24", sys.executable,
               *sys.argv]
        return subprocess.call(cmd)

    from PySide6.QtWidgets import QApplication

    app = QApplication.instance() or QApplication(sys.argv[:1])
    from app.files import EXAMPLES_DIR
    from app.main_window import MainWindow
    from nsm_core import templates

    load_before = round(os.getloadavg()[0], 2)
    window = MainWindow(interactive=False)
    model_process = window.session.mesh_process is not None
    window.resize(1600, 960)
    window.show()
    wait_for(app, lambda: window.model_state != "loading" and settled(window), 120)
    if window.model_state != "ready":
        print(f"the model is not available: {window.last_message}", file=sys.stderr)
        return 1
    proc = window.session.mesh_process  # the live preview's model process, when used
    wait_for(app, lambda: proc is None or proc.ready or bool(proc.failed), 120)
    beat = Heartbeat()
    beat.start()
    run_loop(app, 3.0)
    idle_stall = beat.stall_max_ms()
    garments = {"tee": EXAMPLES_DIR / "tee.json", "dress": EXAMPLES_DIR / "dress.json",
                "jacket": None}
    per: dict[str, dict] = {}
    for name, path in garments.items():
        if path is None:
            window.doc.load(templates.default_pattern(name))
        else:
            window.open_file(path)
        wait_for(app, lambda: settled(window) and window.current_kind == "nsm")
        window.pattern_view.fit()
        run_loop(app, 0.3)
        per[name] = continuous_drag(app, window, beat, args.seconds)
    rapid = rapid_drags(app, window, beat)
    physics = None if args.no_physics else physics_run(app, window, beat)
    window.close()
    lat = [x for r in per.values() for x in r["edit_to_pixels_ms"]]
    out = {
        "drag_updates_per_s": round(min(r["updates_per_s"] for r in per.values()), 2),
        "drag_stall_max_ms": round(max(r["stall_max_ms"] for r in per.values()), 1),
        "idle_stall_max_ms": round(idle_stall, 1),
        "edit_to_pixels_p50_ms": round(float(np.median(lat)), 1) if lat else None,
        "edit_to_pixels_p90_ms": round(float(np.percentile(lat, 90)), 1) if lat else None,
        # the part after the edit is applied (sessions 3–4 measured this one)
        "edit_applied_to_pixels_p50_ms": round(float(np.median(
            [x for r in per.values() for x in r["from_edit_ms"]] or [np.nan])), 1),
        # edit → pixels in stages, p50 of each over the shown meshes of all garments (ms)
        "edit_to_pixels_stages_p50_ms": dict(zip(
            ("mouse_to_edit", "edit_to_job", "job", "job_to_gui", "gui_turn", "show"),
            (round(float(x) * 1e3, 1) for x in np.median(
                [p for r in per.values() for p in r["parts"]] or [[np.nan] * 6], axis=0)),
            strict=True)),
        "garments": {k: {"updates_per_s": round(r["updates_per_s"], 2),
                         "updates": r["updates"], "stall_max_ms": round(r["stall_max_ms"], 1),
                         "show_ms": round(r["show_ms"], 1), "undo_steps": r["undo_steps"],
                         "model_ms_p50": r["model_ms_p50"] and round(r["model_ms_p50"], 1),
                         # the job thread's own CPU time and voluntary switches per mesh
                         "model_cpu_ms_p50": r["model_cpu_ms_p50"]
                         and round(r["model_cpu_ms_p50"], 1),
                         "model_waits_p50": r["model_waits_p50"],
                         # model process → GUI process: pipe and pickling, per mesh
                         "handover_ms_p50": r["handover_ms_p50"]
                         and round(r["handover_ms_p50"], 2)}
                     for k, r in per.items()},
        "rapid_drags": rapid,
        "physics": physics,
        "torch_threads": int(os.environ.get("NSM_TORCH_THREADS", "1")),
        "model_process": model_process,
        "load_average_1min": {"before": load_before, "after": round(os.getloadavg()[0], 2)},
        "cpus": os.cpu_count(),
    }
    if args.json:
        print(json.dumps(out, indent=1))
    else:
        for k, v in out.items():
            print(f"{k:>24}: {v}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
