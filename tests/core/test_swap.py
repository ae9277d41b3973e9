"""Swaps offer only what works, and fitted seams agree (nsm_core.swap)."""

from __future__ import annotations

import pytest

from nsm_core import templates
from nsm_core.pattern import validate
from nsm_core.swap import SEAM_TOLERANCE, fit_seams, seam_lengths, swap_options


def worst(pattern) -> float:
    """The largest relative length difference over the stitches."""
    return max((s.relative for s in seam_lengths(pattern)), default=0.0)


def test_options_grey_out_what_no_garment_combines_with_a_reason():
    opts = swap_options(templates.default_pattern("dress"))
    assert opts["skirt_4"]["skirt_4_panels"].startswith("no garment the model knows has")
    assert "4-panel" in opts["skirt_4"]["skirt_4_panels"].lower() or \
        "skirt" in opts["skirt_4"]["skirt_4_panels"].lower()
    assert opts["sleeves"][""] == ""  # sleeveless dress exists
    assert opts["pants"]["jumpsuit"] == ""  # the skirt becomes trousers
    tee = swap_options(templates.default_pattern("tee"))
    assert tee["waistband"]["skirt_waistband"] != ""
    assert tee["hood"]["tee_hood"] == ""
    assert "" not in tee["hood"]  # nothing to remove


@pytest.mark.parametrize("start", ["tee", "dress", "jacket_hood", "skirt_2_panels"])
def test_every_offered_swap_is_valid_and_its_seams_fit(model, start):
    p = templates.default_pattern(start)
    n = 0
    for group, choices in swap_options(p).items():
        for variant, why in choices.items():
            if why:
                continue
            q = fit_seams(model.swap_group(p, group, variant or None))
            validate(q)
            assert worst(q) <= SEAM_TOLERANCE, (group, variant, worst(q))
            n += 1
    assert n >= 5


def test_fit_seams_lengthens_a_short_side_and_keeps_the_rest():
    p = templates.default_pattern("tee")
    s = p.stitches[0]
    panel = p.panels[s.a.panel]
    e = panel.edges[s.a.edge]
    # Shorten one side by moving its end vertex 15 % of the way back.
    start = panel.vertices[e.start].copy()
    panel.vertices[e.end] = start + 0.85 * (panel.vertices[e.end] - start)
    assert worst(p) > 0.05
    q = fit_seams(p)
    validate(q)
    assert worst(q) <= SEAM_TOLERANCE
    assert worst(p) > 0.05  # the input is untouched
