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


DATA = Path(__file__).resolve().parents[1] / "data" / "garments"


@pytest.fixture(scope="session")
def committed_dataset():
    """The committed dataset (data/garments); skips when it is absent or still empty."""
    from nsm_core.data import DatasetError, GarmentDataset

    try:
        ds = GarmentDataset(DATA)
        recs = ds.records()
    except DatasetError:
        pytest.skip("data/garments is not there")
    if not recs:
        pytest.skip("data/garments has no accepted garment yet")
    return ds
