"""The shared training loop (nsm_core.model.loop): schedule, weighted passes, log, epochs."""

from __future__ import annotations

import csv
import math

import pytest
import torch
from torch import nn

from nsm_core.model.loop import (
    Epochs,
    cosine_lr,
    epoch_generator,
    run_epochs,
    run_pass,
    write_log,
)


def test_cosine_schedule_runs_from_lr_to_its_floor():
    assert cosine_lr(1e-3, 0, 10) == pytest.approx(1e-3)
    assert cosine_lr(1e-3, 5, 10) == pytest.approx(0.5e-3)
    assert cosine_lr(1e-3, 10, 10) == pytest.approx(0.0, abs=1e-12)
    assert cosine_lr(1e-3, 10, 10, floor=0.05) == pytest.approx(0.05e-3)
    assert cosine_lr(1e-3, 5, 10, floor=0.05) == pytest.approx(1e-3 * (0.05 + 0.95 * 0.5))


def test_epoch_generator_is_reproducible_per_epoch():
    a = torch.rand(3, generator=epoch_generator(7, 2))
    assert torch.equal(a, torch.rand(3, generator=epoch_generator(7, 2)))
    assert not torch.equal(a, torch.rand(3, generator=epoch_generator(7, 3)))


def _square_model():
    m = nn.Linear(1, 1, bias=False)
    with torch.no_grad():
        m.weight.fill_(2.0)
    return m


def _step(model):
    def step(batch):
        x, y = batch
        err = ((model(x) - y) ** 2).mean()
        return {"total": err, "abs": (model(x) - y).abs().mean().detach()}, len(x)
    return step


def test_a_pass_weights_batches_by_size_and_trains_only_with_an_optimiser():
    model = _square_model()
    # model(x) = 2x, target 0: batch errors 4 (one garment) and 16 (three garments)
    batches = [(torch.ones(1, 1), torch.zeros(1, 1)), (2 * torch.ones(3, 1), torch.zeros(3, 1))]
    out = run_pass(model, batches, _step(model), ("total", "abs"))
    assert out["total"] == pytest.approx((4 * 1 + 16 * 3) / 4)
    assert out["abs"] == pytest.approx((2 * 1 + 4 * 3) / 4)
    assert float(model.weight.detach()) == 2.0 and not model.training
    opt = torch.optim.SGD(model.parameters(), lr=0.01)
    run_pass(model, batches, _step(model), ("total",), opt, grad_clip=1.0)
    assert float(model.weight.detach()) < 2.0 and model.training
    empty = run_pass(model, [], _step(model), ("total",))
    assert math.isnan(empty["total"])


def test_log_writes_nan_as_an_empty_cell(tmp_path):
    write_log([{"epoch": 0, "seconds": 1.0, "lr": 0.1, "train_total": 2.0,
                "test_total": math.nan}], tmp_path / "log.csv", ("total",))
    with (tmp_path / "log.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert rows == [{"epoch": "0", "seconds": "1.0", "lr": "0.1", "train_total": "2.0",
                     "test_total": ""}]


def test_epochs_resume_from_start_and_save_each(tmp_path):
    model = _square_model()
    opt = torch.optim.SGD(model.parameters(), lr=0.1)
    data = [(torch.ones(2, 1), torch.zeros(2, 1))]
    saved, lrs = [], []

    def train_pass(epoch, bar):
        lrs.append(opt.param_groups[0]["lr"])
        return run_pass(model, data, _step(model), ("total",), opt, bar=bar)

    spec = Epochs(lr_at=lambda e: 0.1 / (e + 1), train_pass=train_pass,
                  test_pass=lambda e: run_pass(model, data, _step(model), ("total",)),
                  save=lambda e, h: saved.append((e, len(h))),
                  describe=lambda r: f"{r['train_total']:.3f}", n_train=2, terms=("total",))
    messages = []
    hist = run_epochs(opt, spec, tmp_path, start=1, epochs=3,
                      history=[{"epoch": 0, "seconds": 0.0, "lr": 0.1}], progress=False,
                      log=messages.append)
    assert [r["epoch"] for r in hist] == [0, 1, 2]
    assert saved == [(1, 2), (2, 3)]
    assert lrs == pytest.approx([0.05, 0.1 / 3])
    assert hist[2]["train_total"] < hist[1]["train_total"]
    assert len(messages) == 2 and messages[0].startswith("epoch 2/3: ")
    assert len((tmp_path / "log.csv").read_text().splitlines()) == 4
