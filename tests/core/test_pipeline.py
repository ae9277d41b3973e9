"""GarmentModel API: mesh from a pattern or γ, interpolation, panel-group swaps, model files."""

from __future__ import annotations

import numpy as np
import pytest

from nsm_core import pipeline, templates
from nsm_core.errors import ModelFileError, PatternError, UnsupportedPanelError
from nsm_core.panels import groups_of
from nsm_core.pattern import validate
from nsm_core.pipeline import GarmentModel

from .patterns import two_squares


def test_mesh_of_a_pattern_has_every_panel_and_stage_timings(model):
    p = templates.default_pattern("tee")
    r = model.mesh(p)
    assert r.mask_source == "pattern" and r.pattern is p
    ro = r.readout
    assert np.all(np.isfinite(ro.mesh.vertices)) and len(ro.mesh.faces) > 100
    assert set(np.unique(ro.panel_id)) == set(range(len(p.panels)))
    assert ro.uv.shape == (len(ro.mesh.vertices), 2) and len(ro.seam_pairs) > 0
    assert set(r.timings) == {"encode_ms", "coverage_ms", "decode_ms", "masks_ms", "readout_ms",
                              "total_ms"}
    assert set(r.maps) == {"shirt_front", "shirt_back", "sleeve_lf", "sleeve_lb", "sleeve_rf",
                           "sleeve_rb"}


def test_mesh_of_gamma_uses_pca_outlines(model):
    p = templates.default_pattern("skirt_4_panels")
    r = model.mesh(model.encode(p))
    assert r.mask_source == "pca" and r.pattern.garment_type == "skirt_4_panels"
    validate(r.pattern)
    maps, masks = model.decode(r.gamma)
    assert set(maps) == set(masks) and all(m.shape == (32, 32) for m in masks.values())


def test_unsupported_pattern_is_refused_with_the_panel_names(model):
    with pytest.raises(UnsupportedPanelError) as info:
        model.mesh(two_squares())
    assert info.value.panels == ["a", "b"]


def test_interpolation_mixes_embeddings(model):
    a = model.encode(templates.default_pattern("tee"))
    b = model.encode(templates.sample("tee", np.random.default_rng(5)))
    np.testing.assert_allclose(model.interpolate(a, b, 1.0), a)
    np.testing.assert_allclose(model.interpolate(a, b, 0.0), b)
    np.testing.assert_allclose(model.interpolate(a, b, 0.25), 0.25 * a + 0.75 * b, rtol=1e-6)


@pytest.mark.parametrize("start,group,variant,expect", [
    ("tee", "sleeves", None, "tee_sleeveless"),
    ("tee_sleeveless", "sleeves", "tee", "tee"),
    ("tee", "hood", "tee_hood", "tee_hood"),
    ("tee_hood", "hood", None, "tee"),
    ("tee", "shirt", "jacket", "jacket"),
    ("skirt_2_panels", "skirt_2", "skirt_8_panels", "skirt_8_panels"),
    ("skirt_2_panels", "skirt_2", "pants_straight_sides", "pants_straight_sides"),
    ("skirt_2_panels", "waistband", "skirt_waistband", "skirt_waistband"),
    ("wb_pants_straight", "waistband", None, "pants_straight_sides"),
    ("dress", "skirt_2", "jumpsuit", "jumpsuit"),
])
def test_swap_group_gives_a_valid_pattern_of_the_expected_type(model, start, group, variant,
                                                               expect):
    p = templates.default_pattern(start)
    q = model.swap_group(p, group, variant)
    validate(q)
    assert q.garment_type == expect
    assert groups_of(q) == groups_of(templates.default_pattern(expect))
    model.mesh(q)  # and the model can mesh it


def test_swap_keeps_the_untouched_panels_exactly(model):
    p = templates.sample("tee", np.random.default_rng(3))
    q = model.swap_group(p, "sleeves", None)
    np.testing.assert_allclose(q.panels["front"].vertices, p.panels["front"].vertices)


def test_swap_to_an_impossible_combination_is_a_pattern_error(model):
    with pytest.raises(PatternError):
        model.swap_group(templates.default_pattern("skirt_2_panels"), "hood", "tee_hood")


def test_ghost_outlines_are_close_to_the_pattern(model):
    p = templates.default_pattern("pants_straight_sides")
    ghost = model.ghost_outlines(p)
    assert set(ghost) == set(p.panels)
    from scipy.spatial import cKDTree

    from nsm_core.pattern import panel_outline

    for name, g in ghost.items():
        real = panel_outline(p.panels[name], 64)
        # cm, both ways; the PCA sees the known space closely
        assert cKDTree(real).query(g)[0].max() < 5.0
        assert cKDTree(g).query(real)[0].max() < 5.0


def test_missing_assets_raise_model_file_error(tmp_path, monkeypatch):
    monkeypatch.setattr(pipeline, "MODEL_DIR", tmp_path)
    with pytest.raises(ModelFileError) as info:
        GarmentModel.from_assets()
    assert str(tmp_path) in str(info.value)


@pytest.fixture(scope="module")
def shipped():
    """The shipped model with its v1 limits, and the same model handing D γ as it is."""
    if not (pipeline.MODEL_DIR / "model.pt").exists():
        pytest.skip("no shipped model in assets/model")
    m = GarmentModel.from_assets()
    assert m.space is not None and m.space.coeff_ranges  # coverage.json holds the ranges
    return m, GarmentModel(m.decoder, m.encoder, m.frames, space=m.space, limit=False)


def test_in_range_meshes_are_unchanged_by_the_gamma_limit(shipped):
    limited, unlimited = shipped
    for t in templates.GARMENT_TYPES:
        p = templates.default_pattern(t)
        a, b = limited.mesh(p), unlimited.mesh(p)
        assert a.limited == {} and a.in_range, (t, a.range_reason)
        np.testing.assert_array_equal(a.readout.mesh.vertices, b.readout.mesh.vertices, t)
        np.testing.assert_array_equal(a.gamma, b.gamma)


def test_a_far_off_coefficient_is_limited_and_decodes_plausibly(shipped):
    from nsm_core.physics_path import plausibility

    limited, unlimited = shipped
    gamma = limited.encode(templates.default_pattern("tee"))
    # The sleeves' last component (std ~0.01 cm): 300 whitened is ~3 cm of shape, the size
    # of GarmentCode's sleeve residue.
    gamma[limited.encoder.group_slice("sleeves")][7] = 300.0
    r = limited.mesh(gamma)
    assert r.limited == {"sleeves": 1} and not r.in_range
    assert "sleeves: " in r.range_reason
    assert "shape limited to the training range on 1 component" in r.range_reason
    assert r.coverage is not None and r.coverage.groups["sleeves"].limited == 1
    assert r.gamma[limited.encoder.group_slice("sleeves")][7] == 300.0  # the raw γ is kept
    assert plausibility(r.readout.mesh).shape_ok, plausibility(r.readout.mesh).describe()
    # ... which the same γ handed to D as it is is not: the limit is what makes it plausible.
    assert not plausibility(unlimited.mesh(gamma).readout.mesh).shape_ok


def test_a_model_without_stored_ranges_limits_to_the_fixed_bound(model):
    from nsm_core.encoding.coverage import FALLBACK_BOUND

    assert model.space is None  # the untrained test model ships no coverage limits
    gamma = model.encode(templates.default_pattern("skirt_2_panels"))
    sl = model.encoder.group_slice("skirt_2")
    gamma[sl][:2] = [40.0, -40.0]
    r = model.mesh(gamma)
    assert r.limited == {"skirt_2": 2} and not r.in_range
    words = f"±{FALLBACK_BOUND:g} training std"
    assert r.range_reason == f"skirt_2: shape limited to {words} on 2 components"
    fed, n = model.limit_gamma(gamma)
    assert n == r.limited and fed[sl][0] == FALLBACK_BOUND and fed[sl][1] == -FALLBACK_BOUND
