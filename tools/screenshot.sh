#!/usr/bin/env bash
# The README pictures: the app editing a real garment (docs/studio.png, grabbed by
# `main.py --screenshot`) and the seam check / measurements dock after a sleeve edit
# that leaves one seam too short (docs/seams_dock.png).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
export PYVISTA_MULTI_SAMPLES=0
xrun() { if [ -n "${DISPLAY:-}" ]; then "$@"; else xvfb-run -a -s "-screen 0 1920x1200x24" "$@"; fi; }
xrun .venv/bin/python main.py --screenshot docs/studio.png --size 1600x960 "$@"
xrun .venv/bin/python - <<'PY'
import sys, time
from pathlib import Path
sys.path.insert(0, ".")
from PySide6.QtWidgets import QApplication
app = QApplication(sys.argv[:1])
from app.main_window import MainWindow
from nsm_core.pattern.edit import HandleKey, move_handle

def wait(cond, timeout=180.0):
    t0 = time.perf_counter()
    while not cond() and time.perf_counter() - t0 < timeout:
        app.processEvents()
        time.sleep(0.01)

w = MainWindow(interactive=False)
w.resize(1600, 960)
w.show()
wait(lambda: w.model_state != "loading" and w.worker.is_idle() and w.current_kind == "nsm")
# Widen one sleeve's cap: its armhole seam no longer matches the bodice.
doc, key = w.doc, HandleKey("rfsleeve", 1)
p = doc.pattern
doc.edit(move_handle(p, key, p.panels["rfsleeve"].vertices[1] + [0.0, 3.0]), "Move")
wait(lambda: w.worker.is_idle())
w.measure_dock.check_now()
bad = w.measure_dock.mismatched()
w.measure_dock.setMinimumWidth(470)  # room for every column in the picture
w.interp_dock.hide()
w.pattern_view.fit()
if bad:
    w.measure_dock.seams.scrollToItem(w.measure_dock.seams.item(bad[0].index, 0))
t0 = time.perf_counter()
while time.perf_counter() - t0 < 1.0:
    app.processEvents()
    time.sleep(0.01)
w.measure_dock.grab().save("docs/seams_dock.png")
print(f"saved docs/seams_dock.png ({len(bad)} mismatched seams)")
w.close()
PY
