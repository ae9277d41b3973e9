"""Every real pattern in ../shared/reference opens and exports through `nsm export` as a
plausible garment on the body: within the body's bounds widened by 40 cm, no welded edge
longer than 8× the median, under 2 % of vertices inside the body (issue 13).

Drapes are cached under pytest's own (ignored) cache folder, so only a cold run drapes.
"""

from __future__ import annotations

import json

import pytest
import trimesh

from nsm_core.physics_path import MAX_EDGE_RATIO, MAX_INSIDE_SHARE, plausibility

from ..plugins.reference import REFERENCE, require_reference


def _files() -> list:
    if not REFERENCE.is_dir():
        return [pytest.param(REFERENCE / "missing", id="reference-missing")]
    skip = ("panel_classes", "spec")
    files = [f for f in sorted(REFERENCE.rglob("*.json"))
             if not any(s in f.parts for s in skip) and not f.name.endswith("_sim_props.json")]
    return [pytest.param(f, id=str(f.relative_to(REFERENCE))) for f in files]


@pytest.fixture(scope="module")
def physics_cache(request):
    return request.config.cache.mkdir("nsm-physics")


def test_the_reference_set_is_complete():
    require_reference()
    ids = [p.id for p in _files()]
    assert sum(i.startswith("garmentcode/") for i in ids) == 4
    assert sum("/templates/" in i for i in ids) == 23
    assert sum("/samples/" in i for i in ids) == 2
    assert sum("/early_format/" in i for i in ids) == 1


@pytest.mark.parametrize("path", _files())
def test_reference_file_exports_a_plausible_garment(path, tmp_path, physics_cache, capsys):
    from nsm_core.cli import main
    from nsm_core.pipeline import MODEL_DIR

    require_reference(str(path.relative_to(REFERENCE)) if path.is_relative_to(REFERENCE) else "x")
    if not (MODEL_DIR / "model.pt").exists():
        pytest.skip("no shipped model in assets/model")
    out = tmp_path / "garment.obj"
    rc = main(["export", str(path), "--out", str(out), "--json", "--cache", str(physics_cache)])
    cap = capsys.readouterr()
    assert rc == 0, cap.err
    info = json.loads(cap.out.strip().splitlines()[-1])
    if info["source"] == "physics":
        assert "physics (Newton drape), not the live model" in cap.err
    mesh = trimesh.load(out, process=False, force="mesh")
    p = plausibility(mesh)
    where = f"{path.name} via {info['source']}: {p.describe()}"
    assert p.in_bounds == 1.0, where
    assert p.edge_ratio <= MAX_EDGE_RATIO, where
    assert p.inside < MAX_INSIDE_SHARE, where
