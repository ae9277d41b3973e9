"""Design space v2: widened ranges, the three sampling spaces, v2 drape rules, v2 builds."""

from __future__ import annotations

import json

import numpy as np
import pytest

from nsm_core import templates as T
from nsm_core.data import GarmentDataset
from nsm_core.data import builder as builder_mod
from nsm_core.data.builder import BuildPlan, garment_seed, run_build
from nsm_core.data.shards import GarmentRecord
from nsm_core.drape.boxmesh import build_box_mesh
from nsm_core.drape.profiles import drape_settings, profile_record
from nsm_core.drape.quality import V2_THRESHOLDS, check_drape
from nsm_core.drape.selfcheck import self_intersections
from nsm_core.pattern.geometry import rotation_matrix
from nsm_core.pattern.io import pattern_to_dict
from nsm_core.templates.garments import NARROW_HOODED
from nsm_core.templates.space import (
    DESIGN_SPACES,
    edit_rejection,
    hem_edges,
    resolve_spaces,
    sample_design,
)


def test_own_ranges_widen_v1_and_reach_what_designers_make():
    for t in T.TEMPLATE_TYPES:
        v1, own = T.param_space(t, "v1"), T.param_space(t, "own")
        assert set(v1) == set(own)
        for k, (lo, hi, d) in v1.items():
            wlo, whi, wd = own[k]
            if k == "waist_girth" and ("skirt" in t or "pants" in t):
                # Narrower on purpose: a waist close to the body's (68.2 cm) holds the garment.
                assert 68.2 < wlo < whi <= 82 and wlo <= wd <= whi
                assert T.build(t, {k: hi})  # v1's loose waists still build
                continue
            if "hood" in t and k in NARROW_HOODED:
                # Narrower on purpose: a hood over a deep V or a narrow neck is placed
                # through the front; v1's values still build.
                assert (wlo, whi) == NARROW_HOODED[k] and wd == d and wlo <= d <= whi
                assert T.build(t, {k: lo}) and T.build(t, {k: hi})
                continue
            assert wlo <= lo and whi >= hi and wd == d, (t, k)
    tee, skirt = T.param_space("tee", "own"), T.param_space("skirt_2_panels", "own")
    assert tee["length"][1] >= 95  # to the knee
    assert tee["sleeve_length"][1] >= 60  # past the wrist
    assert tee["front_neck_depth"][1] >= 25 and tee["neck_width"][1] >= 30  # deep V, boat
    assert skirt["skirt_length"][0] <= 30 and skirt["skirt_length"][1] >= 95  # mini to floor
    assert skirt["flare"][1] >= 3.5
    legs = T.param_space("pants_straight_sides", "own")["leg_width"]
    assert legs[0] <= 12 and legs[1] >= 50  # skinny to wide bell
    with pytest.raises(T.TemplateError):
        T.param_space("tee", "v9")


def test_own_hooded_designs_are_not_placed_through_the_front():
    """The placement a drape starts from: a crossing there stays through the pre-drape."""
    from nsm_core.drape.selfcheck import crossing_pairs

    counts = []
    for k in range(12):
        d = sample_design("own", ("tee_hood", "jacket_hood")[k % 2], np.random.default_rng([7, k]))
        box = build_box_mesh(d.pattern, edge_length=4.5)
        hits = crossing_pairs(box.vertices, box.faces)
        counts.append(int((box.face_panel[hits[:, 0]] != box.face_panel[hits[:, 1]]).sum()))
    assert max(counts) <= 20 and sum(c > 0 for c in counts) <= 2, counts


def test_own_trousers_with_heavy_legs_get_a_snug_waist():
    from nsm_core.templates.garments import HEAVY_LEGS_CM2, HEAVY_LEGS_WAIST

    lo, hi, _ = T.param_space("pants_straight_sides", "own")["waist_girth"]
    heavy, light = [], []
    for k in range(40):
        d = sample_design("own", "pants_straight_sides", np.random.default_rng([55, k]))
        pr = d.source["params"]
        (heavy if pr["leg_width"] * pr["inseam"] > HEAVY_LEGS_CM2 else light).append(
            pr["waist_girth"])
    assert len(heavy) >= 5 and len(light) >= 5
    assert all(HEAVY_LEGS_WAIST[0] <= w <= HEAVY_LEGS_WAIST[1] for w in heavy)
    assert max(light) > HEAVY_LEGS_WAIST[1] + 2.0 and all(lo <= w <= hi for w in light)


def test_own_space_samples_are_valid_and_deterministic():
    for t in ("tee", "skirt_8_panels", "jumpsuit"):
        a = sample_design("own", t, np.random.default_rng([4, 1]))
        b = sample_design("own", t, np.random.default_rng([4, 1]))
        assert json.dumps(pattern_to_dict(a.pattern)) == json.dumps(pattern_to_dict(b.pattern))
        assert a.source["space"] == "own" and set(a.source["params"]) == set(T.param_space(t))
        assert T.rejection_reason(a.pattern) is None


def test_edits_space_records_its_moves_and_stays_valid():
    kinds = set()
    for i in range(12):
        d = sample_design("edits", "tee", np.random.default_rng([7, i]))
        moves = d.source["moves"]
        assert 1 <= len(moves) <= 4 and d.source["base"]["space"] == "own"
        kinds |= {m["kind"] for m in moves}
        assert edit_rejection(d.pattern) is None
        base = T.build("tee", d.source["base"]["params"])
        moved = max(float(np.abs(d.pattern.panels[n].vertices - base.panels[n].vertices).max())
                    for n in base.panels)
        curved = any(e.kind != be.kind for n in base.panels
                     for e, be in zip(d.pattern.panels[n].edges, base.panels[n].edges,
                                      strict=True))
        assert moved > 1e-6 or curved  # the design is not its base
        again = sample_design("edits", "tee", np.random.default_rng([7, i]))
        assert again.source == d.source
    assert {"vertex", "handle", "hem_curve", "hem_corner"} <= kinds


def test_hem_edges_are_the_free_bottom_edges():
    p = T.default_pattern("skirt_2_panels")
    hems = hem_edges(p)
    assert {n for n, _ in hems} == set(p.panels)
    for name, j in hems:
        panel = p.panels[name]
        world = panel.vertices @ rotation_matrix(panel.rotation)[:, :2].T + panel.translation
        e = panel.edges[j]
        assert max(world[e.start, 1], world[e.end, 1]) <= world[:, 1].min() + 3.0


def test_spaces_parse_and_gpg_needs_its_templates():
    assert resolve_spaces("all") == list(DESIGN_SPACES)
    assert resolve_spaces("own,edits") == ["own", "edits"]
    with pytest.raises(T.TemplateError):
        resolve_spaces("own,nope")
    with pytest.raises(T.TemplateError, match="gpg-templates"):
        sample_design("gpg", "tee", np.random.default_rng(0))


def test_gpg_space_places_reference_templates_on_the_body(reference_dir):
    d = sample_design("gpg", "skirt_8_panels", np.random.default_rng(3),
                      gpg_root=reference_dir / "templates")
    assert d.source["space"] == "gpg" and d.source["template"] == "skirt_8_panels.json"
    box = build_box_mesh(d.pattern, edge_length=3.0)
    lo, hi = box.vertices.min(0), box.vertices.max(0)
    # A skirt hangs from our body's waist (110.9 cm), not 20 m above it.
    assert 95 < hi[1] < 125 and lo[1] > 0 and abs(0.5 * (lo[0] + hi[0])) < 10


def test_self_intersections_counts_crossings_not_neighbours():
    v = np.array([[0, 0, 0], [2, 0, 0], [0, 2, 0],  # flat triangle
                  [0.5, 0.5, -1], [0.5, 0.5, 1], [1.5, 0.5, 0.2],  # pierces it
                  [0, 0, 5], [2, 0, 5], [0, 2, 5]], dtype=float)  # far above: no contact
    f = np.array([[0, 1, 2], [3, 4, 5], [6, 7, 8]])
    assert self_intersections(v, f) == 1
    # Two faces sharing an edge touch along it: neighbours, never a crossing.
    v2 = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0.5]], dtype=float)
    assert self_intersections(v2, np.array([[0, 1, 2], [1, 3, 2]])) == 0


def test_v2_rules_reject_moving_and_self_crossing_drapes():
    p = T.default_pattern("skirt_2_panels")
    box = build_box_mesh(p, edge_length=3.0)
    pos = box.vertices.copy()
    # (The flat placement has open seams, so only the v2 rules' own verdicts are checked.)
    ok = check_drape(box, pos, thresholds=V2_THRESHOLDS, settled=True)
    assert ok.figures["self_intersections"] == 0
    assert "self-intersecting" not in ok.reason and "not at rest" not in ok.reason
    moving = check_drape(box, pos, thresholds=V2_THRESHOLDS, settled=False)
    assert not moving.accepted and moving.reason.startswith("not at rest")
    # Tilt the front through the (flat) back: the count goes up and the drape is refused.
    folded = pos.copy()
    front = box.panel_id == box.panel_names.index("front")
    y_mid = folded[front, 1].mean()
    folded[front, 2] = folded[~front, 2].mean() + 0.5 * (folded[front, 1] - y_mid)
    bad = check_drape(box, folded, thresholds=V2_THRESHOLDS, settled=True)
    assert bad.figures["self_intersections"] > 20 and "self-intersecting" in bad.reason
    cfg, th = drape_settings("v2")
    assert cfg.settle_share == 0.015 and cfg.sim_seconds == 5.0 and th.max_stretch_p99 == 1.3
    assert cfg.self_collision and cfg.stretch_ke[0] > drape_settings("v1")[0].stretch_ke[0]
    assert cfg.pre_seconds > 0 and drape_settings("v1")[0].pre_seconds == 0  # v2 folds first
    v1 = drape_settings("v1")[0]
    assert v1.sim_seconds == 2.0 and not v1.self_collision
    rec = profile_record("v2")
    assert rec["sim"]["self_collision"] and rec["sim"]["stretch_ke"] == list(cfg.stretch_ke)
    assert rec["sim"]["pre_seconds"] == cfg.pre_seconds and "pre_stretch_ke" in rec["sim"]
    assert json.loads(json.dumps(rec)) == rec  # build.json compares it after a round trip


def _fake_simulate(garment_type, index, seed, edge_length, sim_seconds, space="v1",
                   profile="v1", gpg_root=None):
    rec = GarmentRecord(garment_type, index, garment_seed(seed, garment_type, index, space),
                        index % 3 != 2, "ok" if index % 3 != 2 else "not at rest: moving",
                        {"wall_s": 1.0}, 4, "x", edge_length, space=space,
                        source={"space": space, "params": {"i": index}})
    pos = np.full((4, 3), float(index), dtype=np.float32) if rec.accepted else None
    return rec, '{"pattern": {"panels": {}}}', pos


def test_v2_build_fills_each_space_and_reports_it(tmp_path, monkeypatch):
    monkeypatch.setattr(builder_mod, "simulate_garment", _fake_simulate)
    plan = BuildPlan(tmp_path, ["tee", "skirt_2_panels"], per_type=4, workers=1,
                     shard_size=2, spaces=["own", "edits"], profile="v2")
    result = run_build(plan)
    assert result["accepted"] == {f"{s}/{t}": 4 for s in ("own", "edits")
                                  for t in ("tee", "skirt_2_panels")}
    ds = GarmentDataset(tmp_path)
    ids = [r.id for r in ds.all_records]
    assert len(ids) == len(set(ids)) and "own_tee_00000" in ids
    info = ds.info()
    assert info["spaces"]["own"]["accepted"] == 8 and info["spaces"]["edits"]["types"]["tee"] \
        == {"attempted": 6, "accepted": 4}
    assert {r.space for r in ds.records(spaces=["edits"])} == {"edits"}
    assert all(r.body["name"] == "nsm_tpose" for r in ds.all_records)
    # Same seed, another space: another design stream.
    assert garment_seed(0, "tee", 1, "own") != garment_seed(0, "tee", 1, "edits")
    assert json.loads((tmp_path / "build.json").read_text())["profile"] == "v2"
    with pytest.raises(Exception, match="other settings"):
        run_build(BuildPlan(tmp_path, ["tee"], 4, workers=1, shard_size=2, spaces=["own"],
                            profile="v1"))


def test_unseen_types_fill_to_their_own_target(tmp_path, monkeypatch):
    monkeypatch.setattr(builder_mod, "simulate_garment", _fake_simulate)
    unseen = T.UNSEEN_TYPES[0]
    plan = BuildPlan(tmp_path, ["tee", unseen], per_type=4, workers=1, shard_size=2,
                     spaces=["own"], profile="v2", unseen_per_type=2)
    assert plan.target("tee") == 4 and plan.target(unseen) == 2 and plan.target_total == 6
    result = run_build(plan)
    assert result["accepted"] == {"own/tee": 4, f"own/{unseen}": 2}
    assert json.loads((tmp_path / "build.json").read_text())["unseen_per_type"] == 2


def _shard_content(path):
    with np.load(path) as z:
        meta = json.loads(z["meta"].tobytes().decode())
        arrays = {k: z[k].copy() for k in z.files if k != "meta"}
    for m in meta:  # wall-clock figures differ run to run; everything else must not
        m["stats"] = {k: v for k, v in m["stats"].items() if "wall" not in k}
    return meta, arrays


def test_dask_cluster_builds_the_same_shards_as_the_local_pool(tmp_path):
    distributed = pytest.importorskip("distributed")
    kw = dict(types=["skirt_2_panels"], per_type=2, workers=1, shard_size=1, sim_seconds=0.05,
              spaces=["own"], profile="v1", edge_length=3.0)
    run_build(BuildPlan(tmp_path / "local", **kw))
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        run_build(BuildPlan(tmp_path / "dask", scheduler=cluster.scheduler_address, **kw))
    local = sorted(p.name for p in (tmp_path / "local").glob("shard_*.npz"))
    # Two Dask workers may start one more shard than one local worker needed; every shard
    # both made must be the same, byte for byte in its arrays.
    assert local and set(local) <= {p.name for p in (tmp_path / "dask").glob("shard_*.npz")}
    for name in local:
        (ma, aa), (mb, ab) = (_shard_content(tmp_path / d / name) for d in ("local", "dask"))
        assert ma == mb and aa.keys() == ab.keys()
        for k in aa:
            assert np.array_equal(aa[k], ab[k]), (name, k)
