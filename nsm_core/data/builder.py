"""`nsm dataset build`: sample → box mesh → Newton drape → quality filter → shards.

Resumable: shard k of a type holds garment indices [k·S, (k+1)·S) and is written
atomically, so a killed run redoes at most the shards that were in flight. Each
garment's design is drawn from `default_rng([seed, type_no, index])`, so the same
garment comes out whatever the worker count or the order shards run in.
"""

from __future__ import annotations

import json
import logging
import time
import traceback
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..templates.space import SAMPLER_REVISION
from ..templates.space import design_seed as garment_seed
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

logger = logging.getLogger(__name__)
MAX_SHARDS_PER_TYPE = 400  # a type whose drapes keep failing must not loop forever
# A cell (space, type) that passes fewer than STARVED_PASS_RATE of its first
# STARVED_ATTEMPTS garments gets no more shards: the emptiest-cell-first order would
# otherwise spend every free worker on it (v2's gpg skirt_8_panels: 0 of 30, all slid).
# Only records of the current `SAMPLER_REVISION` count: a sampler fix gives a cell that
# starved before a fresh trial.
STARVED_ATTEMPTS = 30
STARVED_PASS_RATE = 0.1


@dataclass
class BuildPlan:
    """What to build: `per_type` accepted garments of each type in `types` (with `spaces`:
    of each (space, type) cell); an unseen type takes `unseen_per_type` when it is set."""

    out: Path
    types: list[str]
    per_type: int
    seed: int = 0
    workers: int = 2
    edge_length: float = 1.5
    sim_seconds: float | None = None  # None: the profile's (v1 2 s, v2 up to 5 s to rest)
    shard_size: int = SHARD_SIZE
    spaces: list[str] | None = None  # design spaces v2; None: dataset v1's sampler
    profile: str = "v1"  # drape profile (`drape.profiles`)
    gpg_root: str | None = None  # Korosteleva template folder, for the gpg space
    scheduler: str | None = None  # Dask scheduler address; None: a local process pool
    unseen_per_type: int | None = None  # the unseen types' target; None: per_type

    @property
    def cells(self) -> list[tuple[str, str]]:
        """(space, type) pairs to fill, each to `target(type)` accepted garments."""
        return [(sp, t) for sp in (self.spaces or ["v1"]) for t in self.types]

    def target(self, garment_type: str) -> int:
        """Accepted garments wanted of `garment_type` per cell."""
        from ..templates import UNSEEN_TYPES

        if self.unseen_per_type is not None and garment_type in UNSEEN_TYPES:
            return self.unseen_per_type
        return self.per_type

    @property
    def target_total(self) -> int:
        """Accepted garments wanted over all cells."""
        return sum(self.target(t) for _, t in self.cells)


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
        except BaseException as exc:  # noqa: BLE001 - a Future carries any exception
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
        _WORKER["body_id"] = _body_id(body)
        _WORKER["sdf"] = MeshSignedDistance.from_trimesh(body)
    return _WORKER


def _body_id(body) -> dict:
    import hashlib

    import numpy as np

    h = hashlib.sha1(np.ascontiguousarray(body.vertices, dtype=np.float32).tobytes())
    return {"name": "nsm_tpose", "kind": "collision", "vertices_sha1": h.hexdigest()[:12]}


def simulate_garment(garment_type: str, index: int, seed: int, edge_length: float,
                     sim_seconds: float | None, space: str = "v1", profile: str = "v1",
                     gpg_root: str | None = None
                     ) -> tuple[GarmentRecord, str | None, np.ndarray | None]:
    """Sample, check and drape one garment; never raises (a failure is a rejected record)."""
    from .. import templates
    from ..errors import UnsupportedPanelError
    from ..pattern.io import pattern_to_dict

    rseed = garment_seed(seed, garment_type, index, space)
    rec = GarmentRecord(garment_type, int(index), rseed, False, "", edge_length=edge_length,
                        space=space)
    pattern_json = None
    try:
        rng = np.random.default_rng(rseed)
        if space == "v1":
            pattern = templates.sample(garment_type, rng)
        else:
            from ..templates.space import sample_design

            design = sample_design(space, garment_type, rng, gpg_root=gpg_root)
            pattern, rec.source = design.pattern, design.source
        pattern.name = rec.id
        pattern_json = json.dumps(pattern_to_dict(pattern))
        return rec, pattern_json, drape_record(rec, pattern, sim_seconds, profile)
    except UnsupportedPanelError as exc:
        rec.reason = f"unsupported: {exc}"
    except Exception as exc:  # noqa: BLE001 - one bad garment must not stop the run
        rec.reason = f"error: {type(exc).__name__}: {exc}"
        rec.stats["traceback"] = traceback.format_exc(limit=3)[-800:]
    return rec, pattern_json, None


def drape_record(rec: GarmentRecord, pattern, sim_seconds: float | None, profile: str
                 ) -> np.ndarray | None:
    """Drape `pattern` at `rec.edge_length` with a profile's settings and fill `rec`'s
    verdict, mesh digest, body and stats; the positions (N, 3) cm when accepted. Raises
    what the slot check or the drape raise (the caller records it)."""
    from ..drape import drape_pattern
    from ..drape.profiles import drape_settings
    from ..panels import slots_of

    slots_of(pattern)
    st = _worker_state()
    rec.body = st.get("body_id", rec.body)
    cfg, thresholds = drape_settings(profile, sim_seconds)
    t0 = time.perf_counter()
    res = drape_pattern(pattern, body=st["body"], config=cfg, edge_length=rec.edge_length,
                        signed_distance=st["sdf"], thresholds=thresholds)
    q = res.quality
    rec.n_vertices = res.box.n_vertices
    rec.faces_sha1 = faces_digest(res.box.faces)
    rec.stats = {"wall_s": round(time.perf_counter() - t0, 3),
                 "sim_wall_s": round(res.wall_seconds, 3),
                 "sim_seconds": round(res.sim_seconds, 3), "frames": res.frames,
                 "settled": bool(res.settled), "exploded": bool(res.exploded),
                 "moving_share": round(float(res.moving_share), 4),
                 "self_contact": bool(cfg.self_collision)}
    if q is not None:
        rec.stats.update({k: (round(float(v), 4) if isinstance(v, (float, np.floating))
                              else v) for k, v in q.figures.items()})
    rec.accepted = False
    if res.exploded:
        rec.reason = "exploded: non-finite positions"
    elif q is not None and not q.accepted:
        rec.reason = q.reason
    else:
        rec.accepted = True
        rec.reason = "ok"
    return res.positions if rec.accepted else None


def build_shard(out: str, garment_type: str, k: int, seed: int, edge_length: float,
                sim_seconds: float | None, shard_size: int = SHARD_SIZE, space: str = "v1",
                profile: str = "v1", gpg_root: str | None = None) -> list[GarmentRecord]:
    """Drape the garments of shard k of a (space, type) and write the shard; its records."""
    records, patterns, positions = [], {}, {}
    for i in range(k * shard_size, (k + 1) * shard_size):
        rec, text, pos = simulate_garment(garment_type, i, seed, edge_length, sim_seconds,
                                          space, profile, gpg_root)
        records.append(rec)
        if text is not None:
            patterns[i] = text
        if pos is not None:
            positions[i] = pos
        _freeze_worker_heap()
    write_shard(Path(out) / shard_name(garment_type, k, space), records, patterns, positions)
    return records


def _freeze_worker_heap() -> None:
    """Once per worker process, after its first garment: move what is alive then (Newton,
    Warp and their kernels, the body) out of the collector's reach. Every drape builds
    tens of thousands of Python objects, and the gen-2 collections they set off scanned
    that heap each time: 2.0 s of a 38 s drape, 0.23 s frozen (session 14; positions
    bit for bit the same). Not in the main process (a one-worker build, the tests),
    whose heap is the caller's."""
    import gc
    import multiprocessing

    if _WORKER.get("frozen") or multiprocessing.current_process().name == "MainProcess":
        return
    gc.collect()
    gc.freeze()
    _WORKER["frozen"] = True


def existing_records(out: Path) -> list[GarmentRecord]:
    """Every record of the shards already in `out` (corrupt shards are skipped and reported)."""
    recs = []
    for f in sorted(out.glob(SHARD_GLOB)):
        try:
            recs.extend(read_meta(f))
        except (DatasetError, TypeError) as exc:  # unreadable, or records of another schema
            logger.warning("ignoring %s: %s", f.name, exc)
    return recs


def _executor(plan: BuildPlan):
    """The pool the shards run on: inline (1 worker), local processes, or a Dask cluster."""
    if plan.scheduler:
        try:
            from distributed import Client
        except ImportError as exc:
            raise DatasetError("--scheduler needs Dask's distributed package "
                               "(pip install distributed)") from exc
        try:
            client = Client(plan.scheduler, timeout="20s")
        except OSError as exc:
            raise DatasetError(f"cannot reach the Dask scheduler {plan.scheduler}: {exc}") from exc
        return _DaskPool(client)
    # One worker runs in this process: simpler to debug, and what the tests use.
    return ProcessPoolExecutor(max_workers=plan.workers) if plan.workers > 1 else _InlinePool()


class _DaskPool:
    """A Dask client as a concurrent.futures executor; closes the client on exit."""

    def __init__(self, client):
        self.client = client
        self.executor = client.get_executor(pure=False)

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.client.close()

    def submit(self, fn, *args) -> Future:
        return self.executor.submit(fn, *args)


STOP_FILE = "STOP"
"""A file of this name in the output folder stops a build once the shards in flight are
written (nothing half-draped is lost); the build removes it when it stops."""


def run_build(plan: BuildPlan, progress=None) -> dict:
    """Build (or continue) the dataset; returns accepted/rejected counts per type.

    `progress(accepted_total, target_total, summary: str)` is called after each shard.
    With `plan.spaces` each (space, type) cell fills to `per_type`; results are keyed
    "space/type" then. The shards are the same whichever executor runs them.
    `stopped` is True when a `STOP_FILE` ended it early; `starved` lists the cells given
    no more shards for failing (`STARVED_ATTEMPTS`, `STARVED_PASS_RATE`).
    """
    plan.out.mkdir(parents=True, exist_ok=True)
    v2 = plan.spaces is not None
    sim_seconds = plan.sim_seconds
    if not v2 and sim_seconds is None:
        sim_seconds = 2.0
    settings: dict[str, Any] = {"seed": plan.seed, "edge_length": plan.edge_length,
                                "sim_seconds": sim_seconds, "shard_size": plan.shard_size}
    if v2:
        from ..drape.profiles import profile_record

        settings["profile"] = plan.profile
        settings["drape"] = profile_record(plan.profile)
    info_path = plan.out / "build.json"
    old: dict = {}
    if info_path.exists():
        old = json.loads(info_path.read_text())
        clash = {k: (old.get(k), v) for k, v in settings.items() if old.get(k) != v}
        if clash:
            # Mixing settings would make shards that are not the same dataset.
            raise DatasetError(f"{plan.out} was built with other settings: "
                               + ", ".join(f"{k} {a} (now {b})" for k, (a, b) in clash.items()))
    cells = plan.cells
    key = (lambda sp, t: f"{sp}/{t}") if v2 else (lambda sp, t: t)
    record = {**settings, "per_type": plan.per_type, "types": plan.types}
    if plan.unseen_per_type is not None:
        record["unseen_per_type"] = plan.unseen_per_type
    if v2:
        record["spaces"] = sorted(set(old.get("spaces", [])) | set(plan.spaces or []))
    info_path.write_text(json.dumps(record, indent=1))
    accepted = {key(*c): 0 for c in cells}
    rejected: dict[str, int] = {}
    done_shards: dict[str, set[int]] = {key(*c): set() for c in cells}
    trial = {key(*c): [0, 0] for c in cells}  # attempted, accepted at SAMPLER_REVISION

    def tally(kk: str, r: GarmentRecord) -> None:
        current = not v2 or (r.source or {}).get("revision", 1) == SAMPLER_REVISION
        trial[kk][0] += current
        if r.accepted:
            accepted[kk] += 1
            trial[kk][1] += current
        else:
            why = r.reason.split(":")[0]
            rejected[why] = rejected.get(why, 0) + 1

    for r in existing_records(plan.out):
        kk = key(r.space, r.type)
        if kk not in accepted:
            continue
        done_shards[kk].add(r.index // plan.shard_size)
        tally(kk, r)
    target_total = plan.target_total
    want = {key(*c): plan.target(c[1]) for c in cells}

    def done_total() -> int:
        return sum(min(a, want[kk]) for kk, a in accepted.items())

    def starved(kk: str) -> bool:
        tried, passed = trial[kk]
        return tried >= STARVED_ATTEMPTS and passed < STARVED_PASS_RATE * tried

    def summary() -> str:
        rej = sum(rejected.values())
        why = ", ".join(f"{k} {v}" for k, v in sorted(rejected.items()))
        gone = [kk for kk in accepted if starved(kk)]
        return (f"accepted {sum(accepted.values())}, rejected {rej}" + (f" ({why})" if why else "")
                + (f"; starved: {', '.join(gone)}" if gone else ""))

    inflight: dict = {}
    inflight_count = {key(*c): 0 for c in cells}
    next_k = {key(*c): 0 for c in cells}
    cell_of = {key(*c): c for c in cells}

    def pick():
        # The cell furthest from its target goes next, so every cell fills up together.
        best, best_share = None, None
        for kk in accepted:
            expect = accepted[kk] + inflight_count[kk] * plan.shard_size * 0.8
            if expect >= want[kk] or starved(kk):
                continue
            while next_k[kk] in done_shards[kk]:
                next_k[kk] += 1
            if next_k[kk] >= MAX_SHARDS_PER_TYPE:
                continue
            share = expect / want[kk]
            if best is None or share < best_share:
                best, best_share = kk, share
        return best

    if progress:
        progress(done_total(), target_total, summary())
    n_slots = plan.workers
    with _executor(plan) as pool:
        if isinstance(pool, _DaskPool):
            n_slots = max(1, sum(pool.client.nthreads().values()))
        while True:
            stopping = (plan.out / STOP_FILE).exists()
            while not stopping and len(inflight) < n_slots:
                kk = pick()
                if kk is None:
                    break
                sp, t = cell_of[kk]
                k = next_k[kk]
                done_shards[kk].add(k)
                fut = pool.submit(build_shard, str(plan.out), t, k, plan.seed,
                                  plan.edge_length, sim_seconds, plan.shard_size,
                                  sp, plan.profile if v2 else "v1", plan.gpg_root)
                inflight[fut] = kk
                inflight_count[kk] += 1
            if not inflight:
                break
            finished, _ = wait(inflight, return_when=FIRST_COMPLETED)
            for fut in finished:
                kk = inflight.pop(fut)
                inflight_count[kk] -= 1
                for r in fut.result():
                    tally(kk, r)
            if progress:
                progress(done_total(), target_total, summary())
    # Also when the build ended on its own after a late STOP: the next run must not stop.
    (plan.out / STOP_FILE).unlink(missing_ok=True)
    return {"accepted": accepted, "rejected": rejected, "stopped": stopping,
            "starved": {kk: {"accepted": trial[kk][1], "attempted": trial[kk][0]}
                        for kk in accepted if starved(kk)}}
