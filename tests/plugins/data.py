"""The committed dataset (data/garments) as a session fixture."""

from __future__ import annotations

from pathlib import Path

import pytest

DATA = Path(__file__).resolve().parents[2] / "data" / "garments"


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
