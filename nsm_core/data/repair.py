"""`nsm dataset repair`: re-drape the records whose box mesh no longer rebuilds.

A record stores its drape as positions per box-mesh vertex, and the mesh itself only as a
vertex count and a face digest: loading rebuilds the mesh from the pattern and checks
both. When the rebuilt mesh differs (the mesher or the curve code changed, or the record
was built where numpy's SIMD loops gave other edge points: docs/dataset.md, "Box
meshes"), the positions no longer belong to the mesh and the record cannot be used. This
drapes such records again from their stored pattern, with the build's own profile
(`build.json`) and acceptance rules, and rewrites their shard in place (atomically;
every other record untouched). A record that fails the rules now is kept as rejected,
so a resumed `nsm dataset build` fills its cell up again. Shards with nothing to repair
are not rewritten, so a second run only redoes what an interrupted one left.
"""

from __future__ import annotations

import dataclasses
import json
import time
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from pathlib import Path
from typing import Any

from ..pattern.io import pattern_from_dict
from .dataset import read_build_info
from .shards import SHARD_GLOB, DatasetError, GarmentRecord, faces_digest, read_shard, write_shard


def box_matches(box, record: GarmentRecord) -> bool:
    """Whether a rebuilt box mesh is the one `record` was draped on (count and faces)."""
    return box.n_vertices == record.n_vertices and faces_digest(box.faces) == record.faces_sha1


def build_settings(root: Path) -> tuple[str, float | None]:
    """(drape profile, simulated seconds) a dataset folder was built with (`build.json`);
    refuses a folder whose recorded profile settings are not today's."""
    from ..drape.profiles import profile_record

    info = read_build_info(root)
    profile = info.get("profile", "v1")
    if "drape" in info and info["drape"] != profile_record(profile):
        raise DatasetError(f"{root} was draped with other '{profile}' settings than today's; "
                           f"re-draping with today's would mix two datasets")
    return profile, info.get("sim_seconds")


def repair_shard(path: str, profile: str, sim_seconds: float | None) -> dict:
    """Re-drape the accepted records of one shard whose box mesh does not rebuild and
    rewrite the shard when any did; {shard, checked, redraped, still_accepted, ids}
    ({shard, error} when the shard cannot be read)."""
    from ..drape import build_box_mesh
    from .builder import drape_record

    p = Path(path)
    try:
        records, patterns, positions = read_shard(p)
    except DatasetError as exc:  # one unreadable shard must not end the repair
        return {"shard": p.name, "error": str(exc)}
    out: dict[str, Any] = {"shard": p.name, "checked": 0, "redraped": 0, "still_accepted": 0,
                           "ids": []}
    for i, r in enumerate(records):
        if not r.accepted:
            continue
        out["checked"] += 1
        pattern = pattern_from_dict(json.loads(patterns[r.index]), name=r.id)
        if box_matches(build_box_mesh(pattern, edge_length=r.edge_length), r):
            continue
        new = dataclasses.replace(r, stats={})
        old = {"n_vertices": r.n_vertices, "faces_sha1": r.faces_sha1,
               "stats": r.stats}
        try:
            pos = drape_record(new, pattern, sim_seconds, profile)
        except Exception as exc:  # noqa: BLE001 - recorded as a rejection, as the build does
            new.accepted, new.reason, pos = False, f"error: {type(exc).__name__}: {exc}", None
        new.stats["redraped"] = {"why": "the box mesh rebuilt differently", "before": old,
                                 "at": time.strftime("%Y-%m-%d")}
        records[i] = new
        positions.pop(r.index, None)
        if pos is not None:
            positions[r.index] = pos
        out["redraped"] += 1
        out["still_accepted"] += bool(new.accepted)
        out["ids"].append(r.id)
    if out["redraped"]:
        write_shard(p, records, patterns, positions)
    return out


def repair_dataset(root: str | Path, workers: int = 2,
                   progress: Callable[[int, int, dict], None] | None = None) -> dict:
    """Repair every shard of a dataset folder (`repair_shard`, one shard per job on
    `workers` processes; 1: in this process). A file named STOP in the folder ends the run
    after the shards in flight (and is removed). `progress(done, total, totals)`."""
    from .builder import STOP_FILE, _InlinePool

    root = Path(root)
    profile, sim_seconds = build_settings(root)
    shards = sorted(root.glob(SHARD_GLOB))
    totals: dict[str, Any] = {"shards": len(shards), "checked": 0, "redraped": 0,
                              "still_accepted": 0, "rewritten": [], "errors": [],
                              "profile": profile, "stopped": False}
    stop = root / STOP_FILE

    def add(res: dict) -> None:
        if "error" in res:
            totals["errors"].append(res["error"])
            return
        for k in ("checked", "redraped", "still_accepted"):
            totals[k] += res[k]
        if res["redraped"]:
            totals["rewritten"].append(res["shard"])

    done = 0
    # One worker runs in this process (the builder's inline pool): simpler to debug.
    pool = _InlinePool() if workers <= 1 else ProcessPoolExecutor(max_workers=workers)
    with pool:
        queue = list(shards)
        running: set[Future] = set()
        while queue or running:
            while queue and len(running) < max(1, workers) and not stop.exists():
                running.add(pool.submit(repair_shard, str(queue.pop(0)), profile, sim_seconds))
            if not running:
                totals["stopped"] = True
                break
            finished, running = wait(running, return_when=FIRST_COMPLETED)
            for f in finished:
                add(f.result())
                done += 1
                if progress:
                    progress(done, len(shards), totals)
    if stop.exists():
        totals["stopped"] = totals["stopped"] or done < len(shards)
        stop.unlink(missing_ok=True)
    return totals


__all__ = ["box_matches", "build_settings", "repair_shard", "repair_dataset"]
