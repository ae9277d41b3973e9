"""D's drape-profile input (`nsm train --profile-input`): folders draped with other
physics are learnt apart, the pipeline previews the profile asked for, eval scores each
garment in its own folder's profile, and models without the input behave as before."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
import torch

from nsm_core.errors import ModelFileError
from nsm_core.model.decoder import Decoder, DecoderConfig

from ..plugins.training import _make_dataset
from .test_training import _cfg

torch.set_num_threads(1)
QUIET = {"progress": False, "log": lambda s: None}


def _tell_apart(d: Decoder) -> Decoder:
    """D whose profile rows differ (a fresh embedding is random, but make it plain)."""
    assert d.profile_embedding is not None
    with torch.no_grad():
        w = d.profile_embedding.weight
        w.copy_(torch.arange(w.numel(), dtype=torch.float32).view_as(w) * 0.3 - 1.0)
    return d


def test_the_decoder_meshes_each_garment_in_its_own_profile():
    torch.manual_seed(0)
    d = _tell_apart(Decoder(DecoderConfig(res=32, channels=(32, 16), profiles=("v1", "v2"))))
    assert d.config.default_profile == "v2" and d.config.profile_index(None) == 1
    gamma = torch.randn(2, 130)
    garment, slot = torch.tensor([0, 0, 1]), torch.tensor([3, 4, 3])
    with torch.no_grad():
        default = d(gamma, garment, slot)
        v2 = d(gamma, garment, slot, torch.tensor([1, 1]))
        mixed = d(gamma, garment, slot, torch.tensor([0, 1]))
        v1 = d(gamma, garment, slot, torch.tensor([0, 0]))
    assert torch.equal(default, v2)  # no profile given: the default one
    assert not torch.allclose(v1, v2)
    # Per garment: garment 0's panels as v1's, garment 1's as v2's.
    assert torch.equal(mixed[:2], v1[:2]) and torch.equal(mixed[2:], v2[2:])
    with pytest.raises(ValueError, match="unknown drape profile 'v3'"):
        d.config.profile_index("v3")
    plain = Decoder(DecoderConfig(res=32, channels=(32, 16)))
    assert plain.profile_embedding is None and not plain.config.profile_input
    with pytest.raises(ValueError, match="takes no drape profile"):
        plain(gamma, garment, slot, torch.tensor([0, 0]))
    with pytest.raises(ValueError, match="not one of"):
        DecoderConfig(profiles=("v1", "v2"), default_profile="v3")


def test_model_files_keep_the_profiles_and_older_files_have_none(tmp_path):
    from nsm_core.model.checkpoint import load_decoder, save_decoder
    from nsm_core.panels import load_registry

    names = load_registry().slot_names
    d = _tell_apart(Decoder(DecoderConfig(res=32, channels=(32, 16), profiles=("v1", "v2"))))
    save_decoder(d, tmp_path / "model.pt", names, 0)
    back = load_decoder(tmp_path / "model.pt")
    assert back.config.profiles == ("v1", "v2") and back.config.default_profile == "v2"
    assert torch.equal(back.profile_embedding.weight, d.profile_embedding.weight)
    # A file written before profiles existed: its decoder_config has no profile fields.
    plain = Decoder(DecoderConfig(res=32, channels=(32, 16)))
    save_decoder(plain, tmp_path / "old.pt", names, 0)
    obj = torch.load(tmp_path / "old.pt", weights_only=True)
    for k in ("profiles", "profile_dim", "default_profile"):
        del obj["decoder_config"][k]
    torch.save(obj, tmp_path / "old.pt")
    assert not load_decoder(tmp_path / "old.pt").config.profile_input


@pytest.fixture(scope="module")
def v2_dir(dataset_dir):
    """A second folder recorded as draped with the v2 profile (its build.json)."""
    root = dataset_dir.parent / "v2_folder"
    _make_dataset(root, [("tee", "tee", 2)])
    (root / "build.json").write_text(json.dumps({"seed": 0, "profile": "v2"}))
    return root


def test_training_tells_d_each_folders_profile_and_a_resume_keeps_the_setting(
        dataset_dir, v2_dir, tmp_path, monkeypatch):
    from nsm_core.data import GarmentDataset
    from nsm_core.model import train as train_mod

    assert GarmentDataset(dataset_dir).profile == "v1"  # no build.json: dataset v1's
    assert GarmentDataset(v2_dir).profile == "v2"
    seen: list[tuple[str, int]] = []
    batches = train_mod._batches

    def spy(ds, cfg, epoch, shuffle, dist=None):
        for item in batches(ds, cfg, epoch, shuffle, dist):
            for i, row in zip(item[0]["index"].tolist(), item[0]["profile"].tolist(),
                              strict=True):
                folder, _ = ds.origin(i)
                seen.append((folder.profile, row))
            yield item

    monkeypatch.setattr(train_mod, "_batches", spy)
    run = tmp_path / "run"
    msgs: list[str] = []
    cfg = dataclasses.replace(_cfg("unused", run, epochs=1, profile_input=True),
                              data=[str(dataset_dir), str(v2_dir)])
    train_mod.train(cfg, progress=False, log=msgs.append)
    model = train_mod.load_run(run)[0]
    assert model.config.profiles == ("v1", "v2") and model.config.default_profile == "v2"
    assert {p for p, _ in seen} == {"v1", "v2"}
    assert all(row == model.config.profiles.index(p) for p, row in seen)
    assert any("drape profiles: v1, v2 (default v2)" in m for m in msgs)
    with pytest.raises(ModelFileError, match="profile_input=True"):
        train_mod.train(dataclasses.replace(cfg, epochs=2, profile_input=False), **QUIET)
    monkeypatch.setattr(train_mod, "_batches", batches)
    assert train_mod.train(dataclasses.replace(cfg, epochs=2), **QUIET)["epochs"] == 2


def test_a_checkpoint_from_before_profile_input_resumes_without_it(dataset_dir, tmp_path):
    from nsm_core.model.train import train

    run = tmp_path / "old"
    train(_cfg(dataset_dir, run, epochs=1), **QUIET)
    ck_path = run / "checkpoint.pt"
    ck = torch.load(ck_path, weights_only=True)
    del ck["train_config"]["profile_input"]  # as written before the setting existed
    torch.save(ck, ck_path)
    assert train(_cfg(dataset_dir, run, epochs=2), **QUIET)["epochs"] == 2
    with pytest.raises(ModelFileError, match="profile_input=False"):
        train(_cfg(dataset_dir, run, epochs=3, profile_input=True), **QUIET)


def test_a_run_without_profile_input_gives_d_no_profile(dataset_dir, v2_dir, tmp_path):
    from nsm_core.model.train import load_run, train

    run = tmp_path / "plain"
    cfg = dataclasses.replace(_cfg("unused", run, epochs=1),
                              data=[str(dataset_dir), str(v2_dir)])
    train(cfg, **QUIET)
    assert not load_run(run)[0].config.profile_input


def test_the_pipeline_meshes_the_profile_asked_for(model):
    from nsm_core import templates
    from nsm_core.pipeline import GarmentModel

    pattern = templates.sample("tee", np.random.default_rng(3))
    torch.manual_seed(0)
    d = _tell_apart(Decoder(DecoderConfig(res=32, profiles=("v1", "v2"))))
    with torch.no_grad():  # an untrained head ignores its input: give it some weight
        d.head.weight.normal_(0.0, 0.5)
    gm = GarmentModel(d, model.encoder, model.frames)
    assert gm.profiles == ("v1", "v2")
    v1 = gm.mesh(pattern, profile="v1").readout.mesh.vertices
    v2 = gm.mesh(pattern, profile="v2").readout.mesh.vertices
    default = gm.mesh(pattern).readout.mesh.vertices
    assert np.array_equal(default, v2) and not np.allclose(v1, v2)
    with pytest.raises(ValueError, match="unknown drape profile 'v9'"):
        gm.mesh(pattern, profile="v9")
    # A model that learnt one physics shows it whatever profile is asked for.
    assert model.profiles == ()
    assert np.array_equal(model.mesh(pattern, profile="v1").readout.mesh.vertices,
                          model.mesh(pattern).readout.mesh.vertices)


def test_eval_scores_each_garment_in_its_own_folders_profile(dataset_dir, v2_dir, model,
                                                            monkeypatch):
    from nsm_core import evaluate as ev
    from nsm_core.data import GarmentDataset

    asked: list[tuple[str, str | None]] = []
    mesh = type(model).mesh

    def spy(self, source, template=None, masks=None, profile=None):
        asked.append((source.name, profile))
        return mesh(self, source, template, masks, profile)

    monkeypatch.setattr(type(model), "mesh", spy)
    # Which profile each garment is meshed in is the point here, not its distances (the
    # surface metrics of an untrained D's meshes cost minutes on a busy machine).
    monkeypatch.setattr(ev, "score_mesh", lambda *a, **k: dict.fromkeys(
        ("chamfer", "p2s", "mgle", "chamfer_points", "normal_deg"), 0.0))
    report = ev.evaluate(model, [GarmentDataset(dataset_dir), GarmentDataset(v2_dir)],
                         "test", ["tee"], progress=False)
    by_id = {g["id"]: g["profile"] for g in report["garments"]}
    assert sorted(set(by_id.values())) == ["v1", "v2"]
    assert {p for _, p in asked} == {"v1", "v2"}
    assert report["model_profiles"] == []
