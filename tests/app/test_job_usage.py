"""The live preview's mesh results say how much of the model's time the job thread ran
and how often it waited (app/session.py: compute_mesh, thread_usage)."""

from __future__ import annotations

import sys
import time

import pytest

from app.session import compute_mesh, thread_usage
from nsm_core.pattern import load_pattern

from .conftest import TEE
from .fakes import FakeGarmentModel

LINUX = sys.platform.startswith("linux")


@pytest.mark.skipif(not LINUX, reason="per-thread usage is Linux's RUSAGE_THREAD")
def test_thread_usage_counts_this_threads_cpu_and_its_waits():
    cpu0, waits0 = thread_usage()
    t0 = time.thread_time()
    while time.thread_time() - t0 < 0.05:  # 50 ms of this thread's own CPU, however loaded
        pass
    spent = time.thread_time() - t0
    for _ in range(3):
        time.sleep(0.005)  # three voluntary switches
    cpu1, waits1 = thread_usage()
    assert abs((cpu1 - cpu0) - spent) < 0.02
    assert waits1 - waits0 >= 3


@pytest.mark.skipif(not LINUX, reason="per-thread usage is Linux's RUSAGE_THREAD")
def test_a_mesh_that_waits_reports_little_cpu_and_some_waits():
    pattern = load_pattern(TEE)
    res = compute_mesh(FakeGarmentModel(delay_s=0.06), pattern, pattern)  # sleeps 60 ms
    assert res.kind == "nsm" and res.ghost is not None
    assert res.job_cpu_ms is not None and 0.0 <= res.job_cpu_ms < 40.0
    assert res.job_waits is not None and res.job_waits >= 1


def test_flat_layouts_carry_no_usage():
    pattern = load_pattern(TEE)
    res = compute_mesh(None, pattern, pattern)
    assert res.kind == "rest" and res.job_cpu_ms is None and res.job_waits is None
