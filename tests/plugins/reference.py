"""The reference files in ../shared/reference: present, tests read them; missing, a test
that needs them fails on CI (CI=true) and is skipped locally, loudly (a line at the end of
the run says how many did not run).

Mark a test `@pytest.mark.reference`, take the `reference_dir` fixture, call
`require_reference(...)`, or parametrize over `reference_params()`.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REFERENCE = Path(__file__).resolve().parents[3] / "shared" / "reference"
KOROSTELEVA = REFERENCE / "korosteleva"
_NOT_RUN: list[str] = []


def on_ci() -> bool:
    """Whether this run is CI (the CI environment variable is set to a true value)."""
    return os.environ.get("CI", "").strip().lower() in ("1", "true", "yes")


def require_reference(*parts: str) -> Path:
    """../shared/reference/<parts>; fails the test on CI and skips it elsewhere when missing."""
    path = REFERENCE.joinpath(*parts)
    if path.exists():
        return path
    msg = f"{path} is missing"
    if on_ci():
        pytest.fail(f"{msg}: CI must have ../shared/reference", pytrace=False)
    _NOT_RUN.append(msg)
    pytest.skip(f"{msg}: reference checks NOT RUN")
    raise AssertionError("unreachable")  # pytest.skip raises


def reference_files() -> list[Path]:
    """All 23 reference templates and both dataset samples (empty when ../shared is absent)."""
    if not KOROSTELEVA.is_dir():
        return []
    return sorted(KOROSTELEVA.glob("templates/*/*.json")) + sorted(
        KOROSTELEVA.glob("samples/*/specification.json"))


def reference_params() -> list:
    """`reference_files()` for parametrize; when they are missing, one case that fails on
    CI or skips loudly (an empty parameter set would skip without a word)."""
    files = reference_files()
    if files:
        return files
    return [pytest.param(KOROSTELEVA / "missing", marks=pytest.mark.reference,
                         id="reference-missing")]


@pytest.fixture
def reference_dir() -> Path:
    """../shared/reference/korosteleva (fails on CI, skips locally when missing)."""
    return require_reference("korosteleva")


def pytest_configure(config: pytest.Config) -> None:
    """Register the marker (the suite runs with --strict-markers)."""
    config.addinivalue_line("markers", "reference: needs ../shared/reference (fails on CI "
                                       "when missing, skips loudly elsewhere)")


def pytest_runtest_setup(item: pytest.Item) -> None:
    """A `reference`-marked test needs the reference folder before it starts."""
    if item.get_closest_marker("reference") is not None:
        require_reference("korosteleva")


def pytest_terminal_summary(terminalreporter, exitstatus: int, config: pytest.Config) -> None:
    """Say, at the end, how many tests did not run for want of ../shared/reference."""
    if _NOT_RUN:
        terminalreporter.write_sep("!", f"{len(_NOT_RUN)} tests did NOT run: {REFERENCE} is "
                                        f"missing (CI fails on this)", red=True, bold=True)
