"""Decoder D (γ → UV-position maps), the four NSM losses, training and model files.

See docs/model.md. Needs torch, imported only when one of these names is first used, so
that `nsm --help` and the subcommand modules in this package start without it.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # what type checkers see; at run time __getattr__ below imports them
    from .checkpoint import load_decoder as load_decoder
    from .checkpoint import save_decoder as save_decoder
    from .decoder import Decoder as Decoder
    from .decoder import DecoderConfig as DecoderConfig
    from .losses import LossWeights as LossWeights
    from .losses import inn_loss as inn_loss
    from .losses import int_loss as int_loss
    from .losses import nor_loss as nor_loss
    from .losses import nsm_losses as nsm_losses
    from .losses import rec_loss as rec_loss
    from .losses import sample_maps as sample_maps

# name -> submodule it lives in
_WHERE = {
    "load_decoder": "checkpoint", "save_decoder": "checkpoint",
    "Decoder": "decoder", "DecoderConfig": "decoder",
    "LossWeights": "losses", "nsm_losses": "losses", "rec_loss": "losses",
    "inn_loss": "losses", "int_loss": "losses", "nor_loss": "losses", "sample_maps": "losses",
}
__all__ = list(_WHERE)


def __getattr__(name: str) -> Any:
    """Import the submodule that defines `name` on first use (PEP 562)."""
    if name not in _WHERE:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{_WHERE[name]}", __name__), name)
    globals()[name] = value
    return value
