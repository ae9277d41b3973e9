"""NSM Studio: `python main.py [PATTERN.json]`, or `--screenshot OUT.png` to save a picture.

The screenshot mode opens the same window, waits for the first garment mesh, saves a
grab of the whole window and exits (the README picture and the GUI tests use it).
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

os.environ.setdefault("PYVISTA_MULTI_SAMPLES", "0")  # MSAA breaks some (virtual) displays

SCREENSHOT_TIMEOUT_MS = 180_000


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """Command-line options."""
    p = argparse.ArgumentParser(prog="nsm-studio", description=__doc__.splitlines()[0])
    p.add_argument("pattern", nargs="?", help="sewing pattern JSON (default: an example)")
    p.add_argument("--screenshot", metavar="OUT.png",
                   help="save a grab of the window once the first mesh is shown, then exit")
    p.add_argument("--size", default="1600x960", help="window size WxH (default 1600x960)")
    return p.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    """Run the app; returns the exit code."""
    args = parse_args(argv)
    from PySide6.QtCore import QTimer
    from PySide6.QtWidgets import QApplication

    app = QApplication.instance() or QApplication(sys.argv[:1])
    app.setApplicationName("NSM Studio")
    app.setOrganizationName("NSM")
    from app.main_window import MainWindow

    w, h = (int(v) for v in args.size.lower().split("x"))
    window = MainWindow(interactive=args.screenshot is None)
    window.resize(w, h)
    code = {"rc": 0}
    if args.pattern and not window.open_file(args.pattern):
        print(window.last_message, file=sys.stderr)
        code["rc"] = 2
    window.show()
    if args.screenshot:
        out = Path(args.screenshot)

        def grab() -> None:
            window.viewport.plotter.render()
            app.processEvents()
            window.grab().save(str(out))
            print(f"saved {out} ({window.timing_label.text()})")
            window.close()
            app.quit()

        def on_mesh(kind: str) -> None:
            if kind == "rest" and window.model_state == "loading":
                return  # the placeholder shown while the model loads: wait for NSM's mesh
            window.mesh_ready.disconnect(on_mesh)
            QTimer.singleShot(400, grab)  # let layouts and the 3D view settle

        def give_up() -> None:
            print("no mesh within the time limit; saving the window as it is", file=sys.stderr)
            code["rc"] = 1
            grab()

        window.mesh_ready.connect(on_mesh)
        QTimer.singleShot(SCREENSHOT_TIMEOUT_MS, give_up)
    else:
        QTimer.singleShot(0, window.offer_recovery)
    app.exec()
    return code["rc"]


if __name__ == "__main__":
    sys.exit(main())
