"""The study figures (rrr_analysis.study.figures) draw what the runs table says: the grid
cells' statuses and edges, the runs' boundary, the success rates and medians, and nothing
where there is nothing to show.  The runs tables are built by hand, so every drawn value is
known in advance."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

pd = pytest.importorskip("pandas")

from test_study_outputs import FakeStudy, FakeVary, _runs  # noqa: E402

from rrr_analysis.study.figures import (  # noqa: E402
    _edges,
    fig_distributions,
    fig_sobol,
    fig_stability,
    study_figures,
)
from rrr_analysis.study.summary import STATUSES, summarize  # noqa: E402


@pytest.mark.parametrize("values, edges", [
    ([1.0], [0.95, 1.05]),  # one value: +-5 %
    ([0.0], [-0.5, 0.5]),  # one value at zero: +-0.5
    ([-2.0], [-2.1, -1.9]),  # +-5 % of its magnitude
    ([0.9, 1.0, 1.2], [0.85, 0.95, 1.1, 1.3]),  # midpoints, half a spacing beyond the ends
])
def test_grid_cells_are_centred_on_the_values(values, edges):
    assert_allclose(_edges(values), edges, rtol=0, atol=1e-12)


# an unsorted 1-D grid: the strip must sort it, status by value
KB = (1.1, 0.9, 1.0, 0.95, 1.05)
STATUS = {0.9: "diverged", 0.95: "ok", 1.0: "ok", 1.05: "error", 1.1: "diverged"}


def _strip_case():
    study = FakeStudy("grid", ("SYNC2",), (FakeVary("mismatch.Kb", grid=KB),), n=5)
    runs = _runs([{"run_id": i, "law": "SYNC2", "mismatch.Kb": kb, "status": STATUS[kb]}
                  for i, kb in enumerate(KB)])
    return study, runs, summarize(study, runs)


def test_an_unsorted_grid_axis_brackets_neighbouring_values():
    """Grid values are kept as given (1.1, 0.9, 1.0, 0.95, 1.05): the boundary is between
    neighbours in value, ok from 0.95 to 1.0, so at 0.925 and 1.025 (it was between
    neighbours in the given order, 0.95 and 1.0, before the fix)."""
    _, _, s = _strip_case()
    assert s["stability"]["SYNC2"]["boundary"] == [
        {"fixed": {}, "value": 0.925, "bracket": [0.9, 0.95], "stable_side": "high"},
        {"fixed": {}, "value": 1.025, "bracket": [1.0, 1.05], "stable_side": "low"}]


def test_a_1d_grid_is_a_strip_of_the_statuses_in_value_order_with_the_boundary():
    study, runs, s = _strip_case()
    fig = fig_stability(study, runs, s, "SYNC2")
    (ax,) = [a for a in fig.axes if a.get_visible()]
    (mesh,) = ax.collections[:1]
    want = [STATUSES.index(STATUS[kb]) for kb in sorted(KB)]
    assert_allclose(np.asarray(mesh.get_array()).ravel(), want)
    xs = np.unique(mesh.get_coordinates()[..., 0])
    assert_allclose(xs, [0.875, 0.925, 0.975, 1.025, 1.075, 1.125], atol=1e-12)
    # the ok runs are 0.95..1.0: boundaries at the midpoints 0.925 and 1.025
    dashed = sorted(line.get_xdata()[0] for line in ax.lines if line.get_linestyle() == "--")
    assert_allclose(dashed, [0.925, 1.025], atol=1e-12)
    assert ax.get_xlabel() == "mismatch.Kb"
    assert ax.get_title() == "SYNC2: run status over mismatch.Kb"
    legend = {t.get_text() for t in fig.legends[0].get_texts()}
    assert legend == {"ok", "diverged", "error", "boundary of the runs (bracket)"}


def test_three_axes_give_one_map_per_value_of_the_first():
    """A 3-D grid (J, Kb, seed-like 'mismatch.b'): a panel per J, titled with it, each
    showing that J's statuses (ok only where Kb >= 1.0 and J = 1.0)."""
    J, KB2, B = (0.9, 1.0), (0.95, 1.0, 1.05), (0.5, 1.5)
    vary = (FakeVary("mismatch.J", grid=J), FakeVary("mismatch.Kb", grid=KB2),
            FakeVary("mismatch.b", grid=B))
    study = FakeStudy("grid", ("SYNC2",), vary, n=12)
    rows, i = [], 0
    for j in J:
        for kb in KB2:
            for b in B:
                ok = j == 1.0 and kb >= 1.0
                rows.append({"run_id": i, "law": "SYNC2", "mismatch.J": j, "mismatch.Kb": kb,
                             "mismatch.b": b, "status": "ok" if ok else "diverged"})
                i += 1
    runs = _runs(rows)
    fig = fig_stability(study, runs, summarize(study, runs), "SYNC2")
    panels = [a for a in fig.axes if a.get_visible()]
    assert [a.get_title() for a in panels] == ["mismatch.J = 0.9", "mismatch.J = 1"]
    for ax, j in zip(panels, J, strict=True):
        codes = np.asarray(ax.collections[0].get_array()).reshape(len(B), len(KB2))
        want = [[0 if (j == 1.0 and kb >= 1.0) else 1 for kb in KB2] for _ in B]
        assert_allclose(codes, want)
        assert ax.get_xlabel() == "mismatch.Kb" and ax.get_ylabel() == "mismatch.b"


def test_the_success_rates_are_ok_runs_over_runs_per_law():
    """NONSYNC: 3 of 4 ok, SYNC2: none of 2; the medians of the ok runs' RMS error."""
    vary = (FakeVary("mismatch.Kb", distribution="uniform", params={"low": 0.9, "high": 1.1}),)
    study = FakeStudy("random", ("NONSYNC", "SYNC2"), vary, n=4)
    rms = [1.0, 4.0, 2.0, 1e9]
    rows = [{"run_id": i, "law": "NONSYNC", "mismatch.Kb": 1.0,
             "status": "ok" if i < 3 else "diverged", "rms_platform_error_mm": rms[i]}
            for i in range(4)]
    rows += [{"run_id": i, "law": "SYNC2", "mismatch.Kb": 1.0, "status": "error"}
             for i in range(2)]
    runs = _runs(rows)
    fig = fig_distributions(study, runs, summarize(study, runs))
    visible = [a for a in fig.axes if a.get_visible()]
    bars = visible[-1]
    assert bars.get_ylabel() == "success rate (%)"
    heights = [p.get_height() for p in bars.patches]
    assert_allclose(heights, [75.0, 0.0])
    assert [t.get_text() for t in bars.texts] == ["3/4", "0/2"]
    rms_ax = visible[0]
    assert rms_ax.get_ylabel() == "RMS platform error (mm)"
    assert "no ok run" in [t.get_text() for t in rms_ax.texts]  # SYNC2 has none
    drawn = np.concatenate([ln.get_ydata() for ln in rms_ax.lines])
    assert np.median(rms[:3]) in drawn and 1e9 not in drawn  # the failed run is left out


def test_nothing_to_draw_gives_no_figure():
    vary = (FakeVary("mismatch.Kb", distribution="uniform", params={"low": 0.9, "high": 1.1}),)
    random = FakeStudy("random", ("NONSYNC",), vary, n=2)
    runs = _runs([{"run_id": i, "law": "NONSYNC", "mismatch.Kb": 1.0, "status": "ok"}
                  for i in range(2)])
    s = summarize(random, runs)
    assert fig_stability(random, runs, s, "NONSYNC") is None  # not a grid
    assert fig_distributions(FakeStudy("random", (), vary, n=2), runs, s) is None  # no law
    assert fig_sobol(random, s, "NONSYNC") is None  # no indices
    s["sobol"] = {"NONSYNC": {"energy_J": {"unavailable": "2 runs failed"}}}
    assert fig_sobol(random, s, "NONSYNC") is None  # none available
    assert set(study_figures(random, runs, s)) == {"distributions"}


def test_a_law_name_that_is_no_file_name_gets_a_safe_stem():
    study, runs, s = _strip_case()
    runs["law"] = "my law/v2"
    study = FakeStudy("grid", ("my law/v2",), study.vary, n=5)
    assert set(study_figures(study, runs, summarize(study, runs))) == {
        "distributions", "stability_my_law_v2"}


def _as_nonsync(study, runs):
    """Summarize as SYNC2 (no loop analysis, which takes seconds) and name the law NONSYNC,
    for a hand-made analytic boundary."""
    s = summarize(study, runs)
    s["laws"] = {"NONSYNC": s["laws"]["SYNC2"]}
    s["stability"] = {"NONSYNC": s["stability"]["SYNC2"]}
    runs = runs.assign(law="NONSYNC")
    return FakeStudy(study.design, ("NONSYNC",), study.vary, n=study.n), runs, s


def _blue(ax):
    return [ln for ln in ax.lines if ln.get_color() == "tab:blue"]


def test_a_1d_strip_of_nonsync_draws_the_loop_analysis_boundaries():
    study, runs, s = _as_nonsync(*_strip_case()[:2])
    s["analytic_boundary"] = {"dt_s": 0.01, "at_grid": [{"fixed": {},
                                                         "boundaries": [0.93, 1.07]}]}
    fig = fig_stability(study, runs, s, "NONSYNC")
    (ax,) = fig.axes
    assert sorted(ln.get_xdata()[0] for ln in _blue(ax)) == [0.93, 1.07]
    legend = {t.get_text() for t in fig.legends[0].get_texts()}
    assert "sampled SMC loop, dt = 0.01 s" in legend


def test_a_3d_grid_of_nonsync_marks_the_loop_boundaries_of_each_panels_value():
    """Two J panels, Kb across, b up: the analytic boundaries at (Kb, b) marked per J, each
    in its own panel only; a fifth panel slot of the 2 x 3 layout is hidden."""
    J, KB2, B = (0.9, 1.0, 1.1, 1.2), (0.95, 1.05), (0.5, 1.5)
    vary = (FakeVary("mismatch.J", grid=J), FakeVary("mismatch.Kb", grid=KB2),
            FakeVary("mismatch.b", grid=B))
    rows = [{"run_id": i, "law": "SYNC2", "mismatch.J": j, "mismatch.Kb": kb,
             "mismatch.b": b, "status": "ok" if b > 1.0 else "diverged"}
            for i, (j, kb, b) in enumerate((j, kb, b) for j in J for kb in KB2 for b in B)]
    study, runs, s = _as_nonsync(FakeStudy("grid", ("SYNC2",), vary, n=16), _runs(rows))
    s["analytic_boundary"] = {"dt_s": 0.01, "at_grid": [
        {"fixed": {"mismatch.J": j, "mismatch.Kb": kb}, "boundaries": [j * kb]}
        for j in J for kb in KB2]}
    fig = fig_stability(study, runs, s, "NONSYNC")
    panels = [a for a in fig.axes if a.get_visible()]
    assert len(panels) == len(J) and len(fig.axes) == 6  # 2 x 3: two slots hidden
    for ax, j in zip(panels, J, strict=True):
        dots = sorted((float(ln.get_xdata()[0]), float(ln.get_ydata()[0])) for ln in _blue(ax))
        assert_allclose(dots, [(kb, j * kb) for kb in KB2], rtol=0, atol=1e-12)
