"""Sweep and demo timing (issue 8): the 6 × 4 grid of the paper's Tables 5–6, and `trialkit demo`.

Targets: the grid (pairs_per_wave 6:16:2 × tow.speed 0.3, 0.5, 1.0, 1.5; 1 m / 4 s heave, 140 s each)
in under a minute on this 2-core machine; the demo in under 3 minutes. Wall-clock medians of
``--repeat`` runs, each in a fresh process (so numba's cache load is counted, JIT compilation is not:
one warm-up run first).

``--optimize`` also times ``sweep --optimize`` at its default budget (64 cases) on pairs_per_wave
4:16:2 × wave_section.length 12–30 m at 1.0 m/s, beside the 7 × 7 grid of the same space (length in
3 m steps), and prints each one's front size (target: about a minute for the search).

    python benchmarks/bench_sweep.py [--repeat 3] [--skip-demo] [--optimize]
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TRIALKIT = [sys.executable, "-m", "trialkit.cli"]
GRID = ["sweep", "baseline", "--vary", "wave_section.pairs_per_wave=6:16:2",
        "--vary", "tow.speed=0.3,0.5,1.0,1.5", "--set", "tow.heave_amplitude=1.0",
        "--set", "tow.heave_period=4", "--overwrite"]

SPACE = ["--vary", "wave_section.pairs_per_wave=4:16:2", "--vary", "tow.speed=1.0", "--overwrite", "--json"]
SEARCH = ["sweep", "baseline", "--optimize", "--vary", "wave_section.length=12.0:30", *SPACE]
SEARCH_GRID = ["sweep", "baseline", "--vary", "wave_section.length=12.0:30:3", *SPACE]


def _time_front(args: list[str]) -> tuple[float, int, int]:
    """Wall time [s], cases and cases on the front of one ``sweep --json`` run."""
    t0 = time.perf_counter()
    out = subprocess.run(args, check=True, cwd=ROOT, capture_output=True, text=True).stdout
    cases = json.loads(out)["cases"]
    return time.perf_counter() - t0, len(cases), sum(bool(c["pareto"]) for c in cases)


def _time(args: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(args, check=True, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - t0


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--skip-demo", action="store_true")
    ap.add_argument("--optimize", action="store_true", help="also time sweep --optimize vs its grid")
    a = ap.parse_args()
    work = Path(tempfile.mkdtemp(prefix="bench-sweep-"))
    _time([*TRIALKIT, "sim", "baseline", "--steady"])  # warm the numba cache
    grid = [_time([*TRIALKIT, *GRID, "--out", str(work / f"sw{i}")]) for i in range(a.repeat)]
    print(f"6 x 4 sweep (24 cases, 140 s each): median {statistics.median(grid):.1f} s wall "
          f"(runs: {', '.join(f'{g:.1f}' for g in grid)}); target < 60 s")
    if a.optimize:
        for name, args in (("sweep --optimize (default budget)", SEARCH), ("the 7 x 7 grid", SEARCH_GRID)):
            runs = [_time_front([*TRIALKIT, *args, "--out", str(work / f"opt{i}")]) for i in range(a.repeat)]
            wall = statistics.median(r[0] for r in runs)
            print(f"{name}: {runs[0][1]} cases, {runs[0][2]} on the front, median {wall:.1f} s wall "
                  f"(runs: {', '.join(f'{r[0]:.1f}' for r in runs)})")
    if not a.skip_demo:
        demo = [_time([*TRIALKIT, "demo", "--out", str(work / f"demo{i}")]) for i in range(a.repeat)]
        print(f"trialkit demo: median {statistics.median(demo):.1f} s wall "
              f"(runs: {', '.join(f'{d:.1f}' for d in demo)}); target < 180 s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
