"""Benchmark: the 400 x 400 fixed-orientation map with singularity measures.

Target: under 2 s on a 2-core machine.  The reference is the straightforward way: a Python
loop over poses calling the single-pose API (timed on a 20 x 20 subgrid and scaled).

    python benchmarks/bench_workspace.py
"""

import timeit

import numpy as np

from rrr_analysis import kinematics as kin
from rrr_analysis import workspace as ws


def best_of(fn, repeat=3):
    """Best wall time of ``repeat`` calls, s."""
    return min(timeit.repeat(fn, number=1, repeat=repeat))


def main():
    ws.fixed_orientation_map(resolution=50)  # build and cache the Functions first
    t_map = best_of(lambda: ws.fixed_orientation_map(resolution=400))

    x0, x1, y0, y1 = ws.default_bounds()
    pts = [(x, y) for x in np.linspace(x0, x1, 20) for y in np.linspace(y0, y1, 20)]

    def loop():
        for x, y in pts:
            try:
                kin.singularity_measures([x, y, 0.0])
            except ValueError:
                pass

    t_loop = best_of(loop, repeat=1) * (400 * 400) / len(pts)
    from rrr_analysis import paper_trajectory
    t, poses = paper_trajectory()
    t_check = best_of(lambda: ws.check_trajectory(t, poses), repeat=1)
    t_fk = best_of(lambda: [kin.forward_kinematics_all([0.3, 1.0, 2.0]) for _ in range(100)]) / 100

    print(f"400x400 map with singularity measures: {t_map:.3f} s (target < 2 s)")
    print(f"  per-pose Python loop, scaled to 400x400: {t_loop:.1f} s "
          f"({t_loop / t_map:.0f}x slower)")
    print(f"paper trajectory check (601 samples, with singularity distance): {t_check:.2f} s")
    print(f"forward_kinematics_all, one call: {t_fk * 1e3:.2f} ms")


if __name__ == "__main__":
    main()
