"""Panels find their NSM slots by structure: roles from the stitch graph, 3D placement and
shape (`roles`), slot assignment with merged split halves and split predictions (`match`)."""

from .match import SlotMatch, match_slots
from .roles import GROUP_ROLES, LOWER_ROLES, ROLES, UPPER_ROLES, PanelRole, name_hint, panel_roles

__all__ = ["GROUP_ROLES", "LOWER_ROLES", "ROLES", "UPPER_ROLES", "PanelRole", "SlotMatch",
           "match_slots", "name_hint", "panel_roles"]
