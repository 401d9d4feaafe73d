"""Designs of a study: samples of the unit cube, and the draws of the varied settings.

Every design but the grid samples the unit cube [0, 1)^d and maps each column through its
key's inverse CDF (:meth:`~rrr_analysis.study.spec.Vary.ppf`): the cube's uniform measure
becomes the declared distributions, so Sobol' indices computed on the cube are the indices
of the declared distributions.  The samples are a function of (design, d, n, seed) alone:
the runner cuts the rows into chunks afterwards, so the number of workers changes nothing.

- ``random``: independent uniform samples, ``numpy.random.default_rng(seed).random``;
- ``lhs``: a Latin hypercube, one sample in each of the n strata of every column
  (:class:`scipy.stats.qmc.LatinHypercube`);
- ``saltelli``: Saltelli's extension of a scrambled Sobol' sequence,
  :func:`SALib.sample.sobol.sample` without second-order indices, n (d + 2) rows in SALib's
  order so that :func:`SALib.analyze.sobol.analyze` can read the outputs;
- ``grid``: the Cartesian product of the axes' values, the first axis slowest.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ..errors import ConfigError

__all__ = ["DESIGNS", "unit_samples", "draws", "n_rows", "unit_problem"]

#: the designs of a study
DESIGNS = ("random", "lhs", "grid", "saltelli")


def n_rows(design: str, d: int, n: int) -> int:
    """Rows of a design of ``n`` over ``d`` keys: n, or n (d + 2) for saltelli."""
    return n * (d + 2) if design == "saltelli" else n


def unit_problem(d: int) -> dict:
    """SALib's problem of ``d`` inputs on the unit interval (the inputs are mapped to their
    distributions afterwards, by the inverse CDFs)."""
    return {"num_vars": d, "names": [f"u{j}" for j in range(d)], "bounds": [[0.0, 1.0]] * d}


def _check(design, d, n, seed):
    if design not in DESIGNS:
        raise ConfigError(f"design = {design!r}: unknown (choose from {', '.join(DESIGNS)})")
    for name, value, low in (("d", d, 1), ("n", n, 1), ("seed", seed, 0)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
            raise ConfigError(f"{name} = {value!r}: expected a whole number >= {low}")
    if design == "saltelli" and n & (n - 1):
        raise ConfigError(f"n = {n!r}: a saltelli design needs a power of 2 (SALib's "
                          "Sobol' sequence)")


def unit_samples(design: str, d: int, n: int, seed: int) -> np.ndarray:
    """Samples of the unit cube of a design.

    Parameters
    ----------
    design : {"random", "lhs", "saltelli"}
    d : int
        Dimension (varied keys), >= 1.
    n : int
        Samples (random, lhs), or base samples (saltelli, a power of 2).
    seed : int
        Seed (>= 0): the samples are a function of (design, d, n, seed) alone.

    Returns
    -------
    ndarray, shape (n, d), or (n (d + 2), d) for saltelli
        Samples in [0, 1).

    Raises
    ------
    ConfigError
        For an unknown design, the grid (which has values, not unit samples), or a bad
        d, n or seed.
    """
    _check(design, d, n, seed)
    if design == "random":
        return np.random.default_rng(seed).random((n, d))
    if design == "lhs":
        from scipy.stats import qmc

        return qmc.LatinHypercube(d, seed=seed).random(n)
    if design == "saltelli":
        from SALib.sample import sobol

        return sobol.sample(unit_problem(d), n, calc_second_order=False, scramble=True,
                            seed=seed)
    raise ConfigError("design = 'grid': a grid has axes of values, not unit samples")


def draws(vary: Sequence, design: str, n: int, seed: int) -> np.ndarray:
    """The draws of a design: one row per run, one column per varied key.

    Parameters
    ----------
    vary : sequence of Vary
        The varied keys: grid axes for ``design = "grid"``, distributions otherwise.
    design : str
        One of :data:`DESIGNS`.
    n : int
        As in :func:`unit_samples`; for a grid, the product of the axes' counts.
    seed : int
        The study seed (a grid does not use it).

    Returns
    -------
    ndarray of float64, shape (rows, len(vary))
        Column j is ``vary[j].ppf`` of the design's unit samples, or, for a grid, the
        Cartesian product of the axes with the first axis slowest
        (``numpy.meshgrid(..., indexing="ij")``).

    Raises
    ------
    ConfigError
        For a bad design, n or seed, or axes that do not fit the design.
    """
    vary = tuple(vary)
    if not vary:
        raise ConfigError("vary: a design needs at least one varied key")
    if design == "grid":
        if any(v.grid is None for v in vary):
            raise ConfigError("design = 'grid': every varied key needs a grid axis")
        product = math.prod(len(v.grid) for v in vary)
        if n != product:
            raise ConfigError(f"n = {n!r}: a grid of these axes has {product} points")
        mesh = np.meshgrid(*[np.asarray(v.grid, dtype=np.float64) for v in vary],
                           indexing="ij")
        return np.stack([m.ravel() for m in mesh], axis=1)
    if any(v.grid is not None for v in vary):
        raise ConfigError(f"design = {design!r}: grid axes need design = 'grid'")
    u = unit_samples(design, len(vary), n, seed)
    return np.stack([v.ppf(u[:, j]) for j, v in enumerate(vary)], axis=1).astype(np.float64)
