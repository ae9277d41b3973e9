"""Cloth drape of a box mesh on a static body with Newton's Style3D solver.

Newton works in SI units: positions go in as metres (cm × 0.01) and come out as cm. The
scene is y-up (gravity −9.81 m/s² along y), matching the body (feet at y = 0). The body is
one static triangle-mesh shape; the cloth is one Style3D mesh whose rest shape is the 2D
pattern (per face, so welded seams pull shut). Runs on the CPU by default, where reruns
are byte-identical.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import DrapeCancelled, DrapeError
from ..fileio import atomic_write_bytes
from ..pattern.model import SewingPattern
from .boxmesh import DEFAULT_EDGE_LENGTH, BoxMesh, build_box_mesh
from .quality import QualityReport, QualityThresholds, check_drape
from .replay import frame_graph
from .sdf import MeshSignedDistance, SignedDistance, init_warp, push_outside

CM = 0.01  # metres per cm

ProgressCallback = Callable[[float, str], None]
"""progress(fraction in [0, 1] of the simulated time, message)."""
CancelCallback = Callable[[], bool]
"""cancel() → True to stop the simulation (raises DrapeCancelled)."""


@dataclass
class DrapeConfig:
    """Simulation settings. Lengths in cm, times in s; stiffnesses as Style3D takes them."""

    sim_seconds: float = 2.0  # simulated time (upper bound; stops early when settled)
    fps: float = 60.0  # frames per simulated second (collision detection once per frame)
    substeps: int = 1  # solver steps per frame
    iterations: int = 4  # Style3D non-linear iterations per step
    linear_iterations: int = 10  # PCG iterations per non-linear iteration
    density: float = 0.2  # kg/m² of pattern area
    stretch_ke: tuple[float, float, float] = (1.0e2, 1.0e2, 1.0e1)  # weft, warp, shear
    bend_ke: tuple[float, float, float] = (2.0e-5, 1.0e-5, 5.0e-6)  # anisotropic bending
    particle_radius: float = 0.5  # cm, cloth–body contact distance
    contact_ke: float = 1.0e3  # body contact stiffness (10 lets straps fall through)
    contact_kd: float = 1.0e-5
    contact_mu: float = 0.5  # cloth friction (mixed with the body's 1.0 by sqrt)
    contact_gap: float = 1.0  # cm, extra contact detection distance
    self_collision: bool = False  # Style3D cloth self-contact (about 3× the cost)
    push_out: bool = True  # move initial vertices inside the body out before simulating
    settle_speed: float = 1.0  # cm/s: a vertex slower than this counts as still
    settle_share: float = 0.01  # stop once fewer than this share of vertices move
    min_seconds: float = 0.5  # never stop before this much simulated time
    # Coarse VBD pre-drape (`predrape`), so flared cloth folds instead of fanning out;
    # off at pre_seconds = 0. Stiffnesses as VBD takes them (StVK, dihedral bending).
    pre_seconds: float = 0.0  # simulated seconds of the pre-drape
    pre_edge: float = 4.5  # cm, coarse mesh edge length
    pre_substeps: int = 5
    pre_iterations: int = 5
    pre_stretch_ke: float = 1.0e4
    pre_stretch_kd: float = 1.0e-2
    pre_bend_ke: float = 1.0e-2
    pre_contact_ke: float = 1.0e4  # the coarse mesh needs stiffer body contact to stay on
    pre_particle_radius: float = 1.0  # cm, and a thicker contact distance
    device: str = "cpu"  # Warp device; "cuda:0" is faster but not bit-reproducible

    def validate(self) -> None:
        """Raise ValueError on settings the solver cannot run with."""
        if not self.sim_seconds > 0 or not self.fps > 0:
            raise ValueError("sim_seconds and fps must be positive")
        if self.substeps < 1 or self.iterations < 1 or self.linear_iterations < 1:
            raise ValueError("substeps, iterations and linear_iterations must be >= 1")
        if not self.density > 0 or not self.particle_radius > 0:
            raise ValueError("density and particle_radius must be positive")
        if self.pre_seconds < 0 or (self.pre_seconds > 0 and (
                not self.pre_edge > 0 or self.pre_substeps < 1 or self.pre_iterations < 1)):
            raise ValueError("pre_seconds must be >= 0; pre_edge, pre_substeps and "
                             "pre_iterations positive")


@dataclass
class DrapeResult:
    """A finished drape: `positions` (N, 3) float64 cm for `box`'s vertices.

    `initial` (N, 3) cm the positions the simulation started from; `sim_seconds` the
    simulated time actually run; `wall_seconds` the time spent simulating (setup
    excluded, in `setup_seconds`); `settled`: stopped early because < settle_share of
    vertices still moved; `moving_share` the share still moving at the last frame;
    `exploded`: a non-finite position appeared (the run stopped there); `quality` the
    filter's verdict when a body was given.
    """

    box: BoxMesh
    positions: np.ndarray
    initial: np.ndarray
    sim_seconds: float
    wall_seconds: float
    setup_seconds: float
    frames: int
    settled: bool
    moving_share: float
    exploded: bool = False
    pushed_out: int = 0
    quality: QualityReport | None = None
    timings: dict[str, float] = field(default_factory=dict)

    def mesh(self):
        """The draped welded mesh as a `trimesh.Trimesh` (cm), panel id per vertex/face."""
        m = self.box.to_trimesh(self.positions)
        m.vertex_attributes["panel_id"] = self.box.panel_id
        m.face_attributes["panel_id"] = self.box.face_panel
        return m

    def save(self, path: str | os.PathLike) -> None:
        """Write the draped mesh (cm) atomically; format from the suffix (.obj, .ply, .glb).

        The vertex order is the box mesh's, so the file can be a later `init_mesh`.
        """
        path = Path(path)
        data = self.box.to_trimesh(self.positions).export(file_type=path.suffix.lstrip(".").lower())
        if isinstance(data, str):
            data = data.encode("utf-8")
        atomic_write_bytes(path, data)


def _as_positions(init_mesh, box: BoxMesh) -> np.ndarray:
    """Initial positions (N, 3) float64 cm from an array or a mesh with `.vertices`."""
    p = np.asarray(getattr(init_mesh, "vertices", init_mesh), dtype=np.float64)
    if p.shape != (box.n_vertices, 3):
        raise DrapeError(f"initial mesh has shape {p.shape}, the box mesh needs "
                         f"({box.n_vertices}, 3): was it made from another pattern or "
                         f"edge length?")
    if not np.isfinite(p).all():
        raise DrapeError("initial mesh has non-finite positions")
    return p.copy()


def load_init_mesh(path: str | os.PathLike, box: BoxMesh) -> np.ndarray:
    """Vertex positions (N, 3) cm of a mesh file written for `box` (same vertex order)."""
    import trimesh

    try:
        m = trimesh.load(os.fspath(path), process=False, force="mesh")
    except Exception as exc:
        raise DrapeError(f"{path}: cannot read mesh ({exc})") from exc
    return _as_positions(m, box)


class _Scene:
    """Newton model, solver and collision pipeline for one box mesh on one body."""

    def __init__(self, box: BoxMesh, body, start: np.ndarray, cfg: DrapeConfig,
                 replay: bool = True):
        init_warp()
        import newton
        import warp as wp
        from newton.solvers import SolverStyle3D, style3d

        self.wp = wp
        builder = newton.ModelBuilder(up_axis=newton.Axis.Y)  # gravity −9.81 m/s² along y
        SolverStyle3D.register_custom_attributes(builder)
        with contextlib.redirect_stdout(io.StringIO()):
            style3d.add_cloth_mesh(
                builder,
                pos=wp.vec3(0.0, 0.0, 0.0),
                rot=wp.quat_identity(),
                vel=wp.vec3(0.0, 0.0, 0.0),
                # Arrays, not lists: Newton makes arrays of them (np.array(..., float/int)),
                # so the values are the same and ~10^5 Python objects are never made.
                vertices=start * CM,
                indices=box.faces.ravel(),
                panel_verts=box.rest_uv() * CM,
                panel_indices=box.panel_faces.ravel(),
                density=cfg.density,
                tri_aniso_ke=wp.vec3(*cfg.stretch_ke),
                edge_aniso_ke=wp.vec3(*cfg.bend_ke),
                particle_radius=cfg.particle_radius * CM,
            )
        bv = np.asarray(body.vertices, dtype=np.float32) * CM
        bf = np.asarray(body.faces, dtype=np.int32).ravel()
        builder.add_shape_mesh(body=-1, mesh=newton.Mesh(bv, bf, compute_inertia=False))
        with contextlib.redirect_stdout(io.StringIO()):
            self.model = builder.finalize(device=cfg.device)
        m = self.model
        m.soft_contact_ke = cfg.contact_ke
        m.soft_contact_kd = cfg.contact_kd
        m.soft_contact_mu = cfg.contact_mu
        with contextlib.redirect_stdout(io.StringIO()):
            self.solver = SolverStyle3D(
                m, config=SolverStyle3D.Config(iterations=cfg.iterations,
                                               linear_iterations=cfg.linear_iterations))
        col = self.solver.collision
        if col is not None and not cfg.self_collision:
            col.stiff_vf = col.stiff_ee = col.stiff_ef = 0.0
            col.refit_bvh = lambda pos: None  # BVHs only serve self-contact
        self.pipeline = newton.CollisionPipeline(m, soft_contact_gap=cfg.contact_gap * CM)
        self.contacts = self.pipeline.contacts()
        self.state0 = m.state()
        self.state1 = m.state()
        self.control = m.control()
        self.dt = 1.0 / cfg.fps / cfg.substeps
        self.substeps = cfg.substeps
        self.replay = replay
        self._graphs: dict[int, object] = {}
        self._frames = 0

    def frame(self) -> None:
        """Advance one frame: collision detection, then `substeps` solver steps; after the
        first, replayed from a captured graph when `replay` (the same positions bit for bit,
        `replay.frame_graph`)."""
        graph = None
        if self.replay and self._frames > 0:
            graph = frame_graph(self.wp, self.model.device, self._graphs, self.state0,
                                self._record)
        if graph is None:
            self._advance()
        else:
            self.wp.capture_launch(graph)
            if self.substeps % 2:
                self.state0, self.state1 = self.state1, self.state0
        self._frames += 1

    def _advance(self) -> None:
        self.pipeline.collide(self.state0, self.contacts)
        for _ in range(self.substeps):
            self.state0.clear_forces()
            self.solver.step(self.state0, self.state1, self.control, self.contacts, self.dt)
            self.state0, self.state1 = self.state1, self.state0

    def _record(self) -> None:
        """Record one frame under a capture: nothing runs, so the states stay as they were."""
        states = self.state0, self.state1
        try:
            self._advance()
        finally:
            self.state0, self.state1 = states

    def positions(self) -> np.ndarray:
        """Current positions (N, 3) float64 cm (a copy)."""
        return self.state0.particle_q.numpy().astype(np.float64) / CM


def simulate(box: BoxMesh, body, start: np.ndarray | None = None,
             config: DrapeConfig | None = None, progress: ProgressCallback | None = None,
             cancel: CancelCallback | None = None,
             signed_distance: SignedDistance | None = None, replay: bool = True
             ) -> DrapeResult:
    """Drape `box` on `body` (trimesh, cm) from `start` (N, 3) cm (default: box.vertices).

    Returns positions (N, 3) cm; no quality check (see `drape_pattern`). Raises
    DrapeCancelled when `cancel()` turns True (polled every frame). `replay`: frames after
    the first from a captured Warp graph (bit for bit the plain frames, `_Scene.frame`).
    """
    cfg = config or DrapeConfig()
    cfg.validate()
    t0 = time.perf_counter()
    start = box.vertices.copy() if start is None else _as_positions(start, box)
    pushed = 0
    if cfg.push_out:
        sdf = signed_distance if isinstance(signed_distance, MeshSignedDistance) else \
            MeshSignedDistance.from_trimesh(body)
        start, pushed = push_outside(start, sdf, cfg.particle_radius)
    try:
        scene = _Scene(box, body, start, cfg, replay=replay)
    except (ValueError, RuntimeError, AttributeError) as exc:  # Newton/Warp set-up errors
        raise DrapeError(f"cannot set up the cloth simulation: {exc}") from exc
    setup = time.perf_counter() - t0

    n_frames = max(1, int(round(cfg.sim_seconds * cfg.fps)))
    min_frames = int(round(cfg.min_seconds * cfg.fps))
    still = cfg.settle_speed / cfg.fps  # cm per frame
    prev = scene.positions()
    settled = exploded = False
    moving = 1.0
    frames = 0
    t1 = time.perf_counter()
    for f in range(n_frames):
        if cancel is not None and cancel():
            raise DrapeCancelled("drape cancelled")
        scene.frame()
        frames = f + 1
        cur = scene.positions()
        if not np.isfinite(cur).all():
            exploded = True
            prev = cur
            break
        moving = float(np.mean(np.linalg.norm(cur - prev, axis=1) > still))
        prev = cur
        if progress is not None:
            progress(frames / n_frames, f"t={frames / cfg.fps:.2f}s moving={moving:.1%}")
        if frames >= min_frames and moving < cfg.settle_share:
            settled = True
            break
    wall = time.perf_counter() - t1
    if progress is not None:
        progress(1.0, "settled" if settled else ("exploded" if exploded else "done"))
    return DrapeResult(box=box, positions=prev, initial=start, sim_seconds=frames / cfg.fps,
                       wall_seconds=wall, setup_seconds=setup, frames=frames,
                       settled=settled, moving_share=moving, exploded=exploded,
                       pushed_out=pushed,
                       timings={"setup_s": setup, "sim_s": wall,
                                "s_per_sim_s": wall / max(frames / cfg.fps, 1e-9)})


def drape_pattern(pattern: SewingPattern, body=None, init_mesh=None,
                  sim_seconds: float | None = None, config: DrapeConfig | None = None,
                  edge_length: float = DEFAULT_EDGE_LENGTH,
                  progress: ProgressCallback | None = None,
                  cancel: CancelCallback | None = None,
                  signed_distance: SignedDistance | None = None,
                  thresholds: QualityThresholds | None = None,
                  check: bool = True) -> DrapeResult:
    """Box-mesh, drape and quality-check a pattern on a body (trimesh, cm; default the
    project body). `init_mesh` (N, 3) cm, a mesh or a mesh file: start there for a short refine
    (without `config`: `refine.refine_config()`, ≤ 1.5 s at 30 fps, stopping at rest).
    Returns a DrapeResult with `.quality` when `check`."""
    if body is None:
        from ..body import load_body  # the project's T-pose body

        body = load_body(kind="collision")
    cfg = dataclasses.replace(config) if config is not None else DrapeConfig()
    if init_mesh is not None and config is None:  # starting near rest: the short schedule
        from .refine import refine_config

        cfg = refine_config()
    if sim_seconds is not None:
        cfg.sim_seconds = float(sim_seconds)
    box = build_box_mesh(pattern, edge_length=edge_length)
    sdf = signed_distance
    if sdf is None:
        sdf = MeshSignedDistance.from_trimesh(body)
    start: np.ndarray | None
    if isinstance(init_mesh, (str, os.PathLike)):
        start = load_init_mesh(init_mesh, box)
    else:
        start = None if init_mesh is None else _as_positions(init_mesh, box)
    reference = None  # the quality check measures slides and jumps from the start ...
    pre_timings: dict[str, float] = {}
    main_progress = progress
    if start is None and cfg.pre_seconds > 0:
        t0 = time.perf_counter()
        start = _predraped_start(pattern, box, body, cfg, progress, cancel,
                                 sdf if isinstance(sdf, MeshSignedDistance) else None)
        pre_timings = {"predrape_s": time.perf_counter() - t0,
                       "predrape_ok": float(start is not None)}
        if start is not None:
            reference = box.vertices  # ... or, after a pre-drape, from the placement
        main_progress = _progress_span(progress, _PRE_SHARE, 1.0)
    result = simulate(box, body, start=start, config=cfg, progress=main_progress,
                      cancel=cancel, signed_distance=sdf)
    result.timings.update(pre_timings)
    if check:
        result.quality = check_drape(box, result.positions,
                                     reference=result.initial if reference is None else reference,
                                     signed_distance=sdf, thresholds=thresholds,
                                     settled=result.settled)
    return result


_PRE_SHARE = 0.3  # share of the progress bar the pre-drape takes


def _progress_span(progress: ProgressCallback | None, lo: float, hi: float
                   ) -> ProgressCallback | None:
    """`progress` with its fraction mapped into [lo, hi] (a stage of a longer drape)."""
    if progress is None:
        return None
    return lambda f, msg: progress(lo + (hi - lo) * f, msg)


def _predraped_start(pattern: SewingPattern, box: BoxMesh, body, cfg: DrapeConfig,
                     progress: ProgressCallback | None, cancel: CancelCallback | None,
                     sdf: MeshSignedDistance | None = None) -> np.ndarray | None:
    """Fine start positions (N, 3) cm from a coarse VBD pre-drape, or None (start from
    the placement) when the coarse mesh or its solve fails."""
    from .predrape import predrape
    from .transfer import init_from_readout, readout_from_box

    try:
        coarse = build_box_mesh(pattern, edge_length=cfg.pre_edge)
        pos = predrape(coarse, body, cfg, progress=_progress_span(progress, 0.0, _PRE_SHARE),
                       cancel=cancel, signed_distance=sdf)
    except (ValueError, RuntimeError, FloatingPointError):
        return None
    return init_from_readout(box, readout_from_box(coarse, pos))
