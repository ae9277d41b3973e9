"""Slot frames, masks, and bake → map → lookup."""

from __future__ import annotations

import numpy as np
import pytest
import triangle

from nsm_core.pattern import Edge, Panel, panel_outline
from nsm_core.uv import SlotFrame, bake_panel_maps, lookup_positions, rasterize_mask
from nsm_core.uv.frames import fit_frames, is_mirrored, panel_points_in_frame


def _panel(clockwise: bool = False) -> Panel:
    v = np.array([[-20, -15], [20, -15], [14, 15], [-14, 15]], dtype=float)
    if clockwise:
        v = v[::-1].copy()
    return Panel("p", v, [Edge(0, 1, "quadratic", ((0.5, -0.1),)), Edge(1, 2), Edge(2, 3),
                          Edge(3, 0)])


def _mesh(panel: Panel):
    out = panel_outline(panel, 24)
    n = len(out)
    seg = np.stack([np.arange(n), (np.arange(n) + 1) % n], 1)
    t = triangle.triangulate({"vertices": out, "segments": seg}, "pq30a1.0")
    return t["vertices"], t["triangles"]


def _drape(uv: np.ndarray) -> np.ndarray:
    """Roll the flat panel onto a cylinder of radius 25 cm (a torso-like bend)."""
    r = 25.0
    a = uv[:, 0] / r
    return np.stack([r * np.sin(a), uv[:, 1] + 100, r * np.cos(a)], 1)


def test_frame_round_trip_and_texel_size():
    f = SlotFrame("s", (-50.0, -40.0), 96.0)
    pts = np.array([[0.0, 0.0], [-50.0, 56.0], [10.0, -3.0]])
    np.testing.assert_allclose(f.from_texel(f.to_texel(pts, 64), 64), pts, atol=1e-9)
    assert f.cm_per_texel(128) == pytest.approx(0.75)
    # The top-left corner of the window is texel (0, 0); y grows up in cm, down in rows.
    np.testing.assert_allclose(f.to_texel(np.array([[-50.0, 56.0]]), 64), [[0.0, 0.0]])
    np.testing.assert_allclose(f.to_unit(np.array([[-50.0, 56.0], [46.0, -40.0]])),
                               [[-1, -1], [1, 1]])


def test_fit_frames_holds_every_outline_with_margin():
    a = _panel()
    b = _panel()
    b.vertices = b.vertices * 1.5
    frames = fit_frames({"s": [panel_outline(a), panel_outline(b)]})
    f = frames["s"]
    t = f.to_texel(panel_outline(b), 64)
    assert t.min() > 1 and t.max() < 63


def test_mask_area_matches_polygon_area():
    p = _panel()
    f = fit_frames({"s": [panel_outline(p)]})["s"]
    for res in (64, 128):
        mask = rasterize_mask(f.to_texel(panel_outline(p, 32), res), res)
        area = mask.sum() * f.cm_per_texel(res) ** 2
        from nsm_core.pattern.geometry import signed_area

        true = signed_area(panel_outline(p, 64))
        assert abs(area - true) / true < 0.03


def test_clockwise_panels_are_mirrored_into_the_canonical_layout():
    ccw, cw = _panel(), _panel(clockwise=True)
    assert not is_mirrored(ccw) and is_mirrored(cw)
    np.testing.assert_allclose(panel_points_in_frame(cw, cw.vertices), cw.vertices * [-1, 1])


@pytest.mark.parametrize("res", [64, 128])
def test_bake_then_lookup_reproduces_draped_vertices(res):
    p = _panel()
    uv, faces = _mesh(p)
    pos = _drape(uv)
    f = fit_frames({"s": [panel_outline(p)]})["s"]
    tex = f.to_texel(uv, res)
    mask = rasterize_mask(f.to_texel(panel_outline(p, 32), res), res)
    normals = np.tile([0.0, 0.0, 1.0], (len(uv), 1))
    pmap, nmap = bake_panel_maps(tex, faces, pos, mask, normals)
    assert pmap.shape == (res, res, 3) and pmap.dtype == np.float32
    assert np.all(pmap[~mask] == 0) and np.all(np.isfinite(pmap))
    np.testing.assert_allclose(np.linalg.norm(nmap[mask], axis=1), 1.0, atol=1e-5)
    got = lookup_positions(pmap, tex, mask)
    err = np.linalg.norm(got - pos, axis=1)
    limit = 0.5 if res == 128 else 1.0
    assert err.max() < limit, f"max error {err.max():.3f} cm at {res}²"


def test_v2_frames_hold_v2_designs_and_overflow_is_measured(tmp_path):
    from nsm_core.uv.fit import collect_outlines, overflow
    from nsm_core.uv.frames import load_frames, save_frames

    types = ("tee", "skirt_2_panels")
    v2 = collect_outlines(6, seed=3, space="own,edits", types=types)
    v1 = collect_outlines(6, seed=3, space="v1", types=types)
    assert set(v2) == set(v1) == {"shirt_front", "shirt_back", "sleeve_lf", "sleeve_lb",
                                  "sleeve_rf", "sleeve_rb", "skirt_front", "skirt_back"}
    path = tmp_path / "uv_frames.json"
    save_frames(fit_frames(v2), path)
    frames = load_frames(str(path))
    assert all(o["panels_outside"] == 0.0 for o in overflow(frames, v2).values())
    # A panel 5 cm past a frame's right edge is counted, and by how far.
    f = frames["skirt_front"]
    out = {"skirt_front": [np.array([[f.origin[0] + f.extent + 5.0, f.origin[1] + 1.0]])]}
    got = overflow(frames, out)["skirt_front"]
    assert got["panels_outside"] == 1.0 and abs(got["max_beyond_cm"] - 5.0) < 1e-9
    assert overflow({}, out)["skirt_front"]["panels_outside"] == 1.0


def test_panel_frames_fit_each_panel_and_survive_a_file_round_trip(tmp_path):
    from nsm_core.templates import default_pattern
    from nsm_core.uv.frames import PanelFrames, load_frames, save_frames
    from nsm_core.uv.garment import canonical_outline, pattern_frames, pattern_masks

    slots = load_frames()
    path = tmp_path / "uv_frames.json"
    save_frames(PanelFrames(slots, margin=0.1), path)
    frames = load_frames(str(path))
    assert isinstance(frames, PanelFrames) and frames.margin == pytest.approx(0.1)
    assert dict(frames) == dict(slots)
    save_frames(slots, tmp_path / "slot.json")
    assert not isinstance(load_frames(str(tmp_path / "slot.json")), PanelFrames)

    tee = default_pattern("tee")
    assert pattern_frames(tee, slots) is slots  # slot frames: unchanged
    own = pattern_frames(tee, frames)
    assert pattern_frames(tee, own) is own  # a garment's own frames: idempotent
    from nsm_core.panels import slots_of

    for name, a in slots_of(tee).items():
        q = canonical_outline(tee.panels[name])
        f = own[a.slot]
        # The window is the outline's bounding square with the margin on its longer side.
        assert f.extent == pytest.approx(np.ptp(q, axis=0).max() * 1.2)
        t = f.to_texel(q, 64)
        assert t.min() >= 64 * 0.1 / 1.2 - 1e-6 and t.max() <= 64 * 1.1 / 1.2 + 1e-6
        assert f.extent < slots[a.slot].extent  # the slot window is larger
    # A panel moved within its slot keeps its mask in its own frame, not in the slot's.
    moved = tee.copy()
    moved.panels["front"].vertices = moved.panels["front"].vertices + [6.0, -4.0]
    slot_of = slots_of(tee)["front"].slot
    m0, m1 = pattern_masks(tee, 64, frames)[slot_of], pattern_masks(moved, 64, frames)[slot_of]
    assert np.array_equal(m0, m1)
    assert not np.array_equal(pattern_masks(tee, 64, slots)[slot_of],
                              pattern_masks(moved, 64, slots)[slot_of])


def test_a_rewritten_frames_file_is_read_again(tmp_path):
    import os

    from nsm_core.errors import ModelFileError
    from nsm_core.uv.frames import SlotFrame, load_frames, save_frames

    path = tmp_path / "uv_frames.json"
    save_frames({"shirt_front": SlotFrame("shirt_front", (0.0, 0.0), 60.0)}, path)
    first = load_frames(str(path))
    assert load_frames(str(path)) is first  # cached while the file is unchanged
    save_frames({"shirt_front": SlotFrame("shirt_front", (1.0, 2.0), 70.0)}, path)
    st = path.stat()  # same size: make sure the time differs even on a coarse clock
    os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns + 10**9))
    again = load_frames(str(path))
    assert again["shirt_front"].extent == 70.0 and again["shirt_front"].origin == (1.0, 2.0)
    path.unlink()
    with pytest.raises(ModelFileError, match="cannot read the slot UV frames"):
        load_frames(str(path))
