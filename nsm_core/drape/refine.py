"""The fast physics refine: a short drape that starts from the NSM prediction.

The paper's "1 s" step. A drape from scratch starts from the flat pieces placed around
the body and needs ~2 simulated seconds at 60 fps to fall, close its seams and settle. The
NSM mesh is already on the body with its seams nearly shut, so the refine only has to let
it come to rest: it steps at 30 fps (the implicit solver's larger step damps the first
frames' jolt, where the prediction's stretch relaxes), for at most `REFINE_SECONDS`, and
stops as soon as fewer than 1.5 % of the vertices still move (GarmentCodeData's rest
rule, as the v2 dataset profile uses). The NSM mesh is carried onto the cloth mesh's
vertices by `transfer.init_from_readout` (same pattern point, same panel).
"""

from __future__ import annotations

import dataclasses
import os
import re
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import DrapeError
from ..pattern.model import SewingPattern
from .boxmesh import DEFAULT_EDGE_LENGTH, BoxMesh, build_box_mesh
from .sim import DrapeConfig, DrapeResult, drape_pattern, load_init_mesh
from .transfer import init_from_readout

if TYPE_CHECKING:
    from ..readout import ReadoutMesh

REFINE_SECONDS = 1.5  # simulated seconds at most (it usually stops earlier, at rest)
REFINE_FPS = 30.0
REST_SHARE = 0.015  # at rest: fewer than this share of vertices move (1 cm/s)
REFINE_MIN_SECONDS = 0.3  # the first frames always move (the prediction's stretch relaxes)


def refine_config(base: DrapeConfig | None = None) -> DrapeConfig:
    """The refine schedule on top of `base` (default DrapeConfig: the same cloth, body
    contact and device): 30 fps, ≤ REFINE_SECONDS s, stop at rest (< 1.5 % moving)."""
    return dataclasses.replace(base or DrapeConfig(), sim_seconds=REFINE_SECONDS,
                               fps=REFINE_FPS, settle_share=REST_SHARE,
                               min_seconds=REFINE_MIN_SECONDS)


def refine_from_readout(pattern: SewingPattern, readout: ReadoutMesh,
                        edge_length: float = DEFAULT_EDGE_LENGTH, **options: Any
                        ) -> DrapeResult:
    """Drape `pattern` starting from an NSM mesh of it (`readout`, cm) with the refine
    schedule; `options` go to `drape_pattern` (body, config — default `refine_config()`
    —, progress, cancel, signed_distance, thresholds, check). The result's positions
    (N, 3) cm are in the box mesh's vertex order."""
    box = build_box_mesh(pattern, edge_length=edge_length)
    options.setdefault("config", refine_config())
    return drape_pattern(pattern, init_mesh=init_from_readout(box, readout),
                         edge_length=edge_length, **options)


_ATLAS_SCALE = re.compile(r"#\s*vt:.*1 unit = ([0-9.eE+-]+) cm")


def _export_obj(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[str]] | None:
    """An `nsm export` OBJ as (positions (V, 3) cm, atlas UVs (V, 2) cm, panel (V,) int,
    panel names), one row per readout vertex (its `vt`); None for any other file."""
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError as exc:
        raise DrapeError(f"{path}: cannot read mesh ({exc})") from exc
    m = _ATLAS_SCALE.search(text[:2000])
    if m is None:
        return None
    scale = float(m.group(1))
    v: list[list[float]] = []
    vt: list[list[float]] = []
    corner: dict[int, tuple[int, int]] = {}  # vt index -> (v index, panel)
    names: list[str] = []
    group = -1
    for line in text.splitlines():
        head, _, rest = line.partition(" ")
        if head == "v":
            v.append([float(x) for x in rest.split()[:3]])
        elif head == "vt":
            vt.append([float(x) for x in rest.split()[:2]])
        elif head == "g":
            name = rest.strip()
            group = -1 if name == "seams" else len(names)
            if group >= 0:
                names.append(name)
        elif head == "f" and group >= 0:
            for c in rest.split():
                a, _, b = c.partition("/")
                if b:
                    corner.setdefault(int(b.split("/")[0]) - 1, (int(a) - 1, group))
    if not corner:
        return None
    rows = np.array(sorted(corner), dtype=np.int64)
    vi = np.array([corner[r][0] for r in rows], dtype=np.int64)
    panel = np.array([corner[r][1] for r in rows], dtype=np.int64)
    return (np.asarray(v, dtype=np.float64)[vi], np.asarray(vt, dtype=np.float64)[rows] * scale,
            panel, names)


def start_from_file(path: str | os.PathLike, box: BoxMesh) -> np.ndarray:
    """Start positions (N, 3) cm for `box` from a mesh file: one in the box mesh's vertex
    order (an earlier `nsm drape --out`), or an OBJ that `nsm export` wrote of the same
    pattern, carried onto the box mesh through its panel groups and pattern UVs."""
    from ..readout import ReadoutMesh  # (the box-mesh <-> readout bridge, as transfer)

    path = Path(path)
    obj = _export_obj(path) if path.suffix.lower() == ".obj" else None
    if obj is None:
        return load_init_mesh(path, box)
    pos, atlas, panel, names = obj
    unknown = [n for n in names if n not in box.panel_names]
    if unknown:
        raise DrapeError(f"{path}: its panels {', '.join(unknown[:6])} are not panels of "
                         f"this pattern ({', '.join(box.panel_names)}): was it exported "
                         "from another pattern?")
    # The atlas put each panel's UVs at its own offset: shift them back so that the
    # panel's lower-left corner meets the box mesh's (both cover the same outline).
    uv = atlas.copy()
    for p, name in enumerate(names):
        sel = panel == p
        if name in box.panel_names and sel.any():
            # (every vertex of the panel, its seam vertices welded to a neighbour too)
            mine = box.panel_verts[box.panel_vert_panel == box.panel_names.index(name)]
            uv[sel] += mine.min(0) - atlas[sel].min(0)
    import trimesh

    readout = ReadoutMesh(mesh=trimesh.Trimesh(vertices=pos, process=False), panel_id=panel,
                          slot_id=np.full(len(pos), -1, dtype=np.int64), uv=uv,
                          seam_pairs=np.zeros((0, 2), dtype=np.int64), panel_names=names)
    return init_from_readout(box, readout)


__all__ = ["REFINE_SECONDS", "refine_config", "refine_from_readout", "start_from_file"]
