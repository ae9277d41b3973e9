"""Property tests over edit sequences: every outcome is a typed error or a valid pattern.

Drags include degenerate ones (collapsing an edge onto its neighbour, crossing the
outline, huge and NaN coordinates) and panel deletions; a refused edit leaves the
current pattern untouched, as the editor's document does.
"""

from __future__ import annotations

import os

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from nsm_core import templates
from nsm_core.errors import PatternError
from nsm_core.pattern import load_pattern, save_pattern, validate
from nsm_core.pattern.edit import HandleKey, handle_position, move_handle, remove_panel

FAST = int(os.environ.get("NSM_FUZZ_EXAMPLES", "40"))
SLOW = 1000

BASES = {t: templates.default_pattern(t) for t in ("tee", "skirt_4_panels", "jumpsuit")}

coordinate = st.one_of(
    st.floats(-5, 5),                                   # a small drag
    st.floats(-200, 200),                               # across the sheet
    st.sampled_from([np.nan, np.inf, -np.inf, 1e9, -1e12]),  # garbage input
)
op = st.one_of(
    st.tuples(st.just("drag"), st.integers(0, 99), st.integers(0, 99), coordinate, coordinate),
    st.tuples(st.just("control"), st.integers(0, 99), st.integers(0, 99), coordinate, coordinate),
    st.tuples(st.just("collapse"), st.integers(0, 99), st.integers(0, 99), st.just(0.0),
              st.just(0.0)),
    st.tuples(st.just("delete"), st.integers(0, 99), st.just(0), st.just(0.0), st.just(0.0)),
)


def _apply(pattern, step):
    kind, a, b, dx, dy = step
    names = list(pattern.panels)
    if not names:
        raise PatternError("the pattern has no panels")
    name = names[a % len(names)]
    panel = pattern.panels[name]
    if kind == "delete":
        return remove_panel(pattern, name)
    if kind == "control":
        curved = [i for i, e in enumerate(panel.edges) if e.kind in ("quadratic", "cubic")]
        if curved:
            e = curved[b % len(curved)]
            key = HandleKey(name, 0, e)
            return move_handle(pattern, key, handle_position(pattern, key) + [dx, dy])
    vi = b % len(panel.vertices)
    key = HandleKey(name, vi)
    if kind == "collapse":  # onto the next vertex: a zero-length edge
        target = panel.vertices[(vi + 1) % len(panel.vertices)]
        return move_handle(pattern, key, target)
    return move_handle(pattern, key, handle_position(pattern, key) + [dx, dy])


def _run(base_name, steps):
    current = BASES[base_name]
    for step in steps:
        snapshot = current.copy()
        try:
            cand = _apply(current, step)
            validate(cand)
        except PatternError:
            # Refused: the document keeps its pattern, bit for bit.
            for n, p in current.panels.items():
                np.testing.assert_array_equal(p.vertices, snapshot.panels[n].vertices)
            continue
        current = cand
    validate(current)


@settings(max_examples=FAST, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(sorted(BASES)), st.lists(op, min_size=1, max_size=8))
def test_edit_sequences_give_typed_errors_or_valid_patterns(base_name, steps):
    _run(base_name, steps)


@pytest.mark.slow
@settings(max_examples=SLOW, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(sorted(BASES)), st.lists(op, min_size=1, max_size=8))
def test_edit_sequences_slow(base_name, steps):
    _run(base_name, steps)


def test_base_patterns_are_not_mutated_by_edits():
    before = {n: p.vertices.copy() for n, p in BASES["tee"].panels.items()}
    move_handle(BASES["tee"], HandleKey("front", 0), np.array([1e9, 0.0]))
    for n, v in before.items():
        np.testing.assert_array_equal(BASES["tee"].panels[n].vertices, v)


def test_kill_during_save_leaves_the_old_file_intact(tmp_path):
    """A process killed (SIGKILL) mid-save never leaves a half-written pattern."""
    import signal
    import subprocess
    import sys
    import time

    path = tmp_path / "p.json"
    save_pattern(BASES["tee"], path)
    before = path.read_text()
    code = (
        "import sys; from nsm_core import templates; from nsm_core.pattern import save_pattern\n"
        "p = templates.default_pattern('jumpsuit')\n"
        "print('ready', flush=True)\n"
        "while True: save_pattern(p, sys.argv[1])\n")
    proc = subprocess.Popen([sys.executable, "-c", code, str(path)], stdout=subprocess.PIPE)
    assert proc.stdout.readline().strip() == b"ready"
    time.sleep(0.3)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    proc.stdout.close()
    text = path.read_text()
    loaded = load_pattern(path)  # whole and valid: the old tee or a complete jumpsuit
    assert text == before or set(loaded.panels) == set(BASES["jumpsuit"].panels)
