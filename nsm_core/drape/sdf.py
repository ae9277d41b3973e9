"""Signed distance to a closed triangle mesh (the body) with Warp's mesh BVH, in cm."""

from __future__ import annotations

import contextlib
import io
from collections.abc import Callable

import numpy as np

SignedDistance = Callable[[np.ndarray], np.ndarray]
"""points (N, 3) cm → signed distance (N,) cm, negative inside the body."""

_warp_ready = False


def init_warp() -> None:
    """Import and initialise Warp once, quietly."""
    global _warp_ready
    if _warp_ready:
        return
    import warp as wp

    wp.config.quiet = True
    wp.config.log_level = max(wp.config.log_level, 30)  # no per-module load timings
    with contextlib.redirect_stdout(io.StringIO()):
        wp.init()
    _warp_ready = True


_kernel = None


def _get_kernel():
    """The Warp kernel (compiled once, cached in ~/.cache/warp)."""
    global _kernel
    if _kernel is None:
        import warp as wp

        @wp.kernel
        def _sdf_kernel(mesh: wp.uint64, pts: wp.array[wp.vec3], max_dist: float,
                        out: wp.array[float], closest: wp.array[wp.vec3]):
            tid = wp.tid()
            p = pts[tid]
            q = wp.mesh_query_point_sign_winding_number(mesh, p, max_dist)
            if q.result:
                c = wp.mesh_eval_position(mesh, q.face, q.u, q.v)
                out[tid] = q.sign * wp.length(p - c)
                closest[tid] = c
            else:
                out[tid] = max_dist
                closest[tid] = p

        _kernel = _sdf_kernel
    return _kernel


class MeshSignedDistance:
    """Callable signed distance of a closed mesh: points (N, 3) cm → (N,) cm, < 0 inside.

    The sign comes from the generalised winding number, so small holes in the body do not
    flip it. Points farther than `max_dist` cm report +max_dist.
    """

    def __init__(self, vertices: np.ndarray, faces: np.ndarray, max_dist: float = 1.0e4,
                 device: str = "cpu"):
        init_warp()
        import warp as wp

        self.device = device
        self.max_dist = float(max_dist)
        self._points = wp.array(np.asarray(vertices, dtype=np.float32), dtype=wp.vec3,
                                device=device)
        self._indices = wp.array(np.asarray(faces, dtype=np.int32).ravel(), dtype=wp.int32,
                                 device=device)
        self._mesh = wp.Mesh(points=self._points, indices=self._indices,
                             support_winding_number=True)

    @classmethod
    def from_trimesh(cls, body, **kw) -> MeshSignedDistance:
        """From a `trimesh.Trimesh` body in cm."""
        return cls(np.asarray(body.vertices), np.asarray(body.faces), **kw)

    def query(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Signed distance (N,) cm and closest surface point (N, 3) cm of points (N, 3) cm."""
        import warp as wp

        p = np.asarray(points, dtype=np.float32).reshape(-1, 3)
        if len(p) == 0:
            return np.zeros(0), np.zeros((0, 3))
        pts = wp.array(p, dtype=wp.vec3, device=self.device)
        out = wp.zeros(len(p), dtype=float, device=self.device)
        closest = wp.zeros(len(p), dtype=wp.vec3, device=self.device)
        wp.launch(_get_kernel(), dim=len(p), inputs=[self._mesh.id, pts, self.max_dist],
                  outputs=[out, closest], device=self.device)
        return out.numpy().astype(np.float64), closest.numpy().astype(np.float64)

    def __call__(self, points: np.ndarray) -> np.ndarray:
        """Signed distance (N,) float64 cm of points (N, 3) cm; negative inside."""
        return self.query(points)[0]


def push_outside(points: np.ndarray, sdf: MeshSignedDistance, clearance: float
                 ) -> tuple[np.ndarray, int]:
    """Points (N, 3) cm with any closer than `clearance` cm moved out along the surface
    normal to `clearance` outside; returns the new points and how many moved."""
    p = np.asarray(points, dtype=np.float64).copy()
    d, c = sdf.query(p)
    bad = np.nonzero(d < clearance)[0]
    if len(bad) == 0:
        return p, 0
    delta = p[bad] - c[bad]
    n = delta / np.maximum(np.linalg.norm(delta, axis=1, keepdims=True), 1e-12)
    n *= np.sign(d[bad])[:, None]  # points outward for inside points too
    on_surface = np.abs(d[bad]) < 1e-9
    n[on_surface] = 0.0
    p[bad] = c[bad] + n * clearance
    return p, int(len(bad))
