"""Suite-wide set-up: the fixture plugins in tests/plugins/ (shared reference files, the
committed dataset, reconstruction models, an untrained GarmentModel), loaded for every test
so that test files never import fixtures from each other."""

from __future__ import annotations

import os

os.environ.setdefault("PYVISTA_MULTI_SAMPLES", "0")

pytest_plugins = [
    "tests.plugins.reference",
    "tests.plugins.data",
    "tests.plugins.recon",
    "tests.plugins.models",
    "tests.plugins.training",
]
