"""The four losses of D (rec, inn, int, nor) on hand-made cases of known value."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from nsm_core.model import (
    LossWeights,
    inn_loss,
    int_loss,
    nor_loss,
    nsm_losses,
    rec_loss,
    sample_maps,
)
from nsm_core.uv import SlotFrame

torch.set_num_threads(1)  # the CPUs are shared: one thread is faster and steadier


# ---- losses: hand-made cases of known value --------------------------------------------

def _grid_map(r: int, a: float = 1.0, b: float = 1.0, z: float = 0.0) -> torch.Tensor:
    """(3, r, r): Y[i, j] = (a·j, −b·i, z), a plane with column step a and row step b cm."""
    i, j = torch.meshgrid(torch.arange(r, dtype=torch.float32),
                          torch.arange(r, dtype=torch.float32), indexing="ij")
    return torch.stack([a * j, -b * i, torch.full_like(i, z)])


def test_rec_loss_is_the_masked_l1_per_texel():
    pred = torch.zeros(2, 3, 4, 4)
    target = torch.zeros(2, 3, 4, 4)
    target[:, 0], target[:, 1] = 1.0, -2.0  # |1| + |−2| = 3 cm per texel
    mask = torch.zeros(2, 4, 4, dtype=torch.bool)
    mask[0, :2, :2] = True
    mask[1, 3, 3] = True
    pred[~mask[:, None].expand(-1, 3, -1, -1)] = 100.0  # outside the mask: ignored
    target_out = target.clone()
    assert rec_loss(pred, target_out, mask).item() == pytest.approx(3.0)
    assert rec_loss(pred, pred, mask).item() == 0.0
    assert rec_loss(pred, target, torch.zeros_like(mask)).item() == 0.0


def test_inn_loss_counts_only_pairs_inside_the_mask():
    r = 5
    y = _grid_map(r, a=2.0, b=1.0)[None]  # column pairs 2 cm apart, row pairs 1 cm
    full = torch.ones(1, r, r, dtype=torch.bool)
    s = torch.tensor([1.0])
    # Equal numbers of row and column pairs: (|1 − 1| + |2 − 1|) / 2.
    assert inn_loss(y, full, s).item() == pytest.approx(0.5)
    assert inn_loss(y, full, torch.tensor([2.0])).item() == pytest.approx(0.5)
    assert inn_loss(y, full, torch.tensor([1.5])).item() == pytest.approx(0.5)
    # One row of three texels: two column pairs only.
    row = torch.zeros(1, r, r, dtype=torch.bool)
    row[0, 2, 1:4] = True
    assert inn_loss(y, row, s).item() == pytest.approx(1.0)
    # A pair with one texel outside never counts, whatever the map does there.
    y2 = y.clone()
    y2[0, :, 0, :] = 1e4
    assert inn_loss(y2, row, s).item() == pytest.approx(1.0)
    # Per-panel texel sizes.
    two = torch.cat([y, y])
    assert inn_loss(two, torch.cat([row, row]), torch.tensor([1.0, 2.0])).item() == \
        pytest.approx(0.5)
    # Zero-length neighbours still give finite gradients.
    flat = torch.zeros(1, 3, r, r, requires_grad=True)
    inn_loss(flat, full, s).backward()
    assert torch.isfinite(flat.grad).all()


def test_sampling_matches_slot_frame_to_unit_at_texel_centres():
    r = 8
    frame = SlotFrame("s", (-10.0, -4.0), 16.0)
    y = _grid_map(r)[None]  # value (j, −i, 0) at texel (i, j)
    ij = np.array([[0, 0], [3, 5], [7, 7], [2, 6]])
    centres = frame.from_texel(np.stack([ij[:, 1] + 0.5, ij[:, 0] + 0.5], 1), r)
    uv = torch.from_numpy(frame.to_unit(centres)).float()[None]
    got = sample_maps(y, torch.tensor([0]), uv)[0]
    np.testing.assert_allclose(got[:, 0], ij[:, 1], atol=1e-5)
    np.testing.assert_allclose(got[:, 1], -ij[:, 0], atol=1e-5)
    # Half-way between two texel centres: the mean of the two.
    mid = frame.from_texel(np.array([[3.0, 2.5]]), r)  # between columns 2 and 3
    v = sample_maps(y, torch.tensor([0]), torch.from_numpy(frame.to_unit(mid)).float()[None])
    assert v[0, 0, 0].item() == pytest.approx(2.5)


def test_sampling_is_grid_sample_with_border_padding_values_and_gradients():
    import torch.nn.functional as F

    g = torch.Generator().manual_seed(0)
    maps = torch.randn(5, 3, 8, 8, generator=g, dtype=torch.float64, requires_grad=True)
    panel = torch.tensor([0, 3, 3, 4, 1, 0])
    uv = torch.rand(6, 7, 2, generator=g, dtype=torch.float64) * 2.4 - 1.2  # some outside
    uv[0, :4] = torch.tensor([[-1.0, -1.0], [1.0, 1.0], [1.0, -1.0], [0.9375, 0.9375]])
    want = F.grid_sample(maps[panel], uv[:, None], mode="bilinear", padding_mode="border",
                         align_corners=False)[:, :, 0].permute(0, 2, 1)
    got = sample_maps(maps, panel, uv)
    torch.testing.assert_close(got, want, rtol=0, atol=1e-12)
    w = torch.randn(got.shape, generator=g, dtype=torch.float64)
    g_want, = torch.autograd.grad((want * w).sum(), maps)
    g_got, = torch.autograd.grad((got * w).sum(), maps)
    torch.testing.assert_close(g_got, g_want, rtol=0, atol=1e-12)


def test_finite_difference_normals_are_the_cross_product_of_the_differences():
    from nsm_core.model.losses import finite_difference_normals

    y = torch.randn(2, 3, 5, 5, generator=torch.Generator().manual_seed(1), dtype=torch.float64)
    di = y[:, :, 1:, :-1] - y[:, :, :-1, :-1]
    dj = y[:, :, :-1, 1:] - y[:, :, :-1, :-1]
    torch.testing.assert_close(finite_difference_normals(y), torch.cross(di, dj, dim=1),
                               rtol=0, atol=1e-12)


def test_int_loss_compares_the_paired_samples_of_both_sides():
    r = 8
    maps = torch.stack([_grid_map(r), _grid_map(r, z=5.0), _grid_map(r, z=-1.0)])
    uv = torch.tensor([[[-0.5, -0.5], [0.0, 0.25], [0.5, 0.5]]])  # (1 stitch, 3 points, 2)
    # Same points on maps 0 and 1: they differ by 5 cm in z only.
    assert int_loss(maps, torch.tensor([0]), uv, torch.tensor([1]), uv).item() == \
        pytest.approx(5.0)
    # Two stitches: 5 and 1 cm → mean 3.
    assert int_loss(maps, torch.tensor([0, 0]), uv.repeat(2, 1, 1), torch.tensor([1, 2]),
                    uv.repeat(2, 1, 1)).item() == pytest.approx(3.0)
    # Points in reverse order on the b side: x of a and b differ.
    flipped = int_loss(maps, torch.tensor([0]), uv, torch.tensor([0]), uv.flip(1)).item()
    assert flipped > 1.0
    assert int_loss(maps, torch.zeros(0, dtype=torch.long), uv[:0], torch.zeros(
        0, dtype=torch.long), uv[:0]).item() == 0.0


def test_nor_loss_is_one_minus_cosine_of_finite_difference_normals():
    r = 6
    y = _grid_map(r, a=1.5, b=1.5)[None]  # u right, v up: the normal is +z
    mask = torch.ones(1, r, r, dtype=torch.bool)

    def normal(v):
        return torch.tensor(v, dtype=torch.float32)[None, :, None, None].expand(1, 3, r, r)

    assert nor_loss(y, normal([0, 0, 1]), mask).item() == pytest.approx(0.0, abs=1e-6)
    assert nor_loss(y, normal([0, 0, -1]), mask).item() == pytest.approx(2.0)
    assert nor_loss(y, normal([1, 0, 0]), mask).item() == pytest.approx(1.0)
    c = math.cos(math.radians(60))
    assert nor_loss(y, normal([0, math.sin(math.radians(60)), c]), mask).item() == \
        pytest.approx(1 - c, abs=1e-6)
    # Texels whose forward neighbours leave the mask are skipped: one valid texel here.
    m = torch.zeros(1, r, r, dtype=torch.bool)
    m[0, 2:4, 2:4] = True
    n = normal([0, 0, 1]).clone()
    n[0, :, 3, 3] = torch.tensor([0.0, 0.0, -1.0])  # not a valid texel: ignored
    assert nor_loss(y, n, m).item() == pytest.approx(0.0, abs=1e-6)


def test_total_is_the_weighted_sum():
    r = 6
    y = _grid_map(r)[None].repeat(2, 1, 1, 1)
    batch = {"target": y + 1.0, "mask": torch.ones(2, r, r, dtype=torch.bool),
             "texel_cm": torch.tensor([2.0, 2.0]),
             "normal": torch.tensor([0.0, 0, 1])[None, :, None, None].expand(2, 3, r, r),
             "stitch_a": torch.tensor([0]), "stitch_b": torch.tensor([1]),
             "uv_a": torch.zeros(1, 3, 2), "uv_b": torch.zeros(1, 3, 2)}
    t = nsm_losses(y, batch, LossWeights(rec=2.0, inn=0.5, int=1.0, nor=1.0))
    assert t["rec"].item() == pytest.approx(3.0)
    assert t["inn"].item() == pytest.approx(1.0)
    assert t["total"].item() == pytest.approx(2 * 3.0 + 0.5 * 1.0 + 0 + 0, abs=1e-5)
    assert LossWeights().to_dict() == {"rec": 1.0, "inn": 1e-3, "int": 1e-4, "nor": 1e-2}
