"""Property tests: mutated pattern files raise only typed errors, never a crash."""

from __future__ import annotations

import copy
import json
import os

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from nsm_core.errors import PatternError
from nsm_core.pattern import load_pattern, pattern_from_dict, pattern_to_dict, validate

from .patterns import curvy_panel, two_squares

# CI runs a small profile; `pytest -m slow` runs the full one.
FAST_EXAMPLES = int(os.environ.get("NSM_FUZZ_EXAMPLES", "60"))
SLOW_EXAMPLES = 600

_base = two_squares()
_base.panels["curvy"] = curvy_panel()
BASE = pattern_to_dict(_base)

junk = st.one_of(st.none(), st.booleans(), st.integers(-10**6, 10**6),
                 st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=5),
                 st.lists(st.integers(-3, 12), max_size=4),
                 st.dictionaries(st.text(max_size=3), st.integers(), max_size=2))


def _paths(obj, prefix=()):
    """Every (path) to a value inside nested dicts/lists."""
    yield prefix
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield from _paths(v, prefix + (i,))


ALL_PATHS = [p for p in _paths(BASE) if p]


@st.composite
def mutated(draw):
    data = copy.deepcopy(BASE)
    for _ in range(draw(st.integers(1, 4))):
        path = draw(st.sampled_from(ALL_PATHS))
        parent = data
        try:
            for k in path[:-1]:
                parent = parent[k]
            op = draw(st.sampled_from(["replace", "delete", "dup"]))
            if op == "replace":
                parent[path[-1]] = draw(junk)
            elif op == "delete":
                del parent[path[-1]]
            elif isinstance(parent, list):
                parent.append(copy.deepcopy(parent[path[-1]]))
        except (KeyError, IndexError, TypeError):
            continue  # an earlier mutation removed this path
    return data


def _check(data) -> None:
    try:
        p = pattern_from_dict(data)
        validate(p)
    except PatternError:
        return
    # A mutation that survived must still be a savable, reloadable pattern.
    assert pattern_from_dict(json.loads(json.dumps(pattern_to_dict(p)))) is not None


@settings(max_examples=FAST_EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mutated())
def test_mutated_dicts_give_typed_errors(data):
    _check(data)


@pytest.mark.slow
@settings(max_examples=SLOW_EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mutated())
def test_mutated_dicts_give_typed_errors_slow(data):
    _check(data)


@settings(max_examples=FAST_EXAMPLES, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.binary(max_size=200))
def test_random_bytes_give_typed_errors(tmp_path, blob):
    f = tmp_path / "x.json"
    f.write_bytes(blob)
    with pytest.raises(PatternError):
        load_pattern(f)
