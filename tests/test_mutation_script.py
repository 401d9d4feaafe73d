"""scripts/mutation.py, the score the README's mutation table is generated from: each
mutmut verdict counted where it belongs, equivalents left out, a module's share only when it
was run in full, and the mutants `run --again` picks."""

import importlib.util
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from test_compile_fallback import gone

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("mutation_script", ROOT / "scripts" / "mutation.py")
M = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(M)

LYAP = "rrr_analysis/analysis/lyapunov.py"
SOBOL = "rrr_analysis/study/sobol.py"
LAWS = "rrr_analysis/controllers/__init__.py"


@pytest.mark.parametrize("name, path", [
    ("rrr_analysis.analysis.lyapunov.x_lyapunov_report__mutmut_3", LYAP),
    ("rrr_analysis.study.sobol.x_sobol_indices__mutmut_12", SOBOL),
    # a package's own functions live in its __init__.py
    ("rrr_analysis.controllers.x_make_law__mutmut_1", LAWS),
    ("rrr_analysis.controllers.xǁPaperLawǁstep__mutmut_7", LAWS),
    ("rrr_analysis.kinematics.inverse.x_ik__mutmut_3", "rrr_analysis/kinematics/inverse.py"),
])
def test_a_mutant_belongs_to_the_module_file_it_was_made_in(name, path):
    assert M.module_of(name) == path


def test_a_name_of_no_module_is_refused():
    with pytest.raises(ValueError, match="no module of the package"):
        M.module_of("numpy.linalg.x_solve__mutmut_1")


def _lyap(i):
    return f"rrr_analysis.analysis.lyapunov.x_lyapunov_report__mutmut_{i}"


def _sobol(i):
    return f"rrr_analysis.study.sobol.x_sobol_indices__mutmut_{i}"


def test_the_score_counts_each_verdict_and_leaves_the_equivalents_out():
    status = {_lyap(1): "killed", _lyap(2): "timeout", _lyap(3): "caught by type check",
              _lyap(4): "survived", _lyap(5): "no tests", _lyap(6): "suspicious",
              _lyap(7): "segfault", _lyap(8): "survived", _lyap(9): "killed",
              _lyap(10): "survived"}
    out = M.tally(status, {_lyap(8): {}}, [LYAP, SOBOL])
    m = out["modules"][LYAP]
    assert (m["total"], m["killed"], m["survived"], m["equivalent"], m["unchecked"]) \
        == (10, 4, 5, 1, 0)
    assert m["complete"] and m["surviving_pct"] == pytest.approx(100 * 5 / 9, abs=0.005)
    # a module with no mutant in the results is not listed
    assert SOBOL not in out["modules"]
    assert (out["complete_modules"], out["core_modules"], out["mutants"],
            out["equivalent"], out["survived"]) == (1, 1, 10, 1, 5)
    assert out["surviving_pct"] == m["surviving_pct"]


def test_a_module_not_run_in_full_has_no_share_and_is_left_out_of_the_total():
    status = {_lyap(1): "killed", _lyap(2): "survived", _lyap(3): "killed",
              _lyap(4): "killed",
              _sobol(1): "killed", _sobol(2): "survived", _sobol(3): "not checked"}
    out = M.tally(status, {}, [LYAP, SOBOL])
    s = out["modules"][SOBOL]
    assert (s["unchecked"], s["complete"], s["surviving_pct"]) == (1, False, None)
    assert (out["complete_modules"], out["core_modules"], out["mutants"]) == (1, 2, 4)
    assert out["surviving_pct"] == 25.0


def test_a_module_changed_since_its_mutants_were_made_is_not_run_in_full():
    """Its verdicts are of the code before the change: it keeps no share until it is run
    again, whatever they say."""
    status = {_lyap(1): "killed", _lyap(2): "survived", _sobol(1): "killed",
              _sobol(2): "survived"}
    out = M.tally(status, {}, [LYAP, SOBOL], changed=lambda path: path == SOBOL)
    s = out["modules"][SOBOL]
    assert (s["unchecked"], s["complete"], s["surviving_pct"]) == (0, False, None)
    assert out["modules"][LYAP]["complete"]
    assert (out["complete_modules"], out["mutants"], out["surviving_pct"]) == (1, 2, 50.0)


def test_a_module_is_changed_when_its_source_is_newer_than_its_mutated_copy(tmp_path,
                                                                            monkeypatch):
    monkeypatch.setattr(M, "ROOT", tmp_path)
    src = tmp_path / "rrr_analysis" / "m.py"
    copy = tmp_path / "mutants" / "rrr_analysis" / "m.py"
    src.parent.mkdir(parents=True)
    src.write_text("x = 1\n")
    assert M._changed("rrr_analysis/m.py")  # no copy yet
    copy.parent.mkdir(parents=True)
    copy.write_text("x = 1\n")
    os.utime(src, (1000, 1000))
    os.utime(copy, (2000, 2000))
    assert not M._changed("rrr_analysis/m.py")
    os.utime(src, (3000, 3000))
    assert M._changed("rrr_analysis/m.py")


def test_the_total_share_is_over_the_mutants_not_the_mean_of_the_modules():
    status = {**{_lyap(i): "killed" for i in range(9)}, _lyap(9): "survived",
              _sobol(0): "survived", _sobol(1): "killed"}
    out = M.tally(status, {}, [LYAP, SOBOL])
    assert out["modules"][LYAP]["surviving_pct"] == 10.0
    assert out["modules"][SOBOL]["surviving_pct"] == 50.0
    assert out["surviving_pct"] == pytest.approx(100 * 2 / 12, abs=0.005)


def test_a_module_of_equivalents_only_has_no_share():
    out = M.tally({_sobol(1): "survived"}, {_sobol(1): {}}, [SOBOL])
    assert out["modules"][SOBOL]["surviving_pct"] is None and out["surviving_pct"] is None


def test_run_again_picks_the_mutants_of_its_modules_that_are_not_killed():
    status = {_lyap(1): "killed", _lyap(2): "survived", _lyap(3): "not checked",
              _lyap(4): "timeout", _lyap(5): "no tests", _sobol(1): "survived"}
    assert M.not_killed(status, [LYAP]) == [_lyap(2), _lyap(3), _lyap(5)]
    assert M.not_killed(status, [LYAP, SOBOL]) == [_lyap(2), _lyap(3), _lyap(5), _sobol(1)]
    assert M.not_killed(status, [LAWS]) == []
    # and the mutants judged equivalent, killed or not, to check that each still survives
    equiv = {_lyap(1): {}, _lyap(2): {}, _sobol(1): {}}
    assert M.to_run_again(status, equiv, [LYAP]) == [_lyap(1), _lyap(2), _lyap(3), _lyap(5)]
    assert M.to_run_again(status, equiv, [SOBOL]) == [_sobol(1)]


def test_run_rest_picks_the_mutants_of_its_modules_not_run_yet_only():
    status = {_lyap(1): "killed", _lyap(2): "survived", _lyap(3): "not checked",
              _lyap(4): "timeout", _lyap(5): "no tests", _lyap(6): "not checked",
              _sobol(1): "not checked"}
    assert M.not_run(status, [LYAP]) == [_lyap(3), _lyap(6)]
    assert M.not_run(status, [LYAP, SOBOL]) == [_lyap(3), _lyap(6), _sobol(1)]
    assert M.not_run(status, [LAWS]) == []


def test_a_resumed_run_hands_mutmut_the_mutants_not_run_and_keeps_the_verdicts_alone(
        tmp_path, monkeypatch):
    path = tmp_path / "verified.json"
    path.write_text(json.dumps({_lyap(1): "survived", _sobol(1): "killed"}))
    monkeypatch.setattr(M, "VERIFIED", path)
    monkeypatch.setattr(M, "_changed", lambda f: False)
    monkeypatch.setattr(M, "results", lambda: {_lyap(1): "survived", _lyap(2): "not checked",
                                               _lyap(3): "killed", _sobol(2): "not checked"})
    seen = []
    monkeypatch.setattr(M, "_call", lambda cmd, **kw: seen.append(cmd) or 0)
    assert M.run([LYAP], rest=True) == 0
    assert seen[0][-1] == _lyap(2) and _lyap(1) not in seen[0] and _sobol(2) not in seen[0]
    # the survivor was not run again: its verdict alone stands
    assert json.loads(path.read_text()) == {_lyap(1): "survived", _sobol(1): "killed"}
    # nothing left to run: mutmut is not started
    monkeypatch.setattr(M, "results", lambda: {_lyap(1): "survived"})
    assert M.run([LYAP], rest=True) == 0 and len(seen) == 1


def test_again_and_rest_together_are_bad_input(capsys, monkeypatch):
    monkeypatch.setattr(M, "run", lambda *a: pytest.fail("mutmut started"))
    with pytest.raises(SystemExit) as exc:
        M.main(["run", "--again", "--rest", LYAP])
    assert exc.value.code == 2 and "--again and --rest" in capsys.readouterr().err


@pytest.mark.parametrize("args", [["run", "rrr_analysis/report"], ["verify", "numpy"],
                                  ["survivors", "rrr_analysis/optimal/figures.py"],
                                  ["check-kills", "rrr_analysis/cli.py"]])
def test_a_module_that_is_not_a_core_one_is_bad_input(args, capsys):
    with pytest.raises(SystemExit) as exc:
        M.main(args)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith(f"mutation: error: {args[1]!r} is not a core module")
    assert err.count("\n") == 1


def test_a_module_is_changed_when_its_source_is_newer_than_its_mutants_or_has_none(
        tmp_path, monkeypatch):
    import os

    monkeypatch.setattr(M, "ROOT", tmp_path)
    for rel in ("rrr_analysis/a.py", "rrr_analysis/b.py", "mutants/rrr_analysis/a.py"):
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text("")
    os.utime(tmp_path / "rrr_analysis/a.py", (1000, 1000))
    os.utime(tmp_path / "mutants/rrr_analysis/a.py", (2000, 2000))
    assert not M._changed("rrr_analysis/a.py")
    assert M._changed("rrr_analysis/b.py")  # never mutated
    os.utime(tmp_path / "rrr_analysis/a.py", (3000, 3000))  # edited since
    assert M._changed("rrr_analysis/a.py")


def _previous():
    """A results.json of an earlier run at abc1234: lyapunov run in full at 9999fff and
    carried since, sobol run in full then (an entry written before entries carried their
    own commit), and law.py not."""
    old = M.tally({**{_lyap(i): "killed" for i in range(7)}, _lyap(7): "survived",
                   _sobol(1): "killed", _sobol(2): "survived",
                   "rrr_analysis.controllers.law.x_f__mutmut_1": "not checked"}, {},
                  [LYAP, SOBOL, "rrr_analysis/controllers/law.py"])
    old["modules"][LYAP]["commit"] = "9999fff"
    return {"commit": "abc1234", **old}


def test_a_module_not_run_now_keeps_its_earlier_score_while_its_source_is_unchanged():
    fresh = M.tally({_lyap(1): "not checked", _sobol(1): "not checked", _sobol(2): "killed",
                     "rrr_analysis.controllers.law.x_f__mutmut_1": "not checked"}, {},
                    [LYAP, SOBOL, "rrr_analysis/controllers/law.py"])
    asked = []

    def unchanged(path, commit):
        asked.append((path, commit))
        return path == LYAP

    out = M.carry(_previous(), fresh, "def5678", unchanged)
    lyap, sobol = out["modules"][LYAP], out["modules"][SOBOL]
    # lyapunov: not run now, unchanged since 9999fff: its score then, and that commit
    assert (lyap["total"], lyap["survived"], lyap["complete"], lyap["commit"]) \
        == (8, 1, True, "9999fff")
    # sobol: changed since, and only partly run now: not complete, measured now
    assert (sobol["complete"], sobol["unchecked"], sobol["commit"]) == (False, 1, "def5678")
    # law.py was never complete, so whether it changed is not asked
    assert sorted(asked) == [(LYAP, "9999fff"), (SOBOL, "abc1234")]
    assert (out["complete_modules"], out["mutants"], out["survived"]) == (1, 8, 1)
    assert out["surviving_pct"] == 12.5


def test_a_module_run_in_full_now_takes_this_run_s_score_and_commit():
    fresh = M.tally({_lyap(1): "killed", _lyap(2): "killed", _sobol(1): "killed"}, {},
                    [LYAP, SOBOL])
    out = M.carry(_previous(), fresh, "def5678", lambda path, commit: True)
    assert {p: (m["total"], m["survived"], m["commit"]) for p, m in out["modules"].items()} \
        == {LYAP: (2, 0, "def5678"), SOBOL: (1, 0, "def5678")}
    assert (out["complete_modules"], out["mutants"], out["surviving_pct"]) == (2, 3, 0.0)
    # with no earlier results every module is this run's
    assert M.carry({}, fresh, "def5678", lambda path, commit: True) == out


def test_a_module_is_unchanged_only_while_its_working_copy_matches_the_commit(
        tmp_path, monkeypatch):
    import subprocess

    def git(*args):
        subprocess.run(["git", "-c", "user.name=t", "-c", "user.email=t@t", *args],
                       cwd=tmp_path, check=True, capture_output=True)

    monkeypatch.setattr(M, "ROOT", tmp_path)
    git("init", "-q")
    (tmp_path / "a.py").write_text("x = 1\n")
    (tmp_path / "b.py").write_text("y = 1\n")
    git("add", ".")
    git("commit", "-q", "-m", "one")
    assert M._unchanged("a.py", "HEAD")
    (tmp_path / "a.py").write_text("x = 2\n")  # edited, not committed
    assert not M._unchanged("a.py", "HEAD") and M._unchanged("b.py", "HEAD")
    assert not M._unchanged("a.py", "0000000")  # a commit git does not know


def test_a_module_is_checked_now_when_any_of_its_mutants_has_a_verdict():
    # a module not run now has only "not checked" mutants, its equivalents included: its
    # entries in the equivalents list are then not checked against this run
    status = {_lyap(1): "not checked", _lyap(2): "not checked", _sobol(1): "not checked",
              _sobol(2): "survived", "rrr_analysis.controllers.x_make_law__mutmut_1": "killed"}
    assert M.checked_modules(status) == {SOBOL, LAWS}


def test_the_kills_run_again_are_drawn_from_the_killed_mutants_of_their_modules_only():
    status = {**{_lyap(i): "killed" for i in range(1, 31)}, _lyap(31): "timeout",
              _lyap(32): "survived", _lyap(33): "caught by type check",
              _sobol(1): "killed", _sobol(2): "killed"}
    drawn = M.sample_killed(status, [LYAP], 10, seed=0)
    assert len(drawn) == len(set(drawn)) == 10 and drawn == sorted(drawn)
    assert set(drawn) <= {_lyap(i) for i in range(1, 31)}
    # the same seed draws the same, another seed (almost surely) not
    assert M.sample_killed(status, [LYAP], 10, seed=0) == drawn
    assert M.sample_killed(status, [LYAP], 10, seed=1) != drawn
    # asked for more than there are: every killed one of the modules, timeouts left out
    assert M.sample_killed(status, [LYAP, SOBOL], 100, seed=0) == sorted(
        [_lyap(i) for i in range(1, 31)] + [_sobol(1), _sobol(2)])


def test_the_kills_summary_counts_only_mutants_mutmut_still_calls_killed():
    checked = {_lyap(1): "killed", _lyap(2): "survived", _lyap(3): "exit 5",
               _lyap(4): "killed", _lyap(5): "survived", _lyap(6): "killed"}
    # _lyap(4) is no longer killed (a new run), _lyap(5) no longer known, _lyap(6) in a
    # module not run now (its score carried)
    status = {_lyap(1): "killed", _lyap(2): "killed", _lyap(3): "killed",
              _lyap(4): "survived", _lyap(6): "not checked"}
    assert M.kills_summary(checked, status) == {
        "run_alone": 4, "killed_alone": 2, "not_killed_alone": [_lyap(2), _lyap(3)]}


@pytest.mark.parametrize("n", ["0", "-3"])
def test_a_kill_sample_of_less_than_one_is_bad_input(n, capsys):
    with pytest.raises(SystemExit) as exc:
        M.main(["check-kills", "--sample", n])
    assert exc.value.code == 2
    assert capsys.readouterr().err == f"mutation: error: --sample must be at least 1, not {n}\n"


def test_the_tests_of_a_mutant_are_read_one_per_line_spaces_and_all():
    out = ("tests/test_a.py::test_one\n"
           "tests/test_b.py::test_two[n given as a switch]\n"
           "  tests/test_c.py::test_three[-0.2]  \n\n"
           "some line mutmut prints\n")
    assert M.parse_test_ids(out) == ["tests/test_a.py::test_one",
                               "tests/test_b.py::test_two[n given as a switch]",
                               "tests/test_c.py::test_three[-0.2]"]


@pytest.mark.parametrize("with_mutant, clean_collect, verdict", [
    (0, 0, "survived"), (1, 0, "killed"), (2, 0, "killed"),
    # "found no collectors": the mutant broke a test module's import
    (4, 0, "killed"),
    # a usage error without the mutant too (a test id that is gone): no verdict
    (4, 4, "exit 4"), (5, 0, "exit 5")])
def test_a_mutant_run_alone_is_killed_when_its_tests_fail_or_no_longer_import(
        monkeypatch, with_mutant, clean_collect, verdict):
    calls = []

    def call(cmd, cwd, env, stdout, stderr, timeout):
        calls.append((cmd, env["MUTANT_UNDER_TEST"]))
        return clean_collect if "--collect-only" in cmd else with_mutant

    monkeypatch.setattr(M, "_tests_for", lambda name: ["tests/test_a.py::test_x[a b]"])
    monkeypatch.setattr(M, "_call", call)
    assert M._alone("rrr_analysis.trajectories.x_f__mutmut_1") == verdict
    cmd, mutant = calls[0]
    assert mutant == "rrr_analysis.trajectories.x_f__mutmut_1"
    assert "-x" in cmd and "tests/test_a.py::test_x[a b]" in cmd
    if with_mutant == 4:  # the clean collection runs without the mutant
        assert len(calls) == 2 and calls[1][1] == "" and "--collect-only" in calls[1][0]
    else:
        assert len(calls) == 1


def test_an_equivalent_is_stale_once_killed_or_changed_and_not_judged_before_it_is_reached():
    equiv = {_lyap(1): {"line": "x = 2"}, _lyap(2): {"line": "x = 2"},
             _lyap(3): {"line": "x = 2"}, _lyap(4): {"line": "x = 2"},
             _sobol(1): {"line": "y = 0"}}
    status = {_lyap(1): "survived", _lyap(2): "killed", _lyap(3): "survived",
              _lyap(4): "not checked", _sobol(1): "not checked"}
    diffs = {_lyap(1): "-x = 1\n+x = 2\n", _lyap(3): "-x = 1\n+x = 3\n"}
    assert M.stale_equivalents(equiv, status, diffs.get) == [
        f"{_lyap(2)}: killed, not a survivor",
        f"{_lyap(3)}: its mutated line is no longer 'x = 2'"]


def test_the_mutants_verified_alone_are_the_survivors_segfaults_and_timeouts_of_their_modules():
    status = {_lyap(1): "survived", _lyap(2): "segfault", _lyap(3): "killed",
              _lyap(4): "no tests", _lyap(5): "timeout", _lyap(6): "not checked",
              _sobol(1): "survived", _sobol(2): "segfault"}
    assert M.to_verify(status, [LYAP]) == [_lyap(1), _lyap(2), _lyap(5)]
    assert M.to_verify(status, [LYAP, SOBOL]) == [_lyap(1), _lyap(2), _lyap(5), _sobol(1),
                                                  _sobol(2)]
    # one judged equivalent is left out of the score whatever it does alone
    assert M.to_verify(status, [LYAP, SOBOL], {_lyap(2): {}, _sobol(1): {}}) == [
        _lyap(1), _lyap(5), _sobol(2)]


def test_a_timeout_is_verified_with_ten_times_its_tests_unmutated_time_and_others_with_the_limit(
        tmp_path, monkeypatch):
    monkeypatch.setattr(M, "VERIFIED", tmp_path / "verified.json")
    monkeypatch.setattr(M, "results", lambda: {_lyap(1): "timeout", _lyap(2): "survived",
                                               _lyap(3): "killed", _lyap(4): "survived"})
    monkeypatch.setattr(M, "equivalents", lambda: {_lyap(4): {}})
    clock = iter([100.0, 112.5])  # the unmutated tests of _lyap(1) take 12.5 s
    monkeypatch.setattr(M.time, "monotonic", lambda: next(clock))
    unmutated = []
    monkeypatch.setattr(M, "_tests_for", lambda name: [f"tests/test_{name[-1]}.py"])
    monkeypatch.setattr(M, "_pytest", lambda tests, mutant, *extra, **kw:
                        unmutated.append((tests, mutant, extra)) or 0)
    asked = {}
    monkeypatch.setattr(M, "_alone", lambda name, limit: asked.setdefault(name, limit)
                        and "survived")
    assert M.verify([LYAP]) == {_lyap(1): "survived", _lyap(2): "survived"}
    assert asked == {_lyap(1): 125.0, _lyap(2): M.ALONE_TIMEOUT_S}
    # timed with no mutant active, on the timed-out mutant's own tests
    assert unmutated == [(["tests/test_1.py"], "", ("-q",))]


@pytest.mark.parametrize("took, limit", [(12.5, 125.0), (0.5, 60.0)])
def test_the_limit_of_a_timeout_alone_is_ten_times_its_tests_and_at_least_a_minute(
        monkeypatch, took, limit):
    clock = iter([0.0, took])
    monkeypatch.setattr(M.time, "monotonic", lambda: next(clock))
    monkeypatch.setattr(M, "_tests_for", lambda name: ["tests/test_a.py"])
    monkeypatch.setattr(M, "_pytest", lambda *a, **kw: 0)
    assert M._timeout_limit(_lyap(1)) == limit


def test_forgetting_verdicts_drops_those_of_the_modules_run_again_only(tmp_path):
    path = tmp_path / "verified.json"
    M.forget_verdicts(path, [LYAP])  # no file: nothing to forget, none made
    assert not path.exists()
    path.write_text(json.dumps({_lyap(1): "killed", _sobol(1): "survived"}))
    M.forget_verdicts(path, [LYAP])
    assert json.loads(path.read_text()) == {_sobol(1): "survived"}
    M.forget_verdicts(path, [LAWS])
    assert json.loads(path.read_text()) == {_sobol(1): "survived"}


def test_a_run_forgets_the_verdicts_alone_of_its_modules_before_mutmut_starts(
        tmp_path, monkeypatch):
    path = tmp_path / "verified.json"
    path.write_text(json.dumps({_lyap(1): "timeout", _sobol(1): "killed"}))
    monkeypatch.setattr(M, "VERIFIED", path)
    seen = []
    monkeypatch.setattr(M, "_call", lambda cmd, **kw: seen.append(
        json.loads(path.read_text())) or 0)
    assert M.run([LYAP]) == 0
    assert seen == [{_sobol(1): "killed"}]


def test_a_verdict_alone_turns_a_survivor_or_segfault_into_a_kill_only_when_it_failed_there():
    status = {_lyap(1): "survived", _lyap(2): "segfault", _lyap(3): "segfault",
              _lyap(4): "survived", _lyap(5): "segfault", _lyap(6): "no tests",
              _lyap(7): "killed", _lyap(8): "survived", _lyap(9): "segfault"}
    alone = {_lyap(1): "killed", _lyap(2): "crashed", _lyap(3): "timeout",
             _lyap(4): "survived", _lyap(5): "exit 5",
             # "no tests" is not run alone; a killed one keeps mutmut's verdict
             _lyap(6): "killed", _lyap(7): "survived", _lyap(9): "survived"}
    assert M.verified(status, alone) == {
        _lyap(1): "killed", _lyap(2): "killed", _lyap(3): "killed", _lyap(4): "survived",
        _lyap(5): "segfault", _lyap(6): "no tests", _lyap(7): "killed",
        _lyap(8): "survived", _lyap(9): "survived"}


def test_a_timeout_of_the_batch_whose_tests_pass_alone_survives_and_one_failing_there_is_killed():
    status = {_lyap(1): "timeout", _lyap(2): "timeout", _lyap(3): "timeout",
              _lyap(4): "timeout", _lyap(5): "timeout"}
    alone = {_lyap(1): "survived", _lyap(2): "killed", _lyap(3): "timeout",
             _lyap(4): "exit 5"}
    assert M.verified(status, alone) == {
        _lyap(1): "survived", _lyap(2): "killed", _lyap(3): "killed",
        # no verdict alone, or none that counts: mutmut's stands
        _lyap(4): "timeout", _lyap(5): "timeout"}


@pytest.mark.parametrize("rc, verdict", [(-11, "crashed"), (-6, "crashed"), (-9, "exit -9"),
                                         (-15, "exit -15")])
def test_a_mutant_whose_tests_die_of_a_crash_signal_alone_crashed(monkeypatch, rc, verdict):
    monkeypatch.setattr(M, "_tests_for", lambda name: ["tests/test_a.py::test_x"])
    monkeypatch.setattr(M, "_call", lambda cmd, **kw: rc)
    assert M._alone("rrr_analysis.kinematics.batch.x__mutmut_1") == verdict


def test_a_mutant_whose_tests_run_past_the_limit_alone_timed_out(monkeypatch):
    seen = {}

    def call(cmd, timeout, **kw):
        seen["timeout"] = timeout
        raise M.subprocess.TimeoutExpired(cmd, timeout)

    monkeypatch.setattr(M, "_tests_for", lambda name: ["tests/test_a.py::test_x"])
    monkeypatch.setattr(M, "_call", call)
    assert M._alone("rrr_analysis.kinematics.batch.x__mutmut_1") == "timeout"
    assert seen["timeout"] == M.ALONE_TIMEOUT_S
    assert M._alone("rrr_analysis.kinematics.batch.x__mutmut_1", 75.0) == "timeout"
    assert seen["timeout"] == 75.0


def test_mutants_run_alone_skip_the_verdicts_on_file_and_save_each_new_one(
        tmp_path, capsys, monkeypatch):
    path = tmp_path / "verdicts.json"
    path.write_text(json.dumps({_lyap(1): "killed"}))
    ran, saved = [], []

    def alone(name, limit):
        ran.append((name, limit))
        if len(ran) == 2:  # the first new verdict is on file before the second is asked
            saved.append(json.loads(path.read_text()))
        return "crashed" if name == _lyap(3) else "survived"

    monkeypatch.setattr(M, "_alone", alone)
    done = M.run_alone([_lyap(1), _lyap(2), _lyap(3)], path,
                       limit=lambda name: 60.0 if name == _lyap(3) else 1800)
    assert ran == [(_lyap(2), 1800), (_lyap(3), 60.0)]
    assert saved == [{_lyap(1): "killed", _lyap(2): "survived"}]
    assert done == json.loads(path.read_text()) == {
        _lyap(1): "killed", _lyap(2): "survived", _lyap(3): "crashed"}
    assert capsys.readouterr().out.splitlines() == [f"survived  {_lyap(2)}",
                                                   f"crashed   {_lyap(3)}"]
    assert not list(tmp_path.glob("*.tmp"))


def test_a_kill_that_crashes_or_times_out_alone_is_a_kill_alone():
    checked = {_lyap(1): "crashed", _lyap(2): "timeout", _lyap(3): "survived"}
    status = dict.fromkeys(checked, "killed")
    assert M.kills_summary(checked, status) == {
        "run_alone": 3, "killed_alone": 2, "not_killed_alone": [_lyap(3)]}


def test_the_kills_record_keeps_every_verdict_and_adds_an_earlier_count_once():
    status = {_lyap(1): "killed", _lyap(2): "not checked", _lyap(3): "survived",
              _sobol(1): "killed"}
    # a record of counts only, from before the verdicts were kept
    counts = {"run_alone": 44, "killed_alone": 43, "not_killed_alone": [_sobol(9)]}
    first = M.kills_record(counts, {_lyap(1): "killed", _lyap(3): "killed"}, status)
    assert first["earlier"] == counts
    assert first["verdicts"] == {_lyap(1): "killed", _lyap(3): "killed"}
    # _lyap(3) is no longer killed: left out
    assert (first["run_alone"], first["killed_alone"]) == (45, 44)
    assert first["not_killed_alone"] == [_sobol(9)]
    # scored again with nothing new (a new checkout): the same counts, nothing counted twice
    again = M.kills_record(first, {}, status)
    assert again == first
    # new verdicts join the old ones; a verdict on a carried module ("not checked") counts
    later = M.kills_record(first, {_lyap(2): "survived", _sobol(1): "crashed"}, status)
    assert (later["run_alone"], later["killed_alone"]) == (47, 45)
    assert later["not_killed_alone"] == sorted([_lyap(2), _sobol(9)])
    assert set(later["verdicts"]) == {_lyap(1), _lyap(2), _lyap(3), _sobol(1)}


@pytest.mark.parametrize("stop, rc, word", [
    (lambda: (_ for _ in ()).throw(KeyboardInterrupt()), 130, "interrupted"),
    (lambda: os.kill(os.getpid(), signal.SIGTERM), 143, "terminated")])
def test_ctrl_c_or_sigterm_during_a_run_alone_ends_in_one_line_and_kills_the_child(
        tmp_path, monkeypatch, capsys, stop, rc, word):
    child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])

    def alone(name, limit):  # the pytest child is running when the stop comes
        try:
            stop()
            return child.wait(timeout=30)
        except BaseException:
            child.kill()  # as subprocess.call does with its child
            raise

    monkeypatch.setattr(M, "KILLS_CHECKED", tmp_path / "kills-checked.json")
    monkeypatch.setattr(M, "results", lambda: {_lyap(1): "killed", _lyap(2): "killed"})
    monkeypatch.setattr(M, "_alone", alone)
    before = signal.getsignal(signal.SIGTERM)
    assert M.main(["check-kills", LYAP, "--sample", "2"]) == rc
    assert capsys.readouterr().err == f"mutation: {word}; the verdicts so far are kept\n"
    assert child.wait(timeout=10) != 0  # killed, not left running
    assert signal.getsignal(signal.SIGTERM) is before
    assert not list(tmp_path.iterdir())  # no verdict, no temporary file


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="reads /proc")
def test_a_stopped_call_takes_the_childs_own_children_with_it(tmp_path):
    """mutmut forks its workers, and a test may start processes: when the wait ends in an
    exception (here the timeout; Ctrl-C and SIGTERM take the same path), the whole process
    group goes, not only the child."""
    pidfile = tmp_path / "grandchild"
    child = ("import subprocess, sys, time\n"
             "p = subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(60)'])\n"
             f"open({str(pidfile)!r}, 'w').write(str(p.pid))\n"
             "time.sleep(60)\n")
    with pytest.raises(subprocess.TimeoutExpired):
        M._call([sys.executable, "-c", child], timeout=5)
    grandchild = int(pidfile.read_text())
    for _ in range(50):  # killed at once; reaped by init soon after
        if gone(grandchild):
            break
        time.sleep(0.1)
    assert gone(grandchild)


def test_a_call_that_ends_gives_the_childs_exit_status():
    assert M._call([sys.executable, "-c", "raise SystemExit(3)"]) == 3


_ff_spec = importlib.util.spec_from_file_location(
    "mutmut_fastest_first", ROOT / "scripts" / "mutmut_fastest_first.py")
FF = importlib.util.module_from_spec(_ff_spec)
_ff_spec.loader.exec_module(FF)


def test_a_mutants_tests_go_to_pytest_fastest_first_unmeasured_ones_first_ties_by_id():
    durations = {"t/a.py::slow": 9.0, "t/b.py::fast": 0.1, "t/c.py::mid": 2.0,
                 "t/d.py::fast_too": 0.1}
    tests = {"t/a.py::slow", "t/c.py::mid", "t/b.py::fast", "t/new.py::x", "t/d.py::fast_too"}
    assert FF.fastest_first(tests, durations) == [
        "t/new.py::x", "t/b.py::fast", "t/d.py::fast_too", "t/c.py::mid", "t/a.py::slow"]


def test_the_patched_submit_passes_the_tests_sorted_by_the_durations_known_when_called():
    sent = []

    class Runner:
        def submit(self, mutant_name, tests, cpu_time_limit, estimated_time):
            sent.append((mutant_name, list(tests), cpu_time_limit, estimated_time))

    durations = {"a": 3.0, "b": 1.0}
    FF.patch(Runner, lambda: durations)
    Runner().submit("m1", {"a", "b"}, 60, estimated_time=4.0)
    durations["a"] = 0.5  # read at each call, not once
    Runner().submit("m2", ["b", "a"], 61, 4.5)
    assert sent == [("m1", ["b", "a"], 60, 4.0), ("m2", ["a", "b"], 61, 4.5)]


def test_mutation_runs_start_mutmut_through_the_fastest_first_wrapper(monkeypatch):
    seen = []
    monkeypatch.setattr(M, "_call", lambda cmd, **kw: seen.append(cmd) or 0)
    monkeypatch.setattr(M, "forget_verdicts", lambda *a: None)
    assert M.run([LYAP]) == 0
    assert seen[0][:3] == [sys.executable, str(ROOT / "scripts" / "mutmut_fastest_first.py"),
                           "run"]



def test_under_mutmut_each_test_builds_the_models_it_uses_afresh():
    """conftest's fixture empties the package's caches before each test when mutmut runs it
    (``MUTANT_UNDER_TEST`` set), so that a mutant of a model builder reaches every test that
    uses a model; without mutmut the caches stay."""
    from conftest import clear_model_caches
    from rrr_analysis import dynamics, kinematics, scenarios

    km, sc = kinematics.model(), scenarios.get_scenario(2)
    assert clear_model_caches({}) == 0 and kinematics.model() is km
    assert scenarios.get_scenario(2) is sc
    cached = [f for f in vars(dynamics).values() if hasattr(f, "cache_info")]
    assert cached
    assert clear_model_caches({"MUTANT_UNDER_TEST": "stats"}) >= 1 + len(cached)
    assert kinematics.model() is not km
    assert all(f.cache_info().currsize == 0 for f in cached)
    assert scenarios.get_scenario(2) is not sc and scenarios.get_scenario(2) == sc
