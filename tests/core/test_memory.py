"""Returning freed heap memory to the OS during long editing sessions."""

from __future__ import annotations

import sys

import pytest

from nsm_core import memory


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's malloc_trim")
def test_release_free_memory_works_on_glibc():
    assert memory.release_free_memory() is True


def test_trimmer_trims_on_every_nth_tick(monkeypatch):
    calls = []
    monkeypatch.setattr(memory, "release_free_memory", lambda: calls.append(1) or True)
    t = memory.Trimmer(every=3)
    for _ in range(7):
        t.tick()
    assert len(calls) == 2


def test_without_a_c_library_it_reports_false(monkeypatch):
    monkeypatch.setattr(memory, "_libc_trim", lambda: None)
    assert memory.release_free_memory() is False
