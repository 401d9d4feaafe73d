"""``rrr-tune`` in-process (so that coverage counts it): each refusal of bad input is exit
status 2 and one line on stderr naming the option and the reason, written before any work;
the options reach :func:`rrr_analysis.optimal.tune`; the summary's lines, with a case that
diverged; and ``python -m rrr_analysis.cli_tune`` is the same command."""

import contextlib
import io
import json
import runpy
import sys

import pytest

from rrr_analysis import cli
from rrr_analysis.optimal import TuningResult, tuning

K = "control.smc.K"


def run_tune(*args):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            rc = cli.tune_main([str(a) for a in args])
        except SystemExit as exc:  # argparse
            rc = exc.code
    return rc, out.getvalue(), err.getvalue()


@pytest.fixture
def no_search(monkeypatch):
    """No tuning: a call of tune() fails the test (bad input is refused before any work)."""
    def tune(*args, **kwargs):
        raise AssertionError("tune() called for bad input")

    monkeypatch.setattr(tuning, "tune", tune)


@pytest.mark.parametrize("args, message", [
    (["--param", f"{K}:a:2"], f"--param '{K}:a:2': LOW and HIGH must be numbers"),
    (["--param", f"{K}:1:"], f"--param '{K}:1:': LOW and HIGH must be numbers"),
    (["--param", f"{K}:1:inf"], f"--param '{K}:1:inf': LOW and HIGH must be finite"),
    (["--param", f"{K}:nan:2"], f"--param '{K}:nan:2': LOW and HIGH must be finite"),
    (["--param", f"{K}:1:2", "--param", f" {K} :3:4"],
     f"--param ' {K} :3:4': {K} given twice"),
    (["--param", f"{K}:1:2", "--case", ","], "--case ',': no case given (keys such as 2)"),
    (["--param", f"{K}:1:2", "--case", " , ", "--case", ""],
     "--case ' , ,': no case given (keys such as 2)"),
    (["--param", f"{K}:1:2", "--max-evaluations", "0"], "--max-evaluations 0: must be >= 1"),
    (["--param", f"{K}:1:2", "--max-iter=-3"], "--max-iter -3: must be >= 1"),
    (["--param", f"{K}:1:2", "--sync-weight=-1"], "--sync-weight -1.0: must be >= 0"),
    (["--param", f"{K}:1:2", "--voltage-weight=-0.5"], "--voltage-weight -0.5: must be >= 0"),
])
def test_bad_input_is_status_2_and_one_line_naming_it(tmp_path, no_search, args, message):
    out = tmp_path / "o"
    rc, stdout, stderr = run_tune("NONSYNC", *args, "--out", out)
    assert (rc, stdout, stderr) == (2, "", f"rrr-tune: error: {message}\n")
    assert not out.exists()


@pytest.mark.parametrize("args", [["--max-evaluations", "1", "--max-iter", "1"],
                                  ["--sync-weight", "0", "--voltage-weight", "0"]])
def test_the_smallest_allowed_values_are_taken(tmp_path, monkeypatch, args):
    """The limits are inclusive: one evaluation, one iteration and zero weights are valid."""
    seen = {}

    def tune(law, scenarios, bounds, **kwargs):
        seen.update(kwargs)
        return result()

    monkeypatch.setattr(tuning, "tune", tune)
    rc, _, stderr = run_tune("NONSYNC", "--param", f"{K}:1:2", "--quiet", *args,
                             "--out", tmp_path / "o")
    assert rc == 0, stderr
    names = {"--max-evaluations": "max_evaluations", "--max-iter": "max_iter",
             "--sync-weight": "sync_weight", "--voltage-weight": "voltage_weight"}
    for flag, value in zip(args[::2], args[1::2], strict=True):
        assert seen[names[flag]] == float(value)


def result(**changes):
    """A search's outcome written by hand: the start diverged on case 2, the best settings
    track it; case 4 finishes at both."""
    fields = dict(
        law="NONSYNC", parameters={K: (1.0, 3000.0)}, best_settings={K: 3000.0},
        cost_initial=15000.0, cost_best=12.5, history=[],
        metrics=[{"scenario": "2", "cost": 12.5, "rms_platform_error_mm": 12.04,
                  "rms_sync_error_rad": 0.00425},
                 {"scenario": "4", "cost": 13.0, "rms_platform_error_mm": 12.5,
                  "rms_sync_error_rad": 0.005}],
        metrics_initial=[{"scenario": "2", "cost": 15000.0, "diverged_at_s": 0.5,
                          "diverged": "the pose left the workspace"},
                         {"scenario": "4", "cost": 40.0, "rms_platform_error_mm": 39.5,
                          "rms_sync_error_rad": 0.0051}],
        method="Nelder-Mead", status="converged", success=True, wall_time_s=0.5,
        iterations=3, evaluations=7, start_settings={K: 2000.0}, at_bound=[K],
        scenarios=["2", "4"], cost_weights={"sync_weight": 0.5, "voltage_weight": 2.0},
        notes=["the start was clipped into the bounds"])
    fields.update(changes)
    return TuningResult(**fields)


def test_the_options_reach_tune_and_the_summary_says_which_case_diverged(tmp_path,
                                                                          monkeypatch):
    calls = []

    def tune(law, scenarios, bounds, **kwargs):
        calls.append((law, scenarios, bounds, kwargs))
        return result()

    monkeypatch.setattr(tuning, "tune", tune)
    out = tmp_path / "o"
    rc, stdout, stderr = run_tune(
        "NONSYNC", "--case", "2,4", "--param", f"{K}:1:3000", "--set", f"{K}=2000",
        "--set", "duration_s=0.5", "--method", "Nelder-Mead", "--sync-weight", "0.5",
        "--voltage-weight", "2", "--max-iter", "7", "--max-evaluations", "9", "--out", out)
    assert rc == 0, stderr
    (law, scenarios, bounds, kwargs), = calls
    assert law == "NONSYNC" and bounds == {K: (1.0, 3000.0)}
    assert [sc.key for sc in scenarios] == ["2", "4"]
    assert [(sc.control.smc.K, sc.duration_s) for sc in scenarios] == [(2000.0, 0.5)] * 2
    assert {k: kwargs[k] for k in ("method", "sync_weight", "voltage_weight", "max_iter",
                                   "max_evaluations")} == {
        "method": "Nelder-Mead", "sync_weight": 0.5, "voltage_weight": 2.0, "max_iter": 7,
        "max_evaluations": 9}
    # the costs' column starts after the 27-wide label, whichever label
    assert stdout.splitlines() == [
        "rrr-tune NONSYNC on case 2, 4: Nelder-Mead, converged, 3 iterations, 7 evaluations, "
        "0.50 s",
        "  cost at the --set settings:         15000 (case 2: diverged; case 4: 39.5 mm, "
        "sync 5.1 mrad)",
        "  cost at the best settings:          12.5 (case 2: 12.04 mm, sync 4.25 mrad; "
        "case 4: 12.5 mm, sync 5 mrad)",
        f"  best settings: --set {K}=3000.0 (at a bound: {K})",
        "  note: the start was clipped into the bounds",
        f"wrote tuning.json, tuned.toml in {out.resolve()}/",
    ]
    record = json.loads((out / "tuning.json").read_text())
    assert record["metrics_initial"][0]["diverged_at_s"] == 0.5
    assert record["inputs"]["overrides"] == {K: 2000, "duration_s": 0.5}
    assert record["inputs"]["method"] == "Nelder-Mead"


def test_python_m_cli_tune_is_the_command(monkeypatch, capsys, no_search):
    # run as a fresh __main__, not the module imported already (runpy warns about that)
    monkeypatch.delitem(sys.modules, "rrr_analysis.cli_tune", raising=False)
    monkeypatch.setattr(sys, "argv", ["cli_tune.py", "NONSYNC", "--param", f"{K}:1"])
    with pytest.raises(SystemExit) as done:
        runpy.run_module("rrr_analysis.cli_tune", run_name="__main__")
    assert done.value.code == 2
    assert capsys.readouterr() == ("", f"rrr-tune: error: --param '{K}:1': expected "
                                       "KEY:LOW:HIGH, e.g. control.smc.K:0.1:100\n")
