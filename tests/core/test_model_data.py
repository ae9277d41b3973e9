"""Training data: stitch pairing of the baked samples, the map dataset and its cache."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from nsm_core.model import nsm_losses
from nsm_core.model.data import stitch_reversed, stitch_uv
from nsm_core.panels import load_registry, slots_of
from nsm_core.pattern import load_pattern, place_points
from nsm_core.uv import SlotFrame
from nsm_core.uv.frames import is_mirrored

from ..plugins.reference import reference_files

torch.set_num_threads(1)  # the CPUs are shared: one thread is faster and steadier
REFS = [f for f in reference_files() if "templates" in f.parts]


# ---- stitch pairing and the data pipeline -------------------------------------------------

@pytest.mark.reference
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
    # A drape replaced since (`nsm dataset repair`: a new face digest) is baked again too.
    import dataclasses

    redraped = MapDataset(data, [dataclasses.replace(recs[1], faces_sha1="f" * 40)], 32, frames)
    redraped.dir = ds.dir
    monkeypatch.setattr(data, "load", lambda r, with_box=True: dataclasses.replace(
        GarmentDataset.load(data, recs[1]), record=r))  # the stand-in for a new drape
    assert redraped.build_cache() == 1 and redraped.build_cache() == 0


def test_items_kept_in_memory_are_not_read_again(dataset_dir, monkeypatch):
    import shutil

    from nsm_core.data import GarmentDataset
    from nsm_core.encoding import PCAEncoder
    from nsm_core.model import data as mdata
    from nsm_core.model.data import MapDataset, frames_from_patterns

    data = GarmentDataset(dataset_dir)
    recs = data.records()
    frames = frames_from_patterns(data.load(r, with_box=False).pattern for r in recs)
    ds = MapDataset(data, recs, 32, frames, stitch_samples=8)
    ds.dir = dataset_dir / "cache_ram_test"
    ds.build_cache()
    ds.set_encoder(PCAEncoder().fit([ds.pattern(i) for i in range(len(ds))]))
    one = sum(a.nbytes for a in ds._item_arrays(0).values())
    ds.keep_in_memory(2.5 * one)  # room for two garments of this size, not for all eight
    first = [ds[i] for i in range(len(ds))]
    shutil.rmtree(ds.dir)  # gone from disk: what was kept is served from memory ...
    monkeypatch.setattr(mdata, "bake_item", lambda *a, **k: (_ for _ in ()).throw(
        AssertionError("baked again")))
    kept = [i for i in range(len(ds)) if i in ds._ram]
    assert 0 < len(kept) < len(ds) and ds._ram_used <= ds.ram_bytes
    for i in kept:
        again = ds[i]
        for k in ("position", "normal", "mask", "stitch_uv"):
            np.testing.assert_array_equal(again[k], first[i][k])
    # ... and the others are read (here: baked) again, as with no memory at all.
    with pytest.raises(AssertionError, match="baked again"):
        ds[next(i for i in range(len(ds)) if i not in ds._ram)]
