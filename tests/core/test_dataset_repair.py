"""`nsm dataset repair`: garments whose box mesh no longer rebuilds are draped again."""

from __future__ import annotations

import json

import numpy as np
import pytest

from nsm_core.cli import main
from nsm_core.data import GarmentDataset
from nsm_core.data import builder as builder_mod
from nsm_core.data.repair import repair_dataset
from nsm_core.data.shards import DatasetError, GarmentRecord, faces_digest, read_shard, write_shard
from nsm_core.drape import build_box_mesh
from nsm_core.pattern.io import pattern_to_dict

from .patterns import two_squares

EDGE = 4.0


def _dataset(root, stale: set[int]) -> list[GarmentRecord]:
    """One shard of four garments (index 2 rejected); the `stale` ones record a mesh that
    today's box mesh is not (another face digest), as if draped where edges came out
    otherwise."""
    pattern = two_squares()
    box = build_box_mesh(pattern, edge_length=EDGE)
    text = json.dumps(pattern_to_dict(pattern))
    records, patterns, positions = [], {}, {}
    for i in range(4):
        ok = i != 2
        digest = faces_digest(box.faces) if i not in stale else "0" * 40
        records.append(GarmentRecord("tee", i, [0, 0, i], ok, "ok" if ok else "slid down: 20 cm",
                                     {"wall_s": 1.0}, box.n_vertices, digest, EDGE))
        patterns[i] = text
        if ok:
            positions[i] = box.vertices + [0.0, -float(i), 0.0]
    root.mkdir(parents=True, exist_ok=True)
    (root / "build.json").write_text(json.dumps({"seed": 0, "edge_length": EDGE,
                                                 "sim_seconds": 2.0, "shard_size": 4}))
    write_shard(root / "shard_tee_0000.npz", records, patterns, positions)
    return records


def _fake_drape(rec, pattern, sim_seconds, profile):
    """What builder.drape_record does, without the simulation: today's mesh, lowered 7 cm."""
    box = build_box_mesh(pattern, edge_length=rec.edge_length)
    rec.n_vertices, rec.faces_sha1 = box.n_vertices, faces_digest(box.faces)
    rec.stats = {"wall_s": 0.5, "profile_seen": profile, "sim_seconds_seen": sim_seconds}
    rec.accepted, rec.reason = True, "ok"
    return box.vertices + [0.0, -7.0, 0.0]


def test_stale_garments_are_draped_again_and_the_rest_kept(tmp_path, monkeypatch):
    root = tmp_path / "ds"
    _dataset(root, stale={1})
    ds = GarmentDataset(root)
    stale = next(r for r in ds.records() if r.index == 1)
    with pytest.raises(DatasetError, match="nsm dataset repair"):
        ds.load(stale)
    _, _, before = read_shard(root / "shard_tee_0000.npz")
    monkeypatch.setattr(builder_mod, "drape_record", _fake_drape)
    totals = repair_dataset(root, workers=1)
    assert (totals["checked"], totals["redraped"], totals["still_accepted"]) == (3, 1, 1)
    assert totals["rewritten"] == ["shard_tee_0000.npz"] and totals["profile"] == "v1"
    records, patterns, after = read_shard(root / "shard_tee_0000.npz")
    assert len(patterns) == 4 and [r.accepted for r in records] == [True, True, False, True]
    for i in (0, 3):  # untouched: the same positions, to the stored resolution
        np.testing.assert_array_equal(after[i], before[i])
    np.testing.assert_allclose(after[1], before[1] + [0.0, 1.0 - 7.0, 0.0], atol=0.05)
    fixed = records[1]
    assert fixed.stats["profile_seen"] == "v1" and fixed.stats["sim_seconds_seen"] == 2.0
    assert fixed.stats["redraped"]["before"]["faces_sha1"] == "0" * 40
    assert records[2].reason.startswith("slid down")  # a rejected garment stays as it was
    GarmentDataset(root).load(fixed)  # loads now
    mtime = (root / "shard_tee_0000.npz").stat().st_mtime_ns
    again = repair_dataset(root, workers=1)  # nothing left to do: nothing rewritten
    assert again["redraped"] == 0 and again["rewritten"] == []
    assert (root / "shard_tee_0000.npz").stat().st_mtime_ns == mtime


def test_a_garment_that_fails_its_drape_now_is_kept_as_rejected(tmp_path, monkeypatch):
    root = tmp_path / "ds"
    _dataset(root, stale={0, 3})

    def fails(rec, pattern, sim_seconds, profile):
        if rec.index == 3:
            raise RuntimeError("solver blew up")
        rec.accepted, rec.reason = False, "over-stretched: p99 edge stretch 1.52 (> 1.4)"
        return None  # noqa: RET501 - what drape_record returns for a rejection

    monkeypatch.setattr(builder_mod, "drape_record", fails)
    totals = repair_dataset(root, workers=1)
    assert (totals["redraped"], totals["still_accepted"]) == (2, 0)
    records, _, positions = read_shard(root / "shard_tee_0000.npz")
    assert not records[0].accepted and records[0].reason.startswith("over-stretched")
    assert records[3].reason == "error: RuntimeError: solver blew up"
    assert sorted(positions) == [1]  # only the garment that still fits keeps a drape
    info = GarmentDataset(root).info()
    assert info["types"]["tee"]["accepted"] == 1  # a resumed build fills the cell again


def test_a_stop_file_ends_the_repair_and_another_profile_is_refused(tmp_path, monkeypatch):
    root = tmp_path / "ds"
    _dataset(root, stale={1})
    monkeypatch.setattr(builder_mod, "drape_record", _fake_drape)
    (root / builder_mod.STOP_FILE).touch()
    totals = repair_dataset(root, workers=1)
    assert totals["stopped"] and totals["redraped"] == 0
    assert not (root / builder_mod.STOP_FILE).exists()
    info = json.loads((root / "build.json").read_text())
    info.update(profile="v2", drape={"name": "v2", "sim": {"sim_seconds": 99.0}})
    (root / "build.json").write_text(json.dumps(info))
    with pytest.raises(DatasetError, match="other 'v2' settings"):
        repair_dataset(root, workers=1)


def test_cli_repair_prints_totals(tmp_path, monkeypatch, capsys):
    root = tmp_path / "ds"
    _dataset(root, stale={3})
    monkeypatch.setattr(builder_mod, "drape_record", _fake_drape)
    assert main(["dataset", "repair", str(root), "--workers", "1", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["redraped"] == 1 and out["still_accepted"] == 1
    assert main(["dataset", "repair", str(tmp_path / "missing")]) == 1
    assert "build.json" in capsys.readouterr().err
