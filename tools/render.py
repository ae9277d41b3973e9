"""Off-screen renders (pyvista through EGL, no X needed): the body, draped garments.

`python -m tools.render body` rewrites docs/body.png from the committed body assets;
`python -m tools.render dataset --data DIR` draws the dataset contact sheet;
`python -m tools.render garment --id tee_00003` renders one garment's 256² front view with
the app's front camera;
`python -m tools.render training --data DIR` renders every garment's training images for
`nsm train-image` (4 RGBA views each, jittered camera and lights; resumable).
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
    ap.add_argument("what", choices=["body", "dataset", "garment", "training"])
    ap.add_argument("--id", help="garment id for 'garment', e.g. tee_00003")
    ap.add_argument("--data", type=Path, default=REPO / "data" / "garments",
                    help="dataset folder (for 'dataset')")
    ap.add_argument("--per-type", type=int, default=2)
    ap.add_argument("--out", type=Path)
    ap.add_argument("--views", type=int, default=4, help="views per garment ('training')")
    ap.add_argument("--size", type=int, default=256, help="image size ('training')")
    ap.add_argument("--limit", type=int, default=None,
                    help="at most N garments per type ('training')")
    ap.add_argument("--split", default=None, choices=("train", "test"),
                    help="only this split ('training'; e.g. the test split first)")
    ap.add_argument("--types", default=None,
                    help="garment types for 'training' (default: all; base, unseen or a list)")
    args = ap.parse_args()
    if args.what == "body":
        from nsm_core.body import load_body

        out = args.out or REPO / "docs" / "body.png"
        render_body(load_body("display"), load_body("collision"), out)
    elif args.what == "training":
        from nsm_core.templates import resolve_types

        types = resolve_types(args.types) if args.types else None
        n = render_training_images(args.data, args.size, args.views, types, args.limit,
                                   split=args.split)
        print(f"rendered {n} garments into {args.data}/renders_{args.size}")
        return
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

    return pv.Plotter(off_screen=True, shape=(1, views), window_size=(size * views, size))


def render_on_body(meshes: list[tuple[trimesh.Trimesh, np.ndarray]], body: trimesh.Trimesh,
                   directions: list[tuple[float, float, float]], size: int = 256,
                   path: Path | None = None, scale: float | None = None) -> np.ndarray:
    """Render garments (mesh, per-face RGB (F, 3) in [0, 1]) on the body from each
    direction; returns the (size, size·len(directions), 3) uint8 image (and writes it)."""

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


def render_front(garment, body: trimesh.Trimesh, size: int = 256, path: Path | None = None,
                 camera: list | None = None, view_angle: float | None = None,
                 colours: np.ndarray | None = None, lights: list | None = None,
                 transparent: bool = False) -> np.ndarray:
    """(size, size, 3) uint8 front view of a dataset garment on the body, with the app's
    front camera (perspective, nsm_core.camera). `camera` ([position, focal, up], cm) and
    `view_angle` (degrees) replace the front camera, `colours` (F, 3) in [0, 1] the
    per-panel face colours, `lights` (pyvista Lights) the default light kit;
    `transparent` returns (size, size, 4) RGBA with alpha 0 on the background."""
    import pyvista as pv

    from nsm_core.camera import VIEW_ANGLE, camera_position
    from nsm_core.colors import panel_rgb

    pl = pv.Plotter(off_screen=True, window_size=(size, size), lighting="none" if lights
                    else "light kit")
    for light in lights or []:
        pl.add_light(light)
    pl.set_background("white")
    pl.add_mesh(_pv_mesh(body), color="#d9c6b0", smooth_shading=True)
    gm = _pv_mesh(garment.box.to_trimesh(garment.positions))
    if colours is None:
        colours = np.array([panel_rgb(int(p)) for p in garment.box.face_panel])
    gm.cell_data["rgb"] = (np.asarray(colours) * 255).astype(np.uint8)
    pl.add_mesh(gm, scalars="rgb", rgb=True)
    pl.camera_position = camera or camera_position("front")
    pl.camera.view_angle = VIEW_ANGLE if view_angle is None else view_angle
    img = pl.screenshot(str(path) if path else None, return_img=True,
                        transparent_background=transparent)
    pl.close()
    return img


def training_views(garment_id: str, n_views: int, n_panels: int):
    """The `n_views` render settings of one garment, seeded by its id (re-rendering gives
    the same images): view 0 is the app's front camera with the panel colours and the
    default lights; the others jitter the camera (±6 cm position, ±3 cm focal point, ±1°
    field of view), light the scene from a random direction in front, and from view 2 on
    colour the whole garment one random colour (photos do not colour panels).
    Yields (camera, view_angle, per-panel colours (P, 3) or None, lights or None)."""
    import colorsys
    import zlib

    import pyvista as pv

    from nsm_core.camera import VIEW_ANGLE, camera_position

    rng = np.random.default_rng(zlib.crc32(garment_id.encode()))
    for v in range(n_views):
        if v == 0:
            yield camera_position("front"), VIEW_ANGLE, None, None
            continue
        pos, focal, up = (np.asarray(c, dtype=float) for c in camera_position("front"))
        pos = pos + rng.uniform(-6, 6, 3)
        focal = focal + rng.uniform(-3, 3, 3)
        cam = [tuple(pos), tuple(focal), tuple(up)]
        d = np.array([rng.uniform(-1, 1), rng.uniform(-0.2, 1), rng.uniform(0.5, 1.5)])
        key = pv.Light(position=tuple(focal + 400 * d / np.linalg.norm(d)),
                       focal_point=tuple(focal), intensity=float(rng.uniform(0.6, 1.0)),
                       light_type="scene light")
        fill = pv.Light(light_type="headlight", intensity=float(rng.uniform(0.25, 0.5)))
        colours = None
        if v >= 2:
            rgb = colorsys.hsv_to_rgb(rng.uniform(), rng.uniform(0.3, 0.9),
                                      rng.uniform(0.45, 0.95))
            colours = np.tile(rgb, (n_panels, 1))
        yield cam, VIEW_ANGLE + float(rng.uniform(-1, 1)), colours, [key, fill]


def render_training_images(root: Path, size: int = 256, n_views: int = 4,
                           types: list[str] | None = None, limit: int | None = None,
                           progress: bool = True, split: str | None = None) -> int:
    """Render every accepted garment of the dataset at `root` for `nsm train-image`:
    `n_views` RGBA views (alpha 0 = background, composited on random colours at train
    time) per garment into ROOT/renders_<size>/<id>.npz (nsm_core.model.image reads
    them). Resumable: garments with a complete file are skipped; files are written
    atomically. Returns the number rendered now."""
    from tqdm import tqdm

    from nsm_core.body import load_body
    from nsm_core.colors import panel_rgb
    from nsm_core.data import GarmentDataset
    from nsm_core.evaluate import select_records
    from nsm_core.model.image import render_file, render_is_complete, write_render

    ds = GarmentDataset(root)
    body = load_body("display")
    recs = select_records(ds, split, types, limit)
    todo = [r for r in recs if not render_is_complete(render_file(root, r.id, size), n_views)]
    for rec in tqdm(todo, desc="rendering", unit="garment", disable=not progress):
        g = ds.load(rec)
        n_panels = int(g.box.face_panel.max()) + 1
        views = []
        for cam, angle, pcol, lights in training_views(rec.id, n_views, n_panels):
            if pcol is None:
                pcol = np.array([panel_rgb(p) for p in range(n_panels)])
            views.append(render_front(g, body, size, camera=cam, view_angle=angle,
                                      colours=pcol[g.box.face_panel], lights=lights,
                                      transparent=True))
        write_render(render_file(root, rec.id, size), np.stack(views))
    return len(todo)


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
