"""`nsm train` under torchrun: 2 CPU processes (gloo) learn what one process learns."""

from __future__ import annotations

import csv
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from nsm_core.model.distributed import Dist, resolve_device

torch.set_num_threads(1)

REPO = Path(__file__).resolve().parents[2]
# The torchrun workers are fresh interpreters: they take the fixture's train share
# (half of each type) before running the command itself, unchanged.
_DRIVER = """import sys
import nsm_core.data.dataset as dataset
dataset.TRAIN_SHARE = 0.5
from nsm_core.cli import main
sys.exit(main(sys.argv[1:]))
"""
# 4 train garments in global batches of 3: steps of 2 + 1 and 1 + 0 garments per rank,
# so uneven shares and an empty one (a padded step) are both exercised.
_ARGS = {"res": 32, "epochs": 2, "batch": 3, "lr": 1e-3, "seed": 3}


def _torchrun(tmp_path: Path, data: Path, out: Path, *extra: str
              ) -> subprocess.CompletedProcess:
    driver = tmp_path / "driver.py"
    driver.write_text(_DRIVER)
    cmd = [sys.executable, "-m", "torch.distributed.run", "--standalone",
           "--nproc_per_node", "2", str(driver), "train", "--data", str(data),
           "--out", str(out), "--no-progress", "--threads", "1",
           *(f"--{k}={v}" for k, v in _ARGS.items()), *extra]
    env = {**os.environ, "OMP_NUM_THREADS": "1",
           "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")])}
    return subprocess.run(cmd, cwd=REPO, env=env, capture_output=True, text=True,
                          timeout=300, check=False)


def test_two_processes_match_one_and_resume_in_one(dataset_dir, tmp_path):
    from nsm_core.model.train import TrainConfig, train

    quiet = {"progress": False, "log": lambda s: None}
    one = train(TrainConfig(data=str(dataset_dir), out=str(tmp_path / "one"), threads=1,
                            **{**_ARGS, "epochs": 3}), **quiet)["history"]
    run = tmp_path / "two"
    done = _torchrun(tmp_path, dataset_dir, run)
    assert done.returncode == 0, done.stderr[-3000:]
    # Rank 0 alone prints the summary and writes the run folder.
    assert done.stdout.count("2 epochs; last train loss") == 1, done.stdout
    with (run / "log.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert [int(r["epoch"]) for r in rows] == [0, 1]
    for f in ("checkpoint.pt", "model.pt", "encoder.npz", "uv_frames.json",
              "train_config.json"):
        assert (run / f).is_file(), f
    # Each rank's part of the global batch's loss, DDP's gradient mean times the world:
    # the one-process numbers, up to float summation order.
    for r, ref in zip(rows, one, strict=False):
        for k in ("train_total", "train_rec", "test_total", "test_rec"):
            assert float(r[k]) == pytest.approx(ref[k], rel=1e-4), (r["epoch"], k)
    # The two-process checkpoint resumes in one process, where the one-process run went.
    resumed = train(TrainConfig(data=str(dataset_dir), out=str(run), threads=1,
                                **{**_ARGS, "epochs": 3}), **quiet)["history"]
    assert [h["epoch"] for h in resumed] == [0, 1, 2]
    assert resumed[2]["train_total"] == pytest.approx(one[2]["train_total"], rel=1e-4)


def test_shares_cover_each_batch_once_and_weigh_by_garments():
    chunk = [7, 3, 5]
    shares = [Dist(r, 2).share(chunk) for r in range(2)]
    assert shares == [[7, 5], [3]]
    assert list(Dist(1, 2).part(5)) == [1, 3]
    plain = Dist()
    assert not plain.active and plain.main
    assert plain.all_sum([1, 2.5]) == [1.0, 2.5]
    means = {"rec": torch.tensor(2.0)}
    assert plain.parts(means, {"rec": 5.0}) == means


def test_device_choice():
    assert resolve_device("cpu").type == "cpu"
    assert resolve_device("auto").type == ("cuda" if torch.cuda.is_available() else "cpu")
    with pytest.raises(ValueError, match="unknown device"):
        resolve_device("tpu")
    if not torch.cuda.is_available():
        with pytest.raises(ValueError, match="no CUDA device"):
            resolve_device("cuda")
