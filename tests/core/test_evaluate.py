"""Evaluation: category grouping, metrics sanity, Table 3 structure, `nsm eval --json`."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch
import trimesh

from nsm_core import evaluate as ev
from nsm_core import templates
from nsm_core.cli import main
from nsm_core.drape import build_box_mesh
from nsm_core.encoding import PCAEncoder
from nsm_core.model.checkpoint import save_decoder
from nsm_core.model.decoder import Decoder, DecoderConfig
from nsm_core.panels import load_registry, slots_of
from nsm_core.pattern.geometry import place_points
from nsm_core.pipeline import GarmentModel
from nsm_core.uv import load_frames, panel_points_in_frame
from nsm_core.uv.frames import save_frames

ROWS = list(ev.CATEGORIES) + [ev.ALL_ROW, ev.UNSEEN_ROW]


def test_every_type_is_in_exactly_one_category():
    groups = ev.category_types(templates.TEMPLATE_TYPES)
    assert list(groups) == list(ev.CATEGORIES)
    flat = [t for ts in groups.values() for t in ts]
    assert sorted(flat) == sorted(templates.TEMPLATE_TYPES) and len(set(flat)) == len(flat)
    assert all(groups[c] for c in ev.CATEGORIES)  # no empty category
    expect = {"tee_hood": "t-shirt", "tee_sleeveless": "t-shirt",
              "jacket_hood_sleeveless": "jacket", "wb_dress_sleeveless": "dress",
              "dress": "dress", "skirt_waistband": "skirt", "skirt_8_panels": "skirt",
              "wb_jumpsuit_sleeveless": "jumpsuit", "jumpsuit": "jumpsuit",
              "wb_pants_straight": "pants", "pants_flare": "pants"}
    for t, c in expect.items():
        assert ev.category_of(t) == c
    with pytest.raises(ValueError):
        ev.category_of("hat")


def test_rows_cover_base_types_and_unseen_types_apart():
    rows = ev.row_types()
    assert list(rows) == ROWS
    assert rows[ev.ALL_ROW] == list(templates.BASE_TYPES)
    assert rows[ev.UNSEEN_ROW] == list(templates.UNSEEN_TYPES)
    in_categories = [t for c in ev.CATEGORIES for t in rows[c]]
    assert sorted(in_categories) == sorted(templates.BASE_TYPES)


def test_metrics_of_identical_meshes_are_zero():
    box = build_box_mesh(templates.default_pattern("tee"))
    m = box.to_trimesh()
    s = ev.score_mesh(m, box.panel_id, box.uv, m, box.panel_id, box.uv, n=1000)
    assert s["chamfer"] < 1e-6 and s["p2s"] < 1e-6 and s["mgle"] < 1e-6
    assert s["normal_deg"] < 1e-3
    # The point-cloud Chamfer only has its sampling floor (why it is not the headline).
    assert 0.0 < s["chamfer_points"] < 1.0


def test_metrics_see_a_shift():
    box = build_box_mesh(templates.default_pattern("skirt_2_panels"))
    m = box.to_trimesh()
    moved = box.to_trimesh(box.vertices + [0.0, 0.0, 2.0])
    s = ev.score_mesh(moved, box.panel_id, box.uv, m, box.panel_id, box.uv, n=1000)
    assert 0.2 < s["p2s"] <= 2.0 + 1e-6 and 0.2 < s["chamfer"] <= 2.0 + 1e-6
    assert s["mgle"] < 1e-6  # a rigid motion keeps every geodesic length
    assert s["normal_deg"] < 1e-3  # and a translation every normal


def test_normal_error_sees_orientation_not_position():
    """Rotating a garment 30° about the vertical turns every normal by 30° (where it is not
    vertical itself); flipping the faces points every normal the other way."""
    from nsm_core.metrics import normal_error

    box = build_box_mesh(templates.default_pattern("skirt_2_panels"))
    m = box.to_trimesh()
    rot = trimesh.transformations.rotation_matrix(np.radians(30.0), [0.0, 1.0, 0.0])
    turned = m.copy()
    turned.apply_transform(rot)
    n = np.asarray(m.vertex_normals)
    horizontal = np.linalg.norm(n[:, [0, 2]], axis=1)  # the share of a normal the turn moves
    err = normal_error(turned, box.panel_id, box.uv, m, box.panel_id, box.uv, k=len(n))
    assert 0.5 * 30.0 < err <= 30.0 + 1e-3 and horizontal.mean() > 0.8
    flipped = trimesh.Trimesh(m.vertices, np.asarray(m.faces)[:, ::-1], process=False)
    assert normal_error(flipped, box.panel_id, box.uv, m, box.panel_id, box.uv) > 179.0


def test_mgle_survives_faces_the_weld_collapses():
    """A vertex whose every face the seam weld collapses (two vertices of it coincide) is
    left unreferenced; the heat method must not see it (v2 eval: a gpg jacket failed)."""
    from nsm_core.metrics import mgle

    box = build_box_mesh(templates.default_pattern("tee"))
    v = box.vertices.copy()
    f = np.asarray(box.faces)
    lone = len(v)  # a sliver face hanging off the mesh by a vertex pair welded together
    a = f[0, 0]
    v = np.vstack([v, v[a], v[a] + [0.5, 0.0, 0.0]])
    faces = np.vstack([f, [[a, lone, lone + 1]]])
    m = trimesh.Trimesh(v, faces, process=False)
    pid = np.concatenate([box.panel_id, box.panel_id[[a, a]]])
    uv = np.vstack([box.uv, box.uv[[a, a]]])
    assert mgle(m, pid, uv, m, pid, uv, k=60) < 1e-6


@pytest.fixture(scope="module")
def tiny_model() -> GarmentModel:
    """An encoder fitted on template samples and an untrained decoder (outputs its mean)."""
    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    pats = [templates.sample(t, rng) for t in templates.TEMPLATE_TYPES for _ in range(6)]
    frames = load_frames()
    decoder = Decoder(DecoderConfig(res=32))
    # Mean maps = each slot's panel laid flat in a default template's 3D placement, so an
    # untrained D outputs surfaces around the body, a few cm from a drape (all-zero maps
    # collapse a mesh to a point; far-off ones make the surface metrics crawl).
    res = decoder.config.res
    rows, cols = np.mgrid[0:res, 0:res]
    texel = np.stack([cols.ravel() + 0.5, rows.ravel() + 0.5], axis=1)
    reg = load_registry()
    mean = np.zeros((len(reg.slot_names), 3, res, res), np.float32)
    for t in templates.TEMPLATE_TYPES:
        pat = templates.default_pattern(t)
        for name, a in slots_of(pat, reg).items():
            panel = pat.panels[name]
            local = panel_points_in_frame(panel, frames[a.slot].from_texel(texel, res))
            mean[reg.slot_names.index(a.slot)] = place_points(panel, local).T.reshape(3, res,
                                                                                      res)
    decoder.set_normalisation(torch.from_numpy(mean), 1.0)
    return GarmentModel(decoder, PCAEncoder().fit(pats), frames)


@pytest.fixture(scope="module")
def dataset_split(committed_dataset):
    """(dataset, split, three types) from data/garments; skips when it is absent or empty."""
    ds = committed_dataset
    split = "test" if ds.records("test") else "train"
    types = sorted({r.type for r in ds.records(split)})[:3]
    return ds, split, types


def _check_table(report: dict, sources: list[str]):
    assert list(report["rows"]) == ROWS
    assert report["sources"] == sources and report["units"] == "cm"
    assert report["n_scored"] == report["n_garments"] > 0, report["failures"]
    scored = 0
    for name, row in report["rows"].items():
        assert set(row) >= {"n", "types", "mask_iou", *sources}
        for src in sources:
            a = row[src]
            assert set(a) >= {"n", "chamfer", "p2s", "mgle", "chamfer_points", "normal_deg",
                              "seam_median", "seam_p95", "nan_vertices", "uv_present"}
            if a["n"]:
                assert all(np.isfinite(a[k]) and a[k] >= 0 for k in ("chamfer", "p2s", "mgle",
                                                                      "seam_median"))
                assert 0.0 <= a["normal_deg"] <= 180.0
                assert a["nan_vertices"] == 0 and a["uv_present"] is True
            else:
                assert a["chamfer"] is None
        if name in (ev.ALL_ROW, ev.UNSEEN_ROW):
            scored += row["n"]
    assert scored == report["n_scored"]


def test_evaluation_of_a_tiny_model_gives_table_3(tiny_model, dataset_split):
    ds, split, types = dataset_split
    report = ev.evaluate(tiny_model, ds, split, types, limit=1, progress=False)
    _check_table(report, ["pattern", "pca"])
    assert report["n_garments"] == len(types)
    for row in report["rows"].values():
        if row["n"]:
            assert 0.0 <= row["mask_iou"] <= 1.0
    text = ev.format_table(report, "Table 3")
    assert all(name in text for name in ROWS) and "Chamfer" in text
    json.dumps(report, allow_nan=False)  # strict JSON: no NaN anywhere


def test_cli_json_contract(tiny_model, dataset_split, tmp_path, capsys):
    ds, split, types = dataset_split
    run = tmp_path / "run"
    run.mkdir()
    save_decoder(tiny_model.decoder, run / "model.pt", load_registry().slot_names, 0)
    tiny_model.encoder.save(run / "encoder.npz")
    save_frames(tiny_model.frames, run / "uv_frames.json")
    rc = main(["eval", "--json", "--model", str(run), "--data", str(ds.root), "--split", split,
               "--types", types[0], "--limit", "1", "--res", "32", "--no-progress"])
    assert rc == 0
    report = json.loads(capsys.readouterr().out)
    assert set(report) >= {"split", "model", "data", "res", "sources", "units", "n_garments",
                           "n_scored", "limit_per_type", "categories", "row_types", "rows",
                           "unseen_by_category", "readout", "failures", "garments", "seconds"}
    _check_table(report, ["pattern", "pca", "oracle@32"])
    assert report["res"] == 32 and report["model"] == str(run)
    assert set(report["readout"]) == {"pattern", "pca", "oracle@32"}
    assert set(report["readout"]["pattern"]) == {"seam_median", "seam_p95", "seam_raw_median",
                                                 "seam_raw_p95", "nan_vertices",
                                                 "uv_present", "readout_ms_median",
                                                 "body_contact", "body_contact_raw",
                                                 "body_contact_max", "body_contact_raw_max",
                                                 "max_edge_ratio", "max_edge_ratio_max",
                                                 "max_edge_over_4"}
    # the readout's safety net: nothing left inside the body
    assert report["readout"]["pattern"]["body_contact_max"] == 0.0
    assert report["readout"]["pattern"]["max_edge_ratio"] > 1.0
    g = report["garments"][0]
    assert set(g) >= {"id", "type", "category", "unseen", "mask_iou", "pattern", "pca",
                      "oracle@32", "error"}


def test_oracle_only_reads_out_in_the_model_runs_own_frames(tiny_model, dataset_split,
                                                            tmp_path, capsys, monkeypatch):
    from nsm_core.uv.frames import SlotFrame

    ds, split, types = dataset_split
    run = tmp_path / "run"
    run.mkdir()
    # The run's frames: the shipped ones, each 10 % larger (a refit for a wider space).
    own = {s: SlotFrame(s, f.origin, f.extent * 1.1) for s, f in tiny_model.frames.items()}
    save_frames(own, run / "uv_frames.json")
    used: list[dict] = []
    evaluate_garment = ev.evaluate_garment

    def spy(model, garment, sources, oracle_res, frames=None, seed=0, profile=None):
        used.append(frames)
        return evaluate_garment(model, garment, sources, oracle_res, frames, seed, profile)

    monkeypatch.setattr(ev, "evaluate_garment", spy)
    args = ["eval", "--json", "--oracle-only", "--data", str(ds.root), "--split", split,
            "--types", types[0], "--limit", "1", "--res", "32", "--no-progress"]
    assert main([*args, "--model", str(run)]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["frames"] == str(run / "uv_frames.json") and report["model"] is None
    assert used and all(dict(f) == own for f in used)
    used.clear()
    assert main(args) == 0  # without --model: the shipped frames
    assert json.loads(capsys.readouterr().out)["frames"] == "assets/uv_frames.json"
    assert used and all(dict(f) == dict(load_frames()) for f in used)


def test_cli_reports_a_missing_model(tmp_path, capsys):
    rc = main(["eval", "--model", str(tmp_path), "--data", str(tmp_path), "--no-progress"])
    assert rc == 1 and "error" in capsys.readouterr().err


def _fake_train(calls: list):
    """A stand-in for train.train: records its config and writes a finished run."""

    def fake_train(cfg, progress=True, log=print):
        calls.append(cfg)
        out = Path(cfg.out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "model.pt").write_bytes(b"")
        (out / "train_config.json").write_text(json.dumps(cfg.to_dict()))
        return {"epochs": cfg.epochs, "history": [], "run": str(out)}

    return fake_train


def test_ablation_trains_four_settings_and_skips_finished_ones(tmp_path, monkeypatch):
    from nsm_core.model import train as train_mod

    calls: list = []
    fake_train = _fake_train(calls)

    monkeypatch.setattr(train_mod, "train", fake_train)
    monkeypatch.setattr(GarmentModel, "from_run", classmethod(lambda cls, run, threads=None: run))
    fake_report = {"rows": {r: {"pattern": {"n": 1, "chamfer": 1.0, "p2s": 1.0, "mgle": 1.0,
                                            "seam_median": 0.1, "seam_p95": 0.2}}
                            for r in ROWS}}
    monkeypatch.setattr(ev, "evaluate", lambda *a, **k: dict(fake_report))
    monkeypatch.setattr("nsm_core.data.GarmentDataset", lambda root: None)
    ab = ev.run_ablation(tmp_path / "data", tmp_path / "ab", epochs=2, progress=False,
                         log=lambda m: None)
    assert [Path(c.out).name for c in calls] == ["rec", "rec_inn", "rec_inn_int", "full"]
    w = [c.weights for c in calls]
    assert (w[0].inn, w[0].int, w[0].nor) == (0, 0, 0)
    assert w[1].inn > 0 and (w[1].int, w[1].nor) == (0, 0)
    assert w[2].int > 0 and w[2].nor == 0 and w[3].nor > 0
    assert all(c.epochs == 2 for c in calls) and all(ab["trained_now"].values())
    calls.clear()
    ab = ev.run_ablation(tmp_path / "data", tmp_path / "ab", epochs=2, progress=False,
                         log=lambda m: None)
    assert calls == [] and not any(ab["trained_now"].values())  # resumable: nothing to redo
    ev.run_ablation(tmp_path / "data", tmp_path / "ab", epochs=3, progress=False,
                    log=lambda m: None)
    assert len(calls) == 4  # more epochs asked: each run continues
    text = ev.format_ablation(ab)
    assert "2 epoch(s)" in text and "L_rec" in text and "+ L_nor" in text
    assert "seed noise" not in text  # one seed: no spread to show


def test_ablation_seeds_give_the_noise_and_weights_reach_training(tmp_path, monkeypatch):
    """Each row trains once per seed (further seeds beside the first's folder); the table
    shows the mean over seeds and the half-range as noise; the term weights given are the
    ones each row trains with once it turns the term on."""
    from nsm_core.cli import build_parser
    from nsm_core.model import train as train_mod
    from nsm_core.model.eval_cli import ablation_weights
    from nsm_core.model.losses import LossWeights

    calls: list = []
    fake_train = _fake_train(calls)

    def fake_report(model, *a, **k):  # Chamfer 1.0 for seed 0's runs, 1.2 for seed 5's
        c = 1.2 if str(model).endswith("_seed5") else 1.0
        a = {"n": 1, "chamfer": c, "p2s": c, "mgle": 2 * c, "normal_deg": 10 * c,
             "seam_raw_median": 0.5, "seam_raw_p95": 1.0, "max_edge_ratio": 2.5}
        return {"rows": {r: {"pattern": dict(a)} for r in ROWS}}

    monkeypatch.setattr(train_mod, "train", fake_train)
    monkeypatch.setattr(GarmentModel, "from_run", classmethod(lambda cls, run, threads=None: run))
    monkeypatch.setattr(ev, "evaluate", fake_report)
    monkeypatch.setattr("nsm_core.data.GarmentDataset", lambda root: None)
    w = LossWeights(1.0, 0.3, 0.3, 0.5)
    ab = ev.run_ablation(tmp_path / "data", tmp_path / "ab", epochs=1, progress=False,
                         log=lambda m: None, weights=w, seeds=[0, 5])
    assert [Path(c.out).name for c in calls] == [
        "rec", "rec_seed5", "rec_inn", "rec_inn_seed5", "rec_inn_int", "rec_inn_int_seed5",
        "full", "full_seed5"]
    assert [c.seed for c in calls] == [0, 5] * 4
    assert calls[-1].weights == w and calls[2].weights == LossWeights(1.0, 0.3, 0.0, 0.0)
    s = ab["summary"]["L_rec"]["chamfer"]
    assert s["values"] == [1.0, 1.2] and s["mean"] == pytest.approx(1.1)
    assert ab["noise"]["chamfer"] == pytest.approx(0.1)
    assert ab["noise"]["normal_deg"] == pytest.approx(1.0)
    text = ev.format_ablation(ab)
    assert "± seed noise" in text and "1.100" in text and "seed(s) 0, 5" in text
    assert "int 0.3" in text and "nor 0.5" in text
    args = build_parser().parse_args(["eval", "--ablation-w-int", "0.3", "--ablation-w-nor",
                                      "1"])
    assert ablation_weights(args) == LossWeights(1.0, 1e-3, 0.3, 1.0)
    assert ablation_weights(build_parser().parse_args(["eval"])) is None


def test_space_selects_the_design_space_and_reports_each(tiny_model, dataset_split, capsys):
    from nsm_core.model.eval_cli import _folders

    ds, split, types = dataset_split
    v1 = ev.evaluate(tiny_model, [ds], split, types[:1], limit=1, progress=False,
                     spaces=ev.SPACES["v1"])
    assert v1["n_garments"] == 1 and v1["garments"][0]["space"] == "v1"
    assert list(v1["by_space"]) == ["v1"] and list(v1["by_space"]["v1"]) == ROWS
    row = next(r for name, r in v1["by_space"]["v1"].items()
               if name in (ev.ALL_ROW, ev.UNSEEN_ROW) and r["n"])
    assert row["n"] == 1
    assert row["pattern"]["chamfer"] == pytest.approx(v1["garments"][0]["pattern"]["chamfer"])
    v2 = ev.evaluate(tiny_model, ds, split, types[:1], limit=1, progress=False,
                     spaces=ev.SPACES["v2"])  # data/garments holds no v2 design
    assert v2["n_garments"] == 0 and v2["by_space"] == {}
    assert ev.space_group("gpg") == ev.space_group("edits") == "v2"
    assert _folders(None, "v2") == [str(ev.DEFAULT_DATA_V2)]
    assert _folders(None, "all") == [str(ev.DEFAULT_DATA), str(ev.DEFAULT_DATA_V2)]
    assert _folders("x", "all") == ["x"] and _folders(None, None) == [str(ev.DEFAULT_DATA)]
    assert main(["eval", "--space", "v2", "--task", "image", "--no-progress"]) == 2
    assert "--space applies" in capsys.readouterr().err
