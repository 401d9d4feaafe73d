"""Benchmark: robustness studies (``rrr.run_study``, ``rrr-sweep``) against a plain loop.

- ``loop``: the plain loop of a user, ``simulate`` per draw of case 4 with a random
  mismatch of every motor parameter (NONSYNC, decoupled plant), on one core, timed over
  ``--loop-draws`` draws (per draw: the time of a 1000-draw loop is 1000 times it); and
  the same loop with the package as it was before the batch engine (``--baseline``, a
  commit checked out in a temporary worktree).
- ``decoupled``: the same 1000 draws as a study on a LocalCluster of 2 single-threaded
  workers (the cluster's start and a small warm-up study counted apart: the imports and
  the compiled code, about 2 s), and serially in this process
  (``workers=0``): the ratio to the loop is the target (at least 20x).
- ``multibody``: 1000 runs of the same study on the multibody plant (target: at most 60 s
  on 2 cores).
- ``memory``: a 100,000-run decoupled study streamed to disk (1 s runs, to keep the
  benchmark short: memory is bounded by the chunk, not the run length), with the peak
  resident memory of this process and of each worker (target: at most 1 GB).
- ``same``: serial and Dask tables bitwise equal, and the draws the same for 1 and 2
  workers (asserted).

    python benchmarks/bench_study.py [--skip-multibody] [--skip-memory] [--loop-draws 200]
"""

import argparse
import os
import resource
import tempfile
import time

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402

import rrr_analysis as rrr  # noqa: E402
from rrr_analysis.study import Study, run_study  # noqa: E402

KEYS = ("J", "Kt", "Kb", "Ra", "b", "La")


def study_text(n, plant="decoupled", duration_s=6.0, chunk_size=None):
    lines = ["[study]", 'name = "bench"', 'case = "4"', 'laws = ["NONSYNC"]',
             'design = "random"', f"n = {n}", "seed = 1"]
    if chunk_size:
        lines.append(f"chunk_size = {chunk_size}")
    lines += ["[study.overrides]", f'plant = "{plant}"', f"duration_s = {duration_s}"]
    for k in KEYS:
        lines += [f'[vary."mismatch.{k}"]', 'distribution = "uniform"', "low = 0.97",
                  "high = 1.05"]
    return "\n".join(lines) + "\n"


def loop(study, draws_n):
    """The plain loop over simulate, per draw, s (warm: plant and compiled code built)."""
    draws = study.draws()[:draws_n]
    base = study.base_scenario()
    rrr.simulate(base, "NONSYNC")
    start = time.perf_counter()
    for row in draws:
        sc = base.replace(mismatch=dict(zip(KEYS, row.tolist(), strict=True)))
        try:
            rrr.simulate(sc, "NONSYNC").metrics()
        except rrr.SimulationDivergedError:
            pass
    return (time.perf_counter() - start) / len(draws)


def warm(study, **where):
    """A small study of the same kind first: every process has imported what a study
    imports and loaded the compiled code (a cluster's first seconds, reported apart)."""
    small = Study.from_dict({**study.to_dict(), "study": {**study.to_dict()["study"],
                                                          "n": 8, "chunk_size": 2}})
    run_study(small, progress=False, **where)


_OLD_LOOP = """
import time, numpy as np, rrr_analysis as rrr
rng = np.random.default_rng(1)
draws = 0.97 + 0.08 * rng.random(({n}, 6))
base = rrr.get_scenario("4")
rrr.simulate(base, "NONSYNC")
t0 = time.perf_counter()
for row in draws:
    sc = base.replace(mismatch=dict(zip(("J", "Kt", "Kb", "Ra", "b", "La"), row.tolist())))
    try:
        rrr.simulate(sc, "NONSYNC").metrics()
    except rrr.SimulationDivergedError:
        pass
print((time.perf_counter() - t0) / len(draws))
"""


def loop_at(commit, draws_n):
    """The same plain loop with the package of an earlier commit (a temporary git
    worktree), per draw, s: the loop "of today" as it stood before the batch engine."""
    import subprocess
    import sys

    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    with tempfile.TemporaryDirectory() as tmp:
        tree = os.path.join(tmp, "tree")
        subprocess.run(["git", "-C", root, "worktree", "add", "-q", "--detach", tree, commit],
                       check=True)
        try:
            out = subprocess.run([sys.executable, "-c", _OLD_LOOP.format(n=draws_n)],
                                 cwd=tree, env={**os.environ, "PYTHONPATH": tree},
                                 capture_output=True, text=True, check=True)
        finally:
            subprocess.run(["git", "-C", root, "worktree", "remove", "--force", tree],
                           check=True)
    return float(out.stdout.strip().splitlines()[-1])


def on_cluster(study, workers=2):
    from distributed import Client, LocalCluster

    t0 = time.perf_counter()
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        warm(study, client=client)
        started = time.perf_counter() - t0
        res = run_study(study, client=client, progress=False)
        rss = client.run(lambda: resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)
    return res, started, res.elapsed_s, max(rss.values()) / 1024


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--loop-draws", type=int, default=200)
    ap.add_argument("--skip-multibody", action="store_true")
    ap.add_argument("--skip-memory", action="store_true")
    ap.add_argument("--baseline", metavar="COMMIT", default="0c80f33",
                    help="the commit whose plain loop is the baseline too (before the batch "
                         "engine); '' to skip")
    args = ap.parse_args()
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs")

    dec = Study.from_toml(study_text(1000))
    per_draw = loop(dec, args.loop_draws)
    print(f"loop over simulate: {1e3 * per_draw:.2f} ms a draw ({args.loop_draws} draws), "
          f"{1000 * per_draw:.1f} s for 1000")
    old = loop_at(args.baseline, args.loop_draws) if args.baseline else None
    if old is not None:
        print(f"the same loop at {args.baseline}: {1e3 * old:.2f} ms a draw")
    res, started, wall, _ = on_cluster(dec)
    ok = (res.runs.status == "ok").mean()
    vs_old = f", {1000 * old / wall:.1f}x the loop at {args.baseline}" if old else ""
    print(f"decoupled study, 1000 runs, 2 workers: {wall:.2f} s (cluster start "
          f"{started:.1f} s apart), {1000 * per_draw / wall:.1f}x the loop{vs_old}, "
          f"{85 / wall:.1f}x the issue's 85 ms a draw; {100 * ok:.0f} % ok")
    warm(dec, workers=0)
    serial = run_study(dec, workers=0, progress=False)
    print(f"decoupled study, 1000 runs, serial in this process: {serial.elapsed_s:.2f} s, "
          f"{1000 * per_draw / serial.elapsed_s:.1f}x the loop")
    import pandas as pd

    pd.testing.assert_frame_equal(res.runs, serial.runs, check_exact=True)
    assert np.array_equal(Study.from_toml(study_text(1000)).draws(), dec.draws())
    print("serial and 2-worker tables: bitwise equal")

    if not args.skip_multibody:
        mb = Study.from_toml(study_text(1000, plant="multibody"))
        res, started, wall, _ = on_cluster(mb)
        print(f"multibody study, 1000 runs, 2 workers: {wall:.1f} s (cluster start "
              f"{started:.1f} s apart); {100 * (res.runs.status == 'ok').mean():.0f} % ok")

    if not args.skip_memory:
        big = Study.from_toml(study_text(100_000, duration_s=1.0, chunk_size=500))
        with tempfile.TemporaryDirectory() as tmp:
            from distributed import Client, LocalCluster

            with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                              dashboard_address=None) as cluster, Client(cluster) as client:
                res = run_study(big, client=client, out=os.path.join(tmp, "out"),
                                progress=False)
                rss = client.run(lambda: resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)
        own = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        print(f"100,000-run study to disk: {res.elapsed_s:.0f} s; peak resident memory "
              f"{own:.0f} MB here, {max(rss.values()) / 1024:.0f} MB per worker at most")


if __name__ == "__main__":
    main()
