"""A small hand-made dataset (module-scoped fixture `dataset_dir`) for the model tests."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from nsm_core.pattern import load_pattern

from .reference import reference_files, require_reference


def _make_dataset(root: Path, spec: list[tuple[str, str, int]], edge: float = 3.0) -> None:
    """Shards of hand-made 'draped' garments: reference templates scaled by 0.75–1.25, at
    their welded flat placement, bent by an amount that follows the scale (so the maps
    are not planar, and what they do is a function of the pattern, as a drape is)."""
    from nsm_core.data.shards import GarmentRecord, faces_digest, shard_name, write_shard
    from nsm_core.drape import build_box_mesh
    from nsm_core.pattern.io import pattern_to_dict

    ref = {f.stem: f for f in reference_files() if "templates" in f.parts}
    root.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(0)
    for ty, stem, n in spec:
        base = load_pattern(ref[stem])
        recs, pats, poss = [], {}, {}
        for i in range(n):
            p = base.copy()
            s = rng.uniform(0.75, 1.25, 2)
            for pn in p.panels.values():
                pn.vertices = pn.vertices * s
            p.name = f"{ty}_{i:05d}"
            box = build_box_mesh(p, edge_length=edge)
            v = box.vertices.copy()
            v[:, 2] += 0.02 * (s[0] - 1) * v[:, 0] ** 2 + 60 * (s[1] - 1)
            recs.append(GarmentRecord(ty, i, [0, 0, i], True, "ok",
                                      n_vertices=box.n_vertices,
                                      faces_sha1=faces_digest(box.faces), edge_length=edge))
            pats[i] = json.dumps(pattern_to_dict(p))
            poss[i] = v
        write_shard(root / shard_name(ty, 0), recs, pats, poss)


@pytest.fixture(scope="module")
def dataset_dir(tmp_path_factory):
    """4 skirts and 4 tees, half of each type train (the paper's 90 % would leave no test
    garment). Module-wide, so the baked cache is shared by the tests."""
    require_reference("korosteleva")
    import nsm_core.data.dataset as dsmod

    root = tmp_path_factory.mktemp("nsm") / "data"
    _make_dataset(root, [("skirt_2_panels", "skirt_2_panels", 4), ("tee", "tee", 4)])
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(dsmod, "TRAIN_SHARE", 0.5)
        yield root
