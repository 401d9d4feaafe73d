"""Benchmark: the cost of one right-hand-side evaluation of each plant, and of one 10 ms
integrator step of the multibody plant.

    python benchmarks/bench_dynamics.py
"""

import time

import numpy as np

from rrr_analysis import dynamics as dyn


def per_call(fn, n):
    fn()
    t0 = time.perf_counter()
    for _ in range(n):
        fn()
    return (time.perf_counter() - t0) / n


def main():
    for name in dyn.PLANTS:
        plant = dyn.make_plant(name)
        x0, u0 = dyn.trajectory_operating_point(plant, 1.0)
        single = per_call(lambda p=plant, x=x0, u=u0: p.rhs(x, u), 2000)
        batch = 10_000
        mapped = plant.rhs.map(batch)
        X, U = np.tile(x0, (batch, 1)).T, np.tile(u0, (batch, 1)).T
        t_map = per_call(lambda m=mapped, X=X, U=U: m(X, U), 5) / batch
        print(f"{name:10s} rhs: {single * 1e6:7.1f} us per Python call, "
              f"{t_map * 1e6:6.2f} us per evaluation in a map "
              f"({plant.rhs.n_instructions()} instructions)")
    plant = dyn.make_plant("multibody")
    x0, u0 = dyn.trajectory_operating_point(plant, 1.0)
    F = plant.integrator(0.01, reltol=1e-8, abstol=1e-10)
    print(f"multibody cvodes step of 10 ms (reltol 1e-8): "
          f"{per_call(lambda: F(x0=x0, u=u0), 200) * 1e3:.2f} ms")


if __name__ == "__main__":
    main()
