"""Training runs of D: loss goes down, resume, fine-tuning, `nsm train`."""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import math

import numpy as np
import pytest
import torch

from nsm_core.errors import ModelFileError

torch.set_num_threads(1)  # the CPUs are shared: one thread is faster and steadier


def _cfg(data, out, **kw):
    from nsm_core.model.train import TrainConfig

    base = {"data": str(data), "out": str(out), "res": 32, "epochs": 2, "batch": 2, "lr": 1e-3,
                "hidden": 64, "channels": (64, 32, 16)}
    base.update(kw)
    return TrainConfig(**base)


@pytest.mark.slow  # 10 epochs; the shorter runs below cover the loop in CI
def test_a_tiny_training_run_lowers_the_loss_and_writes_its_files(dataset_dir, tmp_path):
    from nsm_core.encoding import PCAEncoder
    from nsm_core.model.train import load_run, train

    run = tmp_path / "run"
    # 4 train garments, one per step: 40 steps. The untrained D already outputs the
    # slots' mean maps, so what must drop is the γ-dependent residual (±15 cm here).
    out = train(_cfg(dataset_dir, run, epochs=10, batch=1, lr=5e-3), progress=False,
                log=lambda s: None)
    h = out["history"]
    assert len(h) == 10
    assert h[-1]["train_total"] < 0.8 * h[0]["train_total"]
    assert h[-1]["train_rec"] < 0.8 * h[0]["train_rec"]
    assert h[-1]["test_total"] < 0.9 * h[0]["test_total"]  # and it generalises a little
    assert all(math.isfinite(r["test_total"]) for r in h)
    for f in ("checkpoint.pt", "model.pt", "encoder.npz", "uv_frames.json", "log.csv",
              "loss_curve.png"):
        assert (run / f).is_file(), f
    with (run / "log.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 10 and {"train_rec", "train_inn", "train_int", "train_nor",
                               "test_rec", "test_total"} <= set(rows[0])
    assert (run / "loss_curve.png").read_bytes()[:4] == b"\x89PNG"
    model, enc, frames = load_run(run)
    assert isinstance(enc, PCAEncoder) and model.config.res == 32 and frames


def test_resume_continues_where_the_run_stopped(dataset_dir, tmp_path):
    from nsm_core.model.train import train

    quiet = {"progress": False, "log": lambda s: None}
    whole = train(_cfg(dataset_dir, tmp_path / "a", epochs=3), **quiet)
    train(_cfg(dataset_dir, tmp_path / "b", epochs=2), **quiet)  # "killed" after epoch 2
    resumed = train(_cfg(dataset_dir, tmp_path / "b", epochs=3), **quiet)
    assert [r["epoch"] for r in resumed["history"]] == [0, 1, 2]
    # Same seeds, same batches, same optimiser state: the same numbers.
    for ra, rb in zip(whole["history"], resumed["history"], strict=True):
        assert ra["train_total"] == pytest.approx(rb["train_total"], rel=1e-4)
    wa = torch.load(tmp_path / "a" / "model.pt", weights_only=True)["state_dict"]
    wb = torch.load(tmp_path / "b" / "model.pt", weights_only=True)["state_dict"]
    for k in wa:
        torch.testing.assert_close(wa[k], wb[k], rtol=1e-4, atol=1e-5)
    # Resuming with settings that change what is learnt is refused, naming them.
    with pytest.raises(ModelFileError, match="res=32") as ei:
        train(_cfg(dataset_dir, tmp_path / "b", epochs=4, res=64), **quiet)
    assert ei.value.path == tmp_path / "b" / "checkpoint.pt"
    ck = tmp_path / "b" / "checkpoint.pt"
    ck.write_bytes(ck.read_bytes()[:1000])
    with pytest.raises(ModelFileError, match="truncated"):
        train(_cfg(dataset_dir, tmp_path / "b", epochs=4), **quiet)


def test_fine_tuning_keeps_a_given_encoder_and_starts_from_given_weights(dataset_dir,
                                                                          tmp_path):
    from nsm_core.encoding import PCAEncoder
    from nsm_core.model.train import epoch_lr, train

    quiet = {"progress": False, "log": lambda s: None}
    first = tmp_path / "first"
    train(_cfg(dataset_dir, first, epochs=2), **quiet)
    tuned = tmp_path / "tuned"
    cfg = _cfg(dataset_dir, tuned, epochs=1, encoder=str(first / "encoder.npz"),
               init=str(first / "model.pt"), lr_schedule="cosine")
    out = train(cfg, **quiet)
    a, b = PCAEncoder.load(first / "encoder.npz"), PCAEncoder.load(tuned / "encoder.npz")
    for g in a.fitted_groups:
        np.testing.assert_array_equal(a.pca[g].components, b.pca[g].components)
    # It starts where the first run ended: its first epoch is already at that loss.
    h0 = train(_cfg(dataset_dir, first, epochs=2), **quiet)["history"]
    assert out["history"][0]["test_total"] < h0[0]["test_total"]
    assert [epoch_lr(cfg, e) for e in range(1)] == [cfg.lr]
    c4 = _cfg(dataset_dir, tuned, epochs=4, lr_schedule="cosine")
    assert epoch_lr(c4, 2) == pytest.approx(0.5 * c4.lr) and epoch_lr(c4, 3) < epoch_lr(c4, 2)
    other = _cfg(dataset_dir, tmp_path / "other", epochs=1, init=str(first / "model.pt"),
                 hidden=32)
    with pytest.raises(ModelFileError, match="is not the one"):
        train(other, **quiet)


def test_nsm_train_command(dataset_dir, tmp_path, capsys):
    from nsm_core.model.cli import add_commands

    parser = argparse.ArgumentParser(prog="nsm")
    add_commands(parser.add_subparsers(dest="command", required=True))
    run = tmp_path / "cli_run"
    args = parser.parse_args(["train", "--data", str(dataset_dir), "--out", str(run),
                              "--res", "32", "--epochs", "1", "--batch", "4",
                              "--max-steps", "1", "--no-progress", "--w-nor", "0.1"])
    assert args.resume is True and args.lr == 1e-3
    assert args.func(args) == 0
    assert "1 epochs" in capsys.readouterr().out
    assert (run / "checkpoint.pt").is_file()
    cfg = json.loads((run / "train_config.json").read_text())
    assert cfg["weights"]["nor"] == 0.1 and cfg["max_steps"] == 1
    bad = parser.parse_args(["train", "--data", str(tmp_path / "none"), "--out", str(run)])
    assert bad.func(bad) == 1


def test_a_run_on_panel_frames_bakes_each_panel_in_its_own_window(dataset_dir, tmp_path):
    from nsm_core.model.data import CACHE_VERSION
    from nsm_core.model.train import load_run, train
    from nsm_core.pipeline import GarmentModel
    from nsm_core.uv.frames import PanelFrames, load_frames, save_frames

    frames_file = tmp_path / "panel_frames.json"
    save_frames(PanelFrames(load_frames()), frames_file)
    run = tmp_path / "run"
    train(_cfg(dataset_dir, run, epochs=1, frames=str(frames_file)), progress=False,
          log=lambda s: None)
    _, _, frames = load_run(run)
    assert isinstance(frames, PanelFrames)
    # Texel sizes are the garment's own: panels of one slot differ between garments.
    sizes: dict[int, set[float]] = {}
    for f in sorted((dataset_dir / "cache_32").glob("*.npz")):
        with np.load(f) as z:
            if int(z["version"]) != CACHE_VERSION:
                continue
            for slot, s in zip(z["slots"], z["texel_cm"], strict=True):
                sizes.setdefault(int(slot), set()).add(round(float(s), 6))
    assert sizes and max(len(v) for v in sizes.values()) > 1
    # The run meshes a pattern through the same frames (masks and readout agree).
    from nsm_core.templates import default_pattern

    res = GarmentModel.from_run(run).mesh(default_pattern("tee"))
    assert np.isfinite(res.readout.mesh.vertices).all() and len(res.readout.mesh.faces) > 100


def test_the_l_int_step_schedule_changes_its_weight_from_the_epoch_asked(dataset_dir, tmp_path,
                                                                       monkeypatch):
    from nsm_core.model import train as train_mod
    from nsm_core.model.losses import LossWeights

    cfg = _cfg(dataset_dir, tmp_path / "late", epochs=3, weights=LossWeights(1.0, 0.3, 0.3, 1.0),
               w_int_late=3.0, w_int_from=2)
    assert [train_mod.epoch_weights(cfg, e).int for e in range(3)] == [0.3, 0.3, 3.0]
    assert train_mod.epoch_weights(cfg, 2).inn == 0.3  # the other terms keep theirs
    with pytest.raises(ValueError, match="go together"):
        _cfg(dataset_dir, tmp_path / "x", w_int_late=3.0)
    seen: list[float] = []
    losses = train_mod.nsm_losses

    def spy(pred, batch, weights):
        seen.append(weights.int)
        return losses(pred, batch, weights)

    monkeypatch.setattr(train_mod, "nsm_losses", spy)
    train_mod.train(cfg, progress=False, log=lambda s: None)
    # every pass of epochs 0-1 (train and test) at 0.3, of epoch 2 at 3.0
    n = len(seen) // 3
    assert seen == [0.3] * (2 * n) + [3.0] * n
    with pytest.raises(ModelFileError, match=r"w_int_late=3\.0"):  # fixed for the run
        train_mod.train(dataclasses.replace(cfg, epochs=4, w_int_late=1.0), progress=False,
                        log=lambda s: None)


def test_init_from_another_resolution_keeps_every_weight_that_fits(dataset_dir, tmp_path):
    from nsm_core.model.checkpoint import load_decoder
    from nsm_core.model.decoder import DecoderConfig
    from nsm_core.model.train import init_decoder, train

    quiet = {"progress": False, "log": lambda s: None}
    first = tmp_path / "first"
    train(_cfg(dataset_dir, first, epochs=1), **quiet)  # 32²
    src = load_decoder(first / "model.pt")
    up = DecoderConfig(**{**src.config.to_dict(), "res": 64})
    model, from_res = init_decoder(first / "model.pt", up)
    assert from_res == 32 and model.config.res == 64
    s, m = src.state_dict(), model.state_dict()
    n_src_blocks = len(src.blocks)
    assert len(model.blocks) == n_src_blocks + 1
    for k, v in s.items():
        if k == "slot_mean":
            continue
        torch.testing.assert_close(m[k], v, rtol=0, atol=0)  # copied as they were
    new = [k for k in m if k.startswith(f"blocks.{n_src_blocks}.")]
    assert new and all(k not in s for k in new)
    # μ_slot resized bilinearly: each 64² texel is a blend of the 32² texels around it
    # (within their range), and a 2×2 block averages to the texel under it where the
    # mean is smooth (everywhere but the mask borders).
    lo = -torch.nn.functional.max_pool2d(-src.slot_mean, 3, 1, 1)
    hi = torch.nn.functional.max_pool2d(src.slot_mean, 3, 1, 1)
    up_lo = torch.nn.functional.interpolate(lo, scale_factor=2, mode="nearest")
    up_hi = torch.nn.functional.interpolate(hi, scale_factor=2, mode="nearest")
    assert bool(((model.slot_mean >= up_lo - 1e-4) & (model.slot_mean <= up_hi + 1e-4)).all())
    pooled = torch.nn.functional.avg_pool2d(model.slot_mean, 2)
    assert float((pooled - src.slot_mean).abs().median()) < 0.05
    assert float(model.pos_scale) == float(src.pos_scale)
    # A 64² run started from the 32² model trains from there, through `nsm train`'s path.
    out = train(_cfg(dataset_dir, tmp_path / "up", res=64, epochs=1,
                     encoder=str(first / "encoder.npz"), init=str(first / "model.pt")),
                **quiet)
    assert math.isfinite(out["history"][0]["test_total"])
    # Another width is still refused, whatever the resolution.
    with pytest.raises(ModelFileError, match="is not the one"):
        init_decoder(first / "model.pt", DecoderConfig(**{**up.to_dict(), "hidden": 32}))


def test_bf16_training_keeps_float32_weights_and_a_float32_output(dataset_dir, tmp_path):
    from nsm_core.model.checkpoint import load_decoder
    from nsm_core.model.decoder import Decoder, DecoderConfig
    from nsm_core.model.train import TrainConfig, train

    torch.manual_seed(0)
    d = Decoder(DecoderConfig(res=32, hidden=64, channels=(64, 32, 16)))
    with torch.no_grad():
        d.head.weight.normal_(0.0, 0.3)  # a head that says something (it starts near zero)
        g, garment, slot = torch.randn(2, 130), torch.tensor([0, 0, 1]), torch.tensor([0, 3, 5])
        full = d.forward_normalised(g, garment, slot)
        with torch.autocast("cpu", torch.bfloat16):
            low = d.forward_normalised(g, garment, slot)
    assert low.dtype == torch.float32  # the output layers ran in float32
    assert not torch.equal(low, full)  # the stack below them did not
    assert float((low - full).abs().max()) < 0.05 * float(full.abs().max())
    out = train(_cfg(dataset_dir, tmp_path / "bf16", epochs=2, precision="bf16"),
                progress=False, log=lambda s: None)
    assert all(math.isfinite(r["train_total"]) and math.isfinite(r["test_total"])
               for r in out["history"])
    m = load_decoder(tmp_path / "bf16" / "model.pt")
    assert all(p.dtype == torch.float32 for p in m.parameters())
    with pytest.raises(ValueError, match="precision"):
        TrainConfig(data="x", out="y", precision="fp16")


def test_a_stop_file_ends_the_run_after_the_epoch_and_the_same_command_goes_on(
        dataset_dir, tmp_path):
    from nsm_core.model.loop import STOP_FILE
    from nsm_core.model.train import train

    said: list[str] = []
    run = tmp_path / "run"
    run.mkdir()
    (run / STOP_FILE).touch()  # asked to stop before the first epoch has even ended
    out = train(_cfg(dataset_dir, run, epochs=3), progress=False, log=said.append)
    assert [r["epoch"] for r in out["history"]] == [0]  # that epoch was saved, then it stopped
    assert not (run / STOP_FILE).exists()
    assert any("stopped on request" in s and "after epoch 1 of 3" in s for s in said)
    out = train(_cfg(dataset_dir, run, epochs=3), progress=False, log=said.append)
    assert [r["epoch"] for r in out["history"]] == [0, 1, 2]
