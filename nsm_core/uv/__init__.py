"""UV frames of the slots, mask rasterisation, and baking UV-position / normal maps."""

from .frames import PanelFrames, SlotFrame, load_frames, panel_points_in_frame
from .garment import SlotMaps, bake_garment, pattern_frames, pattern_masks
from .maps import bake_panel_maps, lookup_positions, rasterize_mask

__all__ = ["PanelFrames", "SlotFrame", "load_frames", "pattern_frames", "panel_points_in_frame",
           "bake_panel_maps", "lookup_positions", "rasterize_mask", "SlotMaps", "bake_garment",
           "pattern_masks"]
