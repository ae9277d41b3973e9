"""A GarmentModel that needs no shipped weights: an encoder fitted on template samples and
an untrained decoder (it outputs its mean map)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from nsm_core import templates
from nsm_core.encoding import PCAEncoder
from nsm_core.model.decoder import Decoder, DecoderConfig
from nsm_core.pipeline import GarmentModel
from nsm_core.uv import load_frames


@pytest.fixture(scope="module")
def model() -> GarmentModel:
    """An encoder fitted on template samples and an untrained decoder (outputs its mean)."""
    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    pats = [templates.sample(t, rng) for t in templates.TEMPLATE_TYPES for _ in range(6)]
    return GarmentModel(Decoder(DecoderConfig(res=32)), PCAEncoder().fit(pats), load_frames())
