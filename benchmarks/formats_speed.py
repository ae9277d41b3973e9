"""Speed of the format layer that runs per sample or per edit (issue 13).

    .venv/bin/python benchmarks/formats_speed.py [--runs 20] [--json]

`normalise_placement` on our templates (the dataset sampler calls it per sample) and
`match_slots` on the GarmentCode garments (cold: first fit of the corners; warm: an edit
that moved a vertex, corners kept), milliseconds, median over runs. GarmentCode files
come from ../shared/reference when present.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared" / "reference" / "garmentcode"


def _ms(fn, runs: int) -> float:
    out = []
    for _ in range(runs):
        t = time.perf_counter()
        fn()
        out.append((time.perf_counter() - t) * 1e3)
    return statistics.median(out)


def main() -> int:
    """Print the figures (or one JSON object)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=20)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    from nsm_core import templates
    from nsm_core.pattern.io import load_pattern
    from nsm_core.pattern.placement import normalise_placement
    from nsm_core.slots import match as match_mod
    from nsm_core.slots import match_slots

    figures: dict[str, float] = {}
    for t in ("tee", "skirt_8_panels", "jumpsuit"):
        p = templates.default_pattern(t)
        normalise_placement(p)  # registry and landmarks loaded once
        figures[f"placement {t}"] = _ms(lambda p=p: normalise_placement(p), args.runs)
    for f in sorted(SHARED.glob("*.json")):
        p = load_pattern(f)

        def cold(p=p):
            match_mod._CORNERS.clear()
            match_slots(p)

        figures[f"match {f.stem} cold"] = _ms(cold, max(3, args.runs // 4))
        match_slots(p)
        moved = p.copy()
        first = next(iter(moved.panels.values()))
        first.vertices[0] += 0.3
        figures[f"match {f.stem} edit"] = _ms(lambda m=moved: match_slots(m), args.runs)
    if args.json:
        print(json.dumps({k: round(v, 2) for k, v in figures.items()}))
    else:
        for k, v in figures.items():
            print(f"{k:<34} {v:8.2f} ms")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
