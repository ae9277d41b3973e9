"""The suite's own rules: missing reference files fail on CI and skip loudly elsewhere."""

from __future__ import annotations

import pytest

from ..plugins import reference


@pytest.fixture
def no_reference(tmp_path, monkeypatch):
    monkeypatch.setattr(reference, "REFERENCE", tmp_path / "absent")
    monkeypatch.setattr(reference, "KOROSTELEVA", tmp_path / "absent" / "korosteleva")
    monkeypatch.setattr(reference, "_NOT_RUN", [])


@pytest.mark.parametrize("value", ["true", "1", "TRUE"])
def test_missing_reference_fails_on_ci(no_reference, monkeypatch, value):
    monkeypatch.setenv("CI", value)
    with pytest.raises(pytest.fail.Exception, match=r"CI must have \.\./shared/reference"):
        reference.require_reference("korosteleva")


def test_missing_reference_skips_loudly_elsewhere(no_reference, monkeypatch):
    monkeypatch.delenv("CI", raising=False)
    with pytest.raises(pytest.skip.Exception, match="NOT RUN"):
        reference.require_reference("korosteleva")
    assert len(reference._NOT_RUN) == 1


def test_missing_reference_still_gives_one_parametrized_case(no_reference):
    (case,) = reference.reference_params()
    assert case.id == "reference-missing"
    assert [m.name for m in case.marks] == ["reference"]


def test_present_reference_is_returned(tmp_path, monkeypatch):
    (tmp_path / "korosteleva").mkdir()
    monkeypatch.setattr(reference, "REFERENCE", tmp_path)
    monkeypatch.setenv("CI", "true")
    assert reference.require_reference("korosteleva") == tmp_path / "korosteleva"
