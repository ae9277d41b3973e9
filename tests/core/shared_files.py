"""../shared/reference for the format tests: present, they read it; missing, they fail on
CI (CI=true) and are skipped locally with a line saying what did not run."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

SHARED = Path(__file__).resolve().parents[3] / "shared" / "reference"


def require_shared(*parts: str) -> Path:
    """../shared/reference/<parts>, or fail (CI) / skip loudly (elsewhere) when missing."""
    path = SHARED.joinpath(*parts)
    if path.exists():
        return path
    if os.environ.get("CI", "").strip().lower() in ("1", "true", "yes"):
        pytest.fail(f"{path} is missing: CI must have ../shared/reference", pytrace=False)
    pytest.skip(f"{path} is missing: reference-file checks NOT RUN")
    raise AssertionError("unreachable")
