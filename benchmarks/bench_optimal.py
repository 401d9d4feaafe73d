"""Benchmark: the tracking bound (``rrr.optimal.best_tracking``) on case 2, decoupled plant,
600 intervals, with IPOPT.  Target: within 2 s.  The first call in a process also builds
and compiles the NONSYNC warm start; the second is the problem alone.

    python benchmarks/bench_optimal.py
"""

import time

import numpy as np

import rrr_analysis as rrr


def main():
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


if __name__ == "__main__":
    main()
