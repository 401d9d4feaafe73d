"""Sobol' sensitivity indices of a saltelli study's outputs (first-order and total).

The draws of a saltelli design are the unit-cube samples of
:func:`SALib.sample.sobol.sample` mapped through each key's inverse CDF, so the indices that
:func:`SALib.analyze.sobol.analyze` computes from the outputs in the order of the draws are
the indices of the declared distributions.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .design import n_rows, unit_problem

__all__ = ["sobol_indices"]


def sobol_indices(vary: Sequence, n: int, y: np.ndarray, seed: int = 0, *,
                  conf_level: float = 0.95, num_resamples: int = 100) -> dict:
    """First-order and total Sobol' indices of one output of a saltelli study.

    Parameters
    ----------
    vary : sequence of Vary
        The study's varied keys (their order is the order of the draws' columns).
    n : int
        The study's base samples (the draws are n (d + 2)).
    y : array_like, shape (n (d + 2),)
        The output of each draw, in the order of the draws.
    seed : int
        Seed of the bootstrap of the confidence intervals.
    conf_level : float
        Level of the confidence intervals, in (0, 1).
    num_resamples : int
        Bootstrap resamples of the confidence intervals.

    Returns
    -------
    dict
        Per varied key, ``{"S1", "S1_conf", "ST", "ST_conf"}`` (floats; a ``_conf`` is the
        half-width of the confidence interval at ``conf_level``).

    Raises
    ------
    ValueError
        For outputs of the wrong length, non-finite outputs (failed runs: naming how many),
        or constant outputs (no variance to apportion).
    """
    from SALib.analyze import sobol

    keys = [v.key for v in vary]
    d = len(keys)
    y = np.asarray(y, dtype=np.float64).ravel()
    expected = n_rows("saltelli", d, n)
    if y.size != expected:
        raise ValueError(f"Sobol' indices: {y.size} outputs, expected n (d + 2) = {expected} "
                         f"(n = {n}, d = {d})")
    bad = int(np.count_nonzero(~np.isfinite(y)))
    if bad:
        raise ValueError(f"Sobol' indices: {bad} of {y.size} outputs are not finite (failed "
                         "runs); the estimators need every output")
    if np.ptp(y) == 0.0:
        raise ValueError(f"Sobol' indices: the {y.size} outputs are all {float(y[0])!r}: no "
                         "variance to apportion")
    if not 0.0 < conf_level < 1.0:
        raise ValueError(f"conf_level = {conf_level!r}: must be in (0, 1)")
    # SALib seeds its bootstrap only for a truthy seed (seed 0 would draw from numpy's
    # global state); a Generator is always truthy and default_rng passes it through
    rng = np.random.default_rng(seed)
    si = sobol.analyze(unit_problem(d), y, calc_second_order=False,
                       num_resamples=num_resamples, conf_level=conf_level, seed=rng)
    return {k: {name: float(si[name][j]) for name in ("S1", "S1_conf", "ST", "ST_conf")}
            for j, k in enumerate(keys)}
