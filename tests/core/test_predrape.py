"""The coarse VBD pre-drape: flared cloth falls into folds where Style3D alone leaves a fan;
`drape_pattern` runs it as a stage (progress, timings) and starts from the placement when
it fails."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from nsm_core.drape import DrapeConfig, drape_pattern, sim
from nsm_core.drape.boxmesh import build_box_mesh
from nsm_core.drape.predrape import predrape, rest_frames
from nsm_core.drape.profiles import drape_settings

from .test_drape import SIM_EDGE, skirt_pattern, standin_body

FLARED = {"waist": 18.5, "hem": 60.0, "length": 45.0}  # half-widths and length, cm


@pytest.fixture(scope="module")
def body():
    return standin_body()


def _hem_reach(box, pos) -> float:
    """How far the cloth reaches sideways from the body axis, cm."""
    return float(np.abs(pos[:, 0]).max())


def test_rest_frames_are_the_flat_pattern():
    box = build_box_mesh(skirt_pattern(**FLARED), edge_length=6.0)
    inv_d, area = rest_frames(box)
    uv = box.rest_uv()[box.panel_faces] * 0.01
    a, b = uv[:, 1] - uv[:, 0], uv[:, 2] - uv[:, 0]
    want = 0.5 * np.abs(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0])
    np.testing.assert_allclose(area, want, rtol=1e-9)
    d = np.stack([uv[:, 1] - uv[:, 0], uv[:, 2] - uv[:, 0]], axis=-1)
    np.testing.assert_allclose(inv_d @ d, np.broadcast_to(np.eye(2), d.shape), atol=1e-9)


def test_predrape_folds_a_flared_skirt_that_style3d_leaves_as_a_fan(body):
    cfg, _ = drape_settings("v2")
    cfg = dataclasses.replace(cfg, pre_seconds=0.75, self_collision=False)
    box = build_box_mesh(skirt_pattern(**FLARED), edge_length=5.0)
    reach0 = _hem_reach(box, box.vertices)
    fan = sim.simulate(box, body, config=dataclasses.replace(
        cfg, sim_seconds=0.75, min_seconds=0.75))
    folded = predrape(box, body, cfg)
    assert np.isfinite(folded).all()
    # Style3D keeps the flat panels' hem out at the sides; VBD lets it fall in folds
    assert _hem_reach(box, fan.positions) > 0.85 * reach0
    assert _hem_reach(box, folded) < 0.75 * reach0
    # and the skirt stays on the body: its waist does not slide
    assert box.vertices[:, 1].max() - folded[:, 1].max() < 5.0


@pytest.mark.parametrize("substeps", [4, 5])  # even: one graph; odd: one per start state
def test_replayed_frames_give_the_plain_solve_bit_for_bit(body, substeps):
    cfg, _ = drape_settings("v2")
    cfg = dataclasses.replace(cfg, pre_seconds=0.2, pre_substeps=substeps)
    box = build_box_mesh(skirt_pattern(**FLARED), edge_length=6.0)
    plain = predrape(box, body, cfg, replay=False)
    replayed = predrape(box, body, cfg, replay=True)
    assert not np.allclose(plain, box.vertices, atol=0.5)  # it moved: frames did run
    np.testing.assert_array_equal(replayed, plain)


def test_drape_pattern_runs_the_predrape_as_a_stage(body, monkeypatch):
    calls = []

    def fake(coarse, body_, cfg, progress=None, cancel=None, signed_distance=None):
        calls.append(coarse.edge_length)
        for f in (0.5, 1.0):
            progress(f, "folding")
        return coarse.vertices + np.array([0.0, -1.0, 0.0])

    monkeypatch.setattr("nsm_core.drape.predrape.predrape", fake)
    cfg = DrapeConfig(sim_seconds=0.2, min_seconds=0.2, pre_seconds=0.5, pre_edge=6.0)
    fractions: list[float] = []
    res = drape_pattern(skirt_pattern(), body, edge_length=SIM_EDGE, config=cfg,
                        progress=lambda f, msg: fractions.append(f))
    assert calls == [6.0]
    assert res.timings["predrape_ok"] == 1.0 and res.timings["predrape_s"] >= 0.0
    # the fine drape starts from the pre-drape (moved down 1 cm), not from the placement
    box = build_box_mesh(skirt_pattern(), edge_length=SIM_EDGE)
    assert np.mean(box.vertices[:, 1] - res.initial[:, 1]) > 0.5
    assert fractions == sorted(fractions) and fractions[0] < 0.3 < fractions[-1] == 1.0
    # slides are measured from the placement, not from the pre-draped start
    assert res.quality is not None and "top_drop_cm" in res.quality.figures


def test_a_failed_predrape_starts_from_the_placement(body, monkeypatch):
    def broken(*args, **kwargs):
        raise FloatingPointError("the pre-drape produced non-finite positions")

    monkeypatch.setattr("nsm_core.drape.predrape.predrape", broken)
    cfg = DrapeConfig(sim_seconds=0.2, min_seconds=0.2, pre_seconds=0.5)
    res = drape_pattern(skirt_pattern(), body, edge_length=SIM_EDGE, config=cfg)
    assert res.timings["predrape_ok"] == 0.0
    assert np.isfinite(res.positions).all() and res.frames > 0


def test_predrape_settings_are_validated():
    with pytest.raises(ValueError, match="pre_seconds"):
        DrapeConfig(pre_seconds=-1.0).validate()
    with pytest.raises(ValueError, match="pre_edge"):
        DrapeConfig(pre_seconds=1.0, pre_edge=0.0).validate()
