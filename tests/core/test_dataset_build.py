"""Dataset builder: resumable shards, no duplicates, rejects recorded with their reason."""

from __future__ import annotations

import numpy as np
import pytest

from nsm_core.data import GarmentDataset
from nsm_core.data import builder as builder_mod
from nsm_core.data.builder import BuildPlan, run_build
from nsm_core.data.shards import GarmentRecord, decode_positions, encode_positions

from .patterns import two_squares


def _fake_simulate(garment_type, index, seed, edge_length, sim_seconds, *_space_profile_root):
    """A stand-in drape: garment 3 of every type is rejected, the rest accepted."""
    rec = GarmentRecord(garment_type, index, [seed, 0, index], index % 4 != 3,
                        "ok" if index % 4 != 3 else "slid down: top edge dropped 20 cm",
                        {"wall_s": 0.01 * (index + 1)}, 5, "x", edge_length)
    pos = np.full((5, 3), float(index), dtype=np.float32) if rec.accepted else None
    return rec, '{"pattern": {"panels": {}}}', pos


class _Stop(Exception):  # noqa: N818 - a signal to stop the build, not an error
    pass


def test_interrupted_build_resumes_without_duplicates(tmp_path, monkeypatch):
    monkeypatch.setattr(builder_mod, "simulate_garment", _fake_simulate)
    plan = BuildPlan(tmp_path, ["tee", "skirt_2_panels"], per_type=6, workers=1, shard_size=2)
    calls = []

    def stop_after_two(done, total, summary):
        calls.append(done)
        if len(calls) == 3:  # the initial call, then two finished shards
            raise _Stop

    with pytest.raises(_Stop):
        run_build(plan, stop_after_two)
    assert len(list(tmp_path.glob("shard_*.npz"))) == 2
    result = run_build(plan)
    assert result["accepted"] == {"tee": 6, "skirt_2_panels": 6}
    ds = GarmentDataset(tmp_path)
    ids = [r.id for r in ds.all_records]
    assert len(ids) == len(set(ids))
    per_type = {t: sorted(r.index for r in ds.all_records if r.type == t)
                for t in plan.types}
    assert per_type["tee"] == list(range(len(per_type["tee"])))
    info = ds.info()
    assert info["types"]["tee"]["accepted"] == 6 and info["types"]["tee"]["rejected"] == 2
    assert info["reject_reasons"] == {"slid down": 4}
    # The paper's split: the first 90 % of each type in generation order are train.
    tee = ds.records(types=["tee"])
    assert [r.split for r in tee] == ["train"] * 6 and info["garments"]["test"] == 0
    # A rerun with other settings refuses to mix them into the same folder.
    with pytest.raises(Exception, match="other settings"):
        run_build(BuildPlan(tmp_path, ["tee"], 6, workers=1, shard_size=3))


def test_a_stop_file_ends_the_build_after_the_shards_in_flight(tmp_path, monkeypatch):
    monkeypatch.setattr(builder_mod, "simulate_garment", _fake_simulate)
    plan = BuildPlan(tmp_path, ["tee"], per_type=6, workers=1, shard_size=2)
    calls = []

    def stop_after_one(done, total, summary):
        calls.append(done)
        if len(calls) == 2:  # one shard written: ask the build to stop
            (tmp_path / builder_mod.STOP_FILE).touch()

    result = run_build(plan, stop_after_one)
    assert result["stopped"] is True
    assert len(list(tmp_path.glob("shard_*.npz"))) == 1
    assert not (tmp_path / builder_mod.STOP_FILE).exists()  # the next run is not stopped
    result = run_build(plan)
    assert result["stopped"] is False and result["accepted"] == {"tee": 6}


def test_a_cell_that_keeps_failing_is_starved_not_looped_on(tmp_path, monkeypatch):
    def skirts_fail(garment_type, index, *rest):
        rec, pj, pos = _fake_simulate(garment_type, index, *rest)
        if garment_type == "skirt_2_panels":
            rec.accepted, rec.reason, pos = False, "slid down: top edge dropped 20 cm", None
        return rec, pj, pos

    monkeypatch.setattr(builder_mod, "simulate_garment", skirts_fail)
    plan = BuildPlan(tmp_path, ["tee", "skirt_2_panels"], per_type=60, workers=1, shard_size=5)
    result = run_build(plan)
    assert result["starved"] == {"skirt_2_panels": {"accepted": 0,
                                                    "attempted": builder_mod.STARVED_ATTEMPTS}}
    assert result["accepted"]["tee"] == 60  # the other cell still fills
    assert run_build(plan)["starved"].keys() == {"skirt_2_panels"}  # resumed: still starved


def test_a_sampler_fix_gives_a_starved_cell_a_fresh_trial(tmp_path, monkeypatch):
    fixed = {"yes": False}

    def gpg_skirts(garment_type, index, seed, edge_length, sim_seconds, space, *rest):
        rec, pj, pos = _fake_simulate(garment_type, index, seed, edge_length, sim_seconds)
        rec.space = space
        rec.source = {"space": space, "revision": builder_mod.SAMPLER_REVISION}
        if garment_type == "skirt_8_panels" and not fixed["yes"]:
            rec.accepted, rec.reason, pos = False, "slid down: top edge dropped 20 cm", None
        return rec, pj, pos

    monkeypatch.setattr(builder_mod, "simulate_garment", gpg_skirts)
    plan = BuildPlan(tmp_path, ["tee", "skirt_8_panels"], per_type=40, workers=1,
                     shard_size=5, spaces=["gpg"], profile="v2")
    monkeypatch.setattr(builder_mod, "SAMPLER_REVISION", 1)
    assert run_build(plan)["starved"].keys() == {"gpg/skirt_8_panels"}
    # the sampler is fixed (a new revision): the cell gets a fresh trial and fills
    monkeypatch.setattr(builder_mod, "SAMPLER_REVISION", 2)
    fixed["yes"] = True
    result = run_build(plan)
    assert result["starved"] == {}
    assert result["accepted"]["gpg/skirt_8_panels"] >= 40
    # still failing after the fix: starved again once it has had its own trial
    fixed["yes"] = False
    monkeypatch.setattr(builder_mod, "SAMPLER_REVISION", 3)
    plan.per_type = 80
    assert run_build(plan)["starved"].keys() == {"gpg/skirt_8_panels"}


def test_split_puts_the_last_tenth_in_test(tmp_path, monkeypatch):
    monkeypatch.setattr(builder_mod, "simulate_garment", _fake_simulate)
    run_build(BuildPlan(tmp_path, ["tee"], per_type=20, workers=1, shard_size=4))
    recs = GarmentDataset(tmp_path).records(types=["tee"])
    assert len(recs) >= 20
    test = [r for r in recs if r.split == "test"]
    assert len(test) == len(recs) - int(np.ceil(0.9 * len(recs)))
    assert min(r.index for r in test) > max(r.index for r in recs if r.split == "train")


def test_unsupported_and_failing_garments_are_rejected_with_reasons(monkeypatch):
    import nsm_core.drape as drape
    from nsm_core import templates

    monkeypatch.setattr(templates, "sample", lambda t, rng: two_squares())
    rec, text, pos = builder_mod.simulate_garment("tee", 0, 0, 1.5, 1.0)
    assert not rec.accepted and rec.reason.startswith("unsupported:") and pos is None
    assert text is not None  # the pattern is kept so the reject can be inspected

    def boom(*a, **k):
        raise FloatingPointError("solver blew up")

    monkeypatch.setattr(templates, "sample", lambda t, rng: templates.default_pattern(t))
    monkeypatch.setattr(builder_mod, "_worker_state", lambda: {"body": None, "sdf": None})
    monkeypatch.setattr(drape, "drape_pattern", boom)
    rec, _, pos = builder_mod.simulate_garment("tee", 1, 0, 1.5, 1.0)
    assert not rec.accepted and "solver blew up" in rec.reason and pos is None


def test_positions_quantisation_round_trip():
    pos = np.random.default_rng(0).uniform(-100, 200, (50, 3))
    back = decode_positions(encode_positions(pos))
    assert np.abs(back - pos).max() <= 0.5 / 20 + 1e-6


def _freeze_counts() -> tuple[int, int, int]:
    """(frozen objects before, after one call, after a second call), in a worker."""
    import gc

    before = gc.get_freeze_count()
    builder_mod._freeze_worker_heap()
    once = gc.get_freeze_count()
    [object() for _ in range(1000)]  # new objects: a second freeze would take them too
    builder_mod._freeze_worker_heap()
    return before, once, gc.get_freeze_count()


def test_a_build_worker_freezes_its_heap_once_and_the_main_process_never():
    import gc
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    main = gc.get_freeze_count()
    builder_mod._freeze_worker_heap()
    assert gc.get_freeze_count() == main  # the caller's heap is left alone
    with ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn")) as pool:
        before, once, twice = pool.submit(_freeze_counts).result(timeout=120)
    assert before == 0 and once > 0 and twice == once
