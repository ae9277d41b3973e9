"""Reading a built dataset: records, the train/test split, and garments with their mesh."""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np

from ..fileio import atomic_write_text
from ..pattern.io import pattern_from_dict
from ..pattern.model import SewingPattern
from .shards import SHARD_GLOB, DatasetError, GarmentRecord, read_arrays, read_meta

TRAIN_SHARE = 0.9


@dataclass
class Garment:
    """A dataset garment: its pattern, draped positions (N, 3) float32 cm and box mesh."""

    record: GarmentRecord
    pattern: SewingPattern
    positions: np.ndarray
    box: object  # nsm_core.drape.BoxMesh


def select_records(dataset: GarmentDataset, split: str = "test",
                   types: Sequence[str] | None = None, limit: int | None = None,
                   spaces: Sequence[str] | None = None) -> list[GarmentRecord]:
    """The split's accepted records of the given types (and design spaces), at most
    `limit` per type."""
    recs = dataset.records(split, list(types) if types else None,
                           list(spaces) if spaces else None)
    if limit is None:
        return recs
    kept: list[GarmentRecord] = []
    seen: dict[str, int] = {}
    for r in recs:
        if seen.get(r.type, 0) < limit:
            kept.append(r)
            seen[r.type] = seen.get(r.type, 0) + 1
    return kept


def data_folders(spec: str | os.PathLike | Sequence[str | os.PathLike]) -> list[str]:
    """The dataset folders of a `--data` value, in order: one folder, a comma-separated
    list, or a sequence of either. A folder whose own name holds a comma stays whole; a
    folder named twice raises DatasetError (it would weigh its garments double)."""
    items = [spec] if isinstance(spec, (str, os.PathLike)) else list(spec)
    folders: list[str] = []
    for item in items:
        text = os.fspath(item)
        parts = [text] if "," not in text or Path(text).is_dir() else text.split(",")
        folders.extend(p.strip() for p in parts if p.strip())
    if not folders:
        raise DatasetError("no dataset folder given")
    seen: dict[str, str] = {}
    for f in folders:
        key = folder_id(f)
        if key in seen:
            raise DatasetError(f"{f}: dataset folder given twice (as {seen[key]!r} too)")
        seen[key] = f
    return folders


def folder_id(folder: str | os.PathLike) -> str:
    """A dataset folder's identity, as a run records it: its absolute, resolved path."""
    return str(Path(folder).resolve())


def open_datasets(spec: str | os.PathLike | Sequence[str | os.PathLike]
                  ) -> list[GarmentDataset]:
    """The GarmentDatasets of a `--data` value (see `data_folders`), in order."""
    return [GarmentDataset(f) for f in data_folders(spec)]


def folders_changed(recorded: object, old_spec: str | Sequence[str] | None,
                    now: Sequence[str]) -> str | None:
    """Why a run may not resume on the dataset folders `now` (`folder_id`s, in order), or
    None when they are its own. `recorded` is the run's list of {"folder": folder_id, …};
    a run from before several folders has none, and its `--data` (`old_spec`) is resolved
    from the current directory instead."""
    if isinstance(recorded, list):
        before = [str(d.get("folder")) for d in recorded if isinstance(d, dict)]
    else:
        before = [folder_id(f) for f in data_folders(old_spec)] if old_spec else []
    if before == list(now):
        return None
    return f"data={before!r} (now {list(now)!r})"


def folder_counts(datasets: Sequence[GarmentDataset], train: Sequence[Sequence],
                  test: Sequence[Sequence], say: Callable[[str], None] | None = None
                  ) -> list[dict]:
    """One {"folder": folder_id, "train": n, "test": n} per dataset folder (its records
    of each split, in `train` / `test`), as a run records them; says each via `say`."""
    counts = []
    for ds, tr, te in zip(datasets, train, test, strict=True):
        counts.append({"folder": folder_id(ds.root), "train": len(tr), "test": len(te)})
        if say is not None:
            say(f"data {ds.root}: {len(tr)} train / {len(te)} test garments")
    return counts


def write_folders(run: str | os.PathLike, counts: list[dict]) -> None:
    """RUN/data.json: the run's dataset folders and their garment counts, atomically."""
    atomic_write_text(Path(run) / "data.json", json.dumps({"folders": counts}, indent=1)
                      + "\n")


def read_build_info(root: str | Path) -> dict:
    """A dataset folder's `build.json` (how it was built: seed, profile, settings);
    DatasetError when it is missing or unreadable."""
    try:
        info = json.loads((Path(root) / "build.json").read_text())
    except (OSError, ValueError) as exc:
        raise DatasetError(f"{root}: no readable build.json ({exc}); cannot tell how its "
                           f"garments were draped") from None
    if not isinstance(info, dict):
        raise DatasetError(f"{root}: build.json is not an object")
    return info


class GarmentDataset:
    """A dataset folder of shards. Split as the paper: per type, the first 90 % of the
    accepted garments in generation (index) order are train, the rest test."""

    def __init__(self, root: str | Path):
        self.root = Path(root)
        if not self.root.is_dir():
            raise DatasetError(f"{self.root}: no such dataset folder")

    @cached_property
    def profile(self) -> str:
        """The drape profile every garment of the folder was draped with (`build.json`'s
        `profile`; "v1", dataset v1's, where it names none or there is no build.json)."""
        if not (self.root / "build.json").is_file():
            return "v1"
        return str(read_build_info(self.root).get("profile", "v1"))

    @cached_property
    def all_records(self) -> list[GarmentRecord]:
        """Every attempted garment (accepted or rejected), sorted by type then index."""
        recs = []
        for f in sorted(self.root.glob(SHARD_GLOB)):
            recs.extend(read_meta(f))
        recs.sort(key=lambda r: (r.type, r.space, r.index))
        # Split per type and design space, so each space has its own held-out garments.
        by_type: dict[tuple[str, str], list[GarmentRecord]] = {}
        for r in recs:
            if r.accepted:
                by_type.setdefault((r.type, r.space), []).append(r)
        for rs in by_type.values():
            n_train = int(np.ceil(TRAIN_SHARE * len(rs))) if len(rs) > 1 else len(rs)
            for i, r in enumerate(rs):
                r.split = "train" if i < n_train else "test"
        return recs

    def records(self, split: str | None = None, types: list[str] | None = None,
                spaces: list[str] | None = None) -> list[GarmentRecord]:
        """Accepted garments, optionally of one split ('train'/'test'), some types and some
        design spaces ('v1', 'own', 'edits', 'gpg')."""
        return [r for r in self.all_records if r.accepted
                and (split is None or r.split == split)
                and (types is None or r.type in types)
                and (spaces is None or r.space in spaces)]

    def load(self, record: GarmentRecord, with_box: bool = True) -> Garment:
        """Pattern, positions and (rebuilt, checked) box mesh of an accepted garment."""
        text, pos = read_arrays(self.root / record.shard, record.index)
        if pos is None:
            raise DatasetError(f"{record.id} was rejected ({record.reason}); it has no drape")
        pattern = pattern_from_dict(json.loads(text), name=record.id)
        box = None
        if with_box:
            from ..drape import build_box_mesh
            from .repair import box_matches

            box = build_box_mesh(pattern, edge_length=record.edge_length)
            if not box_matches(box, record):
                raise DatasetError(f"{record.id}: the rebuilt box mesh differs from the one "
                                   f"that was draped (code changed since the build?); "
                                   f"`nsm dataset repair {self.root}` drapes such garments "
                                   f"again")
        return Garment(record, pattern, pos, box)

    def info(self) -> dict:
        """Counts per type and split, reject reasons, sim time median/p95, sizes."""
        recs = self.all_records
        types: dict[str, dict] = {}
        reasons: dict[str, int] = {}
        spaces: dict[str, dict] = {}
        for r in recs:
            sp = spaces.setdefault(r.space, {"attempted": 0, "accepted": 0, "types": {}})
            sp["attempted"] += 1
            st = sp["types"].setdefault(r.type, {"attempted": 0, "accepted": 0})
            st["attempted"] += 1
            if r.accepted:
                sp["accepted"] += 1
                st["accepted"] += 1
        for r in recs:
            t = types.setdefault(r.type, {"attempted": 0, "accepted": 0, "train": 0, "test": 0,
                                          "rejected": 0})
            t["attempted"] += 1
            if r.accepted:
                t["accepted"] += 1
                t[r.split] += 1
            else:
                t["rejected"] += 1
                key = r.reason.split(":")[0]
                reasons[key] = reasons.get(key, 0) + 1
        acc = [r for r in recs if r.accepted]
        sim = np.array([r.stats.get("wall_s", np.nan) for r in recs if "wall_s" in r.stats])
        nv = np.array([r.n_vertices for r in acc])
        size = sum(f.stat().st_size for f in self.root.glob(SHARD_GLOB))

        def pct(a, q):
            return round(float(np.percentile(a, q)), 3) if len(a) else None

        return {
            "root": str(self.root),
            "garments": {"attempted": len(recs), "accepted": len(acc),
                         "train": sum(r.split == "train" for r in acc),
                         "test": sum(r.split == "test" for r in acc)},
            "types": dict(sorted(types.items())),
            "spaces": {k: {**v, "types": dict(sorted(v["types"].items()))}
                       for k, v in sorted(spaces.items())},
            "reject_reasons": dict(sorted(reasons.items(), key=lambda kv: -kv[1])),
            "sim_seconds": {"median": pct(sim, 50), "p95": pct(sim, 95)},
            "vertices": {"median": pct(nv, 50), "min": int(nv.min()) if len(nv) else None,
                         "max": int(nv.max()) if len(nv) else None},
            "shards": len(list(self.root.glob(SHARD_GLOB))),
            "size_mb": round(size / 2**20, 2),
        }
