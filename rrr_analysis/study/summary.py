"""The summary of a study: what its runs table says, as one JSON-ready dict.

:func:`summarize` reads the runs table of a study (one row per draw and law, see the
study interface) and gives, per law, the run counts and the distribution of every metric
over the runs that succeeded; for a grid, where along the last axis the runs stop being
stable, and for the SMC (NONSYNC) on motor-mismatch axes the same boundary from the loop
analysis of :mod:`rrr_analysis.analysis.smc`; for a Saltelli design, the Sobol indices of
every metric.  Computation only: :mod:`.figures` and :mod:`.html` draw and write it.
"""

from __future__ import annotations

import itertools

import numpy as np

from ..jsonio import jsonable

__all__ = ["summarize", "metric_columns", "metric_stats", "grid_codes", "grid_status",
           "grid_boundary", "analytic_boundary", "STATUSES", "QUANTILES", "ANALYTIC_FINE_POINTS",
           "ANALYTIC_SCAN_POINTS", "ANALYTIC_RTOL"]

#: the run statuses of the runs table; "ok" is the only one that counts as stable
STATUSES = ("ok", "diverged", "error")

#: the quantiles of each metric, by the name they carry in the summary
QUANTILES = (("q05", 0.05), ("q25", 0.25), ("median", 0.5), ("q75", 0.75), ("q95", 0.95))

#: values of the first axis of a 2-D grid at which the analytic boundary is evaluated (on
#: top of the grid's own values), so that it draws as a curve and not as a polyline
ANALYTIC_FINE_POINTS = 41

#: factors of the last axis on which the loop's margin is scanned for sign changes before
#: they are bisected (two changes between neighbours go unseen; each evaluation is a
#: matrix exponential, ~0.2 ms, and a 2-D grid makes ~(41 + its first axis) scans)
ANALYTIC_SCAN_POINTS = 21

#: relative tolerance of the analytic boundary: far below any grid's spacing, and below the
#: sweep's LIMIT_RTOL (1e-4), which is as large as the limits' dependence on some factors
ANALYTIC_RTOL = 1e-9

#: motor-mismatch keys the SMC loop analysis models (its loop has the current dynamics, so
#: La is one of them too)
_LOOP_KEYS = ("J", "Kt", "Kb", "Ra", "b", "La")


def metric_columns(study, runs) -> list[str]:
    """The metric columns of ``runs``: those of ``study.metrics`` (default every metric of
    :data:`rrr_analysis.simulation.METRICS`) in that order, a list metric as its three
    columns ``name_1..3``; a column the table does not have is left out."""
    from .run import metric_columns as study_columns  # the columns a study's runs have

    return [c for c in study_columns(study) if c in runs.columns]


def metric_stats(values) -> dict:
    """Mean, sample standard deviation (ddof 1), extremes and :data:`QUANTILES` of the
    finite ``values`` (NaN: a metric that was None, e.g. a band never reached), and
    ``count``, how many were finite.  With no finite value every statistic is None; with
    one, the standard deviation is."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    keys = ["mean", "std", "min", *(name for name, _ in QUANTILES), "max"]
    if not v.size:
        return {**dict.fromkeys(keys), "count": 0}
    q = np.quantile(v, [p for _, p in QUANTILES])
    out = {"mean": float(v.mean()), "std": float(v.std(ddof=1)) if v.size > 1 else None,
           "min": float(v.min())}
    out.update({name: float(x) for (name, _), x in zip(QUANTILES, q, strict=True)})
    out.update({"max": float(v.max()), "count": int(v.size)})
    return out


def _law_summary(rows, columns):
    status = rows["status"].astype(str)
    counts = {s: int((status == s).sum()) for s in STATUSES}
    n = int(len(rows))
    ok = rows[status == "ok"]
    return {"runs": n, **counts, "success_rate": counts["ok"] / n if n else None,
            "metrics": {c: metric_stats(ok[c].to_numpy(dtype=float, na_value=np.nan))
                        for c in columns}}


def grid_codes(study, runs, law) -> np.ndarray:
    """The run status of ``law`` at every grid point: an int array of the axes' shape
    (first axis first), the index of the status in :data:`STATUSES` (an unknown status
    counts as "error"), ``len(STATUSES)`` where the table has no run.

    A run is placed by its axis values (each matched to the nearest grid value, relative
    tolerance 1e-9), so the table's row order does not matter.

    Raises
    ------
    ValueError
        For a run whose value of an axis is not one of that axis' grid values.
    """
    rows = runs[runs["law"] == law]
    shape = tuple(len(v.grid) for v in study.vary)
    codes = np.full(shape, len(STATUSES), dtype=int)
    index = []
    for v in study.vary:
        grid = np.asarray(v.grid, dtype=float)
        x = rows[v.key].to_numpy(dtype=float)
        k = np.abs(x[:, None] - grid[None, :]).argmin(axis=1)
        off = ~np.isclose(x, grid[k], rtol=1e-9, atol=0.0)
        if off.any():
            raise ValueError(f"runs of {law}: {v.key} = {float(x[off][0])!r} is not a grid value "
                             f"of that axis ({list(v.grid)})")
        index.append(k)
    status = rows["status"].astype(str).to_numpy()
    codes[tuple(index)] = [STATUSES.index(s) if s in STATUSES else STATUSES.index("error")
                           for s in status]
    return codes


def grid_status(study, runs, law) -> np.ndarray:
    """:func:`grid_codes` as stability: 1 where the run is ok, 0 where it diverged or
    failed, -1 where the table has no run."""
    codes = grid_codes(study, runs, law)
    return np.where(codes == len(STATUSES), -1, (codes == 0).astype(int))


def grid_boundary(study, status) -> list[dict]:
    """Where stability changes along the last grid axis, for every combination of the
    others (in grid order, first axis slowest).

    Parameters
    ----------
    study : Study
        A grid study (its ``vary`` are the axes).
    status : ndarray of int
        :func:`grid_status`: 1 stable, 0 not, -1 no run (no boundary next to it).

    Returns
    -------
    list of dict
        Per change between adjacent grid values: ``fixed`` (the other axes' values by
        key; empty on a 1-D grid), ``value`` (the midpoint on the last axis), ``bracket``
        ([lo, hi], the two grid values) and ``stable_side`` ("low" or "high": which end
        of the bracket ran ok).
    """
    *others, last = study.vary
    values = np.asarray(last.grid, dtype=float)
    order = np.argsort(values, kind="stable")  # a grid's values come as they were given
    values = values[order]
    out = []
    for idx in itertools.product(*(range(len(v.grid)) for v in others)):
        line = status[idx][order]
        fixed = {v.key: float(v.grid[i]) for v, i in zip(others, idx, strict=True)}
        for k in range(len(values) - 1):
            a, b = line[k], line[k + 1]
            if a < 0 or b < 0 or a == b:
                continue
            lo, hi = float(values[k]), float(values[k + 1])
            out.append({"fixed": fixed, "value": 0.5 * (lo + hi), "bracket": [lo, hi],
                        "stable_side": "low" if a == 1 else "high"})
    return out


def _loop_axes(study):
    """The motor parameter names of the grid axes, or None when some axis is not one the
    SMC loop analysis models."""
    names = []
    for v in study.vary:
        head, _, tail = v.key.partition(".")
        if head != "mismatch" or tail not in _LOOP_KEYS:
            return None
        names.append(tail)
    return names


def analytic_boundary(study, n_fine=ANALYTIC_FINE_POINTS) -> dict | None:
    """The stability boundary of the sampled SMC loop (the NONSYNC law) along the last
    grid axis, where every axis is a motor mismatch factor (``mismatch.J|Kt|Kb|Ra|b|La``).

    The loop is :func:`~rrr_analysis.analysis.smc.smc_loop` of the paper's motor, at the
    law's period (the base scenario's ``dt_s`` over its ``smc_substeps``) and SMC settings;
    the true motor carries the base scenario's mismatch factors, the axes' values replacing
    theirs, which is what each run of the grid simulates.  The limits are those of
    :func:`~rrr_analysis.analysis.smc.mismatch_stability_limits` over the last axis' range
    (scanned on :data:`ANALYTIC_SCAN_POINTS` factors), to :data:`ANALYTIC_RTOL`.

    Parameters
    ----------
    study : Study
        A grid study.
    n_fine : int
        On a 2-D grid, the first axis is evaluated at this many values spread evenly
        over its range, besides its grid values (``curve``).

    Returns
    -------
    dict or None
        None when an axis is not a modelled motor factor or the last axis has a single
        value.  Else ``axes``, ``dt_s`` (the law's period), ``plant`` (the base scenario's
        plant model: on ``multibody`` the analysis leaves out the mechanism's reflected
        inertia), ``range`` (the last axis' [lo, hi]), ``base_mismatch`` (the motor
        factors the axes do not set), ``at_grid`` (per combination of the other axes'
        grid values, as :func:`grid_boundary` orders them: ``fixed`` and ``boundaries``,
        every limit in the range, and ``stable_limits``, [lower, upper] next to the
        factor 1) and, on a 2-D grid, ``curve``: ``x`` (first-axis values, ascending)
        and ``boundaries`` (the list per value).
    """
    from ..analysis.smc import mismatch_stability_limits
    from ..params import RobotParams

    names = _loop_axes(study)
    last = study.vary[-1]
    lo, hi = float(min(last.grid)), float(max(last.grid))
    if names is None or not lo < hi:
        return None
    base = study.base_scenario()
    dt = base.dt_s / base.smc_substeps
    settings = base.control.smc
    params = RobotParams.paper()
    mm = base.mismatch
    base_factors = {k: float(getattr(mm, k)) for k in _LOOP_KEYS
                    if mm is not None and getattr(mm, k) != 1.0 and k not in names}

    def limits(fixed_factors):
        others = {**base_factors, **fixed_factors}
        return mismatch_stability_limits(params, names[-1], others, dt=dt, settings=settings,
                                         lo=lo, hi=hi, n=ANALYTIC_SCAN_POINTS,
                                         rtol=ANALYTIC_RTOL)

    at_grid = []
    for combo in itertools.product(*(v.grid for v in study.vary[:-1])):
        combo = [float(x) for x in combo]
        r = limits(dict(zip(names[:-1], combo, strict=True)))
        fixed = {v.key: x for v, x in zip(study.vary[:-1], combo, strict=True)}
        at_grid.append({"fixed": fixed, "boundaries": r["boundaries"],
                        "stable_limits": r["stable_limits"]})
    out = {"axes": [v.key for v in study.vary], "dt_s": dt, "plant": base.plant,
           "range": [lo, hi], "base_mismatch": base_factors, "at_grid": at_grid}
    if len(study.vary) == 2:
        first = study.vary[0]
        x = np.union1d(np.linspace(min(first.grid), max(first.grid), n_fine),
                       np.asarray(first.grid, dtype=float))
        out["curve"] = {"x": x.tolist(),
                        "boundaries": [limits({names[0]: float(v)})["boundaries"] for v in x]}
    return out


def _sobol_summary(study, runs, columns, sobol_fn):
    """Per law and metric column, ``sobol_fn(vary, n, y, seed)`` of the column in the
    order of the draws, or ``{"unavailable": why}``."""
    out = {}
    for law in study.laws:
        rows = runs[runs["law"] == law].sort_values("run_id")
        ids = rows["run_id"].to_numpy()
        expected = study.n * (len(study.vary) + 2)
        bad = int((rows["status"].astype(str) != "ok").sum())
        why = None
        if len(ids) != expected or not np.array_equal(ids, np.arange(expected)):
            why = (f"the table has {len(ids)} runs of {law}, the design {expected} "
                   "(run_id 0 to n (d + 2) - 1, each once)")
        elif bad:
            why = f"{bad} of {len(ids)} runs of {law} failed (status not ok)"
        per = {}
        for c in columns:
            if why is not None:
                per[c] = {"unavailable": why}
                continue
            y = rows[c].to_numpy(dtype=float, na_value=np.nan)
            missing = int(np.count_nonzero(~np.isfinite(y)))
            if missing:  # ok runs all: the metric is None in these (a band never reached)
                per[c] = {"unavailable": f"{c} has no value in {missing} of {y.size} runs of "
                                         f"{law} (the metric was None)"}
                continue
            if np.ptp(y) == 0:
                per[c] = {"unavailable": f"{c} is the same in every run: no variance to "
                                         "attribute"}
                continue
            try:
                per[c] = sobol_fn(study.vary, study.n, y, study.seed)
            except ValueError as exc:  # whatever else the estimator refuses, it says why
                per[c] = {"unavailable": str(exc)}
        out[law] = per
    return out


def _sobol_function():
    """:func:`rrr_analysis.study.sobol.sobol_indices`, or the reason it cannot be had."""
    try:
        from .sobol import sobol_indices
    except ImportError as exc:
        return None, f"rrr_analysis.study.sobol is not available ({exc})"
    return sobol_indices, None


def summarize(study, runs) -> dict:
    """The summary of a study's runs, JSON-ready (NaN and infinities as None).

    Parameters
    ----------
    study : Study
        The study the runs belong to.
    runs : pandas.DataFrame
        The runs table: ``run_id``, ``law``, the varied keys, ``status``, ``error`` and the
        metric columns (see the study interface).

    Returns
    -------
    dict
        ``study`` (``study.to_dict()``), ``n_draws`` (distinct ``run_id`` in the table),
        ``n_runs`` (rows), ``metric_columns`` and ``laws``: per law of the study ``runs``,
        ``ok``, ``diverged``, ``error``, ``success_rate`` (ok / runs; None with no runs)
        and ``metrics``, per metric column the :func:`metric_stats` of its ok runs.
        A grid study adds ``stability`` (per law ``axes`` and ``boundary``, see
        :func:`grid_boundary`) and, when NONSYNC is among the laws and every axis is a
        motor factor, ``analytic_boundary`` (:func:`analytic_boundary`).  A Saltelli study
        adds ``sobol``: per law and metric column, per varied key ``S1``, ``S1_conf``,
        ``ST``, ``ST_conf``, or ``{"unavailable": why}`` (a run failed, a metric missing
        in a run or constant over all, the Sobol module missing).
    """
    columns = metric_columns(study, runs)
    out = {"study": study.to_dict(), "n_draws": int(runs["run_id"].nunique()),
           "n_runs": int(len(runs)), "metric_columns": columns,
           "laws": {law: _law_summary(runs[runs["law"] == law], columns)
                    for law in study.laws}}
    if study.design == "grid":
        out["stability"] = {
            law: {"axes": [v.key for v in study.vary],
                  "boundary": grid_boundary(study, grid_status(study, runs, law))}
            for law in study.laws}
        if "NONSYNC" in study.laws:
            analytic = analytic_boundary(study)
            if analytic is not None:
                out["analytic_boundary"] = analytic
    if study.design == "saltelli":
        fn, why = _sobol_function()
        if fn is None:
            out["sobol"] = {law: {c: {"unavailable": why} for c in columns}
                            for law in study.laws}
        else:
            out["sobol"] = _sobol_summary(study, runs, columns, fn)
    return jsonable(out)
