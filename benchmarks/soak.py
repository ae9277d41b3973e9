"""Soak: thousands of random edits through GarmentModel (and some through the GUI).

Every mesh must be finite and no edit may raise anything but a refused-edit error; RSS
growth from edit 100 to the end must stay ≤ 50 MB. Prints the figures.

    python benchmarks/soak.py [--model DIR] [--edits 5000] [--gui 500] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))


def rss_mb() -> float:
    """Current resident set size, MB (from /proc, so growth is visible, not just the peak)."""
    with Path("/proc/self/statm").open() as f:
        return int(f.read().split()[1]) * resource.getpagesize() / 2**20


def random_edit(pattern, rng):
    """One random drag: a vertex or control point moved by up to 5 cm, sometimes wildly."""
    from nsm_core.pattern.edit import HandleKey, handle_position, move_handle

    names = list(pattern.panels)
    name = names[rng.integers(len(names))]
    panel = pattern.panels[name]
    curved = [i for i, e in enumerate(panel.edges) if e.kind in ("quadratic", "cubic")]
    if curved and rng.random() < 0.3:
        e = curved[rng.integers(len(curved))]
        key = HandleKey(name, int(rng.integers(len(panel.edges[e].control))), e)
    else:
        key = HandleKey(name, int(rng.integers(len(panel.vertices))))
    scale = 40.0 if rng.random() < 0.05 else 5.0  # now and then a drag across the sheet
    return move_handle(pattern, key, handle_position(pattern, key) + rng.normal(size=2) * scale)


def soak_model(model, patterns, n: int, seed: int = 0) -> dict:
    """n random edits (a refused edit keeps the last good pattern), as the editor does."""
    from nsm_core.errors import PatternError
    from nsm_core.pattern import validate

    rng = np.random.default_rng(seed)
    current = list(patterns)
    refused = meshes = 0
    rss = []
    times = []
    for i in range(n):
        k = i % len(current)
        cand = random_edit(current[k], rng)
        try:
            validate(cand)
        except PatternError:
            refused += 1
            cand = None
        if cand is not None:
            t0 = time.perf_counter()
            r = model.mesh(cand)
            times.append((time.perf_counter() - t0) * 1e3)
            if not np.all(np.isfinite(r.readout.mesh.vertices)):
                raise AssertionError(f"edit {i}: non-finite mesh")
            current[k] = cand
            meshes += 1
        if i == 100 or i == n - 1 or i % 500 == 0:
            rss.append((i, rss_mb()))
    base = next(v for j, v in rss if j == 100) if n > 100 else rss[0][1]
    return {"edits": n, "meshes": meshes, "refused": refused,
            "rss_mb_at_100": round(base, 1), "rss_mb_end": round(rss[-1][1], 1),
            "rss_growth_mb": round(rss[-1][1] - base, 1),
            "mesh_ms_p50": round(float(np.percentile(times, 50)), 1),
            "rss_trace": [(j, round(v, 1)) for j, v in rss]}


def _wait(app, done, timeout_s: float = 60.0) -> bool:
    """Process Qt events until done() or the timeout; True when done."""
    end = time.monotonic() + timeout_s
    while not done():
        if time.monotonic() > end:
            return False
        app.processEvents()
        time.sleep(0.002)
    return True


def soak_gui(n: int, model_dir: Path | None, seed: int = 0) -> dict:
    """n random drags through the main window's document, the worker turning each into a
    mesh as in the app (needs a display): refused edits must leave the document as it was,
    every mesh on screen must be finite, RSS must not creep."""
    from PySide6.QtWidgets import QApplication

    from app.main_window import MainWindow

    app = QApplication.instance() or QApplication([])
    w = MainWindow()
    w.show()
    loaded = []
    w.model_ready.connect(loaded.append)
    if not _wait(app, lambda: bool(loaded) or w.model is not None, 120):
        raise AssertionError("the model did not load within 120 s")
    shown = []
    w.mesh_ready.connect(shown.append)

    def check_screen() -> None:
        m = w.current_mesh
        if m is not None and not np.all(np.isfinite(m.mesh.vertices)):
            raise AssertionError("a non-finite mesh reached the viewport")

    rng = np.random.default_rng(seed)
    start = None
    refused = 0
    for i in range(n):
        before = w.doc.pattern
        if not w.doc.edit(random_edit(before, rng), "soak edit"):
            refused += 1
            assert w.doc.pattern is before, "a refused edit changed the document"
        # Like a user who pauses between drags: each edit's mesh reaches the viewport.
        if not _wait(app, w.worker.is_idle, 60):
            raise AssertionError(f"edit {i}: no mesh within 60 s")
        app.processEvents()
        check_screen()
        if i == min(100, n - 1):
            start = rss_mb()
    if not _wait(app, w.worker.is_idle, 60):
        raise AssertionError("the worker did not finish the last mesh within 60 s")
    app.processEvents()
    check_screen()
    end = rss_mb()
    w.close()
    return {"gui_edits": n, "gui_refused": refused, "gui_meshes_shown": len(shown),
            "gui_rss_growth_mb": round(end - (start or end), 1)}


def main(argv: list[str] | None = None) -> int:
    """Run the soak; print figures (or one JSON object)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", type=Path, help="model folder (default: assets/model)")
    ap.add_argument("--edits", type=int, default=5000)
    ap.add_argument("--gui", type=int, default=None,
                    help="edits through the GUI (default 500 when there is a display, e.g. "
                         "under xvfb-run; 0 skips them)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    import torch

    from nsm_core import templates
    from nsm_core.pipeline import MODEL_DIR, GarmentModel

    torch.set_num_threads(2)
    model = GarmentModel.from_run(args.model or MODEL_DIR)
    patterns = [templates.default_pattern(t) for t in templates.BASE_TYPES]
    out = soak_model(model, patterns, args.edits)
    gui = args.gui if args.gui is not None else (500 if os.environ.get("DISPLAY") else 0)
    if gui:
        out.update(soak_gui(gui, args.model))
    elif args.gui is None:
        out["gui_edits"] = "skipped: no display (run under xvfb-run for the GUI soak)"
    if args.json:
        print(json.dumps(out))
    else:
        for k, v in out.items():
            print(f"{k:>20}: {v}")
        ok = out["rss_growth_mb"] <= 50 and out.get("gui_rss_growth_mb", 0) <= 50
        print("RSS growth target (≤ 50 MB from edit 100):", "met" if ok else "MISSED")
    return 0


if __name__ == "__main__":
    sys.exit(main())
