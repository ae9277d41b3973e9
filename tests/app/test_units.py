"""Qt-free app logic (app.document): what part of a pattern NSM can encode."""

from __future__ import annotations

import numpy as np
import pytest

from app.document import encodable_part, structure_key
from nsm_core.pattern import load_pattern
from nsm_core.pattern.model import Edge, Panel

from .conftest import TEE


@pytest.fixture(scope="module")
def tee():
    return load_pattern(TEE)


def test_encodable_part_drops_unknown_panels_and_their_stitches(tee):
    p = tee.copy()
    p.panels["pocket"] = Panel("pocket", np.array([[0, 0], [5, 0], [5, 5]]),
                               [Edge(0, 1), Edge(1, 2), Edge(2, 0)])
    sub, dropped = encodable_part(p)
    assert dropped == ["pocket"] and set(sub.panels) == set(tee.panels)
    assert structure_key(sub) == structure_key(tee)
