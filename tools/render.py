"""Off-screen renders (pyvista through EGL, no X needed): the body, draped garments.

`python -m tools.render body` rewrites docs/body.png from the committed body assets;
`python -m tools.render dataset --data DIR` draws the dataset contact sheet;
`python -m tools.render garment --id tee_00003` renders one garment's 256² front view with
the app's front camera (the renders single-view reconstruction trains on, made on demand).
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
    ap.add_argument("what", choices=["body", "dataset", "garment"])
    ap.add_argument("--id", help="garment id for 'garment', e.g. tee_00003")
    ap.add_argument("--data", type=Path, default=REPO / "data" / "garments",
                    help="dataset folder (for 'dataset')")
    ap.add_argument("--per-type", type=int, default=2)
    ap.add_argument("--out", type=Path)
    args = ap.parse_args()
    if args.what == "body":
        from nsm_core.body import load_body

        out = args.out or REPO / "docs" / "body.png"
        render_body(load_body("display"), load_body("collision"), out)
    elif args.what == "garment":
        from nsm_core.body import load_body
        from nsm_core.data import GarmentDataset

        ds = GarmentDataset(args.data)
        rec = next((r for r in ds.records() if r.id == args.id), None)
        if rec is None:
            raise SystemExit(f"no accepted garment '{args.id}' in {args.data}")
        out = args.out or Path(f"{args.id}_front.png")
        render_front(ds.load(rec), load_body("display"), path=out)
    else:
        out = args.out or REPO / "docs" / "dataset_contact_sheet.png"
        dataset_contact_sheet(args.data, out, args.per_type)
    print(f"wrote {out}")



def _garment_plotter(size: int, views: int):
    import pyvista as pv

    p = pv.Plotter(off_screen=True, shape=(1, views), window_size=(size * views, size))
    return p


def render_on_body(meshes: list[tuple[trimesh.Trimesh, np.ndarray]], body: trimesh.Trimesh,
                   directions: list[tuple[float, float, float]], size: int = 256,
                   path: Path | None = None, scale: float | None = None) -> np.ndarray:
    """Render garments (mesh, per-face RGB (F, 3) in [0, 1]) on the body from each
    direction; returns the (size, size·len(directions), 3) uint8 image (and writes it)."""
    import pyvista as pv

    plotter = _garment_plotter(size, len(directions))
    lo = np.min([m.bounds[0] for m, _ in meshes] + [body.bounds[0]], axis=0)
    hi = np.max([m.bounds[1] for m, _ in meshes] + [body.bounds[1]], axis=0)
    centre = (lo + hi) / 2
    for i, d in enumerate(directions):
        plotter.subplot(0, i)
        plotter.set_background("white")
        plotter.add_mesh(_pv_mesh(body), color="#d9c6b0", smooth_shading=True)
        for mesh, colours in meshes:
            pm = _pv_mesh(mesh)
            pm.cell_data["rgb"] = (np.asarray(colours) * 255).astype(np.uint8)
            plotter.add_mesh(pm, scalars="rgb", rgb=True, smooth_shading=False)
        plotter.camera_position = [tuple(centre + 500.0 * np.asarray(d)), tuple(centre),
                                   (0.0, 1.0, 0.0)]
        plotter.enable_parallel_projection()
        plotter.reset_camera()
        plotter.camera.parallel_scale = scale or 0.55 * float(hi[1] - lo[1])
    img = plotter.screenshot(str(path) if path else None, return_img=True)
    plotter.close()
    return img


def render_front(garment, body: trimesh.Trimesh, size: int = 256, path: Path | None = None
                 ) -> np.ndarray:
    """(size, size, 3) uint8 front view of a dataset garment on the body, with the app's
    front camera (perspective, nsm_core.camera)."""
    import pyvista as pv

    from nsm_core.camera import VIEW_ANGLE, camera_position
    from nsm_core.colors import panel_rgb

    pl = pv.Plotter(off_screen=True, window_size=(size, size))
    pl.set_background("white")
    pl.add_mesh(_pv_mesh(body), color="#d9c6b0", smooth_shading=True)
    gm = _pv_mesh(garment.box.to_trimesh(garment.positions))
    gm.cell_data["rgb"] = (np.array([panel_rgb(int(p)) for p in garment.box.face_panel])
                           * 255).astype(np.uint8)
    pl.add_mesh(gm, scalars="rgb", rgb=True)
    pl.camera_position = camera_position("front")
    pl.camera.view_angle = VIEW_ANGLE
    img = pl.screenshot(str(path) if path else None, return_img=True)
    pl.close()
    return img


def dataset_contact_sheet(root: Path, out: Path, per_type: int = 2, size: int = 256,
                          columns: int = 2) -> None:
    """Front and side renders of `per_type` garments of every type: one PNG grid with
    `columns` types side by side."""
    from PIL import Image, ImageDraw

    from nsm_core.body import load_body
    from nsm_core.colors import panel_rgb
    from nsm_core.data import GarmentDataset

    ds = GarmentDataset(root)
    body = load_body("display")
    types = sorted({r.type for r in ds.records()})
    tiles = []
    for t in types:
        row = []
        for rec in ds.records(types=[t])[:per_type]:
            g = ds.load(rec)
            mesh = g.box.to_trimesh(g.positions)
            colours = np.array([panel_rgb(int(p)) for p in g.box.face_panel])
            img = render_on_body([(mesh, colours)], body, [(0, 0, 1), (1, 0, 0)], size)
            im = Image.fromarray(img)
            ImageDraw.Draw(im).text((4, 4), rec.id, fill=(0, 0, 0))
            row.append(im)
        tiles.append(row)
    w = 2 * size * per_type
    rows = -(-len(tiles) // columns)
    sheet = Image.new("RGB", (w * columns, size * rows), "white")
    for k, row in enumerate(tiles):
        r, col = divmod(k, columns)
        for c, im in enumerate(row):
            sheet.paste(im, (col * w + c * 2 * size, r * size))
    out.parent.mkdir(parents=True, exist_ok=True)
    sheet.save(out)


if __name__ == "__main__":
    main()
