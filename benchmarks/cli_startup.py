"""Wall time of the quick `nsm` commands, which must start in ≤ 0.5 s (issue 15).

    .venv/bin/python benchmarks/cli_startup.py [--runs 10] [--json]

Runs `nsm --help` and `nsm pattern validate assets/examples/tee.json` as fresh processes
(the console script of this interpreter's environment) and reports min / median / max
wall seconds, plus which heavy modules (torch, warp, scipy, trimesh) each one imported.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
TARGET_S = 0.5
HEAVY = ("torch", "warp", "newton", "scipy", "trimesh", "matplotlib", "PIL")
COMMANDS = {
    "nsm --help": ["--help"],
    "nsm pattern validate": ["pattern", "validate", str(REPO / "assets" / "examples" / "tee.json")],
}


def _nsm() -> list[str]:
    """The `nsm` console script beside this interpreter, else `python -m nsm_core.cli`."""
    script = Path(sys.executable).with_name("nsm")
    return [str(script)] if script.is_file() else [sys.executable, "-m", "nsm_core.cli"]


def heavy_imports(args: list[str]) -> list[str]:
    """Heavy top-level packages a command imports (run in-process under a fresh interpreter)."""
    code = ("import sys, runpy; sys.argv = ['nsm'] + sys.argv[1:]\n"
            "try:\n    runpy.run_module('nsm_core.cli', run_name='__main__')\n"
            "except SystemExit:\n    pass\n"
            f"print('HEAVY:' + ' '.join(m for m in {HEAVY!r} if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True,
                         check=False).stdout
    marks = [line for line in out.splitlines() if line.startswith("HEAVY:")]
    return marks[-1].removeprefix("HEAVY:").split() if marks else ["(did not run)"]


def time_command(args: list[str], runs: int) -> list[float]:
    """Wall seconds of `runs` fresh runs of `nsm args` (after one warm-up run)."""
    cmd = _nsm() + args
    subprocess.run(cmd, capture_output=True, check=False)  # page cache warm
    out = []
    for _ in range(runs):
        t0 = time.perf_counter()
        subprocess.run(cmd, capture_output=True, check=False)
        out.append(time.perf_counter() - t0)
    return out


def main(argv: list[str] | None = None) -> int:
    """Time each command; exit 1 when a median is over TARGET_S."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=10)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    report = {}
    for name, cmd in COMMANDS.items():
        t = time_command(cmd, args.runs)
        report[name] = {"min_s": round(min(t), 3), "median_s": round(statistics.median(t), 3),
                        "max_s": round(max(t), 3), "runs": len(t),
                        "heavy_imports": heavy_imports(cmd)}
    if args.json:
        print(json.dumps(report, indent=1))
    else:
        for name, r in report.items():
            ok = "ok" if r["median_s"] <= TARGET_S else f"OVER {TARGET_S} s"
            print(f"{name:24s} min {r['min_s']:.3f}  median {r['median_s']:.3f}  max "
                  f"{r['max_s']:.3f} s  ({ok}; heavy imports: "
                  f"{', '.join(r['heavy_imports']) or 'none'})")
    return 0 if all(r["median_s"] <= TARGET_S for r in report.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
