"""The page of a study (rrr_analysis.study.html): the tables it lays out hold the summary's
numbers, formatted as stated, and the notes say what is missing.  Summaries are built by
hand, so every cell is known in advance."""

from __future__ import annotations

import base64
import dataclasses
import html as html_lib
import re

import pytest

pd = pytest.importorskip("pandas")

from test_study_outputs import FakeStudy, FakeVary, _runs  # noqa: E402

from rrr_analysis.study.html import write_html  # noqa: E402
from rrr_analysis.study.summary import summarize  # noqa: E402

UNIFORM = {"low": 0.9, "high": 1.1}


def _table(page, caption):
    """The rows (lists of cell texts) of the table with this caption."""
    m = re.search(r"<table><caption>" + re.escape(caption) + r"</caption>(.*?)</table>",
                  page, flags=re.S)
    assert m, f"no table {caption!r}"
    return [[html_lib.unescape(c) for c in re.findall(r"<td[^>]*>(.*?)</td>", row)]
            for row in re.findall(r"<tr>(.*?)</tr>", m.group(1), flags=re.S)
            if "<td" in row]


def _page(tmp_path, study, runs, summary, figures=()):
    path = tmp_path / "study.html"
    write_html(study, runs, summary, list(figures), path)
    return path.read_text(encoding="utf-8")


def _ok_runs(n, law="NONSYNC"):
    return _runs([{"run_id": i, "law": law, "mismatch.J": 1.0, "mismatch.Kb": 1.0,
                   "status": "ok", "energy_J": float(i)} for i in range(n)])


def test_sobol_indices_are_tabled_with_their_intervals_and_the_missing_are_named(tmp_path):
    vary = (FakeVary("mismatch.J", distribution="uniform", params=UNIFORM),
            FakeVary("mismatch.Kb", distribution="uniform", params=UNIFORM))
    study = FakeStudy("saltelli", ("NONSYNC",), vary, n=2)
    runs = _ok_runs(8)
    s = summarize(study, runs)
    s["sobol"] = {"NONSYNC": {
        "energy_J": {"mismatch.J": {"S1": 0.6, "S1_conf": 0.1, "ST": 0.7, "ST_conf": 0.15},
                     "mismatch.Kb": {"S1": 0.123456, "S1_conf": None, "ST": 0.2,
                                     "ST_conf": 0.0512}},
        "max_voltage_V": {"unavailable": "2 runs failed"}}}
    page = _page(tmp_path, study, runs, s)
    assert _table(page, "NONSYNC: Sobol indices") == [
        ["energy_J", "mismatch.J", "0.6 ± 0.1", "0.7 ± 0.15"],
        ["", "mismatch.Kb", "0.123 ± –", "0.2 ± 0.051"]]  # 3 digits, 2 for the interval
    assert "NONSYNC, no indices for max_voltage_V: 2 runs failed" in page


def test_the_declaration_lists_the_overrides_and_no_failures_table_when_all_ran(tmp_path):
    vary = (FakeVary("mismatch.Kb", distribution="uniform", params=UNIFORM),)
    study = FakeStudy("random", ("NONSYNC",), vary, n=3,
                      overrides={"duration_s": 0.5, "control.smc.K": 20})
    runs = _ok_runs(3)
    page = _page(tmp_path, study, runs, summarize(study, runs))
    assert "<dt>overrides</dt><dd>duration_s = 0.5, control.smc.K = 20</dd>" in page
    assert "Failed runs by reason" not in page
    assert 'id="sobol"' not in page and 'id="stability"' not in page  # nothing to show


def test_a_grid_law_without_a_status_change_gets_a_note_not_an_empty_table(tmp_path):
    study = FakeStudy("grid", ("SYNC2",), (FakeVary("mismatch.Kb", grid=(0.9, 1.0, 1.1)),),
                      n=3)
    runs = _runs([{"run_id": i, "law": "SYNC2", "mismatch.Kb": kb, "status": "ok"}
                  for i, kb in enumerate((0.9, 1.0, 1.1))])
    page = _page(tmp_path, study, runs, summarize(study, runs))
    assert "SYNC2: no change of status along mismatch.Kb on the grid." in page
    assert "SYNC2: where the runs stop being ok" not in page


def test_the_loop_analysis_column_says_whether_it_is_in_the_bracket(tmp_path):
    """A hand-made analytic boundary: at J = 0.8 the loop's 0.93 is in the runs' bracket
    [0.9, 0.95], at J = 1.0 its 1.2 is not, at J = 1.25 it has none (a dash); the plant
    is multibody, so the page says the analysis is an approximation."""
    J, KB = (0.8, 1.0, 1.25), (0.9, 0.95, 1.0)
    study = FakeStudy("grid", ("NONSYNC",), (FakeVary("mismatch.J", grid=J),
                                             FakeVary("mismatch.Kb", grid=KB)), n=9)
    runs = _runs([{"run_id": 3 * a + b, "law": "SYNC2", "mismatch.J": j, "mismatch.Kb": kb,
                   "status": "ok" if kb >= 0.95 else "diverged"}
                  for a, j in enumerate(J) for b, kb in enumerate(KB)])
    # summarized as SYNC2 (no loop analysis, which takes seconds), then named NONSYNC
    s = summarize(dataclasses.replace(study, laws=("SYNC2",)), runs)
    s["laws"] = {"NONSYNC": s["laws"]["SYNC2"]}
    s["stability"] = {"NONSYNC": s["stability"]["SYNC2"]}
    runs["law"] = "NONSYNC"
    s["analytic_boundary"] = {
        "axes": ["mismatch.J", "mismatch.Kb"], "dt_s": 0.01, "range": [0.9, 1.0],
        "base_mismatch": {"b": 2.0}, "plant": "multibody",
        "at_grid": [{"fixed": {"mismatch.J": 0.8}, "boundaries": [0.93, 0.5],
                     "stable_limits": [0.93, 1.0]},
                    {"fixed": {"mismatch.J": 1.0}, "boundaries": [1.2],
                     "stable_limits": [1.2, 1.0]}],
        "curve": {"x": list(J), "boundaries": [[0.93], [1.2], []]}}
    page = _page(tmp_path, study, runs, s)
    assert _table(page, "NONSYNC: where the runs stop being ok along mismatch.Kb") == [
        ["0.8", "0.925", "[0.9, 0.95]", "high", "0.93", "yes"],
        ["1", "0.925", "[0.9, 0.95]", "high", "1.2", "no"],
        ["1.25", "0.925", "[0.9, 0.95]", "high", "–", "–"]]
    caption = ("Sampled SMC loop (NONSYNC), dt = 0.01 s, mismatch.Kb over [0.9, 1]; other "
               "motor factors of the base scenario: b x 2")
    assert _table(page, caption) == [["0.8", "0.93, 0.5", "0.93", "1"],
                                     ["1", "1.2", "1.2", "1"]]
    assert "The base scenario's plant is multibody" in html_lib.unescape(page)


def test_a_png_without_an_svg_is_embedded_as_its_bytes(tmp_path):
    vary = (FakeVary("mismatch.Kb", distribution="uniform", params=UNIFORM),)
    study = FakeStudy("random", ("NONSYNC",), vary, n=2)
    runs = _ok_runs(2)
    png = b"\x89PNG\r\n\x1a\n not really a picture"
    (tmp_path / "distributions.png").write_bytes(png)
    page = _page(tmp_path, study, runs, summarize(study, runs), ["distributions.png"])
    (data,) = re.findall(r"data:image/png;base64,([A-Za-z0-9+/=]+)", page)
    assert base64.b64decode(data) == png
    assert "Distribution of the key metrics over the ok runs of each law" in page
