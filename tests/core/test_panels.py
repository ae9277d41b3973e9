"""The panel-slot registry: 33 slots in 10 groups; every reference file maps onto it."""

from __future__ import annotations

import numpy as np
import pytest

from nsm_core.errors import UnsupportedPanelError
from nsm_core.panels import groups_of, load_registry, match_type, slots_of
from nsm_core.pattern import load_pattern, sample_edge
from nsm_core.pattern.geometry import signed_area

from ..plugins.reference import reference_files, reference_params
from .patterns import two_squares


def test_registry_counts_and_consistency():
    reg = load_registry()
    assert len(reg.slots) == 33 and len(reg.groups) == 10
    for g, slots in reg.groups.items():
        assert all(reg.slots[s].group == g for s in slots)
    for s, info in reg.slots.items():
        if info.mirror:
            assert reg.slots[info.mirror].mirror == s
            assert reg.slots[info.mirror].n_edges == info.n_edges
    used = {d["slot"] for t in reg.types.values() for d in t.values()}
    assert used == set(reg.slots)
    for t in reg.types:
        slots = [d["slot"] for d in reg.types[t].values()]
        assert len(slots) == len(set(slots)), f"{t} uses a slot twice"
        # Groups are all-or-nothing within a type.
        for g in reg.type_groups(t):
            assert set(reg.groups[g]) <= set(slots), (t, g)


@pytest.mark.parametrize("path", reference_params(), ids=lambda p: f"{p.parent.name}/{p.name}")
def test_reference_files_map_to_slots(path):
    p = load_pattern(path)
    assert match_type(p) is not None
    slots = slots_of(p)
    assert set(slots) == set(p.panels)
    for a in slots.values():
        assert len(a.runs) == load_registry().slots[a.slot].n_edges


def _corners(pattern, assignment):
    """Run-start vertices of a mapped panel, normalised to its bounding box.

    A clockwise loop is a panel drawn mirrored (its rotation flips it back), so it is
    mirrored in x first, as the encoder does.
    """
    panel = pattern.panels[assignment.panel]
    starts = np.array([panel.vertices[panel.edges[r[0]].start] for r in assignment.runs])
    pts = np.concatenate([sample_edge(panel, e, 8) for e in panel.edges])
    if signed_area(pts) < 0:
        starts, pts = starts * [-1, 1], pts * [-1, 1]
    lo, hi = pts.min(0), pts.max(0)
    return (starts - lo) / (hi - lo)


def test_runs_give_the_same_corner_layout_for_every_type_of_a_slot(reference_dir):
    """Merging runs must line slot edges up by role: the corners agree across types."""
    seen: dict[str, np.ndarray] = {}
    for path in reference_files():
        if "_TA_pose" in path.name:
            continue  # rotated legs: same slots, other 2D proportions
        p = load_pattern(path)
        for a in slots_of(p).values():
            c = _corners(p, a)
            if a.slot in seen:
                np.testing.assert_allclose(c, seen[a.slot], atol=0.36,
                                           err_msg=f"{path.name}:{a.panel}→{a.slot}")
            else:
                seen[a.slot] = c


def test_groups_of_reference_types(reference_dir):
    tee = load_pattern(reference_dir / "templates/basic_tee/tee_hood.json")
    assert groups_of(tee) == ["shirt", "sleeves", "hood"]
    jump = load_pattern(reference_dir / "templates/combos/wb_jumpsuit_sleeveless.json")
    assert groups_of(jump) == ["bodice", "waistband", "pants"]


def test_unknown_panels_are_named():
    with pytest.raises(UnsupportedPanelError) as info:
        slots_of(two_squares())
    assert info.value.panels == ["a", "b"]


def test_incomplete_group_is_unsupported(reference_dir):
    p = load_pattern(reference_dir / "templates/basic_tee/tee.json")
    del p.panels["rbsleeve"]
    p.stitches = [s for s in p.stitches if "rbsleeve" not in (s.a.panel, s.b.panel)]
    with pytest.raises(UnsupportedPanelError) as info:
        slots_of(p)
    assert set(info.value.panels) == {"lfsleeve", "lbsleeve", "rfsleeve"}
    assert "sleeves" in str(info.value)


def test_unknown_extra_panel_alone_is_named(reference_dir):
    p = load_pattern(reference_dir / "templates/skirts/skirt_2_panels.json")
    p.panels["pocket"] = two_squares().panels["a"]
    with pytest.raises(UnsupportedPanelError) as info:
        slots_of(p)
    assert info.value.panels == ["pocket"]
