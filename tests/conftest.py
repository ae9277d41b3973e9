"""Shared fixtures: the reference sewing patterns in ../shared (skipped when absent)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

os.environ.setdefault("PYVISTA_MULTI_SAMPLES", "0")

REFERENCE = Path(__file__).resolve().parents[2] / "shared" / "reference" / "korosteleva"


def reference_files() -> list[Path]:
    """All 23 reference templates and both dataset samples (empty when ../shared is absent)."""
    if not REFERENCE.is_dir():
        return []
    return sorted(REFERENCE.glob("templates/*/*.json")) + sorted(
        REFERENCE.glob("samples/*/specification.json"))


@pytest.fixture
def reference_dir() -> Path:
    """The reference folder; skips the test when ../shared is not there."""
    if not REFERENCE.is_dir():
        pytest.skip("../shared/reference is not present")
    return REFERENCE
