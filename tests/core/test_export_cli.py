"""`nsm export PATTERN --out FILE.obj|.glb|.svg` runs the model path headless."""

from __future__ import annotations

import json

import pytest
import trimesh

from nsm_core import templates
from nsm_core.cli import main
from nsm_core.export import read_glb_extras
from nsm_core.pattern import save_pattern
from nsm_core.pipeline import MODEL_DIR

from .patterns import two_squares


@pytest.fixture
def pattern_file(tmp_path):
    path = tmp_path / "tee.json"
    save_pattern(templates.default_pattern("tee"), path)
    return path


@pytest.mark.skipif(not (MODEL_DIR / "model.pt").exists(), reason="no shipped model")
@pytest.mark.parametrize("suffix", [".obj", ".glb"])
def test_export_round_trips_through_trimesh(pattern_file, tmp_path, suffix, capsys):
    out = tmp_path / f"tee{suffix}"
    assert main(["export", str(pattern_file), "--out", str(out), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["vertices"] > 100 and info["total_ms"] > 0
    scene = trimesh.load(out)
    assert sum(len(g.vertices) for g in scene.geometry.values()) >= info["vertices"] - 1
    if suffix == ".glb":
        assert read_glb_extras(out)  # the stitched vertex pairs travel in extras


def test_export_svg_needs_no_model(pattern_file, tmp_path):
    out = tmp_path / "tee.svg"
    assert main(["export", str(pattern_file), "--out", str(out)]) == 0
    assert out.read_text().startswith("<svg")


def test_export_refuses_unsupported_patterns_and_formats(tmp_path, capsys):
    path = tmp_path / "sq.json"
    save_pattern(two_squares(), path)
    assert main(["export", str(path), "--out", str(tmp_path / "x.stl")]) == 2
    if (MODEL_DIR / "model.pt").exists():
        # Without the physics path, a pattern no slot covers is a typed, named error.
        assert main(["export", str(path), "--out", str(tmp_path / "x.obj"),
                     "--physics", "never"]) == 1
        assert "no NSM slot" in capsys.readouterr().err
