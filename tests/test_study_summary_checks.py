"""Checks of a study's summary on hand-made runs tables: every statistic recomputed here
with numpy, every threshold (the grid matching tolerance, the one-value standard
deviation, the design's run count) tried on both sides, every message compared whole.

The study is a small stand-in with the attributes the summary reads (the real ``Study`` of
``rrr_analysis.study.spec`` has them all); only the analytic boundary evaluates the SMC
loop (a few matrix exponentials per limit, no simulation).
"""

from __future__ import annotations

import re
import sys
from dataclasses import dataclass, field
from fractions import Fraction

import numpy as np
import pytest
from numpy.testing import assert_allclose

pd = pytest.importorskip("pandas")

from rrr_analysis.analysis.smc import mismatch_stability_limits  # noqa: E402
from rrr_analysis.params import RobotParams  # noqa: E402
from rrr_analysis.study.summary import (  # noqa: E402
    ANALYTIC_RTOL,
    ANALYTIC_SCAN_POINTS,
    _sobol_summary,
    analytic_boundary,
    grid_boundary,
    grid_codes,
    grid_status,
    metric_stats,
    summarize,
)

METRICS = ("rms_platform_error_mm", "energy_J")


@dataclass(frozen=True)
class Vary:
    key: str
    grid: tuple | None = None
    distribution: str | None = None
    params: dict = field(default_factory=dict)


@dataclass
class Study:
    """The attributes of ``Study`` that the summary reads."""

    design: str
    laws: tuple
    vary: tuple
    n: int
    seed: int = 0
    metrics: tuple | None = METRICS
    case: str = "1"
    overrides: dict = field(default_factory=dict)

    def to_dict(self):
        return {"study": {"case": self.case, "laws": list(self.laws), "design": self.design,
                          "n": np.int64(self.n), "seed": self.seed},
                "vary": {v.key: ({"grid": np.asarray(v.grid, dtype=float)}
                                 if v.grid is not None else
                                 {"distribution": v.distribution, **v.params})
                         for v in self.vary}}

    def base_scenario(self):
        from rrr_analysis.scenarios import get_scenario

        return get_scenario(self.case).replace(**self.overrides)


def _runs(rows, columns=METRICS):
    df = pd.DataFrame(rows)
    for c in columns:
        if c not in df:
            df[c] = np.nan
    df["error"] = ""
    return df


# --------------------------------------------------------------------------- statistics

def test_two_values_have_their_sample_standard_deviation():
    # one value has none (the threshold is 2 values, not 3): mean 2.5, ddof 1 -> 4.5
    got = metric_stats([1.0, 4.0])
    assert_allclose(got["std"], np.sqrt(4.5), rtol=1e-15)
    assert_allclose(got["std"], np.std([1.0, 4.0], ddof=1), rtol=1e-15)
    assert metric_stats([1.0])["std"] is None


def test_none_among_the_values_is_a_missing_value():
    got = metric_stats([1.0, None, 4.0, float("nan")])
    v = np.array([1.0, 4.0])
    assert got["count"] == 2
    assert_allclose([got["mean"], got["min"], got["median"], got["max"]],
                    [v.mean(), v.min(), np.median(v), v.max()], rtol=1e-15)


def test_a_law_without_runs_has_no_success_rate():
    study = Study("random", ("NONSYNC", "SYNC2"), (), n=2)
    runs = _runs([{"run_id": i, "law": "NONSYNC", "status": "ok", "energy_J": 1.0 + i}
                  for i in range(2)])
    s = summarize(study, runs)
    sync = s["laws"]["SYNC2"]
    assert {k: sync[k] for k in ("runs", "ok", "diverged", "error", "success_rate")} == {
        "runs": 0, "ok": 0, "diverged": 0, "error": 0, "success_rate": None}
    assert sync["metrics"]["energy_J"]["count"] == 0
    assert s["laws"]["NONSYNC"]["success_rate"] == 1.0


def test_pd_na_in_a_metric_column_is_a_missing_value():
    # an object column as a table built from Python rows with pd.NA for a metric that was None
    study = Study("random", ("NONSYNC",), (), n=4)
    runs = _runs([{"run_id": i, "law": "NONSYNC", "status": "ok"} for i in range(4)])
    runs["energy_J"] = pd.Series([1.0, pd.NA, 3.0, 6.0], dtype=object)
    got = summarize(study, runs)["laws"]["NONSYNC"]["metrics"]["energy_J"]
    v = np.array([1.0, 3.0, 6.0])
    assert got["count"] == 3
    assert_allclose([got["mean"], got["std"], got["q25"]],
                    [v.mean(), v.std(ddof=1), np.quantile(v, 0.25)], rtol=1e-14)


def test_the_summary_names_its_study_and_metric_columns():
    study = Study("random", ("NONSYNC",), (Vary("mismatch.J", distribution="uniform",
                                                params={"low": 0.9, "high": 1.1}),), n=3,
                  seed=7, metrics=("energy_J", "rms_platform_error_mm"))
    runs = _runs([{"run_id": i, "law": "NONSYNC", "mismatch.J": 1.0, "status": "ok",
                   "energy_J": float(i)} for i in range(3)])
    s = summarize(study, runs)
    assert s["study"] == {"study": {"case": "1", "laws": ["NONSYNC"], "design": "random",
                                    "n": 3, "seed": 7},
                          "vary": {"mismatch.J": {"distribution": "uniform", "low": 0.9,
                                                  "high": 1.1}}}
    assert type(s["study"]["study"]["n"]) is int  # JSON-ready, not numpy's int64
    assert s["metric_columns"] == ["energy_J", "rms_platform_error_mm"]  # the study's order


# --------------------------------------------------------------------------- grid codes

AXIS = (0.9, 1.0, 1.1)


def _line_study(grid=AXIS, key="mismatch.Kb", laws=("SYNC2",)):
    return Study("grid", laws, (Vary(key, grid=grid),), n=len(grid))


def _line_runs(values, statuses, key="mismatch.Kb", law="SYNC2"):
    return _runs([{"run_id": i, "law": law, key: x, "status": s}
                  for i, (x, s) in enumerate(zip(values, statuses, strict=True))])


def test_an_unknown_status_counts_as_error():
    study = _line_study()
    runs = _line_runs(AXIS, ["ok", "timeout", "diverged"])
    codes = grid_codes(study, runs, "SYNC2")
    assert codes.tolist() == [0, 2, 1]  # the index in STATUSES; "timeout" is "error"
    assert grid_status(study, runs, "SYNC2").tolist() == [1, 0, 0]


def test_the_stability_grid_is_an_int_array():
    study = _line_study()
    runs = _line_runs(AXIS[:2], ["ok", "diverged"])
    status = grid_status(study, runs, "SYNC2")
    assert status.dtype.kind == "i" and status.tolist() == [1, 0, -1]
    assert grid_codes(study, runs, "SYNC2").dtype.kind == "i"


@pytest.mark.parametrize(("grid", "value", "on_grid"), [
    (AXIS, 1.0 * (1 + 5e-10), True),   # within the relative tolerance 1e-9
    (AXIS, 1.0 * (1 + 2e-9), False),   # outside it (numpy's default rtol 1e-5 would take it)
    (AXIS, 1.0 + 5e-9, False),         # and no absolute tolerance (numpy's is 1e-8)
    ((0.0, 1.0), 1e-12, False),        # 0 matches 0 only
])
def test_a_run_is_on_the_grid_to_a_relative_tolerance_of_1e_9(grid, value, on_grid):
    # the run at the grid value nearest ``value`` is moved to ``value``
    study = _line_study(grid)
    near = int(np.argmin(np.abs(np.asarray(grid) - value)))
    values = [value if i == near else g for i, g in enumerate(grid)]
    runs = _line_runs(values, ["ok"] * len(grid))
    if on_grid:
        assert grid_codes(study, runs, "SYNC2").tolist() == [0] * len(grid)
    else:
        msg = (f"runs of SYNC2: mismatch.Kb = {value!r} is not a grid value of that axis "
               f"({list(grid)})")
        with pytest.raises(ValueError, match=f"^{re.escape(msg)}$"):
            grid_codes(study, runs, "SYNC2")


def test_a_run_without_an_axis_value_is_off_the_grid():
    study = _line_study()
    runs = _line_runs(AXIS, ["ok"] * 3)
    runs["mismatch.Kb"] = pd.Series([0.9, None, 1.1], dtype=object)
    with pytest.raises(ValueError, match="mismatch.Kb = nan is not a grid value"):
        grid_codes(study, runs, "SYNC2")


def test_an_object_axis_column_is_read_as_numbers():
    study = _line_study()
    runs = _line_runs(AXIS, ["diverged", "ok", "ok"])
    runs["mismatch.Kb"] = runs["mismatch.Kb"].astype(object)
    assert grid_status(study, runs, "SYNC2").tolist() == [0, 1, 1]


def test_grid_values_given_as_numeric_strings_are_numbers():
    # read as numbers, not text: "10" is above "9", and matches the run at 10.0
    grid = ("9", "10", "11")
    study = _line_study(grid)
    runs = _line_runs([11.0, 9.0, 10.0], ["ok", "diverged", "ok"])
    status = grid_status(study, runs, "SYNC2")
    assert status.tolist() == [0, 1, 1]
    assert grid_boundary(study, status) == [
        {"fixed": {}, "value": 9.5, "bracket": [9.0, 10.0], "stable_side": "high"}]


def _reference_boundary(grid, line):
    """The boundary along one line, by Python's (stable) sort of the given grid values."""
    order = sorted(range(len(grid)), key=lambda i: grid[i])
    out = []
    for i, j in zip(order, order[1:], strict=False):
        a, b = line[i], line[j]
        if a >= 0 and b >= 0 and a != b:
            out.append({"fixed": {}, "value": 0.5 * (grid[i] + grid[j]),
                        "bracket": [grid[i], grid[j]], "stable_side": "low" if a else "high"})
    return out


def test_repeated_grid_values_keep_the_order_they_were_given_in():
    # a grid listing a value twice: among equal values the given order is kept (a stable
    # sort), so the statuses next to each other are those of the grid as written
    grid = (1.0, 0.0, 1.0, 0.0, 1.0, 0.0, 1.0, 0.0)
    status = np.array([1, 0, -1, 1, 0, -1, 1, 0])
    study = _line_study(grid)
    want = _reference_boundary(grid, status)
    assert want  # the line has boundaries, among the repeated values too
    assert grid_boundary(study, status) == want


# --------------------------------------------------------------------------- analytic boundary

def _limits(name, others, dt, settings, lo, hi):
    r = mismatch_stability_limits(RobotParams.paper(), name, others, dt=dt, settings=settings,
                                  lo=lo, hi=hi, n=ANALYTIC_SCAN_POINTS, rtol=ANALYTIC_RTOL)
    return r["boundaries"], r["stable_limits"]


def test_the_analytic_boundary_of_a_1d_grid():
    study = _line_study(AXIS, laws=("NONSYNC",))
    base = study.base_scenario()
    b, lim = _limits("Kb", {}, 0.01, base.control.smc, 0.9, 1.1)
    assert len(b) == 1 and lim[0] == b[0] and lim[1] is None  # the lower Kb limit
    assert analytic_boundary(study) == {
        "axes": ["mismatch.Kb"], "dt_s": 0.01, "plant": "decoupled", "range": [0.9, 1.1],
        "base_mismatch": {}, "at_grid": [{"fixed": {}, "boundaries": b, "stable_limits": lim}]}


def test_no_analytic_boundary_on_a_single_value_or_a_factor_the_loop_lacks():
    assert analytic_boundary(_line_study((1.0,), laws=("NONSYNC",))) is None
    assert analytic_boundary(_line_study(AXIS, key="mismatch.mass_link1",
                                         laws=("NONSYNC",))) is None
    runs = _line_runs((1.0,), ["ok"])
    assert "analytic_boundary" not in summarize(_line_study((1.0,), laws=("NONSYNC",)), runs)


def test_the_analytic_boundary_is_at_the_laws_period_gains_and_plant():
    # substeps 2: the SMC's period is dt_s / 2; a reaching gain K = 40 instead of the
    # paper's 10; the multibody plant named in the result
    overrides = {"smc_substeps": 2, "control.smc.K": 40.0, "plant": "multibody"}
    j_axis, kb_axis = (0.8, 1.25), (0.9, 1.0, 1.1)
    study = Study("grid", ("NONSYNC",), (Vary("mismatch.J", grid=j_axis),
                                         Vary("mismatch.Kb", grid=kb_axis)), n=6,
                  overrides=overrides)
    base = study.base_scenario()
    dt = base.dt_s / 2
    assert base.control.smc.K == 40.0 and dt == 0.005
    got = analytic_boundary(study, n_fine=3)
    x = [0.8, 1.025, 1.25]  # linspace(0.8, 1.25, 3) and the grid's values
    want = {"axes": ["mismatch.J", "mismatch.Kb"], "dt_s": dt, "plant": "multibody",
            "range": [0.9, 1.1], "base_mismatch": {},
            "at_grid": [{"fixed": {"mismatch.J": j},
                         **dict(zip(("boundaries", "stable_limits"),
                                    _limits("Kb", {"J": j}, dt, base.control.smc, 0.9, 1.1),
                                    strict=True))}
                        for j in j_axis],
            "curve": {"x": x, "boundaries": [
                _limits("Kb", {"J": j}, dt, base.control.smc, 0.9, 1.1)[0] for j in x]}}
    assert got == want
    # and the period and the gains matter: the paper's period or gains move the limit
    paper = RobotParams.paper()
    for other_dt, settings in ((0.01, base.control.smc), (dt, None)):
        other = mismatch_stability_limits(paper, "Kb", {"J": 0.8}, dt=other_dt,
                                          settings=settings, lo=0.9, hi=1.1,
                                          n=ANALYTIC_SCAN_POINTS, rtol=ANALYTIC_RTOL)
        assert other["boundaries"] != want["at_grid"][0]["boundaries"]


def test_the_analytic_curve_is_at_the_first_axis_values_as_numbers():
    # a grid value given exactly (9/10) is the number 0.9 on the curve
    study = Study("grid", ("NONSYNC",), (Vary("mismatch.J", grid=(0.8, Fraction(9, 10), 1.25)),
                                         Vary("mismatch.Kb", grid=(0.95, 1.05))), n=6)
    curve = analytic_boundary(study, n_fine=2)["curve"]
    assert curve["x"] == [0.8, 0.9, 1.25] and all(type(v) is float for v in curve["x"])


# --------------------------------------------------------------------------- Sobol

SALTELLI_VARY = (Vary("mismatch.J", distribution="uniform", params={"low": 0.9, "high": 1.1}),)


def _saltelli(run_ids, laws=("NONSYNC",), metrics=METRICS):
    study = Study("saltelli", laws, SALTELLI_VARY, n=2, metrics=metrics)  # 2 (1 + 2) = 6 runs
    rows = [{"run_id": i, "law": law, "status": "ok", "rms_platform_error_mm": 1.0 + i,
             "energy_J": 2.0 * i} for law in laws for i in run_ids]
    return study, _runs(rows)


def _recording():
    seen = []

    def fn(vary, n, y, seed):
        seen.append(y)
        return {"mismatch.J": {"S1": float(y.sum()), "S1_conf": 0.0, "ST": 0.0,
                               "ST_conf": 0.0}}
    return fn, seen


@pytest.mark.parametrize(("run_ids", "n_runs"), [
    ([0, 1, 2, 3, 4], 5),          # one run short
    ([0, 1, 2, 3, 4, 4], 6),       # the right count, but run 5 missing and run 4 twice
    ([0, 1, 2, 3, 4, 6], 6),       # the right count, one run_id past the design
])
def test_sobol_needs_each_run_of_the_design_once(run_ids, n_runs):
    study, runs = _saltelli(run_ids)
    fn, seen = _recording()
    why = (f"the table has {n_runs} runs of NONSYNC, the design 6 (run_id 0 to n (d + 2) - 1, "
           "each once)")
    assert _sobol_summary(study, runs, list(METRICS), fn) == {
        "NONSYNC": {c: {"unavailable": why} for c in METRICS}}
    assert seen == []


def test_a_constant_metric_has_no_sobol_indices():
    study, runs = _saltelli(range(6))
    runs["energy_J"] = 3.0
    fn, seen = _recording()
    out = _sobol_summary(study, runs, list(METRICS), fn)
    assert out["NONSYNC"]["energy_J"] == {
        "unavailable": "energy_J is the same in every run: no variance to attribute"}
    assert out["NONSYNC"]["rms_platform_error_mm"]["mismatch.J"]["S1"] == 21.0  # 1 + .. + 6


def test_sobol_reads_object_columns_as_numbers():
    study, runs = _saltelli(range(6))
    runs["energy_J"] = runs["energy_J"].astype(object)
    runs["rms_platform_error_mm"] = pd.Series([1.0, 2.0, pd.NA, 4.0, 5.0, 6.0], dtype=object)
    fn, seen = _recording()
    out = _sobol_summary(study, runs, list(METRICS), fn)
    assert out["NONSYNC"]["rms_platform_error_mm"] == {
        "unavailable": "rms_platform_error_mm has no value in 1 of 6 runs of NONSYNC "
                       "(the metric was None)"}
    assert len(seen) == 1 and seen[0].dtype == np.float64
    assert seen[0].tolist() == [0.0, 2.0, 4.0, 6.0, 8.0, 10.0]
    assert out["NONSYNC"]["energy_J"]["mismatch.J"]["S1"] == 30.0


def test_without_the_sobol_module_every_metric_says_why(monkeypatch):
    monkeypatch.setitem(sys.modules, "rrr_analysis.study.sobol", None)  # import fails
    study, runs = _saltelli(range(6), laws=("NONSYNC", "SYNC2"))
    s = summarize(study, runs)
    why = s["sobol"]["NONSYNC"]["energy_J"]["unavailable"]
    assert re.fullmatch(r"rrr_analysis\.study\.sobol is not available \(.+\)", why)
    assert s["sobol"] == {law: {c: {"unavailable": why} for c in METRICS}
                          for law in ("NONSYNC", "SYNC2")}
