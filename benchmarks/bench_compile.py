"""Benchmark: a process's first multibody run (``simulate(3, "NONSYNC")``, 6 s) with the
compiled-code cache cold (the process compiles the plant) and warm (an earlier process did),
against the same run in a process that has already run it once.  Each process is fresh; the
cache is a temporary folder, new for each round.

Target: with a warm cache, the first run takes at most 0.1 s longer than a run in an
already-warm process.

    python benchmarks/bench_compile.py [rounds]
"""

import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: one fresh process: its imports, its first run, the time spent in it getting native code,
#: and a second run
CHILD = """
import json, time
t = time.perf_counter()
import rrr_analysis
from rrr_analysis import _compile, simulation
imports = time.perf_counter() - t

spent = [0.0]
native = _compile._native
def timed(f):
    t = time.perf_counter()
    try:
        return native(f)
    finally:
        spent[0] += time.perf_counter() - t
_compile._native = timed
t = time.perf_counter(); rrr_analysis.simulate(3, "NONSYNC"); first = time.perf_counter() - t
t = time.perf_counter(); rrr_analysis.simulate(3, "NONSYNC"); again = time.perf_counter() - t
print(json.dumps({"imports": imports, "first": first, "native": spent[0], "again": again}))
"""


def process(cache):
    """One fresh process's times, s (this checkout's package, the given cache)."""
    env = {**os.environ, "MPLBACKEND": "Agg", "RRR_ANALYSIS_CACHE": str(cache),
           "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    out = subprocess.run([sys.executable, "-c", CHILD], env=env, cwd=ROOT, check=True,
                         capture_output=True, text=True).stdout
    return json.loads(out)


def main(rounds=5):
    cold, warm = [], []
    for _ in range(rounds):
        with tempfile.TemporaryDirectory(prefix="bench_compile_") as cache:
            cold.append(process(cache))  # compiles and fills the cache
            warm.append(process(cache))  # loads what the first left

    def med(rows, key):
        return statistics.median(r[key] for r in rows)

    again = statistics.median(r["again"] for r in cold + warm)
    print(f"median of {rounds} rounds, each with a new cache, s:")
    print(f"{'':28s} {'first run':>10s} {'of it: native code':>19s}")
    for label, rows in (("cold cache (compiles)", cold), ("warm cache (loads)", warm)):
        print(f"{label:28s} {med(rows, 'first'):10.3f} {med(rows, 'native'):19.3f}")
    print(f"{'run in a warm process':28s} {again:10.3f}")
    added = med(warm, "first") - again
    print(f"warm cache: first run - warm-process run = {added:.3f} s (target <= 0.1 s); "
          f"the cache saves {med(cold, 'first') - med(warm, 'first'):.3f} s per process")


if __name__ == "__main__":
    main(*(int(a) for a in sys.argv[1:2]))
