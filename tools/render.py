"""Off-screen renders (pyvista through EGL, no X needed): the body, draped garments.

`python -m tools.render body` rewrites docs/body.png from the committed body assets.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import trimesh

REPO = Path(__file__).resolve().parents[1]


def _pv_mesh(mesh: trimesh.Trimesh):
    import pyvista as pv

    cells = np.hstack([np.full((len(mesh.faces), 1), 3), mesh.faces]).ravel()
    return pv.PolyData(np.asarray(mesh.vertices, dtype=np.float64), cells)


def render_body(display: trimesh.Trimesh, collision: trimesh.Trimesh, path: Path) -> None:
    """PNG of the body: front (+z toward the camera), side (from +x), collision mesh."""
    import pyvista as pv

    centre = display.bounds.mean(axis=0)
    views = [
        ("front (camera on +z)", display, (0.0, 0.0, 1.0), False),
        ("side (camera on +x)", display, (1.0, 0.0, 0.0), False),
        (f"collision, {len(collision.faces)} faces", collision, (0.0, 0.0, 1.0), True),
    ]
    plotter = pv.Plotter(off_screen=True, shape=(1, 3), col_weights=[2, 1, 2],
                         window_size=(2000, 800))
    for i, (title, mesh, direction, edges) in enumerate(views):
        plotter.subplot(0, i)
        plotter.set_background("white")
        plotter.add_mesh(_pv_mesh(mesh), color="tan", smooth_shading=not edges,
                         show_edges=edges, edge_color="sienna")
        plotter.add_text(title, font_size=12, color="black")
        plotter.camera_position = [tuple(centre + 400.0 * np.asarray(direction)),
                                   tuple(centre), (0.0, 1.0, 0.0)]
        plotter.enable_parallel_projection()
        plotter.reset_camera()
        plotter.camera.parallel_scale = 100.0  # half the view height, cm
    path.parent.mkdir(parents=True, exist_ok=True)
    plotter.screenshot(str(path))
    plotter.close()


def main() -> None:
    """Command line: `python -m tools.render body`."""
    ap = argparse.ArgumentParser()
    ap.add_argument("what", choices=["body"])
    ap.add_argument("--out", type=Path, default=REPO / "docs" / "body.png")
    args = ap.parse_args()
    from nsm_core.body import load_body

    render_body(load_body("display"), load_body("collision"), args.out)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
