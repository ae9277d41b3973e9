"""Pytest plugins the whole suite loads (`pytest_plugins` in tests/conftest.py): shared
fixtures live here instead of being imported test file to test file."""
