"""Build the T-pose body assets from the Anny body model: `python -m nsm_core.body.build`.

Needs the optional `anny` package and VTK (decimation, the distance grid). The preview
picture is a separate step, `python -m tools.render body` (pyvista, which nsm_core never
imports). The app and the tests only read what this writes to `assets/body/`.
"""

from __future__ import annotations

import argparse
import io
import json
import os
import time
import zipfile
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import trimesh

from nsm_core.body import BODY_DIR
from nsm_core.body.measure import measure_body
from nsm_core.body.sdf import SDFGrid
from nsm_core.fileio import atomic_write_bytes

REPO_ROOT = Path(__file__).resolve().parents[2]
DEFAULT_CACHE = Path.home() / ".cache" / "anny"
TOPOLOGY = "anny-noeyes-notongue"

# Anny bone whose head gives each landmark joint; `*` is L or R.
JOINT_BONES = {
    "root": "root",
    "neck": "neck01",
    "head": "head",
    "shoulder_*": "upperarm01.*",
    "elbow_*": "lowerarm01.*",
    "wrist_*": "wrist.*",
    "hip_*": "upperleg01.*",
    "knee_*": "lowerleg01.*",
    "ankle_*": "foot.*",
}

# Arm chain straightened onto the x axis, each bone aimed at the next joint; the
# twist bones (upperarm02, lowerarm02) ride along with their parents.
ARM_CHAIN = [("upperarm01", "lowerarm01"), ("lowerarm01", "wrist"), ("wrist", "finger3-1")]

# Anny is Z up, facing -Y, metres; ours is Y up, facing +Z, cm. A proper rotation
# (x, y, z) -> (x, z, -y) keeps the character's left arm on +x.
ANNY_TO_OURS = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])


@dataclass(frozen=True)
class BodyParams:
    """Build parameters, recorded in body.json and the LICENSE."""

    # Female: the reference garment templates were cut for SMPL's average female body.
    gender: float = 1.0
    age: float = 0.78  # adult (Anny's default 0.5 is a teenager)
    height: float = 0.44  # about 170 cm for this gender and age
    muscle: float = 0.5
    weight: float = 0.5
    proportions: float = 0.5
    collision_faces: int = 8000
    sdf_spacing: float = 1.25  # cm
    sdf_margin: float = 15.0  # cm of grid beyond the body's bounding box


def _rotation_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(3, 3) rotation of smallest angle taking direction a (3,) onto b (3,)."""
    a = a / np.linalg.norm(a)
    b = b / np.linalg.norm(b)
    axis = np.cross(a, b)
    s, c = np.linalg.norm(axis), float(a @ b)
    if s < 1e-12:
        if c > 0:
            return np.eye(3)
        raise ValueError("cannot rotate a direction onto its opposite")
    k = axis / s
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    angle = np.arctan2(s, c)
    return np.eye(3) + np.sin(angle) * kx + (1 - np.cos(angle)) * kx @ kx


def pose_anny_tpose(
    params: BodyParams, cache_dir: Path
) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray], str]:
    """Anny in T-pose, own frame, m: vertices (V, 3), faces (F, 3), bone heads name -> (3,)."""
    import torch

    torch.set_num_threads(1)  # much faster than the default on small machines
    import anny
    from anny.paths import set_anny_cache_path

    set_anny_cache_path(cache_dir)
    model = anny.Anny(topology=TOPOLOGY)
    phenotype = {
        "gender": params.gender,
        "age": params.age,
        "height": params.height,
        "muscle": params.muscle,
        "weight": params.weight,
        "proportions": params.proportions,
    }
    with torch.no_grad():
        a_pose = model(phenotype_kwargs=phenotype)
        # The identity pose is MakeHuman's A-pose. Edit its world bone poses: rotate each
        # arm subtree about its joint so the chain points straight along ±x, then skin
        # with the edited world poses directly.
        world = a_pose["bone_poses"][0].double().numpy().copy()  # (B, 4, 4)
        labels = list(model.bone_labels)
        parents = [int(p) for p in model.bone_parents]
        children: dict[int, list[int]] = {i: [] for i in range(len(labels))}
        for i, p in enumerate(parents[1:], start=1):
            children[p].append(i)

        def subtree(i: int) -> list[int]:
            out = [i]
            for c in children[i]:
                out += subtree(c)
            return out

        for side, sign in (("L", 1.0), ("R", -1.0)):
            for bone, target in ARM_CHAIN:
                b, t = labels.index(f"{bone}.{side}"), labels.index(f"{target}.{side}")
                head = world[b, :3, 3].copy()
                rot = _rotation_between(world[t, :3, 3] - head, np.array([sign, 0.0, 0.0]))
                g = np.eye(4)
                g[:3, :3] = rot
                g[:3, 3] = head - rot @ head
                idx = subtree(b)
                world[idx] = g @ world[idx]

        dtype = a_pose["bone_poses"].dtype
        posed = model(
            pose_parameters=torch.from_numpy(world)[None].to(dtype),
            phenotype_kwargs=phenotype,
            pose_parameterization="world",
        )
    vertices = posed["vertices"][0].double().numpy()
    faces = model.get_triangular_faces().numpy().astype(np.int64)
    heads = {name: world[i, :3, 3].copy() for i, name in enumerate(labels)}
    return vertices, faces, heads, anny.__version__


def to_our_frame(points_m: np.ndarray, floor_m: float) -> np.ndarray:
    """Anny points (N, 3) m -> ours (N, 3) cm, with the Anny height `floor_m` at y = 0."""
    p = np.asarray(points_m, dtype=np.float64) @ ANNY_TO_OURS.T
    p[:, 1] -= floor_m
    return p * 100.0


def _polydata(mesh: trimesh.Trimesh):
    """The mesh as a vtkPolyData (plain VTK: nsm_core does not use pyvista)."""
    import vtk
    from vtkmodules.util.numpy_support import numpy_to_vtk, numpy_to_vtkIdTypeArray

    points = vtk.vtkPoints()
    points.SetData(numpy_to_vtk(np.asarray(mesh.vertices, dtype=np.float64), deep=True))
    cells = np.hstack([np.full((len(mesh.faces), 1), 3), mesh.faces]).astype(np.int64).ravel()
    polys = vtk.vtkCellArray()
    polys.SetCells(len(mesh.faces), numpy_to_vtkIdTypeArray(cells, deep=True))
    poly = vtk.vtkPolyData()
    poly.SetPoints(points)
    poly.SetPolys(polys)
    return poly


def decimate(mesh: trimesh.Trimesh, faces: int) -> trimesh.Trimesh:
    """Quadric-decimate `mesh` to about `faces` triangles (VTK), keeping it closed."""
    import vtk
    from vtkmodules.util.numpy_support import vtk_to_numpy

    dec = vtk.vtkQuadricDecimation()
    dec.SetInputData(_polydata(mesh))
    dec.SetTargetReduction(1.0 - faces / len(mesh.faces))
    dec.Update()
    out = dec.GetOutput()
    pts = vtk_to_numpy(out.GetPoints().GetData())
    f = vtk_to_numpy(out.GetPolys().GetConnectivityArray()).reshape(-1, 3)
    low = trimesh.Trimesh(np.asarray(pts, dtype=np.float32), f, process=False)
    low.remove_unreferenced_vertices()
    return low


def signed_distance_grid(mesh: trimesh.Trimesh, spacing: float, margin: float) -> SDFGrid:
    """Signed distance (cm, negative inside) to closed `mesh` on a grid: its box + `margin` cm."""
    import vtk
    from vtkmodules.util.numpy_support import numpy_to_vtk, vtk_to_numpy

    lo = np.floor((mesh.bounds[0] - margin) / spacing) * spacing
    hi = mesh.bounds[1] + margin
    n = (np.ceil((hi - lo) / spacing)).astype(int) + 1
    ax = [lo[i] + spacing * np.arange(n[i]) for i in range(3)]
    pts = np.stack(np.meshgrid(*ax, indexing="ij"), axis=-1).reshape(-1, 3)
    poly = _polydata(mesh)
    # Exact closest-point distance; VTK signs it by the surface normal there, which is
    # reliable for a closed, consistently wound mesh.
    implicit = vtk.vtkImplicitPolyDataDistance()
    implicit.SetInput(poly)
    out = vtk.vtkDoubleArray()
    out.SetNumberOfTuples(len(pts))
    implicit.FunctionValue(numpy_to_vtk(pts, deep=True), out)
    values = vtk_to_numpy(out).reshape(tuple(n)).astype(np.float32)
    return SDFGrid(origin=lo.astype(np.float64), spacing=float(spacing), values=values)


def _atomic_write(path: Path, data: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(path, data)


def _npz_bytes(arrays: dict[str, np.ndarray]) -> bytes:
    """A compressed .npz with fixed member timestamps, so rebuilds are byte-identical."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for name, arr in arrays.items():
            info = zipfile.ZipInfo(name + ".npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            member = io.BytesIO()
            # np.ascontiguousarray would turn 0-d scalars into shape (1,).
            np.lib.format.write_array(member, np.array(arr, order="C"), allow_pickle=False)
            zf.writestr(info, member.getvalue())
    return buf.getvalue()


def _mesh_ply(mesh: trimesh.Trimesh) -> bytes:
    data = mesh.export(file_type="ply", encoding="binary")
    assert isinstance(data, bytes)  # binary PLY
    return data


LICENSE_TEXT = """\
Body assets in this folder (body_display.ply, body_collision.ply, body_sdf.npz, body.json)

Derived from the Anny parametric body model (anny {anny_version}, Copyright (c) 2025 NAVER
Corp. / NAVER LABS Europe, https://github.com/naver/anny), whose code is licensed under
the Apache License 2.0 and whose body data are MakeHuman assets adapted from MPFB2
(https://github.com/makehumancommunity/mpfb2), licensed CC0 1.0 Universal. No SMPL or
SMPL-X data (Anny's non-commercial extras) were used. These derived files are provided
under the same terms: Apache-2.0 for what comes from Anny, CC0 for the MakeHuman geometry.

Rebuilt by:

    pip install anny==0.6.2   # the optional `body` extra
    python -m nsm_core.body.build

Parameters: topology="{topology}", phenotype gender={gender}, age={age}, height={height},
muscle={muscle}, weight={weight}, proportions={proportions} (others at Anny defaults);
identity pose (MakeHuman A-pose) with the upper-arm, forearm and hand subtrees of both
sides rotated about their joints onto the +/-x axis (T-pose); converted from Anny's
Z-up, -Y-facing metres to cm, y up, facing +z, feet at y = 0. Collision mesh: VTK
quadric decimation to {collision_faces} faces. Distance grid: VTK implicit polydata
distance to the display mesh, {sdf_spacing} cm spacing, {sdf_margin} cm margin, int16
in 0.01 cm units.
"""


def build_body(
    out_dir: Path = BODY_DIR,
    params: BodyParams = BodyParams(),
    cache_dir: Path = DEFAULT_CACHE,
) -> dict:
    """Pose, convert, decimate and measure the body; write the assets to `out_dir`.

    Returns what body.json holds.
    """
    t0 = time.perf_counter()
    verts_m, faces, heads_m, anny_version = pose_anny_tpose(params, cache_dir)
    floor = float((verts_m @ ANNY_TO_OURS.T)[:, 1].min())
    # Round to float32 now, as the PLY stores them, so grid and landmarks fit the stored mesh.
    vertices = to_our_frame(verts_m, floor).astype(np.float32)
    display = trimesh.Trimesh(vertices, faces, process=False)
    if not (display.is_watertight and display.is_winding_consistent and display.volume > 0):
        raise RuntimeError("the Anny mesh is not closed and outward-wound; check the topology")
    collision = decimate(display, params.collision_faces)
    if not (collision.is_watertight and collision.volume > 0):
        raise RuntimeError("decimation opened the collision mesh")

    joints = {}
    for key, bone in JOINT_BONES.items():
        for side in ("L", "R") if "*" in key else ("",):
            name = key.replace("*", side.lower())
            joints[name] = to_our_frame(heads_m[bone.replace("*", side)][None], floor)[0]
    grid = signed_distance_grid(display, params.sdf_spacing, params.sdf_margin)
    info = measure_body(display, joints)
    info = {
        "format": 1,
        "units": "cm",
        "frame": "y up, feet at y = 0, facing +z, left arm along +x (T-pose)",
        **info,
        "display": {"vertices": len(display.vertices), "faces": len(display.faces)},
        "collision": {
            "vertices": len(collision.vertices),
            "faces": len(collision.faces),
            "watertight": bool(collision.is_watertight),
        },
        "sdf": {
            "spacing": grid.spacing,
            "shape": list(grid.values.shape),
            "origin": [round(float(c), 4) for c in grid.origin],
        },
        "build": {"source": f"anny {anny_version}", "topology": TOPOLOGY, **asdict(params)},
    }

    _atomic_write(out_dir / "body_display.ply", _mesh_ply(display))
    _atomic_write(out_dir / "body_collision.ply", _mesh_ply(collision))
    _atomic_write(out_dir / "body_sdf.npz", _npz_bytes(grid.to_arrays()))
    _atomic_write(out_dir / "body.json", (json.dumps(info, indent=1) + "\n").encode())
    license_text = LICENSE_TEXT.format(
        anny_version=anny_version, topology=TOPOLOGY, **asdict(params)
    )
    _atomic_write(out_dir / "LICENSE", license_text.encode())
    print(f"body assets written to {out_dir} in {time.perf_counter() - t0:.1f} s; "
          "`python -m tools.render body` redraws docs/body.png")
    return info


def main(argv: list[str] | None = None) -> None:
    """Command line entry point; see --help."""
    defaults = BodyParams()
    ap = argparse.ArgumentParser(
        prog="python -m nsm_core.body.build", description=__doc__.splitlines()[0]
    )
    ap.add_argument(
        "--out", type=Path, default=BODY_DIR, help="asset folder (default: %(default)s)"
    )
    ap.add_argument(
        "--cache-dir",
        type=Path,
        default=Path(os.environ.get("ANNY_CACHE_DIR", DEFAULT_CACHE)),
        help="Anny's model cache (~1.8 GB), outside the repository (default: %(default)s)",
    )
    for field in ("gender", "age", "height", "muscle", "weight", "proportions"):
        ap.add_argument(
            f"--{field}", type=float, default=getattr(defaults, field), help="Anny phenotype, 0..1"
        )
    ap.add_argument("--collision-faces", type=int, default=defaults.collision_faces)
    ap.add_argument("--sdf-spacing", type=float, default=defaults.sdf_spacing, help="cm")
    args = ap.parse_args(argv)
    params = BodyParams(
        gender=args.gender,
        age=args.age,
        height=args.height,
        muscle=args.muscle,
        weight=args.weight,
        proportions=args.proportions,
        collision_faces=args.collision_faces,
        sdf_spacing=args.sdf_spacing,
    )
    cache = args.cache_dir.resolve()
    if cache.is_relative_to(REPO_ROOT):
        ap.error(f"--cache-dir {cache} is inside the repository")
    os.environ["ANNY_CACHE_DIR"] = str(cache)
    info = build_body(args.out, params, cache)
    print(
        json.dumps(
            {
                k: info[k]
                for k in ("height", "shoulder_height", "crotch_height", "display", "collision")
            }
        )
    )


if __name__ == "__main__":
    main()
