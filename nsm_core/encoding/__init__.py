"""The unified sewing-pattern encoder: slot-edge samples → PCA per basic panel group → γ.

See docs/model.md for the layout of γ and the design choices.
"""

from .pca import DEFAULT_H, DEFAULT_M, EncodingError, GroupPCA, PCAEncoder
from .refit import pattern_from_slot_edges
from .sampling import group_samples, sample_run, slot_samples

__all__ = ["DEFAULT_H", "DEFAULT_M", "EncodingError", "GroupPCA", "PCAEncoder",
           "pattern_from_slot_edges", "group_samples", "sample_run", "slot_samples"]
