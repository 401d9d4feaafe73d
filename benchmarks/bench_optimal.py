"""Benchmark: the tracking bound (``rrr.optimal.best_tracking``) on case 2, decoupled plant,
600 intervals, with IPOPT.  Target: within 2 s.  The first call in a process also builds
and compiles the NONSYNC warm start; the second is the problem alone.

Then the time-optimal circle (``rrr.optimal.time_optimal``, one revolution rest to rest,
200 intervals) on the decoupled plant (shooting and collocation) and on the multibody plant
with its electrics (collocation), with IPOPT and fatrop: the minimum time, the speed-up
over the paper's 6 s per revolution, the wall times and the playback's agreement.  Target
for the multibody circle: within 10 s.

    python benchmarks/bench_optimal.py [--skip-multibody]
"""

import argparse
import time

import numpy as np

import rrr_analysis as rrr


def time_optimal_section(multibody=True, n=200):
    from rrr_analysis.optimal import OCPSolveError, time_optimal
    from rrr_analysis.optimal.time_optimal import PAPER_REVOLUTION_S

    runs = [("decoupled", "shooting"), ("decoupled", "collocation")]
    if multibody:
        runs.append(("multibody", "collocation"))
    for name, method in runs:
        plant = rrr.make_plant(name)
        for solver in ("ipopt", "fatrop"):
            start = time.perf_counter()
            try:
                res = time_optimal(rrr.CircleTrajectory(), plant, n_intervals=n,
                                   solver=solver, method=method)
            except OCPSolveError as exc:
                print(f"time_optimal circle, {name}, {method}, {solver}: "
                      f"{str(exc).splitlines()[0][:120]} "
                      f"({time.perf_counter() - start:.2f} s)")
                continue
            wall = time.perf_counter() - start
            run = res.playback()
            s = res.stats
            active = ", ".join(k for k, v in res.active.items() if v > 0) or "none"
            print(f"time_optimal circle, {name}, {method}, {solver}: "
                  f"{res.duration_s * 1e3:.3f} ms per revolution, "
                  f"{PAPER_REVOLUTION_S / res.duration_s:.0f}x the paper's 6 s; "
                  f"{wall:.2f} s ({s['status']}, {s['iterations']} iterations, "
                  f"{s['wall_s']:.2f} s in the solver); active: {active}; playback "
                  f"against the prediction {np.max(np.abs(run.pose - res.pose)):.1e} m")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--skip-multibody", action="store_true",
                        help="leave out the multibody time-optimal circle (minutes)")
    args = parser.parse_args()
    for label in ("first call in the process", "second call"):
        start = time.perf_counter()
        bound = rrr.optimal.best_tracking("2")
        wall = time.perf_counter() - start
        s = bound.stats
        print(f"best_tracking case 2 ({label}): {wall:.2f} s; {s['solver']} {s['status']}, "
              f"{s['iterations']} iterations, {s['wall_s']:.2f} s in the solver")
    run = bound.playback()
    print(f"bound RMS platform error {bound.metrics()['rms_platform_error_mm']:.3f} mm; "
          f"playback against the prediction: {np.max(np.abs(run.pose - bound.pose)):.1e} m")
    for law in ("NONSYNC", "SYNC1", "SYNC2"):
        m = rrr.simulate(2, law).metrics()
        print(f"  {law}: {m['rms_platform_error_mm']:.3f} mm "
              f"({m['rms_platform_error_mm'] / bound.metrics()['rms_platform_error_mm']:.1f}x "
              "the bound)")
    time_optimal_section(multibody=not args.skip_multibody)


if __name__ == "__main__":
    main()
