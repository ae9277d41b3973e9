"""Decoder D (γ → UV-position maps), the four NSM losses, training and model files.

See docs/model.md. Needs torch; nothing here imports Qt.
"""

from .checkpoint import load_decoder, save_decoder
from .decoder import Decoder, DecoderConfig
from .losses import LossWeights, inn_loss, int_loss, nor_loss, nsm_losses, rec_loss, sample_maps

__all__ = ["Decoder", "DecoderConfig", "LossWeights", "load_decoder", "save_decoder",
           "nsm_losses", "rec_loss", "inn_loss", "int_loss", "nor_loss", "sample_maps"]
