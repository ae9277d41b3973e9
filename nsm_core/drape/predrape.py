"""A coarse pre-drape with Newton's VBD solver, so flared cloth falls into folds.

Why: Style3D is a projective-dynamics solver; its constant system matrix holds the full
in-plane stretch stiffness, which also resists every out-of-plane motion. Cloth that has
to buckle to hang — a flared skirt whose flat panels must fold around the body — stays a
planar fan or a smooth cone however long it runs (session-6 probes: softer compression,
softer shear, 10× more PCG iterations, a start fluted by hand or an inward force field all
kept the fan). Vertex block descent (Chen et al. 2024) solves each vertex with its own
Hessian, so a compressed sheet buckles. It is ~10× dearer per vertex, so it runs on a
coarse box mesh (`pre_edge`, ~1.5k vertices) for `pre_seconds`; the Style3D drape then
starts from it on the fine mesh (`transfer.init_from_readout`) and keeps its folds.

Units as in `sim`: Newton works in metres, positions come back in cm.
"""

from __future__ import annotations

import contextlib
import functools
import io

import numpy as np

from ..errors import DrapeCancelled
from .boxmesh import BoxMesh
from .replay import frame_graph
from .sdf import MeshSignedDistance, init_warp, push_outside

CM = 0.01  # metres per cm


def rest_frames(box: BoxMesh) -> tuple[np.ndarray, np.ndarray]:
    """Per-face inverse rest matrices (F, 2, 2) 1/m and rest areas (F,) m² from the 2D
    pattern (clockwise panels mirrored, as the solver's rest shape)."""
    uv = box.rest_uv() * CM
    f = box.panel_faces
    d = np.stack([uv[f[:, 1]] - uv[f[:, 0]], uv[f[:, 2]] - uv[f[:, 0]]], axis=-1)
    area = np.linalg.det(d) / 2.0
    bad = ~(area > 0.0)
    d[bad] = np.eye(2)  # degenerate faces get no stiffness (area 0), any inverse will do
    area[bad] = 0.0
    return np.linalg.inv(d), area


def predrape(box: BoxMesh, body, cfg, progress=None, cancel=None,
             signed_distance: MeshSignedDistance | None = None, replay: bool = True
             ) -> np.ndarray:
    """Drape the coarse `box` on `body` (trimesh, cm) for `cfg.pre_seconds` with VBD.

    `cfg` is a `sim.DrapeConfig` (its `pre_*` fields, density, friction); returns
    positions (N, 3) float64 cm; `signed_distance` the body's, when the caller has it.
    `progress(fraction, message)` per frame; raises
    DrapeCancelled when `cancel()` turns True. Raises FloatingPointError when the
    solve produced non-finite positions (the caller starts from the placement instead).
    `replay`: run frames from a captured Warp graph (the same kernels in the same order,
    so the same positions bit for bit, without Python's per-launch cost).
    """
    init_warp()
    import newton
    import warp as wp

    sdf = signed_distance or MeshSignedDistance.from_trimesh(body)
    start, _ = push_outside(box.vertices.copy(), sdf, cfg.pre_particle_radius)
    b = newton.ModelBuilder(up_axis=newton.Axis.Y)
    with contextlib.redirect_stdout(io.StringIO()):
        b.add_cloth_mesh(pos=wp.vec3(0.0, 0.0, 0.0), rot=wp.quat_identity(), scale=1.0,
                         vel=wp.vec3(0.0, 0.0, 0.0), vertices=(start * CM).tolist(),
                         indices=box.faces.ravel().tolist(), density=cfg.density,
                         tri_ke=cfg.pre_stretch_ke, tri_ka=cfg.pre_stretch_ke,
                         tri_kd=cfg.pre_stretch_kd, edge_ke=cfg.pre_bend_ke, edge_kd=0.0,
                         particle_radius=cfg.pre_particle_radius * CM)
    inv_d, area = rest_frames(box)
    if len(b.tri_poses) != len(inv_d):  # Newton dropped faces degenerate in the 3D placement
        raise FloatingPointError("coarse mesh has faces degenerate in its 3D placement")
    # The rest shape is the flat pattern, not the 3D placement (seams start open there).
    b.tri_poses[:] = inv_d.tolist()
    b.tri_areas[:] = area.tolist()
    mass = np.zeros(box.n_vertices)
    for k in range(3):
        np.add.at(mass, box.faces[:, k], cfg.density * area / 3.0)
    b.particle_mass[:] = mass.tolist()
    b.edge_rest_angle[:] = [0.0] * len(b.edge_rest_angle)  # flat cloth at rest
    b.add_shape_mesh(body=-1, mesh=newton.Mesh(
        np.asarray(body.vertices, dtype=np.float32) * CM,
        np.asarray(body.faces, dtype=np.int32).ravel(), compute_inertia=False))
    b.color(include_bending=True)
    with contextlib.redirect_stdout(io.StringIO()):
        model = b.finalize(device=cfg.device)
    model.soft_contact_ke = cfg.pre_contact_ke
    model.soft_contact_kd = cfg.contact_kd
    model.soft_contact_mu = cfg.contact_mu
    with contextlib.redirect_stdout(io.StringIO()):
        solver = newton.solvers.SolverVBD(
            model, iterations=cfg.pre_iterations, particle_enable_self_contact=True,
            particle_self_contact_margin=0.3 * CM, particle_self_contact_gap=0.3 * CM)
    pipeline = newton.CollisionPipeline(model, soft_contact_gap=cfg.contact_gap * CM)
    contacts = pipeline.contacts()
    s0, s1, control = model.state(), model.state(), model.control()
    dt = 1.0 / cfg.fps / cfg.pre_substeps
    n_frames = max(1, int(round(cfg.pre_seconds * cfg.fps)))

    def advance(s0, s1):
        pipeline.collide(s0, contacts)
        for _ in range(cfg.pre_substeps):
            s0.clear_forces()
            solver.step(s0, s1, control, contacts, dt)
            s0, s1 = s1, s0
        return s0, s1

    graphs: dict[int, object] = {}  # one per state that starts a frame (odd substeps swap)
    for f in range(n_frames):
        if cancel is not None and cancel():
            raise DrapeCancelled("drape cancelled")
        # The first frame runs plainly: VBD sizes its contact buffers on its first step.
        graph = frame_graph(wp, model.device, graphs, s0, functools.partial(advance, s0, s1)) \
            if replay and f > 0 else None
        if graph is None:
            s0, s1 = advance(s0, s1)
        else:
            wp.capture_launch(graph)
            if cfg.pre_substeps % 2:
                s0, s1 = s1, s0
        if progress is not None:
            progress((f + 1) / n_frames, f"folding: t={(f + 1) / cfg.fps:.2f}s")
    pos = s0.particle_q.numpy().astype(np.float64) / CM
    if not np.isfinite(pos).all():
        raise FloatingPointError("the pre-drape produced non-finite positions")
    return pos


__all__ = ["predrape", "rest_frames"]
