"""The report's comparison of every law (``--controllers all``): the selection, the turned
table, the bar chart and the section on whether synchronization coupling helps."""

import copy
import html as html_lib
import json
import re

import numpy as np
import pytest
from numpy.testing import assert_allclose

import rrr_analysis.report.build as B
from rrr_analysis.cli import parse_controllers
from rrr_analysis.controllers import CONTROLLERS, LAWS
from rrr_analysis.errors import ConfigError
from rrr_analysis.report.content import _coupling_section, coupling_findings


def test_all_is_every_registered_comparison_law():
    names = B.check_controllers("all")
    assert names == B.check_controllers(["all"]) == parse_controllers("all")
    assert names[:3] == list(CONTROLLERS)
    assert {"LQR", "SYNC-LQR", "MPC", "SYNC-MPC", "NONSYNC-TUNED"} <= set(names)
    assert all(n in LAWS for n in names)
    assert B.check_controllers(None) == list(CONTROLLERS)  # the default stays the paper's
    with pytest.raises(ConfigError, match=r"unknown controller\(s\) \['LQG'\]"):
        B.check_controllers(["LQR", "LQG"])


def test_the_multibody_only_laws_run_on_the_multibody_cases_of_all():
    """NMPC joins "all" on the multibody plant only; named explicitly, it runs anywhere."""
    every = B.check_controllers("all")
    decoupled = B.case_controllers(every, "decoupled")
    assert B.case_controllers(every, "multibody") == every
    assert not set(B.MULTIBODY_ONLY) & set(decoupled)
    assert decoupled == [n for n in every if n not in B.MULTIBODY_ONLY]
    assert B.case_controllers(["NONSYNC", "NMPC"], "decoupled") == ["NONSYNC", "NMPC"]


def _metrics():
    base = {"rms_platform_error_mm": 2.0, "rms_sync_error_rad": 0.010}
    case = {"LQR": dict(base), "SYNC-LQR": {"rms_platform_error_mm": 1.5,
                                            "rms_sync_error_rad": 0.004},
            "MPC": dict(base), "SYNC-MPC": {"rms_platform_error_mm": 2.1,
                                            "rms_sync_error_rad": 0.009}}
    other = copy.deepcopy(case)
    other["SYNC-LQR"] = dict(base)
    return {"cases": {"2": case, "3": other},
            "meta": {"settings": {"2": {"plant": "decoupled", "disturbance": {"a": 1},
                                        "mismatch": None},
                                  "3": {"plant": "multibody", "disturbance": None,
                                        "mismatch": {"J": 1.2}}}}}


def test_coupling_findings_are_the_ratios_of_the_twins():
    found = {(f["case"], f["coupled"]): f for f in coupling_findings(_metrics())}
    assert set(found) == {("2", "SYNC-LQR"), ("2", "SYNC-MPC"), ("3", "SYNC-LQR"),
                          ("3", "SYNC-MPC")}
    f = found["2", "SYNC-LQR"]
    assert f["uncoupled"] == "LQR"
    assert f["platform_ratio"] == pytest.approx(0.75)
    assert f["sync_ratio"] == pytest.approx(0.4)
    assert found["2", "SYNC-MPC"]["platform_ratio"] == pytest.approx(1.05)
    assert found["3", "SYNC-MPC"]["conditions"] == "multibody plant, no disturbance, " \
        "model mismatch"


def test_the_coupling_section_says_where_it_helps_and_where_it_hurts():
    (text,) = [p.text for p in _coupling_section(_metrics()).paragraphs]
    helps, hurts = text.split("it rises by more than 1 % in")
    assert "case 2 (decoupled plant, disturbed)" in helps
    assert "case 3" not in helps.split("falls by more than 1 % in")[1]
    assert "case 2" in hurts and "case 3" in hurts  # SYNC-MPC is 5 % worse in both
    assert "40 to 100 %" in text  # sync ratios 0.4 ... 1.0
    # a diverged twin is left out, not compared
    m = _metrics()
    m["cases"]["2"]["LQR"] = {"diverged": "at t = 1 s", "time_s": 1.0}
    assert ("2", "SYNC-LQR") not in {(f["case"], f["coupled"]) for f in coupling_findings(m)}
    # the text names the pairs that ran, and no other
    m2 = _metrics()
    for case in m2["cases"].values():
        del case["MPC"], case["SYNC-MPC"]
    (only,) = [p.text for p in _coupling_section(m2).paragraphs]
    assert "SYNC-LQR is LQR with a cost" in only and "MPC" not in only
    # only the paper's pair: no section (nothing isolates the coupling)
    assert _coupling_section({"cases": {"2": {"NONSYNC": m["cases"]["3"]["LQR"],
                                              "SYNC2": m["cases"]["3"]["LQR"]}}}) is None


def test_a_report_with_many_laws(tmp_path):
    """A short case-1 report with six laws: every run in metrics.json with the energy, one
    table row per law, the comparison figure, the coupling section; the claims are the
    paper's three controllers' alone (not evaluated: SYNC1, SYNC2 missing)."""
    laws = ["NONSYNC", "NONSYNC-TUNED", "LQR", "SYNC-LQR", "MPC", "SYNC-MPC"]
    m = B.build_report(tmp_path, ["1"], laws, ("html",), progress=False, bound=False,
                       overrides={"duration_s": 0.5})
    assert list(m["cases"]["1"]) == laws
    assert all(np.isfinite(m["cases"]["1"][n]["energy_J"]) for n in laws)
    # the comparison figure's bars are labelled with the runs' metrics, law by law (3
    # significant digits), not just drawn
    texts = re.findall(r"<text[^>]*>([^<]*)</text>",
                       (tmp_path / "figures" / "case1_comparison.svg").read_text())
    for label, key, scale in (("RMS platform error (mm)", "rms_platform_error_mm", 1.0),
                              ("RMS sync error (mrad)", "rms_sync_error_rad", 1e3)):
        at = texts.index(label) + 1
        if label.startswith("RMS platform"):
            assert texts[at:at + len(laws)] == laws  # the bars' names, in the laws' order
            at += len(laws)
        drawn = [float(t) for t in texts[at:at + len(laws)]]
        want = [scale * m["cases"]["1"][n][key] for n in laws]
        assert_allclose(drawn, want, rtol=5e-3)
    html = (tmp_path / "report.html").read_text()
    assert "Does synchronization coupling help?" in html
    assert ">SYNC-MPC<" in html and ">RMS sync error (mrad)<" in html
    assert not any(name in c["evidence"] for c in m["claims"] for name in laws[1:])
    saved = json.loads((tmp_path / "metrics.json").read_text())
    assert saved["cases"]["1"]["LQR"]["rms_platform_error_mm"] < \
        saved["cases"]["1"]["NONSYNC"]["rms_platform_error_mm"]
    csv = (tmp_path / "metrics.csv").read_text().splitlines()
    assert "energy_J" in csv[0] and len(csv) == 1 + len(laws)
    # the report says what it compares, and how to rebuild the tuned law
    from rrr_analysis.controllers.tuned import TUNED
    from rrr_analysis.report.content import TITLE_ALL

    assert TITLE_ALL in html_lib.unescape(html)
    assert saved["meta"]["tuned_laws"]["NONSYNC-TUNED"]["best_settings"] == \
        TUNED["NONSYNC"]["best_settings"]
    assert "Tuned laws" in html and f"{TUNED['NONSYNC']['best_settings']['control.smc.K']}" \
        in html
    # without the bound, the turned table has no column of dashes for the ratio
    assert "RMS platform error / the bound" not in html
