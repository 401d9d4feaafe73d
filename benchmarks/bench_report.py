"""Benchmark: ``rrr-report --case all`` end to end, as a user runs it (targets: 10 s wall,
10 s CPU).

    python benchmarks/bench_report.py [--repeat N] [--cold-repeat M]

Each run is a fresh ``python -m rrr_analysis.cli_report --case all --quiet`` into a
temporary folder.  CPU is user + sys of that process *and* its children (the forked
figure renderer, the C compiler), from ``resource.getrusage(RUSAGE_CHILDREN)`` around the
run.  *Warm*: the compiled code and the report's section cache are filled first (one
untimed run into the same ``RRR_ANALYSIS_CACHE``), as on a second run.  *Cold*: every run
with an empty ``RRR_ANALYSIS_CACHE`` (nothing compiled, no section kept).  The best of the
runs is printed, with the machine's load average (other work makes the wall time longer).
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

TARGET_WALL_S = TARGET_CPU_S = 10.0
ROOT = Path(__file__).resolve().parents[1]


def _cpu_children() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def run_once(cache: Path) -> tuple[float, float]:
    """(wall s, CPU s) of one report with the cache folder ``cache``."""
    env = {**os.environ, "RRR_ANALYSIS_CACHE": str(cache), "MPLBACKEND": "Agg"}
    with tempfile.TemporaryDirectory() as out:
        cpu0, t0 = _cpu_children(), time.perf_counter()
        subprocess.run([sys.executable, "-m", "rrr_analysis.cli_report", "--case", "all",
                        "--quiet", "--out", out], check=True, env=env, cwd=ROOT)
        return time.perf_counter() - t0, _cpu_children() - cpu0


def _line(label, runs):
    wall = min(w for w, _ in runs)
    cpu = min(c for _, c in runs)
    ok = "meets" if wall <= TARGET_WALL_S and cpu <= TARGET_CPU_S else "MISSES"
    return (f"{label}: best of {len(runs)}: wall {wall:.1f} s (target {TARGET_WALL_S:g}), "
            f"CPU {cpu:.1f} s user+sys incl. children (target {TARGET_CPU_S:g}): {ok} "
            f"the targets")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="warm runs (default 3)")
    ap.add_argument("--cold-repeat", type=int, default=1, help="cold runs (default 1)")
    args = ap.parse_args(argv)
    lines = []
    with tempfile.TemporaryDirectory(prefix="bench_report_") as tmp:
        warm_cache = Path(tmp) / "warm"
        run_once(warm_cache)  # fills the compiled code and the section cache
        warm = [run_once(warm_cache) for _ in range(args.repeat)]
        lines.append(_line("rrr-report --case all, warm caches", warm))
        if args.cold_repeat:
            cold = [run_once(Path(tmp) / f"cold{k}") for k in range(args.cold_repeat)]
            lines.append(_line("rrr-report --case all, cold (empty RRR_ANALYSIS_CACHE)", cold))
    load = " ".join(f"{v:.2f}" for v in os.getloadavg())
    for line in lines:
        print(line)
    print(f"load average {load} on {os.cpu_count()} cores")


if __name__ == "__main__":
    main()
