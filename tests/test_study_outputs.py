"""The outputs of a study: its summary, figures and page, and the SMC loop's mismatch limit
they compare a grid with.

The tests build the runs table by hand, so every number they check is known in advance;
the study is a small stand-in with the attributes the outputs read (the real ``Study`` of
``rrr_analysis.study.spec`` has them all).
"""

from __future__ import annotations

import dataclasses
import importlib.util
import json
import re
from dataclasses import dataclass, field

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.linalg import expm

pd = pytest.importorskip("pandas")

from rrr_analysis.analysis.smc import (  # noqa: E402
    LIMIT_RTOL,
    mismatch_stability_limits,
    mismatch_sweep,
)
from rrr_analysis.params import RobotParams  # noqa: E402
from rrr_analysis.study.summary import (  # noqa: E402
    ANALYTIC_FINE_POINTS,
    ANALYTIC_RTOL,
    ANALYTIC_SCAN_POINTS,
    _sobol_summary,
    grid_boundary,
    grid_status,
    metric_stats,
    summarize,
)

METRIC_COLUMNS = ["rms_platform_error_mm", "max_platform_error_after_transient_mm",
                  "max_voltage_V", "energy_J", "time_to_band_s"]


@dataclass(frozen=True)
class FakeVary:
    key: str
    grid: tuple | None = None
    distribution: str | None = None
    params: dict = field(default_factory=dict)


@dataclass
class FakeStudy:
    """The attributes of ``Study`` that the outputs read."""

    design: str
    laws: tuple
    vary: tuple
    n: int
    seed: int = 0
    metrics: tuple | None = tuple(METRIC_COLUMNS)
    name: str = "A test study"
    description: str = "Hand-made runs."
    case: str = "1"
    overrides: dict = field(default_factory=dict)

    @property
    def keys(self):
        return tuple(v.key for v in self.vary)

    def to_dict(self):
        # numpy scalars and arrays, as a real to_dict might hand on: the summary must still
        # be plain JSON
        return {"study": {"case": self.case, "laws": list(self.laws), "design": self.design,
                          "n": np.int64(self.n), "seed": self.seed, "name": self.name},
                "vary": {v.key: ({"grid": np.asarray(v.grid)} if v.grid is not None else
                                 {"distribution": v.distribution, **v.params})
                         for v in self.vary}}

    def base_scenario(self):
        from rrr_analysis.scenarios import get_scenario

        return get_scenario(self.case).replace(**self.overrides)


def _runs(rows):
    """A runs table from dicts, the metric columns NaN where a row does not give them."""
    df = pd.DataFrame(rows)
    for c in METRIC_COLUMNS:
        if c not in df:
            df[c] = np.nan
    df["error"] = df.get("error", pd.Series([""] * len(df))).fillna("")
    return df


# --------------------------------------------------------------------------- statistics

@pytest.fixture
def random_study():
    vary = (FakeVary("mismatch.Kb", distribution="uniform", params={"low": 0.9, "high": 1.1}),
            FakeVary("seed", distribution="integers", params={"low": 0, "high": 9}))
    return FakeStudy("random", ("NONSYNC", "SYNC2"), vary, n=8, seed=3)


@pytest.fixture
def random_runs():
    rng = np.random.default_rng(1)
    rows = []
    status = {"NONSYNC": ["ok"] * 6 + ["diverged", "error"],
              "SYNC2": ["ok"] * 7 + ["diverged"]}
    for law in ("NONSYNC", "SYNC2"):
        for i in range(8):
            s = status[law][i]
            row = {"run_id": i, "law": law, "mismatch.Kb": 0.9 + 0.025 * i, "seed": i,
                   "status": s, "error": "" if s == "ok" else f"{s} at t = 1 s"}
            if s == "ok":
                row.update({"rms_platform_error_mm": rng.lognormal(0, 1),
                            "max_platform_error_after_transient_mm": rng.random() * 5,
                            "max_voltage_V": 10 + rng.random(),
                            "energy_J": rng.random(),
                            # never reached in half of the ok runs
                            "time_to_band_s": rng.random() if i % 2 else np.nan})
            else:  # values a failed run must never contribute, were they there
                row.update({"rms_platform_error_mm": 1e9, "max_voltage_V": -1e9})
            rows.append(row)
    return _runs(rows)


def test_quantiles_match_numpy_over_the_ok_runs(random_study, random_runs):
    s = summarize(random_study, random_runs)
    for law in ("NONSYNC", "SYNC2"):
        ok = random_runs[(random_runs.law == law) & (random_runs.status == "ok")]
        for c in METRIC_COLUMNS:
            v = ok[c].to_numpy(float)
            got = s["laws"][law]["metrics"][c]
            assert got["count"] == np.isfinite(v).sum()
            assert_allclose(got["mean"], np.nanmean(v), rtol=1e-12)
            assert_allclose(got["std"], np.nanstd(v, ddof=1), rtol=1e-12)
            assert_allclose(got["min"], np.nanmin(v), rtol=1e-12)
            assert_allclose(got["max"], np.nanmax(v), rtol=1e-12)
            for name, q in (("q05", 0.05), ("q25", 0.25), ("median", 0.5), ("q75", 0.75),
                            ("q95", 0.95)):
                assert_allclose(got[name], np.nanquantile(v, q), rtol=1e-12)


def test_an_all_nan_column_gives_none_and_the_json_has_no_nan(random_study, random_runs):
    runs = random_runs.copy()
    runs["energy_J"] = np.nan
    runs.loc[0, "max_voltage_V"] = np.inf  # a non-finite value is no value either
    s = summarize(random_study, runs)
    assert s["laws"]["SYNC2"]["metrics"]["energy_J"] == {
        "mean": None, "std": None, "min": None, "q05": None, "q25": None, "median": None,
        "q75": None, "q95": None, "max": None, "count": 0}
    assert s["laws"]["NONSYNC"]["metrics"]["max_voltage_V"]["count"] == 5
    text = json.dumps(s, allow_nan=False)
    assert "NaN" not in text and "Infinity" not in text


def test_one_value_has_no_standard_deviation():
    assert metric_stats([2.0, np.nan])["std"] is None
    assert metric_stats([2.0, np.nan])["median"] == 2.0


def test_success_rate_counts(random_study, random_runs):
    s = summarize(random_study, random_runs)
    assert s["n_runs"] == 16 and s["n_draws"] == 8
    assert {k: s["laws"]["NONSYNC"][k] for k in ("runs", "ok", "diverged", "error")} == {
        "runs": 8, "ok": 6, "diverged": 1, "error": 1}
    assert s["laws"]["NONSYNC"]["success_rate"] == 6 / 8
    assert s["laws"]["SYNC2"]["success_rate"] == 7 / 8
    assert "stability" not in s and "sobol" not in s


# --------------------------------------------------------------------------- grid boundary

J_AXIS = (0.8, 1.0, 1.25)
KB_AXIS = (0.9, 0.95, 1.0, 1.05, 1.1)


def _grid_runs(status_fn, laws=("NONSYNC",), drop=()):
    """Runs on the J x Kb grid (first axis slowest, as draws() orders a grid), in a
    shuffled order; ``status_fn(law, J, Kb)`` gives the status; ``drop``: (law, J, Kb)
    points without a run."""
    rows = []
    for law in laws:
        for i, (j, kb) in enumerate((j, kb) for j in J_AXIS for kb in KB_AXIS):
            if (law, j, kb) in drop:
                continue
            s = status_fn(law, j, kb)
            rows.append({"run_id": i, "law": law, "mismatch.J": j, "mismatch.Kb": kb,
                         "status": s, "error": "" if s == "ok" else "diverged",
                         "rms_platform_error_mm": 1.0 if s == "ok" else np.nan})
    return _runs(rows).sample(frac=1.0, random_state=0).reset_index(drop=True)


def _grid_study(laws=("NONSYNC",), case="1"):
    return FakeStudy("grid", laws, (FakeVary("mismatch.J", grid=J_AXIS),
                                    FakeVary("mismatch.Kb", grid=KB_AXIS)),
                     n=len(J_AXIS) * len(KB_AXIS), case=case)


def test_a_known_2d_status_boundary_gives_its_points_and_brackets():
    # ok from Kb 0.95 up at J 0.8, from 1.0 at J 1.0; at J 1.25 an unstable island at 1.05
    def status(law, j, kb):
        if j == 0.8:
            return "ok" if kb >= 0.95 else "diverged"
        if j == 1.0:
            return "ok" if kb >= 1.0 else "error"
        return "diverged" if np.isclose(kb, 1.05) else "ok"

    study = _grid_study()
    b = grid_boundary(study, grid_status(study, _grid_runs(status), "NONSYNC"))
    assert b == [
        {"fixed": {"mismatch.J": 0.8}, "value": 0.925, "bracket": [0.9, 0.95],
         "stable_side": "high"},
        {"fixed": {"mismatch.J": 1.0}, "value": 0.975, "bracket": [0.95, 1.0],
         "stable_side": "high"},
        {"fixed": {"mismatch.J": 1.25}, "value": 1.025, "bracket": [1.0, 1.05],
         "stable_side": "low"},
        {"fixed": {"mismatch.J": 1.25}, "value": (1.05 + 1.1) / 2, "bracket": [1.05, 1.1],
         "stable_side": "high"},
    ]


def test_a_missing_grid_point_makes_no_boundary_next_to_it():
    study = _grid_study()
    runs = _grid_runs(lambda law, j, kb: "ok" if kb >= 1.0 else "diverged",
                      drop={("NONSYNC", 1.0, 0.95), ("NONSYNC", 1.0, 1.0)})
    status = grid_status(study, runs, "NONSYNC")
    assert status[1].tolist() == [0, -1, -1, 1, 1]
    b = grid_boundary(study, status)
    assert [p["fixed"]["mismatch.J"] for p in b] == [0.8, 1.25]
    assert all(p["value"] == 0.975 for p in b)


def test_a_1d_grid_lists_its_boundary_points():
    study = FakeStudy("grid", ("SYNC2",), (FakeVary("mismatch.Kb", grid=KB_AXIS),), n=5)
    runs = _runs([{"run_id": i, "law": "SYNC2", "mismatch.Kb": kb,
                   "status": "ok" if 0.95 <= kb <= 1.05 else "diverged"}
                  for i, kb in enumerate(KB_AXIS)])
    s = summarize(study, runs)
    assert s["stability"]["SYNC2"] == {"axes": ["mismatch.Kb"], "boundary": [
        {"fixed": {}, "value": 0.925, "bracket": [0.9, 0.95], "stable_side": "high"},
        {"fixed": {}, "value": (1.05 + 1.1) / 2, "bracket": [1.05, 1.1],
         "stable_side": "low"}]}
    assert "analytic_boundary" not in s  # no NONSYNC among the laws


def test_a_run_off_the_grid_is_an_error():
    study = _grid_study()
    runs = _grid_runs(lambda law, j, kb: "ok")
    runs.loc[3, "mismatch.Kb"] = 0.97
    with pytest.raises(ValueError, match="mismatch.Kb = 0.97 is not a grid value"):
        grid_status(study, runs, "NONSYNC")


# --------------------------------------------------------------------------- the SMC limit

def _independent_kb_limit(motor, j_factor, dt=0.01, K=10.0, C=2.0):
    """The lower Kb limit of the ZOH-sampled SMC loop written out from eqs. (5), (6), (12)
    (di/dt neglected) and bisected on the largest |eigenvalue| to 1e-12."""
    m = motor
    G = m.Ra * m.J / m.Kt
    alpha = (m.Ra * m.b + m.Kb * m.Kt) / (m.Ra * m.J)
    F = G * np.array([-K * C, alpha - C - K, 0.0])

    def radius(kb_factor):
        J, Kb = m.J * j_factor, m.Kb * kb_factor
        A = np.array([[0, 1, 0], [0, -m.b / J, m.Kt / J], [0, -Kb / m.La, -m.Ra / m.La]])
        B = np.array([0, 0, 1 / m.La])
        M = np.zeros((4, 4))
        M[:3, :3], M[:3, 3] = A, B
        E = expm(M * dt)  # the zero-order hold: [[Ad, Bd], [0, 1]]
        Phi = E[:3, :3] + np.outer(E[:3, 3], F)
        return np.max(np.abs(np.linalg.eigvals(Phi)))

    lo, hi = 0.9, 1.0  # unstable at 0.9, stable at the nominal
    assert radius(lo) > 1 > radius(hi)
    while hi - lo > 1e-12:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if radius(mid) > 1 else (lo, mid)
    return 0.5 * (lo + hi)


def test_the_limit_with_j_nominal_is_the_sweeps_kb_limit():
    params = RobotParams.paper()
    sweep = mismatch_sweep(params)["Kb"]["sampled_stable_limits"][0]
    assert_allclose(sweep, 0.98226, atol=5e-6)  # the paper's dt 0.01 s
    same = mismatch_stability_limits(params, "Kb", {"J": 1.0}, lo=0.5, hi=2.0)
    assert same["stable_limits"][0] == sweep  # the same scan and bisection
    narrow = mismatch_stability_limits(params, "Kb", {"J": 1.0}, lo=0.9, hi=1.1, n=7)
    assert_allclose(narrow["stable_limits"][0], sweep, rtol=LIMIT_RTOL)
    assert narrow["stable_limits"][1] is None and not narrow["all_stable"]
    assert narrow["stable_range"] == [narrow["stable_limits"][0], 1.1]


def test_a_heavier_true_motor_moves_the_kb_limit_as_the_eigenvalues_say():
    params = RobotParams.paper()
    js = (1.0, 1.2, 2.0)
    got = [mismatch_stability_limits(params, "Kb", {"J": j}, lo=0.9, hi=1.1, rtol=1e-10)
           ["stable_limits"][0] for j in js]
    ref = [_independent_kb_limit(params.motor, j) for j in js]
    assert_allclose(got, ref, rtol=0, atol=1e-9)
    # the eigenvalues say: a heavier true rotor leaves less room below the nominal Kb
    # (by 3.6e-5 at J x 2: below the sweep's LIMIT_RTOL, hence the tight tolerance here)
    assert np.all(np.diff(ref) > 5e-6) and np.all(np.diff(got) > 5e-6)
    # and the sweep's tolerance is what it says
    loose = mismatch_stability_limits(params, "Kb", {"J": 2.0}, lo=0.9, hi=1.1)
    assert_allclose(loose["stable_limits"][0], ref[2], rtol=LIMIT_RTOL)


def test_the_limit_rejects_bad_input():
    params = RobotParams.paper()
    with pytest.raises(ValueError, match="'Q'"):
        mismatch_stability_limits(params, "Q")
    with pytest.raises(ValueError, match="factors must be > 0"):
        mismatch_stability_limits(params, "Kb", {"J": 0.0})
    with pytest.raises(ValueError, match="both swept and fixed"):
        mismatch_stability_limits(params, "Kb", {"Kb": 1.0})


@pytest.fixture(scope="module")
def kb_limits():
    params = RobotParams.paper()
    return {j: mismatch_stability_limits(params, "Kb", {"J": j}, lo=0.9, hi=1.1,
                                         n=ANALYTIC_SCAN_POINTS, rtol=ANALYTIC_RTOL)
            ["stable_limits"][0]
            for j in J_AXIS}


@pytest.fixture(scope="module")
def grid_case(kb_limits):
    """NONSYNC stable where the loop analysis says, SYNC2 from Kb 1.0 up."""
    def status(law, j, kb):
        limit = kb_limits[j] if law == "NONSYNC" else 0.99
        return "ok" if kb > limit else "diverged"

    study = _grid_study(("NONSYNC", "SYNC2"))
    runs = _grid_runs(status, laws=study.laws)
    return study, runs, summarize(study, runs)


def test_the_analytic_boundary_brackets_the_runs_boundary(grid_case, kb_limits):
    study, runs, s = grid_case
    a = s["analytic_boundary"]
    assert a["axes"] == ["mismatch.J", "mismatch.Kb"] and a["dt_s"] == 0.01
    assert a["range"] == [0.9, 1.1] and a["base_mismatch"] == {}
    for g, b in zip(a["at_grid"], s["stability"]["NONSYNC"]["boundary"], strict=True):
        assert g["fixed"] == b["fixed"]
        assert g["boundaries"] == [kb_limits[g["fixed"]["mismatch.J"]]]
        assert b["bracket"] == [0.95, 1.0]
    assert set(J_AXIS) <= set(a["curve"]["x"]) and len(a["curve"]["x"]) >= ANALYTIC_FINE_POINTS
    assert all(len(b) == 1 for b in a["curve"]["boundaries"])


def test_the_analytic_boundary_carries_the_base_scenarios_mismatch():
    s = summarize(_grid_study(case="4"), _grid_runs(lambda law, j, kb: "ok"))
    a = s["analytic_boundary"]
    assert a["base_mismatch"] == {"Kt": 0.8, "Ra": 1.2}  # case 4; J is an axis
    params = RobotParams.paper()
    want = mismatch_stability_limits(params, "Kb", {"Kt": 0.8, "Ra": 1.2, "J": 1.0},
                                     lo=0.9, hi=1.1, n=ANALYTIC_SCAN_POINTS,
                                     rtol=ANALYTIC_RTOL)
    assert a["at_grid"][1]["boundaries"] == want["boundaries"]


def test_no_analytic_boundary_off_the_motor_factors():
    study = FakeStudy("grid", ("NONSYNC",), (FakeVary("mismatch.J", grid=J_AXIS),
                                             FakeVary("control.smc.K", grid=(5.0, 10.0))),
                      n=6)
    runs = _runs([{"run_id": i, "law": "NONSYNC", "mismatch.J": j, "control.smc.K": k,
                   "status": "ok"} for i, (j, k) in
                  enumerate((j, k) for j in J_AXIS for k in (5.0, 10.0))])
    assert "analytic_boundary" not in summarize(study, runs)


# --------------------------------------------------------------------------- Sobol

def test_sobol_reads_the_outputs_in_draw_order_and_says_why_not():
    vary = (FakeVary("mismatch.J", distribution="uniform", params={"low": 0.9, "high": 1.1}),)
    study = FakeStudy("saltelli", ("NONSYNC", "SYNC2"), vary, n=2, metrics=None)
    n_draws = 2 * (1 + 2)
    rows = []
    for law in study.laws:
        for i in range(n_draws):
            failed = law == "SYNC2" and i == 4
            rows.append({"run_id": i, "law": law, "status": "diverged" if failed else "ok",
                         "rms_platform_error_mm": np.nan if failed else 10.0 * i,
                         "energy_J": 5.0, "time_to_band_s": np.nan if i == 1 else 1.0})
    runs = _runs(rows).sample(frac=1.0, random_state=2)
    seen = []

    def fake(v, n, y, seed):
        if set(y.tolist()) == {0.0, 1.0}:
            raise ValueError("refused")
        seen.append((v, n, y.tolist(), seed))
        return {"mismatch.J": {"S1": 0.5, "S1_conf": 0.1, "ST": 0.6, "ST_conf": 0.1}}

    runs["max_voltage_V"] = 0.0 + runs["run_id"] % 2
    out = _sobol_summary(study, runs, ["rms_platform_error_mm", "energy_J",
                                       "time_to_band_s", "max_voltage_V"], fake)
    assert seen == [(vary, 2, [0.0, 10.0, 20.0, 30.0, 40.0, 50.0], 0)]
    assert out["NONSYNC"]["rms_platform_error_mm"]["mismatch.J"]["S1"] == 0.5
    assert "same in every run" in out["NONSYNC"]["energy_J"]["unavailable"]
    assert out["NONSYNC"]["time_to_band_s"] == {
        "unavailable": "time_to_band_s has no value in 1 of 6 runs of NONSYNC (the metric "
                       "was None)"}
    assert out["NONSYNC"]["max_voltage_V"] == {"unavailable": "refused"}
    assert out["SYNC2"]["rms_platform_error_mm"] == {
        "unavailable": "1 of 6 runs of SYNC2 failed (status not ok)"}


@pytest.mark.skipif(importlib.util.find_spec("rrr_analysis.study.sobol") is None,
                    reason="rrr_analysis.study.sobol (sobol_indices) is not in this tree yet")
def test_sobol_indices_of_a_saltelli_table():
    from SALib.analyze import sobol as salib_sobol
    from SALib.sample import sobol as salib_sample

    d, n = 2, 64
    problem = {"num_vars": d, "names": ["a", "b"], "bounds": [[0, 1]] * d}
    u = salib_sample.sample(problem, n, calc_second_order=False, seed=0)
    vary = tuple(FakeVary(k, distribution="uniform", params={"low": 0.0, "high": 1.0})
                 for k in ("mismatch.J", "mismatch.Kb"))
    study = FakeStudy("saltelli", ("NONSYNC",), vary, n=n, metrics=("energy_J",))
    y = 4 * u[:, 0] + u[:, 1] ** 2
    runs = _runs([{"run_id": i, "law": "NONSYNC", "mismatch.J": u[i, 0],
                   "mismatch.Kb": u[i, 1], "status": "ok", "energy_J": y[i]}
                  for i in range(len(y))])
    got = summarize(study, runs)["sobol"]["NONSYNC"]["energy_J"]
    want = salib_sobol.analyze(problem, y, calc_second_order=False, seed=0)
    # the first-order indices do not depend on the resampling of the intervals
    assert_allclose([got[k]["S1"] for k in study.keys], want["S1"], rtol=1e-9)
    assert got["mismatch.J"]["ST"] > got["mismatch.Kb"]["ST"]
    json.dumps(summarize(study, runs), allow_nan=False)


# --------------------------------------------------------------------------- figures, page

def _colours(png):
    import matplotlib.image

    img = matplotlib.image.imread(png)
    return len(np.unique(img[..., :3].reshape(-1, 3), axis=0))


def test_figures_of_a_grid_are_written_and_drawn(grid_case, tmp_path):
    from rrr_analysis.study.figures import write_figures

    study, runs, s = grid_case
    names = write_figures(study, runs, s, tmp_path / "fig")
    stems = {n.rsplit(".", 1)[0] for n in names}
    assert stems == {"distributions", "stability_NONSYNC", "stability_SYNC2"}
    assert sorted(names) == sorted(f"{t}.{e}" for t in stems for e in ("png", "svg"))
    for stem in stems:
        assert _colours(tmp_path / "fig" / f"{stem}.png") > 10
    svg = (tmp_path / "fig" / "stability_NONSYNC.svg").read_text()
    for label in ("mismatch.J", "mismatch.Kb", "sampled SMC loop", "diverged", "ok"):
        assert label in svg
    assert "sampled SMC loop" not in (tmp_path / "fig" / "stability_SYNC2.svg").read_text()
    svg = (tmp_path / "fig" / "distributions.svg").read_text()
    for label in ("success rate (%)", "RMS platform error (mm)", "NONSYNC", "SYNC2"):
        assert label in svg


def test_a_sobol_figure_shows_both_indices(tmp_path):
    from rrr_analysis.study.figures import write_figures

    vary = (FakeVary("mismatch.J", distribution="uniform", params={"low": 0.9, "high": 1.1}),
            FakeVary("mismatch.Kb", distribution="uniform", params={"low": 0.9, "high": 1.1}))
    study = FakeStudy("saltelli", ("NONSYNC",), vary, n=2)
    runs = _runs([{"run_id": i, "law": "NONSYNC", "mismatch.J": 1.0, "mismatch.Kb": 1.0,
                   "status": "ok", "energy_J": float(i)} for i in range(8)])
    s = summarize(study, runs)
    idx = {"S1": 0.6, "S1_conf": 0.1, "ST": 0.7, "ST_conf": 0.15}
    s["sobol"] = {"NONSYNC": {"energy_J": {"mismatch.J": idx, "mismatch.Kb": idx},
                              "max_voltage_V": {"unavailable": "2 runs failed"}}}
    names = write_figures(study, runs, s, tmp_path)
    assert "sobol_NONSYNC.svg" in names
    svg = (tmp_path / "sobol_NONSYNC.svg").read_text()
    for label in ("S1", "ST", "mismatch.Kb", "Sobol index", "2 runs failed"):
        assert label in svg
    assert _colours(tmp_path / "sobol_NONSYNC.png") > 10


def test_the_page_is_self_contained_and_has_the_numbers(grid_case, tmp_path, kb_limits):
    from rrr_analysis.study.figures import write_figures
    from rrr_analysis.study.html import write_html

    study, runs, s = grid_case
    names = write_figures(study, runs, s, tmp_path)
    # a PNG without its SVG is embedded as a data URI
    (tmp_path / "stability_SYNC2.svg").unlink()
    names = [n for n in names if n != "stability_SYNC2.svg"]
    write_html(study, runs, s, names, tmp_path / "study.html")
    html = (tmp_path / "study.html").read_text(encoding="utf-8")
    assert "http://" not in html and "https://" not in html
    sources = re.findall(r"""\bsrc\s*=\s*["']([^"']*)""", html)
    assert sources and all(src.startswith("data:image/png;base64,") for src in sources)
    assert not re.search(r"<link|<script|@import|url\((?!#)", html)  # url(#id): in-page
    assert re.findall(r"\bhref\s*=\s*\"([^\"]*)", html) and all(
        h.startswith("#") for h in re.findall(r"\bhref\s*=\s*\"([^\"]*)", html))
    assert html.count("<svg") == 2  # distributions, stability_NONSYNC
    for text in ("A test study", "NONSYNC", "SYNC2", "mismatch.Kb", "0.975", "[0.95, 1]",
                 "Sampled SMC loop", "border-collapse"):
        assert text in html
    for limit in kb_limits.values():
        assert f"{limit:.6g}" in html
    assert "Failed runs by reason" in html


def test_the_page_of_a_random_study(random_study, random_runs, tmp_path):
    from rrr_analysis.study.figures import write_figures
    from rrr_analysis.study.html import write_html

    s = summarize(random_study, random_runs)
    names = write_figures(random_study, random_runs, s, tmp_path)
    assert names == ["distributions.png", "distributions.svg"]
    write_html(random_study, random_runs, s, names, tmp_path / "study.html")
    html = (tmp_path / "study.html").read_text(encoding="utf-8")
    for text in ("uniform", "low = 0.9", "integers", "75.0 %", "87.5 %", "diverged at t = 1 s",
                 "rms_platform_error_mm"):
        assert text in html
    assert "Stability boundary" not in html and "Sobol" not in html


def test_the_smc_module_lists_the_new_function():
    import rrr_analysis.analysis.smc as smc

    assert "mismatch_stability_limits" in smc.__all__


def test_list_metrics_are_their_three_columns_in_the_studys_order():
    from rrr_analysis.simulation import METRICS
    from rrr_analysis.study.summary import metric_columns

    study = FakeStudy("random", ("NONSYNC",), (), n=1,
                      metrics=("max_voltage_V", "rms_tracking_error_rad"))
    runs = pd.DataFrame(columns=["run_id", "law", "status", "error", "energy_J",
                                 "rms_tracking_error_rad_1", "rms_tracking_error_rad_2",
                                 "rms_tracking_error_rad_3", "max_voltage_V"])
    assert metric_columns(study, runs) == ["max_voltage_V", "rms_tracking_error_rad_1",
                                           "rms_tracking_error_rad_2",
                                           "rms_tracking_error_rad_3"]
    every = dataclasses.replace(study, metrics=None)
    # METRICS' order: the tracking errors, then the voltage, then the energy
    assert METRICS.index("rms_tracking_error_rad") < METRICS.index("max_voltage_V") \
        < METRICS.index("energy_J")
    assert metric_columns(every, runs) == ["rms_tracking_error_rad_1",
                                           "rms_tracking_error_rad_2",
                                           "rms_tracking_error_rad_3", "max_voltage_V",
                                           "energy_J"]


def test_failed_runs_are_grouped_by_their_reason_not_their_numbers():
    from rrr_analysis.study.html import _failures

    runs = pd.DataFrame({
        "law": ["A", "A", "A", "A", "B"],
        "status": ["diverged", "diverged", "error", "ok", "diverged"],
        "error": ["diverged at t = 1.2 s: angles [1.5, -2.25e-3]",
                  "diverged at t = 3 s: angles [0.7, 4]",
                  "mismatch.J = -0.1: must be > 0", "", "diverged at t = 1.2 s: angles [1, 2]"]})
    rows = _failures(runs).rows
    assert [(r[0], r[1], r[3]) for r in rows] == [("A", "diverged", "2"), ("A", "error", "1"),
                                                  ("B", "diverged", "1")]
    assert rows[0][2] == "diverged at t = 1.2 s: angles [1.5, -2.25e-3]"  # the first, whole
