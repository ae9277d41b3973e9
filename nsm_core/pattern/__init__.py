"""Sewing patterns: data model, file formats, geometry, validation, SVG."""

from .geometry import edge_length, panel_outline, place_points, rotation_matrix, sample_edge
from .io import load_pattern, pattern_from_dict, pattern_to_dict, save_pattern
from .model import Edge, EdgeRef, Panel, SewingPattern, Stitch
from .validate import PatternWarning, find_problems, is_valid, validate

__all__ = [
    "Edge", "EdgeRef", "Panel", "SewingPattern", "Stitch", "PatternWarning",
    "edge_length", "panel_outline", "place_points", "rotation_matrix", "sample_edge",
    "load_pattern", "save_pattern", "pattern_from_dict", "pattern_to_dict",
    "find_problems", "is_valid", "validate",
]
