"""The readout's safety net: body clearance, spike repair and smooth shading normals.

Whatever the decoder predicts, a mesh should leave the pipeline outside the body, without
spikes at hems and outlines, and with normals that do not crease at closed seams.

- **Clearance** (`push_clear`): every vertex within a band of the body moves out along
  the gradient of the body's signed-distance grid to a remapped distance
  (`remap_distance`): unchanged beyond `CLEARANCE_CM` + `BAND_CM`, never below
  `CLEARANCE_CM` inside it, monotone and C¹. The push is a smooth function of position,
  so the vertices beside a pushed patch move with it and the push fades to nothing at
  the band's edge: no dent, no crease. A few gradient steps catch what the first left
  short, which makes the rule exact.
- **Spike repair** (`repair_spikes`): a draped garment stretches its pattern only a few
  per cent, so a vertex whose edges are all far longer in 3D than in the 2D pattern is a
  decoder outlier (typically an outline vertex read from an extrapolated map). It is put
  back where the affine fit of its sound neighbours (3D against pattern cm) puts it.
- **Normals** (`smooth_normals`): area-weighted face normals summed over every group of
  coincident seam vertices, so both sides of a closed seam shade alike.

Everything works on flat arrays (no mesh adjacency to build), so it costs about a
millisecond per live mesh.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .lru import LRU

CLEARANCE_CM = 0.3  # every output vertex at least this far outside the body
AIM_MARGIN_CM = 0.05  # deep inside, vertices land this far beyond the clearance
BAND_CM = 0.7  # the push fades out this far beyond the clearance
SPIKE_STRETCH = 2.0  # 3D ÷ 2D length of an edge beyond which it counts as overstretched
SPIKE_SLACK_CM = 0.5  # ... and by more than this, so millimetre edges are not flagged
REPAIR_PASSES = 8  # spike repair passes (a spike a few vertices wide needs more than one)
REPAIR_PATIENCE = 2  # passes without fewer overstretched edges before giving up
SPIKE_MEDIAN_FACTOR = 3.5  # an edge this many median edges long is a spike unless 2D says so


@dataclass
class SafetyReport:
    """What the safety net did to one mesh: vertices inside the body (`inside_before`,
    signed distance < 0) and closer than the clearance (`close_before`) before it, pushed
    (`pushed`), the largest move (cm), the spikes repaired, and its milliseconds."""

    inside_before: int = 0
    close_before: int = 0
    pushed: int = 0
    max_push_cm: float = 0.0
    repaired: int = 0
    ms: float = 0.0

    def to_dict(self) -> dict[str, float]:
        """JSON-friendly copy."""
        return dict(self.__dict__)


class GridField:
    """Fast trilinear read-back of an `SDFGrid` (the same values) with its analytic gradient.

    One gather of the eight corners per point through flat indices: about 2.5× faster than
    `SDFGrid.__call__`, which matters at a budget of a couple of milliseconds per mesh.
    """

    def __init__(self, grid):
        self.origin = np.asarray(grid.origin, dtype=np.float64)
        self.spacing = float(grid.spacing)
        values = np.ascontiguousarray(grid.values, dtype=np.float32)
        _, ny, nz = values.shape
        self._shape = np.asarray(values.shape)
        self._flat = values.ravel()
        self._strides = np.array([ny * nz, nz, 1])
        self._corners = np.array([dx * ny * nz + dy * nz + dz
                                  for dx in (0, 1) for dy in (0, 1) for dz in (0, 1)])
        self._upper = self.origin + self.spacing * (self._shape - 1)

    def __call__(self, points: np.ndarray) -> np.ndarray:
        """Signed distance (N,) float64 cm at points (N, 3) cm (as `SDFGrid.__call__`)."""
        return self.query(points)[0]

    def query(self, points: np.ndarray, gradient: bool = False
              ) -> tuple[np.ndarray, np.ndarray | None]:
        """(signed distance (N,) cm, its gradient (N, 3) inside the grid box or None);
        NaN for non-finite points (a broken prediction is left for the caller to see)."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        broken = np.asarray(~np.isfinite(p).all(axis=1))
        if broken.any():
            p = np.where(broken[:, None], self.origin, p)
        c = np.clip(p, self.origin, self._upper)
        g = (c - self.origin) / self.spacing
        i0 = np.minimum(g.astype(np.int64), self._shape - 2)
        t = g - i0
        v = self._flat[(i0 @ self._strides)[:, None] + self._corners]  # (N, 8), x-major
        tx, ty, tz = t[:, 0:1], t[:, 1:2], t[:, 2]
        dx4 = v[:, 4:] - v[:, :4]
        vx = v[:, :4] + dx4 * tx  # (N, 4) over (y, z)
        dy2 = vx[:, 2:] - vx[:, :2]
        vy = vx[:, :2] + dy2 * ty  # (N, 2) over z
        dz = vy[:, 1] - vy[:, 0]
        d = (vy[:, 0] + dz * tz).astype(np.float64)
        off = p - c
        if off.any():
            d += np.linalg.norm(off, axis=1)
        d[broken] = np.nan
        if not gradient:
            return d, None
        dxy = dx4[:, :2] + (dx4[:, 2:] - dx4[:, :2]) * ty
        gx = dxy[:, 0] + (dxy[:, 1] - dxy[:, 0]) * tz
        gy = dy2[:, 0] + (dy2[:, 1] - dy2[:, 0]) * tz
        g = np.stack([gx, gy, dz], axis=1).astype(np.float64) / self.spacing
        g[broken] = np.nan
        return d, g


_FIELD: list[GridField] = []


def body_field() -> GridField:
    """The body's signed-distance grid as a `GridField` (built once)."""
    if not _FIELD:
        from .body import body_sdf_grid

        _FIELD.append(GridField(body_sdf_grid()))
    return _FIELD[0]


def _query(sdf, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(distance (N,) cm, unit outward direction (N, 3)) of any signed-distance callable;
    central differences over half a grid cell where it has no analytic gradient, (0, 1, 0)
    where the field is flat."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if isinstance(sdf, GridField):
        d, g = sdf.query(p, gradient=True)
        assert g is not None  # asked for
    else:
        h = 0.5 * float(getattr(sdf, "spacing", 1.0))
        n = len(p)
        probes = np.concatenate([p + o for o in np.eye(3) * h] + [p - o for o in np.eye(3) * h])
        dd = sdf(probes).reshape(2, 3, n)
        d, g = sdf(p), (dd[0] - dd[1]).T / (2 * h)
    return d, _unit(g)


def _unit(g: np.ndarray) -> np.ndarray:
    """Gradients (N, 3) as unit vectors; (0, 1, 0) where the field is flat."""
    norm = np.linalg.norm(g, axis=1, keepdims=True)
    out = g / np.maximum(norm, 1e-12)
    out[norm[:, 0] < 1e-6] = (0.0, 1.0, 0.0)
    return out


def sdf_gradient(sdf, points: np.ndarray) -> np.ndarray:
    """Unit outward direction (N, 3) of a signed distance at points (N, 3) cm."""
    return _query(sdf, points)[1]


_GROUPS: LRU[SeamGroups] = LRU(16)


@dataclass(frozen=True)
class SeamGroups:
    """Stitched vertices `members` (M,) and the group `group` (M,) each belongs to: the two
    sides of a closed seam, three or four where panels meet at a corner."""

    members: np.ndarray
    group: np.ndarray

    @staticmethod
    def of(pairs: np.ndarray | None) -> SeamGroups:
        """Groups joined through stitched vertex pairs (K, 2) (memoised: a drag keeps them)."""
        if pairs is None or len(pairs) == 0:
            empty = np.zeros(0, dtype=np.int64)
            return SeamGroups(empty, empty)
        pairs = np.ascontiguousarray(pairs, dtype=np.int64)
        return _GROUPS.get((pairs.shape, pairs.tobytes()), lambda: SeamGroups._build(pairs))

    @staticmethod
    def _build(pairs: np.ndarray) -> SeamGroups:
        from scipy.sparse import coo_matrix
        from scipy.sparse.csgraph import connected_components

        members, local = np.unique(np.asarray(pairs), return_inverse=True)
        local = local.reshape(-1, 2)
        m = len(members)
        graph = coo_matrix((np.ones(len(local)), (local[:, 0], local[:, 1])), shape=(m, m))
        _, group = connected_components(graph, directed=False)
        return SeamGroups(members, group)

    def mean(self, values: np.ndarray) -> None:
        """Give every member its group's mean of `values` (V, C), in place."""
        if len(self.members) == 0:
            return
        x = values[self.members]
        cnt = np.bincount(self.group)
        sums = np.stack([np.bincount(self.group, weights=x[:, k]) for k in range(x.shape[1])],
                        axis=1)
        values[self.members] = sums[self.group] / cnt[self.group, None]

    def sum(self, values: np.ndarray) -> None:
        """Give every member its group's sum of `values` (V, C), in place."""
        if len(self.members) == 0:
            return
        x = values[self.members]
        sums = np.stack([np.bincount(self.group, weights=x[:, k]) for k in range(x.shape[1])],
                        axis=1)
        values[self.members] = sums[self.group]


def remap_distance(d: np.ndarray, clearance: float = CLEARANCE_CM, band: float = BAND_CM,
                   margin: float = AIM_MARGIN_CM) -> np.ndarray:
    """Target signed distance (N,) cm for distances `d` (N,) cm: unchanged beyond
    clearance + band; below it an exponential that meets the identity with slope 1 and
    tends to clearance + margin deep inside — monotone, so the order of layers along the
    normal is kept, and C¹, so the push fades without a crease."""
    d = np.asarray(d, dtype=np.float64)
    top = clearance + band
    soft = band - margin
    return np.where(d < top, clearance + margin + soft * np.exp((np.minimum(d, top) - top) / soft),
                    d)


def push_clear(vertices: np.ndarray, clearance: float = CLEARANCE_CM, sdf=None,
               band: float = BAND_CM, report: SafetyReport | None = None) -> np.ndarray:
    """Vertices (V, 3) cm moved so that every one is ≥ `clearance` cm outside the body.

    Each vertex within `clearance + band` of the body moves along the distance gradient to
    the distance `remap_distance` gives it: a smooth function of where the vertex is, so a
    pushed patch and the vertices around it move together, the push fading to nothing at
    the band's edge. Vertices that coincide (a closed seam) move alike. What the gradient
    step leaves short is projected out directly. `sdf`: a `GridField` or any callable
    points (N, 3) cm → (N,) cm, negative inside (default the body's grid).
    """
    sdf = body_field() if sdf is None else sdf
    v = np.array(vertices, dtype=np.float64)
    rep = report if report is not None else SafetyReport()
    if isinstance(sdf, GridField):  # one read-back gives the gradient too
        d, grad = sdf.query(v, gradient=True)
    else:
        d, grad = sdf(v), None
    rep.inside_before = int((d < 0).sum())
    rep.close_before = int((d < clearance).sum())
    if rep.close_before == 0:
        return v
    near = np.nonzero(d < clearance + band)[0]
    start = v[near].copy()
    if grad is None:
        dn, g = _query(sdf, v[near])
    else:
        dn, g = d[near], _unit(grad[near])
    v[near] += (remap_distance(dn, clearance, band) - dn)[:, None] * g
    idx = near
    d = sdf(v[idx])
    # The gradient of a sampled field is only locally right (a curved patch, where two body
    # parts meet at the armpit or crotch): step again, aiming a little further each time.
    for k in range(12):
        short = d < clearance
        if not short.any():
            break
        idx = idx[short]
        dd, gg = _query(sdf, v[idx])
        v[idx] += np.maximum(clearance + AIM_MARGIN_CM * (k + 2) - dd, 0.0)[:, None] * gg
        d = sdf(v[idx])
    delta = np.linalg.norm(v[near] - start, axis=1)
    rep.pushed = int((delta > 1e-9).sum())
    rep.max_push_cm = float(delta.max()) if len(delta) else 0.0
    return v


def clearance_of(vertices: np.ndarray, sdf=None) -> np.ndarray:
    """Signed distance (V,) cm of vertices (V, 3) cm to the body (negative inside)."""
    sdf = body_field() if sdf is None else sdf
    return sdf(np.asarray(vertices, dtype=np.float64))


def repair_spikes(vertices: np.ndarray, uv: np.ndarray, panel_edges: np.ndarray,
                  pairs: np.ndarray | None = None, stretch: float = SPIKE_STRETCH,
                  slack: float = SPIKE_SLACK_CM, report: SafetyReport | None = None,
                  groups: SeamGroups | None = None, rest: np.ndarray | None = None
                  ) -> np.ndarray:
    """Vertices (V, 3) cm with outlier vertices put back on their neighbourhood.

    `uv` (V, 2) panel-local pattern cm, `panel_edges` (E, 2) edges inside one panel each
    (their 2D length is meaningful), `pairs` (K, 2) stitched vertex pairs (kept together,
    or their `groups`). A vertex is an outlier when most of its edges are longer in 3D than
    `stretch` × their pattern length + `slack` cm; it takes the position the least-squares
    affine map (uv → 3D) of its sound neighbours gives its uv, or their mean when they are
    too few. `rest` (E,) the edges' pattern lengths, cm, when the caller has them.
    """
    v = np.array(vertices, dtype=np.float64)
    e = np.asarray(panel_edges, dtype=np.int64).reshape(-1, 2)
    if len(e) == 0:
        return v
    n = len(v)
    if rest is None:
        d2 = uv[e[:, 0]] - uv[e[:, 1]]
        rest = np.sqrt(np.einsum("ij,ij->i", d2, d2))
    rest = np.asarray(rest, dtype=np.float64)
    # Overstretched: beyond `stretch` × its pattern length, or (the max-edge rule) beyond
    # SPIKE_MEDIAN_FACTOR × the median pattern edge while stretched by a quarter or more.
    limit = np.minimum(stretch * rest + slack,
                       np.maximum(SPIKE_MEDIAN_FACTOR * np.median(rest), 1.25 * rest + slack)) ** 2
    fixed = np.zeros(n, dtype=bool)
    deg = src = dst = None
    # A spike often spans a few vertices (one bad texel feeds four bilinear lookups): each
    # pass rebuilds the outliers that have sound neighbours, the next the ones inside.
    d3 = v[e[:, 0]] - v[e[:, 1]]
    over = np.einsum("ij,ij->i", d3, d3) > limit
    left, stalled = int(over.sum()), 0
    for _ in range(REPAIR_PASSES):
        if not left:
            break
        if deg is None:  # only meshes with a spike pay for the adjacency
            groups = groups if groups is not None else SeamGroups.of(pairs)
            deg = np.bincount(e.ravel(), minlength=n)
            src = np.concatenate([e[:, 0], e[:, 1]])
            dst = np.concatenate([e[:, 1], e[:, 0]])
        bad_deg = np.bincount(e[over].ravel(), minlength=n)
        outlier = (bad_deg * 2 > deg) & (deg > 0)
        # An overstretched edge whose ends both look sound still has a culprit: the end
        # with the larger share of overstretched edges.
        oe = e[over]
        cand = oe[~outlier[oe[:, 0]] & ~outlier[oe[:, 1]]]
        if len(cand):
            share = bad_deg / np.maximum(deg, 1)
            outlier[np.where(share[cand[:, 0]] >= share[cand[:, 1]], cand[:, 0],
                             cand[:, 1])] = True
        assert src is not None and dst is not None and groups is not None  # set above
        done = _rebuild(v, uv, outlier, src, dst)
        if not done.any():
            break
        fixed |= done
        if len(groups.members) and done[groups.members].any():
            # a rebuilt stitched vertex takes its group along (mean of the rebuilt members)
            m, g = groups.members, groups.group
            w = done[m].astype(np.float64)
            cnt = np.bincount(g, weights=w)
            hit = cnt[g] > 0
            mean = np.stack([np.bincount(g, weights=w * v[m, k]) for k in range(3)], axis=1)
            v[m[hit]] = mean[g[hit]] / cnt[g[hit], None]
            done[m[hit]] = True
        # only the edges of moved vertices can change; stop when a pass gains nothing
        touched = done[e[:, 0]] | done[e[:, 1]]
        d3 = v[e[touched, 0]] - v[e[touched, 1]]
        over[touched] = np.einsum("ij,ij->i", d3, d3) > limit[touched]
        now = int(over.sum())
        stalled = stalled + 1 if now >= left else 0
        if stalled >= REPAIR_PATIENCE:  # what is left has no sound neighbours
            break
        left = now
    if report is not None:
        report.repaired = int(fixed.sum())
    return v


def _rebuild(v: np.ndarray, uv: np.ndarray, outlier: np.ndarray, src: np.ndarray,
             dst: np.ndarray) -> np.ndarray:
    """Move each outlier with sound neighbours (directed edges src → dst) to their affine
    fit (uv → 3D) at its uv, in place (all outliers at once: weighted normal equations,
    3 × 3 per vertex); returns which vertices moved (V,) bool."""
    keep = outlier[src] & ~outlier[dst]
    src, dst = src[keep], dst[keep]
    done = np.zeros(len(v), dtype=bool)
    if not len(src):
        return done
    bad, slot = np.unique(src, return_inverse=True)
    k = len(bad)
    a = np.c_[uv[dst] - uv[src], np.ones(len(src))]  # (M, 3) neighbour offsets in 2D, 1
    ata = np.zeros((k, 3, 3))
    atb = np.zeros((k, 3, 3))
    np.add.at(ata, slot, a[:, :, None] * a[:, None, :])
    np.add.at(atb, slot, a[:, :, None] * v[dst][:, None, :])
    count = np.bincount(slot, minlength=k)
    mean = np.stack([np.bincount(slot, weights=v[dst, c], minlength=k) for c in range(3)],
                    axis=1) / count[:, None]
    # the fit's constant term is the position at the vertex's own uv; too few or collinear
    # neighbours (a badly conditioned system) fall back to their mean
    ok = (count >= 3) & (np.linalg.det(ata) > 1e-6 * np.einsum("kii->k", ata) ** 3 + 1e-12)
    fit = mean.copy()
    if ok.any():
        fit[ok] = np.linalg.solve(ata[ok], atb[ok])[:, 2, :]
    v[bad] = fit
    done[bad] = True
    return done


def smooth_normals(vertices: np.ndarray, faces: np.ndarray, pairs: np.ndarray | None = None,
                   groups: SeamGroups | None = None) -> np.ndarray:
    """Unit vertex normals (V, 3): area-weighted face normals, summed over each group of
    stitched vertices (`pairs` (K, 2) or their `groups`) so a closed seam shades smoothly;
    (0, 0, 1) where no face has area."""
    v = np.asarray(vertices, dtype=np.float64)
    f = np.ascontiguousarray(faces, dtype=np.int64)
    n = len(v)
    fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])  # |fn| = 2·area
    flat = f.ravel()
    # three bincounts: about 5× faster than building a sparse incidence matrix, and a drag
    # changes the faces every call, so there is nothing to memoise
    acc = np.stack([np.bincount(flat, weights=np.repeat(fn[:, k], 3), minlength=n)
                    for k in range(3)], axis=1)
    groups = groups if groups is not None else SeamGroups.of(pairs)
    groups.sum(acc)
    norm = np.linalg.norm(acc, axis=1, keepdims=True)
    out = acc / np.maximum(norm, 1e-12)
    out[norm[:, 0] < 1e-12] = (0.0, 0.0, 1.0)
    return out


def safety_net(vertices: np.ndarray, faces: np.ndarray, uv: np.ndarray,
               panel_edges: np.ndarray, pairs: np.ndarray,
               clearance: float | None = CLEARANCE_CM, sdf=None,
               rest: np.ndarray | None = None
               ) -> tuple[np.ndarray, np.ndarray, SafetyReport]:
    """(vertices (V, 3) cm, normals (V, 3), report): spikes repaired, then every vertex
    pushed ≥ `clearance` cm outside the body (None: no push), then smooth normals.

    `faces` (F, 3), `uv` (V, 2) panel-local pattern cm, `panel_edges` (E, 2) edges inside
    one panel each (with their pattern lengths `rest` (E,) cm when known), `pairs` (K, 2)
    stitched vertex pairs whose sides coincide (closed).
    """
    t0 = time.perf_counter()
    rep = SafetyReport()
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    groups = SeamGroups.of(pairs)
    v = repair_spikes(vertices, uv, panel_edges, report=rep, groups=groups, rest=rest)
    if clearance is not None:
        v = push_clear(v, clearance, sdf, report=rep)
    normals = smooth_normals(v, faces, groups=groups)
    rep.ms = (time.perf_counter() - t0) * 1e3
    return v, normals, rep


__all__ = ["CLEARANCE_CM", "SafetyReport", "GridField", "body_field", "SeamGroups",
           "sdf_gradient", "remap_distance", "push_clear", "clearance_of", "repair_spikes",
           "smooth_normals", "safety_net"]
