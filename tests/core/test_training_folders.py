"""Training on several dataset folders (`--data A --data B`): D, the PointNet and E/H see
the union of the folders' train splits, a one-folder run is what it was, and a run
resumes only on its own folders."""

from __future__ import annotations

import argparse
import dataclasses
import json

import numpy as np
import pytest
import torch

from nsm_core.data.dataset import data_folders
from nsm_core.errors import DatasetError, ModelFileError

from ..plugins.recon import SHARDS, TYPES
from ..plugins.training import _make_dataset
from .test_training import _cfg

torch.set_num_threads(1)
QUIET = {"progress": False, "log": lambda s: None}


@pytest.fixture(scope="module")
def second_dir(dataset_dir):
    """A second folder: 2 tees (1 train, 1 test under dataset_dir's train share), whose ids
    repeat the first folder's (tee_00000, tee_00001) on other garments."""
    root = dataset_dir.parent / "second"
    _make_dataset(root, [("tee", "tee", 2)])
    return root


def _spy_batches(monkeypatch) -> dict[str, list]:
    """Record (folder, garment id) of every garment the train / test passes of D batch."""
    from nsm_core.model import train as train_mod

    seen: dict[str, list] = {"train": [], "test": []}
    batches = train_mod._batches

    def spy(ds, cfg, epoch, shuffle, dist=None):
        for item in batches(ds, cfg, epoch, shuffle, dist):
            for i in item[0]["index"].tolist():
                folder, rec = ds.origin(i)
                seen["train" if shuffle else "test"].append((str(folder.root), rec.id))
            yield item

    monkeypatch.setattr(train_mod, "_batches", spy)
    return seen


def _folders_cfg(data, out, **kw):
    """The small test run of test_training on `data` (folders as given: a list, say)."""
    return dataclasses.replace(_cfg("unused", out, **kw), data=data)


def _split(*folders) -> dict[str, set]:
    from nsm_core.data import GarmentDataset

    return {s: {(str(f), r.id) for f in folders for r in GarmentDataset(f).records(s)}
            for s in ("train", "test")}


def test_two_folders_train_on_the_union_of_their_train_splits(dataset_dir, second_dir,
                                                              tmp_path, monkeypatch):
    from nsm_core.encoding import PCAEncoder
    from nsm_core.model.train import train

    fitted: list[int] = []
    fit = PCAEncoder.fit

    def spy_fit(self, patterns):
        patterns = list(patterns)
        fitted.append(len(patterns))
        return fit(self, patterns)

    monkeypatch.setattr(PCAEncoder, "fit", spy_fit)
    seen = _spy_batches(monkeypatch)
    msgs: list[str] = []
    run = tmp_path / "run"
    out = train(_folders_cfg([str(dataset_dir), str(second_dir)], run, epochs=1),
                progress=False, log=msgs.append)
    want = _split(dataset_dir, second_dir)
    assert len(want["train"]) == 5 and len(want["test"]) == 5
    # Every train garment of both folders once per epoch, no test garment; the test pass
    # is both folders' test splits. tee_00000 of each folder counts apart.
    assert sorted(seen["train"]) == sorted(want["train"])
    assert sorted(seen["test"]) == sorted(want["test"])
    assert fitted == [5]  # the PCA is fitted on the union of the train splits
    counts = [{"folder": str(dataset_dir.resolve()), "train": 4, "test": 4},
              {"folder": str(second_dir.resolve()), "train": 1, "test": 1}]
    assert out["folders"] == counts
    assert json.loads((run / "data.json").read_text()) == {"folders": counts}
    assert any(f"data {second_dir}: 1 train / 1 test garments" in m for m in msgs)
    assert torch.load(run / "checkpoint.pt", weights_only=True)["data"] == counts
    # Each folder keeps its own map cache.
    assert (second_dir / "cache_32" / "tee_00000.npz").is_file()


def test_a_one_folder_run_is_unchanged(dataset_dir, tmp_path, monkeypatch):
    from nsm_core.model.train import train

    seen = _spy_batches(monkeypatch)
    h = train(_cfg(dataset_dir, tmp_path / "one", epochs=2), **QUIET)["history"]
    want = _split(dataset_dir)
    assert sorted(seen["train"]) == sorted(2 * list(want["train"]))
    # The numbers of this run with the code before several folders (commit 2d80abb, same
    # fixture, seed and settings). Another change to D, its losses or the shipped frames
    # moves them: then record the new ones from a one-folder run of that code.
    assert [r["train_total"] for r in h] == pytest.approx([6.689297, 9.825903], rel=1e-5)
    assert [r["test_total"] for r in h] == pytest.approx([16.330041, 16.314382], rel=1e-5)
    assert [r["train_rec"] for r in h] == pytest.approx([6.68466, 9.820988], rel=1e-5)


def test_resume_on_other_folders_is_refused(dataset_dir, second_dir, tmp_path):
    from nsm_core.model.train import train

    both = [str(dataset_dir), str(second_dir)]
    run = tmp_path / "run"
    train(_folders_cfg(both, run, epochs=1), **QUIET)
    for other in ([str(dataset_dir)], both[::-1]):
        with pytest.raises(ModelFileError, match=r"data=\[.*\] \(now \[") as ei:
            train(_folders_cfg(other, run, epochs=2), **QUIET)
        assert "--no-resume" in str(ei.value)
    msgs: list[str] = []
    # the same folders, spelt as one comma-separated value, resume
    out = train(_cfg(",".join(both), run, epochs=2), progress=False, log=msgs.append)
    assert out["epochs"] == 2 and any("resuming" in m for m in msgs)
    # A checkpoint from before several folders (no "data" entry) resumes on its --data
    # and is refused on other folders.
    ck_path = run / "checkpoint.pt"
    ck = torch.load(ck_path, weights_only=True)
    del ck["data"]
    ck["train_config"]["data"] = str(dataset_dir)
    torch.save(ck, ck_path)
    with pytest.raises(ModelFileError, match="data="):
        train(_folders_cfg(both, run, epochs=3), **QUIET)
    assert train(_cfg(dataset_dir, run, epochs=3), **QUIET)["epochs"] == 3


def test_the_data_option_takes_folders_repeated_or_comma_separated(tmp_path):
    from nsm_core.cliopts import data_option
    from nsm_core.model.cli import add_commands

    parser = argparse.ArgumentParser(prog="nsm")
    add_commands(parser.add_subparsers(dest="command", required=True))
    a, b = tmp_path / "a", tmp_path / "b,c"
    a.mkdir()
    b.mkdir()

    def data(*argv: str):
        return data_option(parser.parse_args(["train", *argv, "--out", "r"]).data)

    assert data("--data", str(a)) == str(a)  # one folder: the string, as before
    assert data("--data", str(a), "--data", "x") == [str(a), "x"]
    assert data_folders(data("--data", f"{a},x")) == [str(a), "x"]
    assert data_folders(f"{a}, x ,") == [str(a), "x"]
    assert data_folders([str(b)]) == [str(b)]  # a folder with a comma in its name
    with pytest.raises(DatasetError, match="given twice"):
        data_folders([str(a), str(tmp_path / "." / "a")])
    with pytest.raises(DatasetError, match="no dataset folder"):
        data_folders(" , ")


def test_pointnet_and_image_sets_span_several_folders(tiny_dataset, tmp_path):
    from nsm_core.data import GarmentDataset
    from nsm_core.model.heads import nsm_encoder
    from nsm_core.model.image import ImageSet, render_file, write_render
    from nsm_core.model.pointnet import PointNetTrainConfig, train_pointnet
    from nsm_core.templates import resolve_types

    from ..plugins.recon import fake_views

    # The second folder holds the first's tee shard again: same ids, other folder.
    other = tmp_path / "other"
    other.mkdir()
    (other / SHARDS[0]).symlink_to((tiny_dataset.root / SHARDS[0]).resolve())
    ds2 = GarmentDataset(other)
    types = resolve_types(TYPES)
    # Fresh instances, as the trainer opens them: the session's tiny_dataset cached its
    # split before other tests' fixtures changed TRAIN_SHARE.
    n1, n2 = (len(d.records("train", types))
              for d in (GarmentDataset(tiny_dataset.root), ds2))
    run = tmp_path / "run"
    out = train_pointnet(PointNetTrainConfig(
        data=[str(tiny_dataset.root), str(other)], out=str(run), epochs=1, points=256,
        batch=8, max_steps=1, types=TYPES, threads=1), **QUIET)
    assert out["n_train"] == n1 + n2 and [f["train"] for f in out["folders"]] == [n1, n2]
    with np.load(run / "points_train.npz") as z:
        keys = z.files
    assert len(keys) == n1 + n2 and len({k.split("_", 1)[0] for k in keys}) == 2
    with pytest.raises(ModelFileError, match="data="):
        train_pointnet(PointNetTrainConfig(data=str(tiny_dataset.root), out=str(run),
                                           epochs=2, points=256, types=TYPES), **QUIET)
    # E/H: each folder's own renders; a folder without them names what to run.
    enc = nsm_encoder()[0]
    recs2 = ds2.records("train", types)[:2]
    with pytest.raises(ModelFileError, match=r"tools\.render training --data \S*other"):
        ImageSet([(tiny_dataset, []), (ds2, recs2)], enc, res=64)
    write_render(render_file(other, recs2[0].id), fake_views(0))
    recs1 = tiny_dataset.records("train", types)[:2]
    s = ImageSet([(tiny_dataset, recs1), (ds2, recs2)], enc, res=64)
    assert s.records == recs1 + recs2[:1] and s.missing == [recs2[1].id]
    assert s.gamma.shape == (3, enc.dim)
