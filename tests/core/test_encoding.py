"""The unified sewing-pattern encoder: slot-edge sampling, PCA γ, inverse, files."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from nsm_core.encoding import EncodingError, PCAEncoder, sample_run, slot_samples
from nsm_core.encoding.refit import fit_circle, fit_cubic, fit_quadratic, split_slot_edge
from nsm_core.errors import ModelFileError
from nsm_core.panels import load_registry, match_type, slots_of
from nsm_core.pattern import (
    Edge,
    Panel,
    load_pattern,
    pattern_from_dict,
    pattern_to_dict,
    sample_edge,
    validate,
)
from nsm_core.pattern.geometry import panel_outline, signed_area
from nsm_core.uv import pattern_masks
from nsm_core.uv.frames import fit_frames, is_mirrored, panel_points_in_frame

from ..plugins.reference import reference_files

REFS = reference_files()
needs_refs = pytest.mark.reference  # fails on CI when ../shared is missing


def _jitter(pattern, rng):
    """A design variation: per-pattern x/y scale and slightly changed curvature."""
    q = pattern.copy()
    sx, sy = rng.uniform(0.85, 1.15, 2)
    bend = rng.normal(0.0, 0.04)
    for p in q.panels.values():
        p.vertices = p.vertices * [sx, sy]
        for e in p.edges:
            if e.kind == "quadratic":
                (cx, cy), = e.control
                e.control = ((cx, cy + bend),)
    return q


@pytest.fixture(scope="module")
def refs():
    return [load_pattern(f) for f in REFS]


@pytest.fixture(scope="module")
def fitted(refs):
    if not refs:
        pytest.skip("../shared/reference is not present")
    rng = np.random.default_rng(0)
    train = refs + [_jitter(p, rng) for p in refs for _ in range(6)]
    test = [_jitter(p, rng) for p in refs]
    return PCAEncoder().fit(train), train, test


def _frames(patterns):
    outlines: dict[str, list] = {}
    for p in patterns:
        for name, a in slots_of(p).items():
            panel = p.panels[name]
            outlines.setdefault(a.slot, []).append(
                panel_points_in_frame(panel, panel_outline(panel, 16)))
    return fit_frames(outlines)


# ---- sampling ---------------------------------------------------------------------------

def test_run_samples_are_uniform_in_arc_length_over_the_whole_run():
    # A run of two straight edges, 10 cm then 30 cm, and a curved one.
    v = np.array([[0, 0], [10, 0], [40, 0], [40, 20], [0, 20]], dtype=float)
    p = Panel("p", v, [Edge(0, 1), Edge(1, 2), Edge(2, 3, "quadratic", ((0.5, 0.3),)),
                       Edge(3, 4), Edge(4, 0)])
    pts = sample_run(p, (0, 1), 9)
    np.testing.assert_allclose(pts[:, 0], np.linspace(0, 40, 9), atol=1e-9)
    assert np.allclose(pts[:, 1], 0)
    # Three edges, one curved: consecutive gaps are (almost) equal, endpoints exact.
    pts = sample_run(p, (1, 2, 3), 33)
    fine = np.concatenate([sample_edge(p, p.edges[k], 2001) for k in (1, 2, 3)])
    cum = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(fine, axis=0), axis=1))])
    at = cum[np.linalg.norm(fine[None] - pts[:, None], axis=2).argmin(1)]
    np.testing.assert_allclose(at, np.linspace(0, cum[-1], 33), atol=0.05)
    np.testing.assert_allclose(pts[[0, -1]], v[[1, 4]])
    with pytest.raises(ValueError):
        sample_run(p, (0,), 1)


@needs_refs
def test_slot_samples_share_corners_and_use_the_canonical_layout(refs):
    m = 16
    reg = load_registry()
    seen_mirrored = False
    for pat in refs:
        for name, a in slots_of(pat).items():
            panel = pat.panels[name]
            s = slot_samples(panel, a, m)
            assert s.shape == (reg.slots[a.slot].n_edges, m, 2)
            np.testing.assert_allclose(s[:, -1], np.roll(s[:, 0], -1, axis=0), atol=1e-9)
            # The canonical outline runs counter-clockwise, whatever the file's loop does.
            assert signed_area(s[:, :-1].reshape(-1, 2)) > 0
            seen_mirrored |= is_mirrored(panel)
    assert seen_mirrored


# ---- γ layout and PCA -------------------------------------------------------------------

@needs_refs
def test_embedding_layout_presence_and_absent_zeros(fitted, refs):
    enc, _, _ = fitted
    reg = load_registry()
    assert enc.dim == 130 == len(reg.group_names) * 13
    for pat in refs:
        g = enc.encode(pat)
        assert g.dtype == np.float32 and g.shape == (130,)
        t = match_type(pat)
        expect = reg.type_groups(t)
        pres = g[enc.presence_slice()]
        assert [n for n, v in zip(reg.group_names, pres, strict=True) if v == 1.0] == expect
        assert set(np.unique(pres)) <= {0.0, 1.0}
        for grp in reg.group_names:
            if grp not in expect:
                assert not g[enc.group_slice(grp)].any()
        assert enc.present_groups(g) == expect


@needs_refs
def test_whitened_coefficients_have_unit_spread_on_the_training_set(fitted):
    enc, train, _ = fitted
    gammas = np.stack([enc.encode(p) for p in train])
    for grp, pca in enc.pca.items():
        used = np.linalg.norm(pca.components, axis=1) > 0
        rows = gammas[gammas[:, enc.presence_slice()][:, enc.groups.index(grp)] == 1]
        c = rows[:, enc.group_slice(grp)]
        np.testing.assert_allclose(c[:, used].std(0, ddof=1), 1.0, rtol=1e-3)
        assert np.allclose(c[:, ~used], 0)


@needs_refs
def test_reconstruction_error_is_below_half_a_centimetre_per_group(fitted, refs):
    enc, _, test = fitted
    for patterns in (refs, test):
        err = enc.reconstruction_error(patterns)
        assert set(err) == set(enc.fitted_groups)
        for grp, e in err.items():
            assert e["mean"] <= 0.5, (grp, e)
            assert e["p95"] >= e["mean"] - 1e-12 and e["n"] > 0


@needs_refs
def test_decoded_outlines_are_closed_ccw_polygons_on_the_panel(fitted, refs):
    enc, _, _ = fitted
    reg = load_registry()
    for pat in refs[:8]:
        outs = enc.decode_outlines(enc.encode(pat))
        for name, a in slots_of(pat).items():
            poly = outs[a.slot]
            assert poly.shape == (reg.slots[a.slot].n_edges * (enc.m - 1), 2)
            assert signed_area(poly) > 0
            panel = pat.panels[name]
            true = panel_points_in_frame(panel, panel_outline(panel, 64))
            d = np.linalg.norm(poly[:, None] - true[None], axis=2).min(1)
            assert d.max() < 0.5


@needs_refs
def test_masks_of_gamma_match_the_pattern_masks(fitted, refs):
    enc, train, _ = fitted
    frames = _frames(train)
    for pat in refs[::4]:
        g = enc.encode(pat)
        for res in (64, 128):
            got = enc.masks(g, res, frames)
            want = pattern_masks(pat, res, frames)
            assert set(got) == set(want)
            for slot in got:
                inter = (got[slot] & want[slot]).sum()
                union = (got[slot] | want[slot]).sum()
                assert got[slot].shape == (res, res) and inter / union > 0.97, slot


# ---- inverse: γ → pattern ---------------------------------------------------------------

def test_curve_fits_recover_known_curves():
    v = np.array([[0, 0], [30, 5], [10, 25]], dtype=float)
    for kind, control in [("quadratic", ((0.7, -0.4),)), ("cubic", ((0.2, 0.3), (0.8, -0.2))),
                          ("circle", (18.0, False, True)), ("circle", (16.0, True, False))]:
        p = Panel("p", v, [Edge(0, 1, kind, control), Edge(1, 2), Edge(2, 0)])
        q = sample_edge(p, p.edges[0], 17)
        s = np.linspace(0, 1, 17)
        if kind == "quadratic":
            c = fit_quadratic(q[0], q[-1], q[1:-1], s[1:-1])
            from nsm_core.pattern.geometry import control_points

            np.testing.assert_allclose(c, control_points(p, p.edges[0])[0], atol=1e-3)
        elif kind == "cubic":
            from nsm_core.pattern.geometry import control_points

            c = fit_cubic(q[0], q[-1], q[1:-1], s[1:-1])
            np.testing.assert_allclose(c, control_points(p, p.edges[0]), atol=1e-2)
        else:
            r, large, right = fit_circle(q[0], q[-1], q[8])
            assert r == pytest.approx(control[0], rel=1e-6)
            assert (large, right) == control[1:]


def test_split_lands_on_a_corner_inside_a_run():
    # A V: (0, 0) → (10, −4) → (20, 0), sampled as one run with the corner between samples.
    v = np.array([[0, 0], [10, -4], [20, 0], [10, 10]], dtype=float)
    p = Panel("p", v, [Edge(0, 1), Edge(1, 2), Edge(2, 3), Edge(3, 0)])
    poly = sample_run(p, (0, 1), 16)
    (a0, a1, _), (b0, b1, _) = split_slot_edge(poly, np.array([0.0, 0.5, 1.0]))
    np.testing.assert_allclose(a1, [10, -4], atol=1e-9)
    np.testing.assert_allclose(b0, [10, -4], atol=1e-9)
    np.testing.assert_allclose([a0, b1], [[0, 0], [20, 0]], atol=1e-9)


@needs_refs
def test_to_pattern_round_trips_every_reference_pattern(fitted, refs):
    enc, _, _ = fitted
    for pat in refs:
        out = enc.to_pattern(enc.encode(pat), pat)
        validate(out)  # raises on any error
        assert out.stitches == pat.stitches and list(out.panels) == list(pat.panels)
        for name, p in pat.panels.items():
            q = out.panels[name]
            assert is_mirrored(q) == is_mirrored(p)
            assert [e.kind for e in q.edges] == [e.kind for e in p.edges]
            np.testing.assert_allclose(q.vertices, p.vertices, atol=0.05)
            d = np.linalg.norm(panel_outline(q, 16) - panel_outline(p, 16), axis=1)
            assert d.max() < 0.2, (pat.name, name, d.max())
            np.testing.assert_array_equal(q.translation, p.translation)
        # The editor's file format takes it as it is.
        again = pattern_from_dict(json.loads(json.dumps(pattern_to_dict(out))))
        validate(again)
    assert enc.to_pattern(enc.encode(refs[0]), refs[0]) is not refs[0]


@needs_refs
def test_to_pattern_of_an_interpolated_gamma_encodes_back_to_it(fitted, refs):
    enc, _, _ = fitted
    rng = np.random.default_rng(3)
    for pat in refs[::3]:
        a, b = enc.encode(_jitter(pat, rng)), enc.encode(_jitter(pat, rng))
        mid = (a + b) / 2
        out = enc.to_pattern(mid, pat)
        validate(out)
        # γ → pattern → γ: the same outlines (compared in cm: whitened units magnify the
        # small components), up to the curve fits.
        want, got = enc.decode_outlines(mid), enc.decode_outlines(enc.encode(out))
        for slot in want:
            assert np.linalg.norm(want[slot] - got[slot], axis=1).max() < 0.25, slot


@needs_refs
def test_to_pattern_refuses_a_gamma_without_the_templates_groups(fitted, refs):
    enc, _, _ = fitted
    tee = next(p for p in refs if p.name == "tee")
    skirt = next(p for p in refs if p.name == "skirt_2_panels")
    with pytest.raises(EncodingError, match="shirt"):
        enc.to_pattern(enc.encode(skirt), tee)


# ---- errors and files -------------------------------------------------------------------

@needs_refs
def test_bad_inputs_raise_typed_errors(fitted, refs):
    enc, _, _ = fitted
    with pytest.raises(EncodingError, match="length"):
        enc.decode_outlines(np.zeros(12))
    with pytest.raises(EncodingError, match="non-finite"):
        enc.decode_outlines(np.full(130, np.nan))
    skirts_only = PCAEncoder().fit([p for p in refs if p.name.startswith("skirt_2")])
    with pytest.raises(EncodingError, match="shirt"):
        skirts_only.encode(next(p for p in refs if p.name == "tee"))
    with pytest.raises(EncodingError):
        PCAEncoder().fit([])


@needs_refs
def test_save_load_round_trip_and_bad_files(fitted, refs, tmp_path: Path):
    enc, _, _ = fitted
    path = tmp_path / "encoder.npz"
    enc.save(path)
    assert [p.name for p in tmp_path.iterdir()] == ["encoder.npz"]  # no temp file left
    back = PCAEncoder.load(path)
    for pat in refs[:5]:
        np.testing.assert_array_equal(back.encode(pat), enc.encode(pat))
    assert (back.m, back.h, back.whiten) == (enc.m, enc.h, enc.whiten)

    with pytest.raises(ModelFileError, match="no such") as ei:
        PCAEncoder.load(tmp_path / "missing.npz")
    assert ei.value.path == tmp_path / "missing.npz"

    cut = tmp_path / "cut.npz"
    cut.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    with pytest.raises(ModelFileError, match="truncated") as ei:
        PCAEncoder.load(cut)
    assert "cut.npz" in str(ei.value)

    # Same file layout, other m: the arrays no longer fit the config.
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    cfg = json.loads(arrays["config"].tobytes())
    cfg["m"] = 12
    arrays["config"] = np.frombuffer(json.dumps(cfg).encode(), np.uint8)
    bad = tmp_path / "bad_m.npz"
    np.savez(bad, **arrays)
    with pytest.raises(ModelFileError, match="shapes"):
        PCAEncoder.load(bad)
    cfg["m"] = enc.m
    cfg["slots"]["shirt"][0][1] = 7  # a registry with another edge count
    arrays["config"] = np.frombuffer(json.dumps(cfg).encode(), np.uint8)
    np.savez(bad, **arrays)
    with pytest.raises(ModelFileError, match="registry"):
        PCAEncoder.load(bad)
    np.savez(bad, something=np.zeros(3))
    with pytest.raises(ModelFileError, match="config"):
        PCAEncoder.load(bad)


def test_fits_the_template_library_within_half_a_centimetre():
    templates = pytest.importorskip("nsm_core.templates")
    if not hasattr(templates, "sample"):
        pytest.skip("the template library has no sampler yet")
    train, test = [], []
    for i, t in enumerate(templates.BASE_TYPES):
        rng = np.random.default_rng([11, i])
        ps = [templates.sample(t, rng) for _ in range(24)]
        train += ps[:20]
        test += ps[20:]
    enc = PCAEncoder().fit(train)
    for grp, e in enc.reconstruction_error(test).items():
        assert e["mean"] <= 0.5, (grp, e)


def test_directions_with_too_little_spread_get_no_component():
    # A tee family varying in width, plus a hem corner jittered by a few hundredths of a
    # centimetre: that jitter is noise, and whitening it would turn a 1 cm move of the
    # corner in an unseen pattern into a coefficient of hundreds of σ.
    from nsm_core.encoding.pca import MIN_COMPONENT_STD
    from nsm_core.templates import default_pattern

    base = default_pattern("tee")
    rng = np.random.default_rng(0)

    def family(jitter_cm: float) -> list:
        out = []
        for _ in range(40):
            q = base.copy()
            sx = rng.uniform(0.85, 1.15)
            for p in q.panels.values():
                p.vertices = p.vertices * [sx, 1.0]
            q.panels["front"].vertices[0] += rng.normal(0.0, jitter_cm, 2)
            out.append(q)
        return out

    def kept(enc) -> int:
        return int((np.linalg.norm(enc.pca["shirt"].components, axis=1) > 0).sum())

    quiet = PCAEncoder().fit(family(0.2 * MIN_COMPONENT_STD))
    loud = PCAEncoder().fit(family(10 * MIN_COMPONENT_STD))
    assert kept(quiet) == 1  # the width only
    assert kept(loud) >= 2  # a real corner move gets its own component
    far = base.copy()
    far.panels["front"].vertices[0] += [1.0, 1.0]
    assert np.abs(quiet.encode(far)[quiet.group_slice("shirt")]).max() < 10
