"""`nsm dataset build`: sample → box mesh → Newton drape → quality filter → shards.

Resumable: shard k of a type holds garment indices [k·S, (k+1)·S) and is written
atomically, so a killed run redoes at most the shards that were in flight. Each
garment's design is drawn from `default_rng([seed, type_no, index])`, so the same
garment comes out whatever the worker count or the order shards run in.
"""

from __future__ import annotations

import json
import time
import traceback
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .shards import (
    SHARD_GLOB,
    SHARD_SIZE,
    DatasetError,
    GarmentRecord,
    faces_digest,
    read_meta,
    shard_name,
    write_shard,
)

MAX_SHARDS_PER_TYPE = 400  # a type whose drapes keep failing must not loop forever


@dataclass
class BuildPlan:
    """What to build: `per_type` accepted garments of each type in `types`."""

    out: Path
    types: list[str]
    per_type: int
    seed: int = 0
    workers: int = 2
    edge_length: float = 1.5
    sim_seconds: float = 2.0
    shard_size: int = SHARD_SIZE


class _InlinePool:
    """A stand-in for ProcessPoolExecutor that runs each job at submit time."""

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        return None

    def submit(self, fn, *args) -> Future:
        fut: Future = Future()
        try:
            fut.set_result(fn(*args))
        except BaseException as exc:
            fut.set_exception(exc)
        return fut


_WORKER: dict = {}


def _worker_state() -> dict:
    """Per-process body and signed distance, loaded once."""
    if not _WORKER:
        from ..body import load_body
        from ..drape import MeshSignedDistance

        body = load_body(kind="collision")
        _WORKER["body"] = body
        _WORKER["sdf"] = MeshSignedDistance.from_trimesh(body)
    return _WORKER


def simulate_garment(garment_type: str, index: int, seed: int, edge_length: float,
                     sim_seconds: float) -> tuple[GarmentRecord, str | None, np.ndarray | None]:
    """Sample, check and drape one garment; never raises (a failure is a rejected record)."""
    from .. import templates
    from ..drape import drape_pattern
    from ..errors import UnsupportedPanelError
    from ..panels import slots_of
    from ..pattern.io import pattern_to_dict

    type_no = templates.TEMPLATE_TYPES.index(garment_type)
    rseed = [int(seed), type_no, int(index)]
    rec = GarmentRecord(garment_type, int(index), rseed, False, "", edge_length=edge_length)
    pattern_json = None
    try:
        pattern = templates.sample(garment_type, np.random.default_rng(rseed))
        pattern.name = rec.id
        pattern_json = json.dumps(pattern_to_dict(pattern))
        slots_of(pattern)
        st = _worker_state()
        t0 = time.perf_counter()
        res = drape_pattern(pattern, body=st["body"], sim_seconds=sim_seconds,
                            edge_length=edge_length, signed_distance=st["sdf"])
        q = res.quality
        rec.n_vertices = res.box.n_vertices
        rec.faces_sha1 = faces_digest(res.box.faces)
        rec.stats = {"wall_s": round(time.perf_counter() - t0, 3),
                     "sim_wall_s": round(res.wall_seconds, 3),
                     "sim_seconds": round(res.sim_seconds, 3), "frames": res.frames,
                     "settled": bool(res.settled), "exploded": bool(res.exploded)}
        if q is not None:
            rec.stats.update({k: (round(float(v), 4) if isinstance(v, (float, np.floating))
                                  else v) for k, v in q.figures.items()})
        if res.exploded:
            rec.reason = "exploded: non-finite positions"
        elif q is not None and not q.accepted:
            rec.reason = q.reason
        else:
            rec.accepted = True
            rec.reason = "ok"
        return rec, pattern_json, res.positions if rec.accepted else None
    except UnsupportedPanelError as exc:
        rec.reason = f"unsupported: {exc}"
    except Exception as exc:  # one bad garment must not stop the run
        rec.reason = f"error: {type(exc).__name__}: {exc}"
        rec.stats["traceback"] = traceback.format_exc(limit=3)[-800:]
    return rec, pattern_json, None


def build_shard(out: str, garment_type: str, k: int, seed: int, edge_length: float,
                sim_seconds: float, shard_size: int = SHARD_SIZE) -> list[GarmentRecord]:
    """Drape the garments of shard k of a type and write the shard; returns its records."""
    records, patterns, positions = [], {}, {}
    for i in range(k * shard_size, (k + 1) * shard_size):
        rec, text, pos = simulate_garment(garment_type, i, seed, edge_length, sim_seconds)
        records.append(rec)
        if text is not None:
            patterns[i] = text
        if pos is not None:
            positions[i] = pos
    write_shard(Path(out) / shard_name(garment_type, k), records, patterns, positions)
    return records


def existing_records(out: Path) -> list[GarmentRecord]:
    """Every record of the shards already in `out` (corrupt shards are skipped and reported)."""
    recs = []
    for f in sorted(out.glob(SHARD_GLOB)):
        try:
            recs.extend(read_meta(f))
        except Exception as exc:
            print(f"warning: ignoring {f.name}: {exc}")
    return recs


def run_build(plan: BuildPlan, progress=None) -> dict:
    """Build (or continue) the dataset; returns accepted/rejected counts per type.

    `progress(accepted_total, target_total, summary: str)` is called after each shard.
    """
    plan.out.mkdir(parents=True, exist_ok=True)
    settings = {"seed": plan.seed, "edge_length": plan.edge_length,
                "sim_seconds": plan.sim_seconds, "shard_size": plan.shard_size}
    info_path = plan.out / "build.json"
    if info_path.exists():
        old = json.loads(info_path.read_text())
        clash = {k: (old.get(k), v) for k, v in settings.items() if old.get(k) != v}
        if clash:
            # Mixing settings would make shards that are not the same dataset.
            raise DatasetError(f"{plan.out} was built with other settings: "
                               + ", ".join(f"{k} {a} (now {b})" for k, (a, b) in clash.items()))
    info_path.write_text(json.dumps({**settings, "per_type": plan.per_type,
                                     "types": plan.types}, indent=1))
    accepted = {t: 0 for t in plan.types}
    rejected: dict[str, int] = {}
    done_shards: dict[str, set[int]] = {t: set() for t in plan.types}
    for r in existing_records(plan.out):
        if r.type not in accepted:
            continue
        done_shards[r.type].add(r.index // plan.shard_size)
        if r.accepted:
            accepted[r.type] += 1
        else:
            key = r.reason.split(":")[0]
            rejected[key] = rejected.get(key, 0) + 1
    target_total = plan.per_type * len(plan.types)

    def done_total() -> int:
        return sum(min(a, plan.per_type) for a in accepted.values())

    def summary() -> str:
        rej = sum(rejected.values())
        why = ", ".join(f"{k} {v}" for k, v in sorted(rejected.items()))
        return f"accepted {sum(accepted.values())}, rejected {rej}" + (f" ({why})" if why else "")

    inflight: dict = {}
    inflight_count = {t: 0 for t in plan.types}
    next_k = {t: 0 for t in plan.types}

    def pick():
        # The type furthest from its target goes next, so every type fills up together.
        best, best_share = None, None
        for t in plan.types:
            expect = accepted[t] + inflight_count[t] * plan.shard_size * 0.8
            if expect >= plan.per_type:
                continue
            while next_k[t] in done_shards[t]:
                next_k[t] += 1
            if next_k[t] >= MAX_SHARDS_PER_TYPE:
                continue
            share = expect / plan.per_type
            if best is None or share < best_share:
                best, best_share = t, share
        return best

    if progress:
        progress(done_total(), target_total, summary())
    # One worker runs in this process: simpler to debug, and what the tests use.
    pool = ProcessPoolExecutor(max_workers=plan.workers) if plan.workers > 1 else _InlinePool()
    with pool:
        while True:
            while len(inflight) < plan.workers:
                t = pick()
                if t is None:
                    break
                k = next_k[t]
                done_shards[t].add(k)
                fut = pool.submit(build_shard, str(plan.out), t, k, plan.seed,
                                  plan.edge_length, plan.sim_seconds, plan.shard_size)
                inflight[fut] = t
                inflight_count[t] += 1
            if not inflight:
                break
            finished, _ = wait(inflight, return_when=FIRST_COMPLETED)
            for fut in finished:
                t = inflight.pop(fut)
                inflight_count[t] -= 1
                for r in fut.result():
                    if r.accepted:
                        accepted[t] += 1
                    else:
                        key = r.reason.split(":")[0]
                        rejected[key] = rejected.get(key, 0) + 1
            if progress:
                progress(done_total(), target_total, summary())
    return {"accepted": accepted, "rejected": rejected}
