"""Training data: baked per-slot maps of dataset garments, cached, batched for D.

Each garment is baked once per resolution into `DIR/cache_<res>/<id>.npz`: per present
slot its mask (R, R) bool, UV-position map (R, R, 3) float32 cm and normal map
(R, R, 3) float32; per stitch the two slots and k paired sample points of the stitched
edges in grid_sample coordinates; each slot's texel size (cm, its frame's: with panel
frames it differs per garment); and the pattern JSON (γ is computed from it with the
run's encoder). A cache file records the frames it was baked in and the face digest of
the record's drape: a file baked in other frames, from a drape since replaced (`nsm
dataset repair`), or an unreadable one, is baked again.
"""

from __future__ import annotations

import hashlib
import json
import zipfile
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch.utils.data import Dataset

from ..fileio import atomic_open, open_npz
from ..panels import Registry, load_registry, slots_of
from ..pattern.geometry import panel_outline, sample_edge
from ..pattern.io import pattern_from_dict, pattern_to_dict
from ..pattern.model import SewingPattern
from ..pattern.stitching import stitch_reversed
from ..uv.frames import PanelFrames, SlotFrame, fit_frames, panel_points_in_frame
from ..uv.garment import pattern_frames

CACHE_VERSION = 3  # 2: texel sizes stored (panel frames differ per garment); 3: drape digest
STITCH_SAMPLES = 16  # paired points per stitched edge for L_int


def frames_digest(frames: dict[str, SlotFrame]) -> str:
    """SHA-1 of the frames (slot, origin, extent; mode and margin for PanelFrames), to
    tell which frames a cache used."""
    data: list = sorted((s, [round(v, 9) for v in f.origin], round(f.extent, 9))
                        for s, f in frames.items())
    if isinstance(frames, PanelFrames):
        data.append(["panel", round(frames.margin, 9)])
    return hashlib.sha1(json.dumps(data).encode()).hexdigest()


def frames_from_patterns(patterns: Iterable[SewingPattern], reg: Registry | None = None
                         ) -> dict[str, SlotFrame]:
    """Slot frames fitted to the canonical outlines of the given patterns (fit_frames)."""
    outlines: dict[str, list[np.ndarray]] = {}
    for p in patterns:
        for name, a in slots_of(p, reg).items():
            panel = p.panels[name]
            outlines.setdefault(a.slot, []).append(
                panel_points_in_frame(panel, panel_outline(panel, 16)))
    return fit_frames(outlines)


def stitch_uv(pattern: SewingPattern, frames: dict[str, SlotFrame], k: int = STITCH_SAMPLES,
              reversed_: list[bool] | None = None, reg: Registry | None = None
              ) -> tuple[np.ndarray, np.ndarray]:
    """Paired stitch samples: slot indices (S, 2) int64 (registry slot order) and
    grid_sample coords (S, 2, k, 2) float32 of k arc-length-uniform points per side.

    Side b is reversed where the seam pairs a[i] with b[k−1−i] (`reversed_`, default
    `stitch_reversed`; pass the box mesh's `stitch_reversed` for draped data).
    """
    reg = reg or load_registry()
    frames = pattern_frames(pattern, frames)
    order = {s: i for i, s in enumerate(reg.slot_names)}
    slot_of = {name: a.slot for name, a in slots_of(pattern, reg).items()}
    rev = stitch_reversed(pattern) if reversed_ is None else list(reversed_)
    slots, uvs = [], []
    for s, r in zip(pattern.stitches, rev, strict=True):
        sides = []
        for ref in s.sides():
            panel = pattern.panels[ref.panel]
            pts = panel_points_in_frame(panel, sample_edge(panel, panel.edges[ref.edge], k))
            sides.append(frames[slot_of[ref.panel]].to_unit(pts))
        if r:
            sides[1] = sides[1][::-1]
        slots.append([order[slot_of[s.a.panel]], order[slot_of[s.b.panel]]])
        uvs.append(np.stack(sides))
    return (np.array(slots, dtype=np.int64).reshape(-1, 2),
            np.array(uvs, dtype=np.float32).reshape(-1, 2, k, 2))


def _write_npz(path: Path, arrays: dict[str, Any]) -> None:
    """Compressed .npz written atomically (temp file + rename)."""
    with atomic_open(path) as f:
        np.savez_compressed(f, **arrays)


def _baked(a: np.ndarray | None) -> np.ndarray:
    """A map bake_garment made (it always bakes normals for dataset garments)."""
    if a is None:
        raise ValueError("a slot was baked without its normal map")
    return a


def bake_item(garment, res: int, frames: dict[str, SlotFrame], k: int = STITCH_SAMPLES,
              reg: Registry | None = None) -> dict[str, np.ndarray]:
    """Cache arrays of one dataset Garment (pattern, positions, box) at resolution `res`."""
    from ..uv.garment import bake_garment

    reg = reg or load_registry()
    order = {s: i for i, s in enumerate(reg.slot_names)}
    missing = sorted({a.slot for a in slots_of(garment.pattern, reg).values()} - set(frames))
    if missing:
        raise ValueError(f"{garment.pattern.name}: no UV frame for slot(s) "
                         f"{', '.join(missing)} (refit the frames or pass --frames)")
    own = pattern_frames(garment.pattern, frames)
    maps = bake_garment(garment.pattern, garment.box, garment.positions, res, own)
    slots = sorted(maps, key=order.__getitem__)
    rev = getattr(garment.box, "stitch_reversed", None) or None
    st_slots, st_uv = stitch_uv(garment.pattern, own, k, rev, reg)
    return {
        "version": np.array(CACHE_VERSION),
        "frames": np.frombuffer(frames_digest(frames).encode(), np.uint8),
        "drape": np.frombuffer(garment.record.faces_sha1.encode(), np.uint8),
        "texel_cm": np.array([own[s].cm_per_texel(res) for s in slots], dtype=np.float32),
        "pattern": np.frombuffer(json.dumps(pattern_to_dict(garment.pattern)).encode(),
                                 np.uint8),
        "slots": np.array([order[s] for s in slots], dtype=np.int64),
        "mask": np.stack([maps[s].mask for s in slots]),
        "position": np.stack([maps[s].position for s in slots]).astype(np.float32),
        "normal": np.stack([_baked(maps[s].normal) for s in slots]).astype(np.float32),
        "stitch_slots": st_slots,
        "stitch_uv": st_uv,
    }


# What a training item reads from its cache file (not the pattern: γ is computed once).
ITEM_KEYS = ("slots", "mask", "position", "normal", "texel_cm", "stitch_slots", "stitch_uv")


def _read_cache(path: Path, digest: str, drape: str, keys: Iterable[str] | None = None
                ) -> dict[str, np.ndarray] | None:
    """The arrays `keys` (default all) of a cache file, or None when missing, unreadable
    or baked otherwise (other frames `digest`, or another drape: the record's face digest
    `drape`). Each array is decompressed only when asked for: an epoch reads every file."""
    try:
        with open_npz(path) as z:
            if (int(z["version"]) != CACHE_VERSION or z["frames"].tobytes().decode() != digest
                    or z["drape"].tobytes().decode() != drape):
                return None
            return {k: z[k] for k in (z.files if keys is None else keys)}
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile):
        return None


class MapDataset(Dataset):
    """Dataset garments as baked maps at one resolution; items are dicts of numpy arrays.

    `records` are GarmentRecords of `dataset` (a GarmentDataset). `build_cache()` bakes
    the missing cache files; `set_encoder(enc)` computes every item's γ.
    """

    def __init__(self, dataset, records: list, res: int, frames: dict[str, SlotFrame],
                 stitch_samples: int = STITCH_SAMPLES, reg: Registry | None = None):
        self.dataset = dataset
        self.records = list(records)
        self.res = int(res)
        self.frames = frames
        self.k = int(stitch_samples)
        self.reg = reg or load_registry()
        self.dir = Path(dataset.root) / f"cache_{self.res}"
        self.digest = frames_digest(frames)
        self.gamma: np.ndarray | None = None
        # Embedding row of each drape profile, for a D with profile input (`set_profiles`).
        self.profile_rows: dict[str, int] | None = None
        # Items kept decompressed in memory (`keep_in_memory`): every epoch reads every
        # cache file, and inflating them was ~12 % of a 64² training epoch (py-spy).
        self.ram_bytes = 0
        self._ram: dict[int, dict[str, np.ndarray]] = {}
        self._ram_used = 0

    def __len__(self) -> int:
        return len(self.records)

    def path(self, i: int) -> Path:
        """Cache file of item i."""
        return self.dir / f"{self.records[i].id}.npz"

    def _arrays(self, i: int, keys: Iterable[str] | None = None) -> dict[str, np.ndarray]:
        """Item i's cache arrays `keys` (default all; a superset when it was just baked)."""
        d = _read_cache(self.path(i), self.digest, self.records[i].faces_sha1, keys)
        if d is None:
            self.dir.mkdir(parents=True, exist_ok=True)
            d = bake_item(self.dataset.load(self.records[i]), self.res, self.frames, self.k,
                          self.reg)
            _write_npz(self.path(i), d)
        return d

    def keep_in_memory(self, nbytes: float) -> None:
        """From now on keep up to `nbytes` of decompressed items in memory, first read
        first kept (0: none); what is kept stays."""
        self.ram_bytes = int(nbytes)

    def _item_arrays(self, i: int) -> dict[str, np.ndarray]:
        """The `ITEM_KEYS` arrays of item i, from memory when kept there."""
        d = self._ram.get(i)
        if d is None:
            d = self._arrays(i, ITEM_KEYS)
            d = {k: d[k] for k in ITEM_KEYS}
            size = sum(a.nbytes for a in d.values())
            if self._ram_used + size <= self.ram_bytes:
                self._ram[i] = d
                self._ram_used += size
        return d

    def build_cache(self, progress: bool = False, items: Iterable[int] | None = None) -> int:
        """Bake every missing or stale cache file (of `items`, default all: the ranks of a
        distributed run bake their parts); returns how many were baked."""
        from tqdm import tqdm

        baked = 0
        todo = list(range(len(self)) if items is None else items)
        for i in tqdm(todo, desc=f"bake {self.res}²", unit="garment",
                      disable=not progress, leave=False):
            if _read_cache(self.path(i), self.digest, self.records[i].faces_sha1, ()) is None:
                self._arrays(i)
                baked += 1
        return baked

    def pattern(self, i: int) -> SewingPattern:
        """The pattern of item i (from the cache, reading only that entry)."""
        text = None
        try:
            with open_npz(self.path(i)) as z:
                if (int(z["version"]) == CACHE_VERSION
                        and z["frames"].tobytes().decode() == self.digest
                        and z["drape"].tobytes().decode() == self.records[i].faces_sha1):
                    text = z["pattern"].tobytes().decode()
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile):
            pass
        if text is None:
            text = self._arrays(i)["pattern"].tobytes().decode()
        return pattern_from_dict(json.loads(text), name=self.records[i].id)

    def profile_of(self, i: int) -> str:
        """The drape profile of item i: its dataset folder's (`GarmentDataset.profile`)."""
        return self.dataset.profile

    def set_profiles(self, profiles: tuple[str, ...]) -> None:
        """Give every item its profile's row in `profiles` (a D's `DecoderConfig.profiles`);
        ValueError when an item's profile is not among them."""
        rows = {p: k for k, p in enumerate(profiles)}
        for i in range(len(self)):
            if self.profile_of(i) not in rows:
                raise ValueError(f"{self.records[i].id}: drape profile {self.profile_of(i)!r} "
                                 f"is not one of the decoder's {profiles}")
        self.profile_rows = rows

    def set_encoder(self, encoder) -> None:
        """Compute γ (len, dim) float32 of every item with a fitted PCAEncoder."""
        g = [encoder.encode(self.pattern(i)) for i in range(len(self))]
        self.gamma = np.array(g, dtype=np.float32).reshape(len(self), encoder.dim)

    def normalisation(self) -> tuple[np.ndarray, float]:
        """Per-slot mean maps (n_slots, 3, R, R) float32 cm and the RMS spread σ (cm) of
        the masked positions about them; one streaming pass.

        A texel's mean is over the garments whose mask covers it; texels no garment
        covers take the nearest covered texel's mean, slots without training data 0.
        """
        from scipy import ndimage

        n, r = len(self.reg.slot_names), self.res
        s1 = np.zeros((n, r, r, 3))
        s2 = np.zeros((n, r, r))
        cnt = np.zeros((n, r, r))
        for i in range(len(self)):
            d = self._item_arrays(i)  # (also fills the memory kept for the epochs)
            for j, slot in enumerate(d["slots"]):
                m = d["mask"][j]
                p = d["position"][j].astype(np.float64) * m[..., None]
                s1[slot] += p
                s2[slot] += (p * p).sum(-1)
                cnt[slot] += m
        mean = s1 / np.maximum(cnt, 1)[..., None]
        # Σ‖p − μ‖² = Σ‖p‖² − n‖μ‖² per texel.
        sq = float(np.maximum(s2 - cnt * (mean * mean).sum(-1), 0).sum())
        spread = float(np.sqrt(sq / max(3 * cnt.sum(), 1)))
        for k in range(n):
            seen = cnt[k] > 0
            if seen.any() and not seen.all():
                _, (ri, ci) = ndimage.distance_transform_edt(~seen, return_indices=True)
                mean[k] = mean[k][ri, ci]
        return (np.ascontiguousarray(mean.transpose(0, 3, 1, 2)).astype(np.float32),
                spread if spread > 0 else 1.0)

    def __getitem__(self, i: int) -> dict:
        if self.gamma is None:
            raise RuntimeError("call set_encoder(encoder) before reading items")
        d = self._item_arrays(i)
        item = {"gamma": self.gamma[i], "slots": d["slots"], "mask": d["mask"],
                "position": d["position"], "normal": d["normal"], "texel_cm": d["texel_cm"],
                "stitch_slots": d["stitch_slots"], "stitch_uv": d["stitch_uv"], "index": i}
        if self.profile_rows is not None:
            item["profile"] = self.profile_rows[self.profile_of(i)]
        return item


def collate_garments(items: list[dict]) -> dict[str, torch.Tensor]:
    """A batch of garments as flat panel tensors for D and the losses.

    gamma (B, dim); garment, slot (P,) int64; target, normal (P, 3, R, R) float32;
    mask (P, R, R) bool; texel_cm (P,) cm; stitch_a, stitch_b (S,) int64 into the panels;
    uv_a, uv_b (S, k, 2) float32 grid_sample coords; index (B,) dataset indices; profile
    (B,) int64 drape-profile rows when the items carry them (`MapDataset.set_profiles`).
    """
    garment, slot, sa, sb, uva, uvb = [], [], [], [], [], []
    offset = 0
    for b, it in enumerate(items):
        n = len(it["slots"])
        garment.append(np.full(n, b))
        slot.append(it["slots"])
        where = {int(s): offset + j for j, s in enumerate(it["slots"])}
        if len(it["stitch_slots"]):
            sa.append([where[int(s)] for s in it["stitch_slots"][:, 0]])
            sb.append([where[int(s)] for s in it["stitch_slots"][:, 1]])
            uva.append(it["stitch_uv"][:, 0])
            uvb.append(it["stitch_uv"][:, 1])
        offset += n
    k = items[0]["stitch_uv"].shape[2] if items else STITCH_SAMPLES

    def cat(xs, shape, dtype):
        return (torch.from_numpy(np.concatenate(xs)).to(dtype) if xs
                else torch.zeros(shape, dtype=dtype))

    out = {
        "gamma": torch.from_numpy(np.stack([it["gamma"] for it in items])).float(),
        "garment": torch.from_numpy(np.concatenate(garment)).long(),
        "slot": torch.from_numpy(np.concatenate(slot)).long(),
        "target": torch.from_numpy(np.concatenate([it["position"] for it in items])
                                   ).permute(0, 3, 1, 2).contiguous(),
        "normal": torch.from_numpy(np.concatenate([it["normal"] for it in items])
                                   ).permute(0, 3, 1, 2).contiguous(),
        "mask": torch.from_numpy(np.concatenate([it["mask"] for it in items])).bool(),
        "texel_cm": torch.from_numpy(np.concatenate([it["texel_cm"] for it in items])),
        "stitch_a": cat([np.asarray(x) for x in sa], (0,), torch.long),
        "stitch_b": cat([np.asarray(x) for x in sb], (0,), torch.long),
        "uv_a": cat(uva, (0, k, 2), torch.float32),
        "uv_b": cat(uvb, (0, k, 2), torch.float32),
        "index": torch.tensor([it["index"] for it in items], dtype=torch.long),
    }
    if items and "profile" in items[0]:
        out["profile"] = torch.tensor([it["profile"] for it in items], dtype=torch.long)
    return out
