"""Decoder D: shapes, batching, normalisation, its sub-pixel upsampling."""

from __future__ import annotations

import pytest
import torch

from nsm_core.model import (
    Decoder,
    DecoderConfig,
)

torch.set_num_threads(1)  # the CPUs are shared: one thread is faster and steadier


# ---- decoder ------------------------------------------------------------------------------

@pytest.mark.parametrize("res", [64, 128])
def test_decoder_shapes_and_batching(res):
    torch.manual_seed(0)
    model = Decoder(DecoderConfig(res=res)).eval()
    gamma = torch.randn(2, 130)
    garment = torch.tensor([0, 0, 0, 1, 1])
    slot = torch.tensor([0, 1, 7, 13, 14])
    with torch.no_grad():
        out = model(gamma, garment, slot)
        assert out.shape == (5, 3, res, res) and out.dtype == torch.float32
        # A panel's map depends only on its garment's γ and its slot.
        alone = model(gamma[1:], torch.tensor([0]), torch.tensor([14]))
    torch.testing.assert_close(out[4:], alone, rtol=1e-4, atol=1e-4)


def test_decoder_normalisation_is_applied_in_cm():
    torch.manual_seed(0)
    model = Decoder(DecoderConfig(res=32)).eval()
    mean = torch.zeros(33, 3)
    mean[5] = torch.tensor([10.0, 120.0, -3.0])
    model.set_normalisation(mean, 25.0)
    g = torch.randn(1, 130)
    with torch.no_grad():
        raw = model.forward_normalised(g, torch.tensor([0]), torch.tensor([5]))
        out = model(g, torch.tensor([0]), torch.tensor([5]))
    torch.testing.assert_close(out, raw * 25.0 + mean[5][None, :, None, None])
    assert "slot_mean" in model.state_dict() and "pos_scale" in model.state_dict()


def test_decoder_config_checks_the_resolution():
    with pytest.raises(ValueError):
        DecoderConfig(res=100)
    assert DecoderConfig(res=128).widths() == [96, 48, 24, 16, 16]


def test_upsample_conv_equals_nearest_upsampling_then_conv():
    import torch.nn.functional as F

    from nsm_core.model.decoder import upsample_conv3x3

    g = torch.Generator().manual_seed(0)
    for n in (1, 5, 8):
        x = torch.randn(3, 7, n, n, generator=g, dtype=torch.float64)
        w = torch.randn(4, 7, 3, 3, generator=g, dtype=torch.float64)
        want = F.conv2d(F.interpolate(x, scale_factor=2, mode="nearest"), w, padding=1)
        torch.testing.assert_close(upsample_conv3x3(x, w), want, rtol=0, atol=1e-12)
