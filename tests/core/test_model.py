"""Decoder D, the four losses, the data pipeline, model files and training runs."""

from __future__ import annotations

import argparse
import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest
import torch

from nsm_core.errors import ModelFileError
from nsm_core.model import (
    Decoder,
    DecoderConfig,
    LossWeights,
    inn_loss,
    int_loss,
    load_decoder,
    nor_loss,
    nsm_losses,
    rec_loss,
    sample_maps,
    save_decoder,
)
from nsm_core.model.data import stitch_reversed, stitch_uv
from nsm_core.panels import load_registry, slots_of
from nsm_core.pattern import load_pattern, place_points
from nsm_core.uv import SlotFrame
from nsm_core.uv.frames import is_mirrored

from ..conftest import reference_files

torch.set_num_threads(1)  # the CPUs are shared: one thread is faster and steadier
REFS = [f for f in reference_files() if "templates" in f.parts]
needs_refs = pytest.mark.skipif(not REFS, reason="../shared/reference is not present")


# ---- losses: hand-made cases of known value --------------------------------------------

def _grid_map(r: int, a: float = 1.0, b: float = 1.0, z: float = 0.0) -> torch.Tensor:
    """(3, r, r): Y[i, j] = (a·j, −b·i, z), a plane with column step a and row step b cm."""
    i, j = torch.meshgrid(torch.arange(r, dtype=torch.float32),
                          torch.arange(r, dtype=torch.float32), indexing="ij")
    return torch.stack([a * j, -b * i, torch.full_like(i, z)])


def test_rec_loss_is_the_masked_l1_per_texel():
    pred = torch.zeros(2, 3, 4, 4)
    target = torch.zeros(2, 3, 4, 4)
    target[:, 0], target[:, 1] = 1.0, -2.0  # |1| + |−2| = 3 cm per texel
    mask = torch.zeros(2, 4, 4, dtype=torch.bool)
    mask[0, :2, :2] = True
    mask[1, 3, 3] = True
    pred[~mask[:, None].expand(-1, 3, -1, -1)] = 100.0  # outside the mask: ignored
    target_out = target.clone()
    assert rec_loss(pred, target_out, mask).item() == pytest.approx(3.0)
    assert rec_loss(pred, pred, mask).item() == 0.0
    assert rec_loss(pred, target, torch.zeros_like(mask)).item() == 0.0


def test_inn_loss_counts_only_pairs_inside_the_mask():
    r = 5
    y = _grid_map(r, a=2.0, b=1.0)[None]  # column pairs 2 cm apart, row pairs 1 cm
    full = torch.ones(1, r, r, dtype=torch.bool)
    s = torch.tensor([1.0])
    # Equal numbers of row and column pairs: (|1 − 1| + |2 − 1|) / 2.
    assert inn_loss(y, full, s).item() == pytest.approx(0.5)
    assert inn_loss(y, full, torch.tensor([2.0])).item() == pytest.approx(0.5)
    assert inn_loss(y, full, torch.tensor([1.5])).item() == pytest.approx(0.5)
    # One row of three texels: two column pairs only.
    row = torch.zeros(1, r, r, dtype=torch.bool)
    row[0, 2, 1:4] = True
    assert inn_loss(y, row, s).item() == pytest.approx(1.0)
    # A pair with one texel outside never counts, whatever the map does there.
    y2 = y.clone()
    y2[0, :, 0, :] = 1e4
    assert inn_loss(y2, row, s).item() == pytest.approx(1.0)
    # Per-panel texel sizes.
    two = torch.cat([y, y])
    assert inn_loss(two, torch.cat([row, row]), torch.tensor([1.0, 2.0])).item() == \
        pytest.approx(0.5)
    # Zero-length neighbours still give finite gradients.
    flat = torch.zeros(1, 3, r, r, requires_grad=True)
    inn_loss(flat, full, s).backward()
    assert torch.isfinite(flat.grad).all()


def test_sampling_matches_slot_frame_to_unit_at_texel_centres():
    r = 8
    frame = SlotFrame("s", (-10.0, -4.0), 16.0)
    y = _grid_map(r)[None]  # value (j, −i, 0) at texel (i, j)
    ij = np.array([[0, 0], [3, 5], [7, 7], [2, 6]])
    centres = frame.from_texel(np.stack([ij[:, 1] + 0.5, ij[:, 0] + 0.5], 1), r)
    uv = torch.from_numpy(frame.to_unit(centres)).float()[None]
    got = sample_maps(y, torch.tensor([0]), uv)[0]
    np.testing.assert_allclose(got[:, 0], ij[:, 1], atol=1e-5)
    np.testing.assert_allclose(got[:, 1], -ij[:, 0], atol=1e-5)
    # Half-way between two texel centres: the mean of the two.
    mid = frame.from_texel(np.array([[3.0, 2.5]]), r)  # between columns 2 and 3
    v = sample_maps(y, torch.tensor([0]), torch.from_numpy(frame.to_unit(mid)).float()[None])
    assert v[0, 0, 0].item() == pytest.approx(2.5)


def test_int_loss_compares_the_paired_samples_of_both_sides():
    r = 8
    maps = torch.stack([_grid_map(r), _grid_map(r, z=5.0), _grid_map(r, z=-1.0)])
    uv = torch.tensor([[[-0.5, -0.5], [0.0, 0.25], [0.5, 0.5]]])  # (1 stitch, 3 points, 2)
    # Same points on maps 0 and 1: they differ by 5 cm in z only.
    assert int_loss(maps, torch.tensor([0]), uv, torch.tensor([1]), uv).item() == \
        pytest.approx(5.0)
    # Two stitches: 5 and 1 cm → mean 3.
    assert int_loss(maps, torch.tensor([0, 0]), uv.repeat(2, 1, 1), torch.tensor([1, 2]),
                    uv.repeat(2, 1, 1)).item() == pytest.approx(3.0)
    # Points in reverse order on the b side: x of a and b differ.
    flipped = int_loss(maps, torch.tensor([0]), uv, torch.tensor([0]), uv.flip(1)).item()
    assert flipped > 1.0
    assert int_loss(maps, torch.zeros(0, dtype=torch.long), uv[:0], torch.zeros(
        0, dtype=torch.long), uv[:0]).item() == 0.0


def test_nor_loss_is_one_minus_cosine_of_finite_difference_normals():
    r = 6
    y = _grid_map(r, a=1.5, b=1.5)[None]  # u right, v up: the normal is +z
    mask = torch.ones(1, r, r, dtype=torch.bool)

    def normal(v):
        return torch.tensor(v, dtype=torch.float32)[None, :, None, None].expand(1, 3, r, r)

    assert nor_loss(y, normal([0, 0, 1]), mask).item() == pytest.approx(0.0, abs=1e-6)
    assert nor_loss(y, normal([0, 0, -1]), mask).item() == pytest.approx(2.0)
    assert nor_loss(y, normal([1, 0, 0]), mask).item() == pytest.approx(1.0)
    c = math.cos(math.radians(60))
    assert nor_loss(y, normal([0, math.sin(math.radians(60)), c]), mask).item() == \
        pytest.approx(1 - c, abs=1e-6)
    # Texels whose forward neighbours leave the mask are skipped: one valid texel here.
    m = torch.zeros(1, r, r, dtype=torch.bool)
    m[0, 2:4, 2:4] = True
    n = normal([0, 0, 1]).clone()
    n[0, :, 3, 3] = torch.tensor([0.0, 0.0, -1.0])  # not a valid texel: ignored
    assert nor_loss(y, n, m).item() == pytest.approx(0.0, abs=1e-6)


def test_total_is_the_weighted_sum():
    r = 6
    y = _grid_map(r)[None].repeat(2, 1, 1, 1)
    batch = {"target": y + 1.0, "mask": torch.ones(2, r, r, dtype=torch.bool),
             "texel_cm": torch.tensor([2.0, 2.0]),
             "normal": torch.tensor([0.0, 0, 1])[None, :, None, None].expand(2, 3, r, r),
             "stitch_a": torch.tensor([0]), "stitch_b": torch.tensor([1]),
             "uv_a": torch.zeros(1, 3, 2), "uv_b": torch.zeros(1, 3, 2)}
    t = nsm_losses(y, batch, LossWeights(rec=2.0, inn=0.5, int=1.0, nor=1.0))
    assert t["rec"].item() == pytest.approx(3.0)
    assert t["inn"].item() == pytest.approx(1.0)
    assert t["total"].item() == pytest.approx(2 * 3.0 + 0.5 * 1.0 + 0 + 0, abs=1e-5)
    assert LossWeights().to_dict() == {"rec": 1.0, "inn": 1e-3, "int": 1e-4, "nor": 1e-2}


# ---- decoder ------------------------------------------------------------------------------

@pytest.mark.parametrize("res", [64, 128])
def test_decoder_shapes_and_batching(res):
    torch.manual_seed(0)
    model = Decoder(DecoderConfig(res=res)).eval()
    gamma = torch.randn(2, 130)
    garment = torch.tensor([0, 0, 0, 1, 1])
    slot = torch.tensor([0, 1, 7, 13, 14])
    with torch.no_grad():
        out = model(gamma, garment, slot)
        assert out.shape == (5, 3, res, res) and out.dtype == torch.float32
        # A panel's map depends only on its garment's γ and its slot.
        alone = model(gamma[1:], torch.tensor([0]), torch.tensor([14]))
    torch.testing.assert_close(out[4:], alone, rtol=1e-4, atol=1e-4)


def test_decoder_normalisation_is_applied_in_cm():
    torch.manual_seed(0)
    model = Decoder(DecoderConfig(res=32)).eval()
    mean = torch.zeros(33, 3)
    mean[5] = torch.tensor([10.0, 120.0, -3.0])
    model.set_normalisation(mean, 25.0)
    g = torch.randn(1, 130)
    with torch.no_grad():
        raw = model.forward_normalised(g, torch.tensor([0]), torch.tensor([5]))
        out = model(g, torch.tensor([0]), torch.tensor([5]))
    torch.testing.assert_close(out, raw * 25.0 + mean[5][None, :, None, None])
    assert "slot_mean" in model.state_dict() and "pos_scale" in model.state_dict()


def test_decoder_config_checks_the_resolution():
    with pytest.raises(ValueError):
        DecoderConfig(res=100)
    assert DecoderConfig(res=128).widths() == [96, 48, 24, 16, 16]


# ---- model files --------------------------------------------------------------------------

def _saved(tmp_path: Path) -> tuple[Decoder, Path]:
    torch.manual_seed(1)
    model = Decoder(DecoderConfig(res=32, hidden=64, channels=(32, 16))).eval()
    path = tmp_path / "model.pt"
    save_decoder(model, path, load_registry().slot_names, epoch=3)
    return model, path


def test_model_file_round_trip(tmp_path):
    model, path = _saved(tmp_path)
    back = load_decoder(path, expect={"res": 32})
    g = torch.randn(1, 130)
    with torch.no_grad():
        torch.testing.assert_close(back(g, torch.tensor([0]), torch.tensor([3])),
                                   model(g, torch.tensor([0]), torch.tensor([3])))
    assert not back.training
    assert sorted(p.name for p in tmp_path.iterdir()) == ["model.pt"]  # no temp left


def test_missing_truncated_and_mismatched_model_files(tmp_path):
    _, path = _saved(tmp_path)
    with pytest.raises(ModelFileError, match="no such") as ei:
        load_decoder(tmp_path / "nope.pt")
    assert ei.value.path == tmp_path / "nope.pt"
    cut = tmp_path / "cut.pt"
    cut.write_bytes(path.read_bytes()[:400])
    with pytest.raises(ModelFileError, match="truncated") as ei:
        load_decoder(cut)
    assert "cut.pt" in str(ei.value)
    with pytest.raises(ModelFileError, match="res=32"):
        load_decoder(path, expect={"res": 64})
    obj = torch.load(path, weights_only=True)
    obj["decoder_config"]["hidden"] = 128  # the weights are for hidden=64
    bad = tmp_path / "bad.pt"
    torch.save(obj, bad)
    with pytest.raises(ModelFileError, match="architecture"):
        load_decoder(bad)
    obj["decoder_config"]["res"] = 100
    torch.save(obj, bad)
    with pytest.raises(ModelFileError, match="decoder_config"):
        load_decoder(bad)
    torch.save({"format": "something-else", "version": 1}, bad)
    with pytest.raises(ModelFileError, match="not an nsm-decoder"):
        load_decoder(bad)
    obj = torch.load(path, weights_only=True)
    obj["slots"] = obj["slots"][:-1]
    torch.save(obj, bad)
    with pytest.raises(ModelFileError, match="slots"):
        load_decoder(bad)


class _Evil:
    """Unpickling this would create a file: proof that code ran."""

    def __init__(self, marker: Path):
        self.marker = marker

    def __reduce__(self):
        return (open, (str(self.marker), "w"))


def test_a_malicious_pickle_is_refused_without_running(tmp_path):
    marker = tmp_path / "pwned"
    path = tmp_path / "evil.pt"
    torch.save({"format": "nsm-decoder", "version": 1, "payload": _Evil(marker)}, path)
    assert not marker.exists()
    with pytest.raises(ModelFileError, match="refused") as ei:
        load_decoder(path)
    assert not marker.exists()
    assert ei.value.path == path


# ---- stitch pairing and the data pipeline -------------------------------------------------

@needs_refs
def test_stitch_pairing_agrees_with_the_3d_placement_and_the_box_mesh():
    from nsm_core.drape import build_box_mesh
    from nsm_core.model.data import frames_from_patterns

    reg = load_registry()
    pats = [load_pattern(f) for f in REFS]
    frames = frames_from_patterns(pats)
    n = better = 0
    for p in pats[::2]:
        rev = stitch_reversed(p)
        assert rev == build_box_mesh(p, edge_length=4.0).stitch_reversed
        slots, uv = stitch_uv(p, frames, 9)
        slot_panel = {a.slot: name for name, a in slots_of(p).items()}
        for (sa, sb), pair in zip(slots, uv, strict=True):
            placed = []
            for slot_i, pts in ((sa, pair[0]), (sb, pair[1])):
                slot = reg.slot_names[slot_i]
                panel = p.panels[slot_panel[slot]]
                tex = np.stack([(pts[:, 0] + 1) / 2 * 64, (pts[:, 1] + 1) / 2 * 64], 1)
                local = frames[slot].from_texel(tex, 64) * ([-1, 1] if is_mirrored(panel)
                                                             else [1, 1])
                placed.append(place_points(panel, local))
            # The paired points keep a near-constant offset (the gap between the panels
            # before the drape); pairing the other way round spreads it.
            d = placed[0] - placed[1]
            d_flip = placed[0] - placed[1][::-1]
            spread = np.linalg.norm(d - d.mean(0), axis=1).mean()
            spread_flip = np.linalg.norm(d_flip - d_flip.mean(0), axis=1).mean()
            n += 1
            better += spread <= spread_flip + 1e-6
    assert n > 50 and better / n > 0.97


def _make_dataset(root: Path, spec: list[tuple[str, str, int]], edge: float = 3.0) -> None:
    """Shards of hand-made 'draped' garments: reference templates scaled by 0.75–1.25, at
    their welded flat placement, bent by an amount that follows the scale (so the maps
    are not planar, and what they do is a function of the pattern, as a drape is)."""
    from nsm_core.data.shards import GarmentRecord, faces_digest, shard_name, write_shard
    from nsm_core.drape import build_box_mesh
    from nsm_core.pattern.io import pattern_to_dict

    ref = {f.stem: f for f in REFS}
    root.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(0)
    for ty, stem, n in spec:
        base = load_pattern(ref[stem])
        recs, pats, poss = [], {}, {}
        for i in range(n):
            p = base.copy()
            s = rng.uniform(0.75, 1.25, 2)
            for pn in p.panels.values():
                pn.vertices = pn.vertices * s
            p.name = f"{ty}_{i:05d}"
            box = build_box_mesh(p, edge_length=edge)
            v = box.vertices.copy()
            v[:, 2] += 0.02 * (s[0] - 1) * v[:, 0] ** 2 + 60 * (s[1] - 1)
            recs.append(GarmentRecord(ty, i, [0, 0, i], True, "ok",
                                      n_vertices=box.n_vertices,
                                      faces_sha1=faces_digest(box.faces), edge_length=edge))
            pats[i] = json.dumps(pattern_to_dict(p))
            poss[i] = v
        write_shard(root / shard_name(ty, 0), recs, pats, poss)


@pytest.fixture(scope="module")
def dataset_dir(tmp_path_factory):
    """4 skirts and 4 tees, half of each type train (the paper's 90 % would leave no test
    garment). Module-wide, so the baked cache is shared by the tests."""
    if not REFS:
        pytest.skip("../shared/reference is not present")
    import nsm_core.data.dataset as dsmod

    root = tmp_path_factory.mktemp("nsm") / "data"
    _make_dataset(root, [("skirt_2_panels", "skirt_2_panels", 4), ("tee", "tee", 4)])
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(dsmod, "TRAIN_SHARE", 0.5)
        yield root


def test_map_dataset_bakes_caches_and_collates(dataset_dir, monkeypatch):
    from nsm_core.data import GarmentDataset
    from nsm_core.encoding import PCAEncoder
    from nsm_core.model import data as mdata
    from nsm_core.model.data import MapDataset, collate_garments, frames_from_patterns
    from nsm_core.uv.maps import extend_map

    data = GarmentDataset(dataset_dir)
    recs = data.records()
    assert [r.split for r in recs] == ["train", "train", "test", "test"] * 2
    frames = frames_from_patterns(data.load(r, with_box=False).pattern for r in recs)
    ds = MapDataset(data, recs, 32, frames, stitch_samples=8)
    ds.dir = dataset_dir / "cache_test"  # not the training runs' cache
    assert ds.build_cache() == 8
    assert sorted(p.name for p in ds.dir.iterdir()) == sorted(f"{r.id}.npz" for r in recs)
    assert ds.build_cache() == 0
    enc = PCAEncoder().fit([ds.pattern(i) for i in range(len(ds))])
    ds.set_encoder(enc)

    def no_bake(*a, **k):
        raise AssertionError("baked again")

    monkeypatch.setattr(mdata, "bake_item", no_bake)
    items = [ds[i] for i in range(len(ds))]
    b = collate_garments(items)
    n_panels = sum(len(it["slots"]) for it in items)
    assert n_panels == 4 * 2 + 4 * 6
    assert b["gamma"].shape == (8, 130)
    assert b["target"].shape == (n_panels, 3, 32, 32) and b["mask"].shape == (n_panels, 32, 32)
    assert b["normal"].shape == b["target"].shape
    assert b["uv_a"].shape == (len(b["stitch_a"]), 8, 2) and b["uv_a"].abs().max() <= 1
    assert (b["garment"][b["stitch_a"]] == b["garment"][b["stitch_b"]]).all()
    names = load_registry().slot_names
    s = b["slot"][0].item()
    assert b["texel_cm"][0].item() == pytest.approx(frames[names[s]].cm_per_texel(32))
    # The ground truth scores well on its own losses; its normals face the way N does.
    ext = torch.from_numpy(np.stack([extend_map(t.permute(1, 2, 0).numpy(), m.numpy())
                                     for t, m in zip(b["target"], b["mask"], strict=True)]
                                    )).permute(0, 3, 1, 2)
    t = nsm_losses(ext, b)
    assert t["rec"].item() == 0.0 and t["nor"].item() < 0.1
    assert nsm_losses(ext, {**b, "normal": -b["normal"]})["nor"].item() > 1.9
    assert t["int"].item() < nsm_losses(ext, {**b, "uv_b": b["uv_b"].flip(1)})["int"].item()

    # Other frames: the cache is stale and is baked again.
    monkeypatch.undo()
    other = {k: SlotFrame(k, f.origin, f.extent * 1.1) for k, f in frames.items()}
    again = MapDataset(data, recs[:1], 32, other)
    again.dir = ds.dir
    assert again.build_cache() == 1


def _cfg(data, out, **kw):
    from nsm_core.model.train import TrainConfig

    base = dict(data=str(data), out=str(out), res=32, epochs=2, batch=2, lr=1e-3,
                hidden=64, channels=(64, 32, 16))
    base.update(kw)
    return TrainConfig(**base)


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
    rows = list(csv.DictReader((run / "log.csv").open()))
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


def test_upsample_conv_equals_nearest_upsampling_then_conv():
    import torch.nn.functional as F

    from nsm_core.model.decoder import upsample_conv3x3

    g = torch.Generator().manual_seed(0)
    for n in (1, 5, 8):
        x = torch.randn(3, 7, n, n, generator=g, dtype=torch.float64)
        w = torch.randn(4, 7, 3, 3, generator=g, dtype=torch.float64)
        want = F.conv2d(F.interpolate(x, scale_factor=2, mode="nearest"), w, padding=1)
        torch.testing.assert_close(upsample_conv3x3(x, w), want, rtol=0, atol=1e-12)
