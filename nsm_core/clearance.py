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
  back where the affine fit of its sound neighbours (3D against pattern cm) puts it. What
  that leaves too long for the max-edge rule (a region stretched as a whole, with no sound
  neighbours to rebuild from) is strain-limited: its edges are shortened to the rule.
- **Normals** (`smooth_normals`): area-weighted face normals summed over every group of
  coincident seam vertices, so both sides of a closed seam shade alike.

Everything works on flat arrays (no mesh adjacency to build), so it costs about two
milliseconds per live mesh (`benchmarks/clearance.py`).
"""

from __future__ import annotations

import math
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
STRAIN_ITERS = 10  # strain-limiting passes over what spike repair leaves overstretched
CULPRIT_FACTOR = 1.5  # an edge with two sound-looking ends is rebuilt beyond this × its limit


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


@dataclass(frozen=True)
class _Band:
    """The grid cells with a corner below some distance: `row` (nx·ny·nz,) int32 of each
    cell in the tables (−1: not in the band); `tables`, four (K, 8) float64: the cells'
    eight corner distances, then each component of their central-difference gradients (so
    a point reads contiguous rows); `nodes` (K, 8) int32 the corners' ids among the
    band's `n_nodes` grid nodes; `low` (K,) each cell's smallest corner."""

    row: np.ndarray
    tables: list[np.ndarray]
    nodes: np.ndarray
    n_nodes: int
    low: np.ndarray  # (K,) float32 each cell's smallest corner, cm


class GridField:
    """Fast trilinear read-back of an `SDFGrid` (the same values) with its analytic gradient,
    and `near`: the distance and a smooth outward direction of the points close to the
    surface, at a cost that goes with how many there are.

    One gather of the eight corners per point through flat indices: about 2.5× faster than
    `SDFGrid.__call__`, which matters at a budget of a couple of milliseconds per mesh.
    """

    def __init__(self, grid):
        self.origin = np.asarray(grid.origin, dtype=np.float64)
        self.spacing = float(grid.spacing)
        values = np.ascontiguousarray(grid.values, dtype=np.float32)
        self._values = values
        _, ny, nz = values.shape
        self._shape = np.asarray(values.shape)
        self._flat = values.ravel()
        self._strides = np.array([ny * nz, nz, 1])
        self._corners = np.array([dx * ny * nz + dy * nz + dz
                                  for dx in (0, 1) for dy in (0, 1) for dz in (0, 1)])
        self._upper = self.origin + self.spacing * (self._shape - 1)
        self._strides_f = self._strides.astype(np.float64)
        self._inv_spacing = 1.0 / self.spacing
        self._inner_q = (self._shape - 1) * (1.0 - 1e-9)  # the last cell's far side, cells
        # the largest change between neighbouring samples per cm: 1 for a true distance
        self.lipschitz = max(float(np.abs(np.diff(values, axis=k)).max(initial=0.0))
                             for k in range(3)) / self.spacing
        self._bands: dict[float, _Band] = {}

    def __call__(self, points: np.ndarray) -> np.ndarray:
        """Signed distance (N,) float64 cm at points (N, 3) cm (as `SDFGrid.__call__`)."""
        return self.query(points)[0]

    def _cells(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(flat index of each point's lower cell corner (N,), its position in the cell
        (N, 3) in [0, 1], its distance beyond the grid box (N,) cm) for finite points."""
        c = np.clip(p, self.origin, self._upper)
        g = (c - self.origin) / self.spacing
        i0 = np.minimum(g.astype(np.int64), self._shape - 2)
        off = p - c
        beyond = np.sqrt(np.einsum("ij,ij->i", off, off)) if off.any() else np.zeros(len(p))
        return i0 @ self._strides, g - i0, beyond

    def _band(self, distance: float) -> _Band:
        """The cells with a corner below `distance` cm (built once per distance)."""
        band = self._bands.get(distance)
        if band is None:
            v = self._values
            nx, ny, nz = v.shape
            low = np.minimum.reduce([v[dx:nx - 1 + dx, dy:ny - 1 + dy, dz:nz - 1 + dz]
                                     for dx in (0, 1) for dy in (0, 1) for dz in (0, 1)])
            lowest = np.full(v.shape, np.inf, dtype=np.float32)  # by lower corner
            lowest[:-1, :-1, :-1] = low
            cells = np.nonzero(lowest.ravel() < distance)[0]
            row = np.full(v.size, -1, dtype=np.int32)
            row[cells] = np.arange(len(cells), dtype=np.int32)
            corners = cells[:, None] + self._corners
            tables = [np.ascontiguousarray(x.ravel()[corners], dtype=np.float32)
                      for x in [v, *np.gradient(v, self.spacing)]]
            node_ids, nodes = np.unique(corners, return_inverse=True)
            band = self._bands[distance] = _Band(row, tables, nodes.reshape(-1, 8)
                                                 .astype(np.int32), len(node_ids),
                                                 lowest.ravel()[cells])
        return band

    def near(self, points: np.ndarray, distance: float
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(indices (M,) of the finite points (N, 3) cm that may lie closer than `distance`
        cm to the surface — every one that does, and some that do not —, their signed
        distance (M,) cm, their unit outward direction (M, 3)).

        A point is looked at only when a corner of its cell is below `distance` (the
        trilinear value never is below its cell's smallest corner, nor is the value beyond
        the box below the box's). The direction is the trilinear blend of the grid's
        central-difference gradients: continuous across cell faces, where the analytic
        gradient of the trilinear field jumps (a patch straddling a cell face would be
        pushed two ways and fold).
        """
        return self._near(points, distance)

    def _near(self, points: np.ndarray, distance: float
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """`near`: `_locate` in `_band(distance)` then `_read`."""
        band = self._band(distance)
        idx, cell, t, beyond = self._locate(points, band)
        d, g, _ = self._read(band, cell, t)
        return idx, d + beyond, g

    def _locate(self, points: np.ndarray, band: _Band
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(indices (M,) of the finite points (N, 3) cm in a cell of `band`, that cell (M,)
        (its row in the band), their positions in it (M, 3) in [0, 1], their distance
        beyond the grid box (M,) cm)."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        if not np.isfinite(p).all():
            keep = np.nonzero(np.isfinite(p).all(axis=1))[0]
            sub, cell, t, beyond = self._locate(p[keep], band)
            return keep[sub], cell, t, beyond
        # in cell units, clipped a hair inside the last cell, so the floor is a valid lower
        # corner (the value there differs by ~1e-9 cm); floats for the flat index: a BLAS
        # product; what lies beyond the box only for the points found
        q = (p - self.origin) * self._inv_spacing
        qc = np.minimum(np.maximum(q, 0.0), self._inner_q)  # np.clip's wrapper costs
        i0 = np.floor(qc)
        cell = band.row[(i0 @ self._strides_f).astype(np.int64)]
        idx = np.nonzero(cell >= 0)[0]
        t = np.take(qc - i0, idx, axis=0)  # np.take: ~2× a fancy-indexed row gather
        if (q != qc).any():
            off = np.take(q - qc, idx, axis=0)
            beyond = self.spacing * np.sqrt(np.einsum("ij,ij->i", off, off))
        else:
            beyond = np.zeros(len(idx))
        return idx, cell[idx], t, beyond

    @staticmethod
    def _read_distance(band: _Band, cell: np.ndarray, t: np.ndarray) -> np.ndarray:
        """The distance (M,) cm of `_read` alone (a quarter of the reads)."""
        w = _trilinear_weights(t.astype(np.float32))
        return np.einsum("mk,mk->m", np.take(band.tables[0], cell, axis=0), w).astype(np.float64)

    @staticmethod
    def _read(band: _Band, cell: np.ndarray, t: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(trilinear distance (M,) cm inside the box, unit direction (M, 3), the corner
        weights (M, 8)) at points in the band's cells `cell` (M,) at in-cell positions `t`
        (M, 3)."""
        w = _trilinear_weights(t.astype(np.float32))
        # per channel a contiguous (M, 8) read and a row dot: broadcasting over the corner
        # axis of an (M, 4, 8) block costs ~3× as much (numpy's inner loops would be 4
        # long); float32, as the grid is (a few 1e-7 cm off float64 interpolation)
        d, gx, gy, gz = [np.einsum("mk,mk->m", np.take(tab, cell, axis=0), w)
                         for tab in band.tables]
        return d.astype(np.float64), _unit(np.stack([gx, gy, gz], axis=1).astype(np.float64)), w

    def query(self, points: np.ndarray, gradient: bool = False
              ) -> tuple[np.ndarray, np.ndarray | None]:
        """(signed distance (N,) cm, its gradient (N, 3) inside the grid box or None);
        NaN for non-finite points (a broken prediction is left for the caller to see)."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        broken = np.asarray(~np.isfinite(p).all(axis=1))
        if broken.any():
            p = np.where(broken[:, None], self.origin, p)
        base, t, beyond = self._cells(p)
        v = self._flat[base[:, None] + self._corners]  # (N, 8), x-major
        tx, ty, tz = t[:, 0:1], t[:, 1:2], t[:, 2]
        dx4 = v[:, 4:] - v[:, :4]
        vx = v[:, :4] + dx4 * tx  # (N, 4) over (y, z)
        dy2 = vx[:, 2:] - vx[:, :2]
        vy = vx[:, :2] + dy2 * ty  # (N, 2) over z
        dz = vy[:, 1] - vy[:, 0]
        d = (vy[:, 0] + dz * tz).astype(np.float64) + beyond
        d[broken] = np.nan
        if not gradient:
            return d, None
        dxy = dx4[:, :2] + (dx4[:, 2:] - dx4[:, :2]) * ty
        gx = dxy[:, 0] + (dxy[:, 1] - dxy[:, 0]) * tz
        gy = dy2[:, 0] + (dy2[:, 1] - dy2[:, 0]) * tz
        g = np.stack([gx, gy, dz], axis=1).astype(np.float64) / self.spacing
        g[broken] = np.nan
        return d, g


def _trilinear_weights(t: np.ndarray) -> np.ndarray:
    """Weights (N, 8) of a cell's corners (x-major, as `GridField._corners`) at in-cell
    positions t (N, 3) in [0, 1]."""
    tx, ty, tz = t[:, 0], t[:, 1], t[:, 2]
    ux, uy, uz = 1 - tx, 1 - ty, 1 - tz
    w = np.empty((len(tx), 8), dtype=t.dtype)
    for k, wxy in enumerate((ux * uy, ux * ty, tx * uy, tx * ty)):
        w[:, 2 * k] = wxy * uz
        w[:, 2 * k + 1] = wxy * tz
    return w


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
    norm = np.sqrt(np.einsum("ij,ij->i", g, g))  # a row dot: ~3× np.linalg.norm(axis=1)
    out = g / np.maximum(norm, 1e-12)[:, None]
    out[norm < 1e-6] = (0.0, 1.0, 0.0)
    return out


def sdf_gradient(sdf, points: np.ndarray) -> np.ndarray:
    """Unit outward direction (N, 3) of a signed distance at points (N, 3) cm."""
    return _query(sdf, points)[1]


_GROUPS: LRU[SeamGroups] = LRU(16)
_LIMITS: LRU[tuple[np.ndarray, np.ndarray]] = LRU(4)  # `_spike_limits` per pattern lengths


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
        members, local = np.unique(pairs, return_inverse=True)
        a, b = local.reshape(-1, 2).T
        # Label propagation: every member takes the smallest label of its pairs until
        # none changes — groups are 2–4 vertices, so a few rounds (a drag that changes an
        # edge's sample count rebuilds this; scipy's connected_components costs ~4×).
        label = np.arange(len(members))
        while True:
            low = np.minimum(label[a], label[b])
            if (label[a] == low).all() and (label[b] == low).all():
                break
            np.minimum.at(label, a, low)
            np.minimum.at(label, b, low)
        _, group = np.unique(label, return_inverse=True)
        return SeamGroups(members, group.reshape(-1))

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
        x = np.take(values, self.members, axis=0)
        sums = np.stack([np.bincount(self.group, weights=x[:, k]) for k in range(x.shape[1])],
                        axis=1)
        values[self.members] = np.take(sums, self.group, axis=0)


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


def _reach(sdf: GridField, top: float) -> float:
    """The distance (cm) whose band holds the cells with a corner below `top` and those
    sharing a node with them (their corners are at most a cell diagonal, × the grid's
    Lipschitz bound, above the first's)."""
    return top + math.sqrt(3.0) * sdf.spacing * max(sdf.lipschitz, 1.0)


def _grid_moves(v: np.ndarray, clearance: float, band: float, sdf: GridField,
                rep: SafetyReport
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
    """`push_clear`'s first step on a grid: (indices (M,) of the vertices that move, their
    positions (M, 3), step lengths (M,) cm, unit directions (M, 3), distances (M,) cm), or
    None when no vertex is closer than the clearance; fills `rep`'s counts."""
    top = clearance + band
    # The band's cells and those that share a node with them: the first are read, the
    # second only where a shared node moves.
    cells = sdf._band(_reach(sdf, top))
    idx, cell, t, beyond = sdf._locate(v, cells)
    in_core = cells.low[cell] < top
    core = np.nonzero(in_core)[0]
    ccell = cell[core]
    # (np.take for row gathers: ~2× fancy indexing)
    w = _trilinear_weights(np.take(t, core, axis=0).astype(np.float32))
    d = np.einsum("mk,mk->m", np.take(cells.tables[0], ccell, axis=0), w
                  ).astype(np.float64) + beyond[core]
    if not _count_close(d, clearance, rep):
        return None
    need = remap_distance(d, clearance, band) - d  # 0 beyond the band
    pushed = np.nonzero(need > 0)[0]
    nodes = np.take(cells.nodes, ccell, axis=0)  # (M, 8)
    at_node = np.zeros(cells.n_nodes)
    hold = np.take(nodes, pushed, axis=0).ravel()
    np.maximum.at(at_node, hold, np.repeat(need[pushed], 8))
    step = np.einsum("mk,mk->m", at_node[nodes].astype(np.float32), w).astype(np.float64)
    move = np.nonzero(step > 0)[0]
    parts = [(core[move], ccell[move], np.take(w, move, axis=0), step[move], d[move])]
    ring = np.nonzero(~in_core)[0]
    if len(ring):
        rnodes = np.take(cells.nodes, cell[ring], axis=0)
        touched = np.nonzero(at_node[rnodes] @ np.ones(8) > 0)[0]  # ~5× any(axis=1)
        if len(touched):
            ring, rnodes = ring[touched], rnodes[touched]
            rcell = cell[ring]
            wr = _trilinear_weights(np.take(t, ring, axis=0).astype(np.float32))
            dr = np.einsum("mk,mk->m", np.take(cells.tables[0], rcell, axis=0), wr
                           ).astype(np.float64) + beyond[ring]
            sr = np.einsum("mk,mk->m", at_node[rnodes].astype(np.float32), wr
                           ).astype(np.float64)
            m = np.nonzero(sr > 0)[0]
            parts.append((ring[m], rcell[m], np.take(wr, m, axis=0), sr[m], dr[m]))
    sel, mcell, mw, step, d = (np.concatenate(x) if len(parts) > 1 else x[0]
                               for x in zip(*parts, strict=True))
    # the direction only where a vertex moves: the gradient channels' blend
    g = np.stack([np.einsum("mk,mk->m", np.take(tab, mcell, axis=0), mw)
                  for tab in cells.tables[1:]], axis=1).astype(np.float64)
    sel = idx[sel]
    return sel, np.take(v, sel, axis=0), step, _unit(g), d


def _count_close(d: np.ndarray, clearance: float, rep: SafetyReport) -> bool:
    """Fill `rep`'s before-counts from signed distances `d` (N,) cm; True when any vertex
    is closer than `clearance` (the net has work to do)."""
    rep.inside_before = int((d < 0).sum())
    rep.close_before = int((d < clearance).sum())
    return rep.close_before > 0


def push_clear(vertices: np.ndarray, clearance: float = CLEARANCE_CM, sdf=None,
               band: float = BAND_CM, report: SafetyReport | None = None) -> np.ndarray:
    """Vertices (V, 3) cm moved so that every one is ≥ `clearance` cm outside the body.

    Each vertex within `clearance + band` of the body needs to move out to the distance
    `remap_distance` gives it: a smooth function of where the vertex is, so a pushed patch
    and the vertices around it move together, fading to nothing at the band's edge. With
    a `GridField` (the default: the body's grid) the moves are then shared in space: each
    grid node takes the largest move of the vertices in the cells around it and every
    vertex the trilinear blend of its cell's nodes (never less than its own), along the
    field's smooth `near` direction — so layers of cloth that lie close together (a fold,
    the two sides of a seam) move as one instead of being squeezed into each other. What
    the first step leaves short steps again along the gradient, which makes the rule
    exact. `sdf` may also be any callable points (N, 3) cm → (N,) cm, negative inside
    (then each vertex moves by its own need along central differences).
    """
    sdf = body_field() if sdf is None else sdf
    v = np.array(vertices, dtype=np.float64)
    rep = report if report is not None else SafetyReport()
    if isinstance(sdf, GridField):
        moved = _grid_moves(v, clearance, band, sdf, rep)
        if moved is None:
            return v
        idx, start, step, g, d = moved
    else:
        d = sdf(v)
        if not _count_close(d, clearance, rep):
            return v
        step = remap_distance(d, clearance, band) - d  # 0 beyond the band
        idx = np.nonzero(step > 0)[0]
        d, step, start = d[idx], step[idx], v[idx]
        g = _query(sdf, start)[1]
    p = start + step[:, None] * g
    # The direction is only locally right (a curved patch, where two body parts meet at
    # the armpit or crotch): step again along the gradient, aiming a little further each
    # time. A vertex that cannot have landed short is not looked at again: a grid whose
    # neighbouring samples differ by at most L × their spacing has a trilinear field that
    # changes by at most L × the L1 length of a move (a true distance by its length).
    grid = isinstance(sdf, GridField)
    lip = sdf.lipschitz if grid else 1.0
    sub = np.nonzero(d - lip * step * (np.abs(g) @ np.ones(3)) < clearance + 1e-6)[0]
    if grid:  # (a point outside the cells read is ≥ top)
        cells = sdf._band(_reach(sdf, clearance + band))
        hit, cell, t, beyond = sdf._locate(p[sub], cells)
        sub, d = sub[hit], sdf._read_distance(cells, cell, t) + beyond
    else:
        d = sdf(p[sub])
    for k in range(12):
        short = d < clearance + (1e-5 if k == 0 and grid else 0.0)  # the float32 read
        if not short.any():
            break
        sub = sub[short]
        dd, gg = _query(sdf, p[sub])
        p[sub] += np.maximum(clearance + AIM_MARGIN_CM * (k + 2) - dd, 0.0)[:, None] * gg
        d = sdf(p[sub])
    v[idx] = p
    delta = p - start
    delta = np.sqrt(np.einsum("ij,ij->i", delta, delta))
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
    # SPIKE_MEDIAN_FACTOR × the median pattern edge while stretched by a quarter or more
    # (memoised on the pattern lengths: the median alone costs as much as the spike test).
    limit, cap = _LIMITS.get((rest.tobytes(), stretch, slack),
                             lambda: _spike_limits(rest, stretch, slack))
    fixed = np.zeros(n, dtype=bool)
    e0, e1 = e[:, 0], e[:, 1]
    over = _edge_length2(v, e0, e1) > limit
    left, stalled = int(over.sum()), 0
    if left:
        groups = groups if groups is not None else SeamGroups.of(pairs)
    # A spike often spans a few vertices (one bad texel feeds four bilinear lookups): each
    # pass rebuilds the outliers that have sound neighbours, the next the ones inside.
    # A pass reads only the edges of the overstretched edges' ends (`local`, with every
    # edge of the `covered` vertices), gathered again only when the spikes reach further.
    covered = np.zeros(n, dtype=bool)
    local = np.zeros(0, dtype=np.int64)  # edge ids
    for _ in range(REPAIR_PASSES):
        if not left:
            break
        ends = e[over].ravel()
        if not covered[ends].all():
            covered[ends] = True
            local = np.nonzero(covered[e0] | covered[e1])[0]
        le = e[local]
        lover = over[local]
        deg = np.bincount(le.ravel(), minlength=n)
        bad_deg = np.bincount(le[lover].ravel(), minlength=n)
        outlier = (bad_deg * 2 > deg) & (deg > 0)
        # An overstretched edge whose ends both look sound still has a culprit: the end
        # with the larger share of overstretched edges.
        # Only where the edge is clearly too long (beyond CULPRIT_FACTOR × its limit): a
        # marginal one is no spike, and rebuilding an end from its neighbours' fit put it
        # through a layer beside it (a jumpsuit's seam, 2 new crossing edges); what stays
        # too long for the max-edge rule is strain-limited below.
        loc = local[lover]
        oe = le[lover][_edge_length2(v, e0[loc], e1[loc]) > CULPRIT_FACTOR ** 2 * limit[loc]]
        cand = oe[~outlier[oe[:, 0]] & ~outlier[oe[:, 1]]]
        if len(cand):
            share = bad_deg / np.maximum(deg, 1)
            outlier[np.where(share[cand[:, 0]] >= share[cand[:, 1]], cand[:, 0],
                             cand[:, 1])] = True
        assert groups is not None  # set above
        done = _rebuild(v, uv, outlier, np.concatenate([le[:, 0], le[:, 1]]),
                        np.concatenate([le[:, 1], le[:, 0]]))
        if not done.any():
            break
        fixed |= done
        if len(groups.members):
            # a rebuilt stitched vertex takes its group along (mean of the rebuilt members)
            _follow_groups(v, groups, done)
        # only the edges of moved vertices can change; stop when a pass gains nothing
        if covered[done].all():
            touched = local[done[le[:, 0]] | done[le[:, 1]]]
        else:  # a seam partner outside the covered vertices moved along
            touched = np.nonzero(done[e0] | done[e1])[0]
        over[touched] = _edge_length2(v, e0[touched], e1[touched]) > limit[touched]
        now = int(over.sum())
        stalled = stalled + 1 if now >= left else 0
        if stalled >= REPAIR_PATIENCE:  # what is left has no sound neighbours
            break
        left = now
    if left:  # to the max-edge rule only: moving more vertices made more crossings
        long = np.zeros(len(e), dtype=bool)
        sel = np.nonzero(over)[0]  # (the cap is never below the limit)
        long[sel] = _edge_length2(v, e0[sel], e1[sel]) > cap[sel]
        if long.any():
            fixed |= _limit_strain(v, e, long, cap, groups)
    if report is not None:
        report.repaired = int(fixed.sum())
    return v


def _spike_limits(rest: np.ndarray, stretch: float, slack: float
                  ) -> tuple[np.ndarray, np.ndarray]:
    """(squared length (E,) cm² beyond which an edge of pattern length `rest` (E,) cm is
    overstretched, the squared length (E,) that strain limiting shortens it to: that, or
    SPIKE_MEDIAN_FACTOR median pattern edges where longer)."""
    med = SPIKE_MEDIAN_FACTOR * _median(rest)
    limit = np.minimum(stretch * rest + slack, np.maximum(med, 1.25 * rest + slack)) ** 2
    return limit, np.maximum(limit, med * med)


def _limit_strain(v: np.ndarray, e: np.ndarray, over: np.ndarray, limit: np.ndarray,
                  groups: SeamGroups | None, iters: int = STRAIN_ITERS) -> np.ndarray:
    """Shorten the overstretched edges (E,) bool of `e` (E, 2) to their squared length
    `limit` (E,), in place: each pass moves both ends of every such edge half the excess
    (to 1 % inside the limit) towards each other (Jacobi: a vertex takes the mean of its
    corrections); moved stitched vertices then take their group along. Provot's strain
    limiting, for what spike repair leaves: a region stretched as a whole, whose vertices
    have no sound neighbours to rebuild from. Returns which vertices moved (V,) bool."""
    n = len(v)
    moved = np.zeros(n, dtype=bool)
    local = np.nonzero(over)[0]
    seen = np.zeros(n, dtype=bool)
    for _ in range(iters):
        sel = local[over[local]]
        if not len(sel):
            break
        ends = e[sel]
        if not seen[ends].all():  # the edges around every vertex that may move
            seen[ends.ravel()] = True
            local = np.nonzero(seen[e[:, 0]] | seen[e[:, 1]])[0]
        a, b = ends[:, 0], ends[:, 1]
        d = np.take(v, a, axis=0) - np.take(v, b, axis=0)
        length = np.sqrt(np.einsum("ij,ij->i", d, d))
        # aimed 1 % inside the limit: exactly at it, rounding leaves the edge "too long"
        corr = (0.5 * (1.0 - 0.99 * np.sqrt(limit[sel]) / length))[:, None] * d
        # on the moving vertices' own numbering: bincounts over all V cost ~4× as much
        hit, slot = np.unique(ends.T, return_inverse=True)
        slot = slot.reshape(-1)
        cnt = np.bincount(slot, minlength=len(hit))
        shift = np.stack([np.bincount(slot, weights=np.concatenate([-corr[:, k], corr[:, k]]),
                                      minlength=len(hit)) for k in range(3)], axis=1)
        v[hit] += shift / cnt[:, None]
        moved[hit] = True
        over[local] = _edge_length2(v, e[local, 0], e[local, 1]) > limit[local]
    if groups is not None and len(groups.members) and moved.any():
        _follow_groups(v, groups, moved)  # once at the end: each pass would cost ~2×
    return moved


def _follow_groups(v: np.ndarray, groups: SeamGroups, done: np.ndarray) -> None:
    """Every seam group with a `done` (V,) member to the mean of its done members, in
    place (the group stays closed); marks the whole group done."""
    m, g = groups.members, groups.group
    w = done[m].astype(np.float64)
    if not w.any():
        return
    cnt = np.bincount(g, weights=w)
    hit = cnt[g] > 0
    mean = np.stack([np.bincount(g, weights=w * v[m, k]) for k in range(3)], axis=1)
    v[m[hit]] = mean[g[hit]] / cnt[g[hit], None]
    done[m[hit]] = True


def _median(x: np.ndarray) -> float:
    """`np.median` of a 1-D array without its general-case overhead."""
    k = len(x) // 2
    if len(x) % 2:
        return float(np.partition(x, k)[k])
    part = np.partition(x, [k - 1, k])
    return float(0.5 * (part[k - 1] + part[k]))


def _edge_length2(v: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Squared 3D lengths (E,) of the edges a (E,) → b (E,) of vertices v (V, 3), one
    coordinate at a time (a row gather of an (N, 3) array costs ~3× as much)."""
    out = np.zeros(len(a))
    for k in range(3):
        c = v[:, k]
        dk = c[a] - c[b]
        out += dk * dk
    return out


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
    a = np.ones((len(src), 3))  # (M, 3) neighbour offsets in 2D, 1
    a[:, :2] = uv[dst] - uv[src]
    ata = np.zeros((k, 3, 3))
    atb = np.zeros((k, 3, 3))
    np.add.at(ata, slot, a[:, :, None] * a[:, None, :])
    np.add.at(atb, slot, a[:, :, None] * v[dst][:, None, :])
    count = ata[:, 2, 2]  # the constant column: neighbour count and position sums
    mean = atb[:, 2, :] / count[:, None]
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
    # One coordinate at a time: gathering rows of an (N, 3) array costs ~3× as much.
    x, y, z = v[:, 0], v[:, 1], v[:, 2]
    f0, f1, f2 = f[:, 0], f[:, 1], f[:, 2]
    ax, ay, az = x[f0], y[f0], z[f0]
    ux, uy, uz = x[f1] - ax, y[f1] - ay, z[f1] - az
    wx, wy, wz = x[f2] - ax, y[f2] - ay, z[f2] - az
    flat = f.ravel()
    # |cross| = 2·area; bincounts: about 5× faster than building a sparse incidence matrix,
    # and a drag changes the faces every call, so there is nothing to memoise
    acc = np.empty((n, 3))
    for k, c in enumerate((uy * wz - uz * wy, uz * wx - ux * wz, ux * wy - uy * wx)):
        acc[:, k] = np.bincount(flat, weights=np.repeat(c, 3), minlength=n)
    groups = groups if groups is not None else SeamGroups.of(pairs)
    groups.sum(acc)
    norm = np.sqrt(np.einsum("ij,ij->i", acc, acc))[:, None]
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
