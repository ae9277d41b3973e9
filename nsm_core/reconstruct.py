"""Image or 3D garment → γ → mesh and a valid sewing pattern (shared by `nsm reconstruct`
and the app's File → Import photo / Import 3D garment).

- an image goes through networks E (per-group PCA coefficients) and H (group presence);
- a mesh (OBJ, PLY, GLB, …) is sampled uniformly by area and goes through the PointNet.
Both give coefficients and presence probabilities; `heads.assemble_gamma` keeps the
groups of the most likely combination the templates support, and the NSM model turns γ
into a mesh (PCA⁻¹ masks on that type's template) and a pattern the editor can open.

A mesh in another frame or unit (a scan, another body) is first brought into ours:
millimetres or metres are guessed from its size; a mesh that is not already where our
garments hang is centred in x and z on the body with its top at the shoulders, and after
a first prediction moved again so its top and centre match the predicted garment's (a
skirt hangs from the waist), and predicted once more. `align=False` keeps the mesh as it
is (our own drapes and exports).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import trimesh

from .errors import InputFileError, ModelFileError
from .pipeline import MODEL_DIR, GarmentModel, MeshResult

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".webp")
MESH_SUFFIXES = (".obj", ".ply", ".glb", ".gltf", ".stl", ".off")
SHOULDER_TOP = 146.0  # cm: the top of our tees and jackets (shoulder seam on the body)


@dataclass
class Reconstruction:
    """What a reconstruction gives: γ (dim,), the template type of its group combination,
    H's / the PointNet's presence probability per group, the NSM mesh and pattern, and
    the error against the input when there is a ground truth (cm; for a mesh input: the
    surface Chamfer between it, as aligned, and the reconstruction)."""

    source: str  # "image" or "mesh"
    gamma: np.ndarray
    garment_type: str
    groups: list[str]
    presence: dict[str, float]
    result: MeshResult
    chamfer: float | None = None
    p2s: float | None = None
    input_mesh: trimesh.Trimesh | None = None
    shift: np.ndarray = field(default_factory=lambda: np.zeros(3))
    scale: float = 1.0

    @property
    def pattern(self):
        """The predicted sewing pattern (valid, opens in the editor)."""
        return self.result.pattern

    def summary(self) -> dict:
        """JSON-friendly summary."""
        ro = self.result.readout
        return {"source": self.source, "garment_type": self.garment_type,
                "groups": list(self.groups),
                "presence": {g: round(p, 4) for g, p in self.presence.items()},
                "vertices": int(len(ro.mesh.vertices)), "faces": int(len(ro.mesh.faces)),
                "chamfer_cm": None if self.chamfer is None else round(self.chamfer, 3),
                "p2s_cm": None if self.p2s is None else round(self.p2s, 3),
                "input_scale": self.scale, "input_shift_cm": [round(float(v), 2)
                                                              for v in self.shift]}


def read_image(path: str | os.PathLike) -> np.ndarray:
    """(H, W, 3|4) uint8 pixels of an image file; InputFileError when unreadable."""
    from PIL import Image, UnidentifiedImageError

    path = Path(path)
    try:
        with Image.open(path) as opened:
            im = opened.convert("RGBA" if opened.mode in ("RGBA", "LA", "P") else "RGB")
            a = np.asarray(im)
    except FileNotFoundError:
        raise InputFileError(path, "no such file") from None
    except (UnidentifiedImageError, OSError, ValueError) as exc:
        raise InputFileError(path, f"not a readable image ({exc})") from None
    if a.shape[0] < 16 or a.shape[1] < 16:
        raise InputFileError(path, f"image of {a.shape[1]}×{a.shape[0]} pixels is too small")
    return a


def read_mesh(path: str | os.PathLike) -> trimesh.Trimesh:
    """One triangle mesh of a mesh file (a scene's meshes concatenated); InputFileError
    when unreadable, empty or not finite."""
    path = Path(path)
    if not path.is_file():
        raise InputFileError(path, "no such file")
    try:
        mesh = trimesh.load(path, force="mesh", process=False)
    except Exception as exc:  # noqa: BLE001 — trimesh's loaders raise many kinds
        raise InputFileError(path, f"not a readable mesh ({type(exc).__name__}: {exc})"
                             ) from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise InputFileError(path, "no triangles in the file")
    if not np.isfinite(mesh.vertices).all():
        raise InputFileError(path, "non-finite vertex coordinates")
    if mesh.area <= 0:
        raise InputFileError(path, "the mesh has no surface area")
    return mesh


def unit_scale(mesh: trimesh.Trimesh) -> float:
    """Factor to cm guessed from the size: a garment is 0.2–3 m across."""
    extent = float(np.max(mesh.extents))
    if extent > 400:
        return 0.1  # mm
    if extent < 4:
        return 100.0  # m
    return 1.0


class Reconstructor:
    """Loads the NSM model and, on first use, E/H (`image.pt`) and the PointNet
    (`pointnet.pt`) from a model folder; a missing or stale file raises ModelFileError
    naming it and the command that makes it."""

    def __init__(self, model: GarmentModel | None = None, folder: str | os.PathLike = MODEL_DIR,
                 threads: int | None = None):
        from .model.heads import file_sha1

        self.folder = Path(folder)
        self.model = model or GarmentModel.from_run(self.folder, threads)
        enc = self.folder / "encoder.npz"
        self.encoder_sha1 = file_sha1(enc) if enc.is_file() else None
        self._image = None
        self._pointnet = None

    def _load(self, name: str, loader, command: str):
        path = self.folder / name
        if not path.is_file():
            raise ModelFileError(path, f"no trained model here (train one with `{command}` "
                                       f"and copy its model.pt to {path})")
        return loader(path, self.encoder_sha1)

    @property
    def image_net(self):
        """Networks E and H."""
        if self._image is None:
            from .model.image import IMAGE_FILE, load_image_net

            self._image = self._load(IMAGE_FILE, load_image_net, "nsm train-image")
        return self._image

    @property
    def pointnet(self):
        """The PointNet."""
        if self._pointnet is None:
            from .model.pointnet import POINTNET_FILE, load_pointnet

            self._pointnet = self._load(POINTNET_FILE, load_pointnet, "nsm train-pointnet")
        return self._pointnet

    def _finish(self, source: str, coef: np.ndarray, prob: np.ndarray) -> Reconstruction:
        from .model.heads import assemble_gamma
        from .pipeline import _default_template

        enc = self.model.encoder
        gamma, gtype = assemble_gamma(coef, prob, enc)
        result = self.model.mesh(gamma, template=_default_template(gtype))
        result.pattern.garment_type = gtype
        result.pattern.name = f"reconstructed_{gtype}"
        return Reconstruction(source, gamma, gtype, enc.present_groups(gamma),
                              {g: float(p) for g, p in zip(enc.groups, prob, strict=True)}, result)

    def from_image(self, image: np.ndarray) -> Reconstruction:
        """Reconstruct from one picture (H, W, 3|4) uint8: a photo or a front render."""
        from .model.image import predict_image

        coef, prob = predict_image(self.image_net, image)
        return self._finish("image", coef, prob)

    def from_points(self, points: np.ndarray) -> Reconstruction:
        """Reconstruct from (N, 3) cm points in the body frame."""
        from .model.pointnet import predict_points

        coef, prob = predict_points(self.pointnet, points)
        return self._finish("mesh", coef, prob)

    def from_mesh(self, mesh: trimesh.Trimesh, align: bool = True, seed: int = 0,
                  score: bool = True) -> Reconstruction:
        """Reconstruct from a 3D garment; `score` measures the Chamfer / P2S between the
        (aligned) input and the result."""
        from .model.pointnet import sample_points

        mesh = mesh.copy()
        scale = unit_scale(mesh) if align else 1.0
        if scale != 1.0:
            mesh.apply_scale(scale)
        shift = self._first_guess_shift(mesh) if align else None
        if shift is not None:
            mesh.apply_translation(shift)
        n = self.pointnet.config.points  # as many as it saw in training (max pooling)
        rec = self.from_points(sample_points(mesh, n, seed))
        if shift is not None:  # once more, with the predicted garment as the reference
            more = _match_shift(mesh.bounds, rec.result.readout.mesh.bounds)
            if np.linalg.norm(more) > 0.5:
                mesh.apply_translation(more)
                shift = shift + more
                n = self.pointnet.config.points  # as many as it saw in training (max pooling)
        rec = self.from_points(sample_points(mesh, n, seed))
        shift = np.zeros(3) if shift is None else shift
        rec.input_mesh, rec.shift, rec.scale = mesh, shift, scale
        if score:
            rec.chamfer, rec.p2s = surface_errors(rec.result.readout.mesh, mesh, seed)
        return rec

    def _first_guess_shift(self, mesh: trimesh.Trimesh) -> np.ndarray | None:
        """None for a mesh already on our body (left as it is); otherwise the shift that
        centres it on the body (x, z) with its top at the shoulders."""
        from .body import load_body

        lo, hi = mesh.bounds
        body = load_body("display").bounds
        inside = (lo[1] >= body[0][1] - 5 and hi[1] <= body[1][1] + 5
                  and abs((lo[0] + hi[0]) / 2) < 15 and hi[1] > 60)
        if inside:
            return None
        target_z = (body[0][2] + body[1][2]) / 2
        return np.array([-(lo[0] + hi[0]) / 2, SHOULDER_TOP - hi[1],
                         target_z - (lo[2] + hi[2]) / 2])

    def from_file(self, path: str | os.PathLike, align: bool = True) -> Reconstruction:
        """Dispatch on the suffix: an image or a mesh file."""
        path = Path(path)
        suffix = path.suffix.lower()
        if suffix in IMAGE_SUFFIXES:
            return self.from_image(read_image(path))
        if suffix in MESH_SUFFIXES:
            return self.from_mesh(read_mesh(path), align=align)
        raise InputFileError(path, f"unknown kind of file '{suffix}': images "
                             + ", ".join(IMAGE_SUFFIXES) + "; meshes "
                             + ", ".join(MESH_SUFFIXES))


def _match_shift(bounds: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """Translation putting `bounds`' top (y) and x/z centre on `ref`'s."""
    (lo, hi), (rlo, rhi) = bounds, ref
    return np.array([(rlo[0] + rhi[0] - lo[0] - hi[0]) / 2, rhi[1] - hi[1],
                     (rlo[2] + rhi[2] - lo[2] - hi[2]) / 2])


def surface_errors(pred: trimesh.Trimesh, gt: trimesh.Trimesh, seed: int = 0
                   ) -> tuple[float, float]:
    """(surface Chamfer, P2S) cm of a reconstruction against a reference mesh, as
    `nsm eval` measures them."""
    from .evaluate import SURFACE_SAMPLES
    from .metrics import point_to_surface

    p2s = point_to_surface(pred, gt, SURFACE_SAMPLES, seed)
    back = point_to_surface(gt, pred, SURFACE_SAMPLES, seed + 1)
    return 0.5 * (p2s + back), p2s


def write_output(rec: Reconstruction, out: str | os.PathLike) -> None:
    """FILE.json → the predicted pattern; FILE.obj / .glb → the mesh."""
    from .export import export_mesh
    from .pattern.io import save_pattern

    out = Path(out)
    if out.suffix.lower() == ".json":
        save_pattern(rec.pattern, out)
    else:
        export_mesh(rec.result.readout, out)


# ---- evaluation (`nsm eval --task image|pointcloud`) -----------------------------------

TASKS = ("image", "pointcloud")


def evaluate_reconstruction(rc: Reconstructor, dataset, task: str, split: str = "test",
                            types=None, limit: int | None = None, progress: bool = True,
                            seed: int = 0) -> dict:
    """The paper's Table 1 layout for single-view (`image`: view 0 of each garment's
    training renders, the app's front camera, on white) or point-cloud reconstruction
    (`pointcloud`: as many points as the PointNet trained on, sampled on the drape),
    scored against the draped ground truth like `nsm eval` (Chamfer, P2S, MGLE, cm),
    plus the presence accuracy: `presence` (H's thresholded vector is exactly right),
    `combination` (the chosen supported combination is the true one), per-group
    accuracy, and the mean |γ − γ̂| over the coefficients of the true groups."""
    import time

    from tqdm import tqdm

    from . import evaluate as ev
    from .model.image import missing_renders_message, read_render, render_file

    if task not in TASKS:
        raise ValueError(f"task must be one of {TASKS}")
    t0 = time.perf_counter()
    enc = rc.model.encoder
    recs = ev.select_records(dataset, split, types, limit)
    scores, presence, combo, per_group, l1 = [], [], [], [], []
    missing = []
    for rec in tqdm(recs, desc=f"eval {task} {split}", unit="garment", disable=not progress):
        sc = ev.GarmentScore(rec.id, rec.type)
        try:
            g = dataset.load(rec)
            gt = g.box.to_trimesh(g.positions)
            if task == "image":
                path = render_file(dataset.root, rec.id)
                if not path.is_file():
                    missing.append(rec.id)
                    continue
                r = rc.from_image(read_render(path)[0])
            else:
                r = rc.from_mesh(gt, align=False, seed=seed, score=False)
            sc.scores[task], sc.gaps[task] = ev.score_readout(r.result.readout, gt,
                                                              g.box.panel_id, g.box.uv, seed)
            true = enc.encode(g.pattern)
            flags = enc.is_present(true[enc.presence_slice()])
            predicted = enc.is_present(np.array(list(r.presence.values())))
            presence.append(bool((predicted == flags).all()))
            combo.append(set(r.groups) == set(enc.present_groups(true)))
            per_group.append(predicted == flags)
            mask = np.repeat(flags, enc.h)
            coef = r.gamma[:len(mask)]
            # (coefficients of groups the prediction dropped count as predicted 0)
            l1.append(float(np.abs(coef[mask] - true[:len(mask)][mask]).mean()))
            sc.scores[task]["predicted_type"] = r.garment_type
        except Exception as exc:  # noqa: BLE001 — one bad garment must not end the table
            sc.error = f"{type(exc).__name__}: {exc}"
        scores.append(sc)
    if task == "image" and missing and not scores:
        raise ModelFileError(render_file(dataset.root, missing[0]).parent,
                             missing_renders_message(dataset.root))
    report = ev.build_report(scores, [task])
    pg = np.array(per_group) if per_group else np.zeros((0, len(enc.groups)), bool)
    report.update({
        "task": task, "split": split, "sources": [task], "units": "cm",
        "n_garments": len(recs), "n_scored": sum(s.error is None for s in scores),
        "limit_per_type": limit, "missing_renders": missing,
        "presence_accuracy": float(np.mean(presence)) if presence else None,
        "combination_accuracy": float(np.mean(combo)) if combo else None,
        "group_accuracy": {gname: float(pg[:, i].mean()) if len(pg) else None
                           for i, gname in enumerate(enc.groups)},
        "gamma_l1": float(np.mean(l1)) if l1 else None,
        "garments": [s.to_dict() for s in scores],
        "seconds": round(time.perf_counter() - t0, 1),
    })
    return ev._clean(report)


def format_reconstruction(report: dict, title: str = "") -> str:
    """Table 1 as text, then the presence figures."""
    from .evaluate import format_table

    lines = [format_table(report, title), "",
             ("presence (H thresholded, whole vector right): "
              f"{_pct(report['presence_accuracy'])}; supported combination right: "
              f"{_pct(report['combination_accuracy'])}; mean |γ − γ̂| over the true groups' "
              f"coefficients: {_num(report['gamma_l1'])}"),
             "per group: " + ", ".join(f"{g} {_pct(a)}"
                                       for g, a in report["group_accuracy"].items())]
    if report.get("missing_renders"):
        lines.append(f"{len(report['missing_renders'])} garments without renders were left "
                     f"out (python -m tools.render training)")
    return "\n".join(lines)


def _pct(v) -> str:
    return "—" if v is None else f"{100 * v:.1f} %"


def _num(v) -> str:
    return "—" if v is None else f"{v:.3f}"


__all__ = ["Reconstructor", "Reconstruction", "InputFileError", "read_image", "read_mesh",
           "write_output", "surface_errors", "IMAGE_SUFFIXES", "MESH_SUFFIXES",
           "evaluate_reconstruction", "format_reconstruction", "TASKS"]
