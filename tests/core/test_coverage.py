"""Coverage: the distance of a pattern from the design space, and the shipped v1 / v2 spaces."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from nsm_core import templates as T
from nsm_core.encoding.coverage import (
    OUTLINE_LIMIT_CM,
    RANGE_MARGIN,
    coverage_report,
    fit_space,
    gamma_limits,
    load_space,
    save_limits,
)
from nsm_core.errors import ModelFileError
from nsm_core.pattern.edit import HandleKey, handle_position, move_handle
from nsm_core.pattern.io import load_pattern

from ..plugins.reference import reference_params


@pytest.fixture(scope="module")
def small_space():
    rng = np.random.default_rng(0)
    pats = [T.sample(t, rng) for t in ("tee", "skirt_2_panels") for _ in range(40)]
    return fit_space("v2", pats)


def _pulled(pattern, cm: float):
    """The tee with its front's first vertex pulled `cm` sideways (a shape no sample has)."""
    key = HandleKey("front", 0)
    return move_handle(pattern, key, handle_position(pattern, key) + np.array([cm, 0.0]))


def test_far_off_patterns_score_worse(small_space):
    base = T.sample("tee", np.random.default_rng(99))
    figures = [small_space.coverage(_pulled(base, d)) for d in (0.0, 6.0, 25.0)]
    assert figures[0].inside, figures[0].reason
    errs = [f.groups["shirt"].outline_p95_cm for f in figures]
    assert errs[0] < errs[1] < errs[2]
    far = figures[2]
    assert not far.inside and far.outline_p95_cm > OUTLINE_LIMIT_CM
    assert "cm off the space" in far.reason


def test_extreme_coefficients_flagged_even_when_the_outline_fits(small_space):
    """A design the PCA represents but far past the training's spread: the score says so."""
    base = T.build("skirt_2_panels", {"skirt_length": 35.0})
    long_ = T.build("skirt_2_panels", {"skirt_length": 100.0, "flare": 4.0})
    a, b = small_space.coverage(base), small_space.coverage(long_)
    assert b.score > a.score and b.score > 1.0 and not b.inside


def test_space_files_round_trip(tmp_path, small_space):
    small_space.encoder.save(tmp_path / "encoder_v2.npz")
    save_limits([small_space], tmp_path)
    back = load_space("v2", tmp_path)
    p = T.sample("skirt_2_panels", np.random.default_rng(5))
    assert back.coverage(p).to_dict() == small_space.coverage(p).to_dict()
    assert json.loads((tmp_path / "coverage.json").read_text())["v2"]["score_limits"]


def test_coefficient_ranges_round_trip_and_hold_the_training_designs(tmp_path, small_space):
    rng = np.random.default_rng(0)  # the designs small_space was fitted on
    pats = [T.sample(t, rng) for t in ("tee", "skirt_2_panels") for _ in range(40)]
    assert set(small_space.coeff_ranges) == {"shirt", "sleeves", "skirt_2"}
    small_space.encoder.save(tmp_path / "encoder_v2.npz")
    save_limits([small_space], tmp_path)
    back = load_space("v2", tmp_path)
    assert set(back.coeff_ranges) == set(small_space.coeff_ranges)
    for g, r in small_space.coeff_ranges.items():
        stored = back.coeff_ranges[g]
        assert stored.shape == (2, small_space.encoder.h)
        assert (stored[0] <= r[0]).all() and (stored[1] >= r[1]).all()  # rounded outwards
        np.testing.assert_allclose(stored, r, atol=1e-4)
    lim = gamma_limits(back.encoder, back)
    assert all(lim.apply(back.encoder.encode(p))[1] == {} for p in pats)
    sl = back.encoder.group_slice("skirt_2")
    assert lim.hi[sl][0] == np.float32(back.coeff_ranges["skirt_2"][1][0] + RANGE_MARGIN)
    # A damaged range is the file's error, not a silent unlimited decoder.
    bad = tmp_path / "bad"  # another folder: past load_space's cache
    bad.mkdir()
    small_space.encoder.save(bad / "encoder_v2.npz")
    data = json.loads((tmp_path / "coverage.json").read_text())
    data["v2"]["coeff_ranges"]["shirt"] = {"lo": [1.0] * 12, "hi": [0.0] * 12}
    (bad / "coverage.json").write_text(json.dumps(data))
    with pytest.raises(ModelFileError, match="bad coefficient range"):
        load_space("v2", bad)


def test_shipped_spaces_hold_coefficient_ranges():
    for name in ("v1", "v2"):
        sp = load_space(name)
        assert set(sp.coeff_ranges) == set(sp.encoder.fitted_groups), name
        for g, r in sp.coeff_ranges.items():
            zero = ~sp.encoder.pca[g].components.any(axis=1)  # components left out
            assert (r[:, zero] == 0).all() and (r[0] < r[1])[~zero].all(), (name, g)


def test_shipped_spaces_cover_their_own_designs():
    v1, v2 = load_space("v1"), load_space("v2")
    rng = np.random.default_rng(11)
    inside_v2, inside_v1_wide = [], []
    for t in T.BASE_TYPES:
        for _ in range(4):
            p = T.sample(t, rng)  # a v1 design is inside both spaces
            assert v1.coverage(p).outline_p95_cm < OUTLINE_LIMIT_CM, t
            inside_v2.append(v2.coverage(p).inside)
            wide = T.sample(t, rng, space="own")  # v2 covers what it was fitted on
            inside_v2.append(v2.coverage(wide).inside)
            inside_v1_wide.append(v1.coverage(wide).inside)
    assert np.mean(inside_v2) >= 0.9
    assert np.mean(inside_v1_wide) < np.mean(inside_v2)  # v1 does not know the wide designs


def test_bundled_examples_are_inside_the_shipped_models_space():
    # The examples were drawn with an earlier template whose panels sat 5-7 cm elsewhere in
    # their own 2D frame: the shipped tee opened "outside what the model was trained on".
    from nsm_core.assets import EXAMPLES_DIR

    v1 = load_space("v1")
    files = sorted(EXAMPLES_DIR.glob("*.json"))
    assert files
    for f in files:
        c = v1.coverage(load_pattern(f))
        assert c.inside, (f.name, c.reason)


@pytest.mark.parametrize("path", reference_params(), ids=lambda p: f"{p.parent.name}/{p.name}")
def test_reference_patterns_inside_v2(path):
    from ..plugins.reference import require_reference

    require_reference("korosteleva")
    c = load_space("v2").coverage(load_pattern(path, validate=False))
    worst = max(g.outline_p95_cm for g in c.groups.values())
    assert worst <= OUTLINE_LIMIT_CM, (path.name, c.reason)


def test_cli_coverage_json(tmp_path):
    p = T.sample("tee", np.random.default_rng(2))
    from nsm_core.pattern.io import save_pattern

    f = tmp_path / "tee.json"
    save_pattern(p, f)
    out = subprocess.run([sys.executable, "-m", "nsm_core.cli", "pattern", "coverage", str(f),
                          "--json"], capture_output=True, text=True, check=True)
    res = json.loads(out.stdout)["patterns"][0]
    assert res["inside"] is True and set(res["spaces"]) == {"v1", "v2"}
    assert res["spaces"]["v2"]["groups"]["shirt"]["outline_p95_cm"] < OUTLINE_LIMIT_CM


def test_pipeline_says_when_the_model_is_guessing():
    from nsm_core.pipeline import GarmentModel

    model = GarmentModel.from_assets(threads=1)
    assert model.space is not None and model.space.encoder is model.encoder
    tee = T.sample("tee", np.random.default_rng(21))
    res = model.mesh(tee)
    assert res.in_range and res.range_reason == "" and res.coverage.groups["shirt"].inside
    far = _pulled(tee, 30.0)
    out = model.mesh(far)
    assert not out.in_range and "shirt" in out.range_reason
    mixed = model.mesh(model.interpolate(res.gamma, res.gamma * 8.0, 0.0))
    assert not mixed.in_range  # an embedding far past the training's spread


def test_export_says_on_stderr_when_the_design_is_out_of_range(tmp_path):
    from nsm_core.pattern.io import save_pattern

    # A knee-length tee with sleeves past the wrist: design space v2, not what the shipped
    # (v1) model was trained on.
    far = T.build("tee", {"length": 100.0, "sleeve_length": 62.0, "front_neck_depth": 28.0})
    f = tmp_path / "far.json"
    save_pattern(far, f)
    out = subprocess.run([sys.executable, "-m", "nsm_core.cli", "export", str(f), "--out",
                          str(tmp_path / "far.obj"), "--physics", "never", "--json"],
                         capture_output=True, text=True, check=True)
    info = json.loads(out.stdout)
    assert info["in_range"] is False and "shirt" in info["range_reason"]
    assert "outside what the model was trained on" in out.stderr


@pytest.mark.parametrize("name", ["shirt_mean", "dress_pencil", "js_mean_all"])
def test_garmentcode_base_types_land_near_the_space(name):
    """GarmentCode's own 2D frames and darts are canonicalised away (slots.match): what is
    left is shape, a few cm at most (26–53 cm before), and the sleeves fit within 1 cm."""
    from ..plugins.reference import require_reference

    rep = coverage_report(load_pattern(require_reference("garmentcode", f"{name}.json")))
    assert rep["layout"] == "merged into slot panels"
    groups = rep["spaces"]["v2"]["groups"]
    assert max(g["outline_p95_cm"] for g in groups.values()) < 3.0, groups
    if "sleeves" in groups:
        assert groups["sleeves"]["outline_p95_cm"] < 1.0, groups["sleeves"]
    assert ("notes" in rep) == (name != "shirt_mean")  # its torso has no darts
