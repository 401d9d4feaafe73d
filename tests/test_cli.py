"""The command-line tools as a user meets them: in a subprocess, with foreign files in the
output folder, bad input, Ctrl-C and SIGTERM."""

import json
import os
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path

import pytest

ENTRY = {"rrr-report": "report_main", "rrr-workspace": "workspace_main",
         "rrr-smc-analysis": "smc_analysis_main", "rrr-lyapunov": "lyapunov_main",
         "rrr-ocp": "ocp_main"}

#: quick arguments for each command
FAST = {
    "rrr-workspace": ["--resolution", "30", "--orientation-resolution", "0", "--quiet"],
    "rrr-smc-analysis": ["--no-tracking", "--quiet"],
    "rrr-lyapunov": ["--case", "1"],
    # the file-handling checks need a report, not its bound or a full run: 1 s, no bound
    "rrr-report": ["--case", "1", "--controllers", "NONSYNC", "--format", "html", "--quiet",
                   "--no-bound", "--set", "duration_s=1.0"],
    "rrr-ocp": ["bound", "--set", "duration_s=0.3", "--quiet"],
}
#: where a command's options (and their defaults) are listed: rrr-ocp's under each problem
HELP = {"rrr-ocp": ["bound"]}


def _cmd(command, *args):
    code = (f"import sys; from rrr_analysis.cli import {ENTRY[command]} as m; "
            "sys.exit(m())")
    return [sys.executable, "-c", code, *map(str, args)]


class Ran:
    def __init__(self, returncode, stdout, stderr):
        self.returncode, self.stdout, self.stderr = returncode, stdout, stderr


def run(command, *args, cwd=None):
    """Run a command in this process (as its entry point does), capturing its output."""
    import contextlib
    import io

    from rrr_analysis import cli

    out, err = io.StringIO(), io.StringIO()
    old = os.getcwd()
    try:
        if cwd is not None:
            os.chdir(cwd)
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                rc = getattr(cli, ENTRY[command])([str(a) for a in args])
            except SystemExit as exc:  # --help, --version and argparse errors
                rc = exc.code
    finally:
        os.chdir(old)
    return Ran(rc, out.getvalue(), err.getvalue())


def one_line(stderr):
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, stderr
    assert "Traceback" not in stderr
    return lines[0]


@pytest.fixture
def tmpenv(tmp_path):
    """A private TMPDIR, so that a compile folder left behind would be seen."""
    t = tmp_path / "tmp"
    t.mkdir()
    return {"TMPDIR": str(t)}, t


@pytest.mark.parametrize("command", ["rrr-workspace", "rrr-smc-analysis", "rrr-lyapunov"])
def test_a_users_files_in_out_survive_every_command(tmp_path, command):
    out = tmp_path / "d"
    out.mkdir()
    (out / "thesis.tex").write_text("x")
    (out / "notes").mkdir()
    (out / "notes" / "a.txt").write_text("y")
    r = run(command, *FAST[command], "--out", out)
    assert r.returncode in (0, 1), r.stderr  # rrr-lyapunov exits 1 when its check fails
    assert (out / "thesis.tex").read_text() == "x"
    assert (out / "notes" / "a.txt").read_text() == "y"
    # beside the user's files: the command's manifest and exactly the entries it records
    # (no temporary folder, nothing unrecorded)
    manifest = f".rrr_analysis-{command}.json"
    entries = json.loads((out / manifest).read_text())["entries"]
    assert any(name.endswith(".json") for name in entries)
    assert sorted(p.name for p in out.iterdir()) == sorted(
        ["thesis.tex", "notes", manifest, *entries])


def test_an_entry_the_command_no_longer_writes_is_removed_and_nothing_else(tmp_path):
    out = tmp_path / "ws"
    r = run("rrr-workspace", *FAST["rrr-workspace"], "--check-trajectory", "--out", out)
    assert r.returncode == 0, r.stderr
    assert (out / "trajectory_check.json").exists()
    (out / "mine.json").write_text("{}")
    r = run("rrr-workspace", *FAST["rrr-workspace"], "--out", out)
    assert r.returncode == 0, r.stderr
    assert not (out / "trajectory_check.json").exists()  # the previous run's, now stale
    assert (out / "workspace_summary.json").exists() and (out / "mine.json").read_text() == "{}"


def test_a_replaced_entry_is_the_users_and_is_not_removed(tmp_path):
    out = tmp_path / "ws"
    assert run("rrr-workspace", *FAST["rrr-workspace"], "--check-trajectory",
               "--out", out).returncode == 0
    (out / "trajectory_check.json").unlink()
    (out / "trajectory_check.json").write_text("my own")  # a new file: not the command's
    assert run("rrr-workspace", *FAST["rrr-workspace"], "--out", out).returncode == 0
    assert (out / "trajectory_check.json").read_text() == "my own"


@pytest.mark.parametrize("command", list(ENTRY))
def test_out_naming_a_file_is_refused_and_the_file_untouched(tmp_path, command):
    f = tmp_path / "thesis.tex"
    f.write_text("precious")
    r = run(command, *FAST[command], "--out", f)
    assert r.returncode == 2
    assert "is an existing file" in one_line(r.stderr)
    assert f.read_text() == "precious"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["thesis.tex"]


def test_out_dot_works(tmp_path):
    (tmp_path / "keep.txt").write_text("k")
    r = run("rrr-workspace", *FAST["rrr-workspace"], "--out", ".", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "workspace_summary.json").exists()
    assert (tmp_path / "keep.txt").read_text() == "k"
    assert not [p for p in tmp_path.iterdir() if "partial" in p.name]


def test_output_folders_get_the_users_umask(tmp_path):
    out = tmp_path / "new" / "r"
    old = os.umask(0o022)
    try:
        r = run("rrr-report", *FAST["rrr-report"], "--out", out)
    finally:
        os.umask(old)
    assert r.returncode == 0, r.stderr
    for d in (out.parent, out, out / "figures", out / "results"):
        assert stat.S_IMODE(d.stat().st_mode) == 0o755, d


@pytest.mark.slow  # two reports, about 12 s: CI runs it with -m slow
def test_format_pdf_over_an_html_report_leaves_no_stale_html(tmp_path):
    out = tmp_path / "r"
    assert run("rrr-report", *FAST["rrr-report"], "--out", out).returncode == 0
    assert (out / "report.html").exists()
    args = [a if a != "html" else "pdf" for a in FAST["rrr-report"]]
    r = run("rrr-report", *args, "--out", out)
    assert r.returncode == 0, r.stderr
    assert sorted(p.name for p in out.iterdir()) == sorted(
        [".rrr_analysis-rrr-report.json", "report.pdf", "metrics.json", "metrics.csv",
         "figures", "results"])


def _default_signals():
    """In the child before exec: Ctrl-C and SIGTERM at their defaults (a shell running the
    tests in the background ignores SIGINT, and the child would inherit that)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _partial(out):
    return [p for p in Path(out).rglob("*") if "partial" in p.name or "old-" in p.name]


# slow (about 10 s each: a report run twice as a subprocess): CI runs it with -m slow
@pytest.mark.slow
@pytest.mark.parametrize("sig, code, word", [(signal.SIGTERM, 143, "terminated"),
                                             (signal.SIGINT, 130, "interrupted")])
def test_a_signal_mid_run_leaves_the_previous_output_and_no_litter(tmp_path, tmpenv, sig, code,
                                                                   word):
    env, tmpdir = tmpenv
    out = tmp_path / "r"
    assert run("rrr-report", *FAST["rrr-report"], "--out", out).returncode == 0  # previous
    (out / "thesis.tex").write_text("x")
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    # case 3 compiles the multibody plant into TMPDIR: the signal lands during the runs
    p = subprocess.Popen(_cmd("rrr-report", "--case", "3", "--format", "html", "--quiet",
                              "--out", out),
                         env={**os.environ, "MPLBACKEND": "Agg", **env},
                         stderr=subprocess.PIPE, text=True, start_new_session=True,
                         preexec_fn=_default_signals)
    deadline = time.time() + 60
    while time.time() < deadline and not list(tmpdir.glob("rrr_analysis_cc_*/*.so")):
        time.sleep(0.05)
    time.sleep(0.3)
    assert p.poll() is None, "the run ended before the signal"
    os.killpg(p.pid, sig)  # as a terminal's Ctrl-C does: the whole process group
    _, err = p.communicate(timeout=60)
    assert p.returncode == code, err
    assert word in one_line(err)
    assert {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()} == before
    assert not _partial(out)
    assert list(tmpdir.iterdir()) == []  # no compile folder left


def test_ctrl_c_while_the_figures_render_in_the_child_process(tmp_path):
    out = tmp_path / "r"
    p = subprocess.Popen(_cmd("rrr-report", "--case", "1,2", "--quiet", "--out", out),
                         env={**os.environ, "MPLBACKEND": "Agg"}, stderr=subprocess.PIPE,
                         text=True, start_new_session=True, preexec_fn=_default_signals)
    deadline = time.time() + 120
    while time.time() < deadline and not list(out.glob(".rrr_analysis-partial-*/figures/*")):
        time.sleep(0.02)
    assert p.poll() is None, "the run ended before the figures"
    os.killpg(p.pid, signal.SIGINT)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 130
    assert "interrupted" in one_line(err)
    assert not _partial(out) and not (out / "report.html").exists()


@pytest.mark.parametrize("command", list(ENTRY))
def test_a_non_utf8_config_is_one_line(tmp_path, command):
    cfg = tmp_path / "robot.toml"
    cfg.write_bytes(b"[motor]\nKt = 0.03 # \xff\xfe\n")
    r = run(command, *FAST[command], "--config", cfg, "--out", tmp_path / "o")
    assert r.returncode == 2
    line = one_line(r.stderr)
    assert "robot.toml" in line and "UTF-8" in line
    assert not (tmp_path / "o").exists()


def test_a_non_utf8_trajectory_csv_is_one_line(tmp_path):
    csv = tmp_path / "traj.csv"
    csv.write_bytes(b"t,x,y,phi\n0,0.5,0.35,0\n\xff,0.5,0.35,0\n")
    r = run("rrr-workspace", *FAST["rrr-workspace"], "--check-trajectory", csv,
            "--out", tmp_path / "o")
    assert r.returncode == 2
    assert "traj.csv" in one_line(r.stderr)


@pytest.mark.parametrize("setting, fragment", [
    ('control.smc.K="abc"', "control.smc.K = 'abc': expected a number"),
    ('seed="x"', "seed = 'x': expected a whole number"),
    ("dt_s=", "no value given for dt_s"),
    ("dt_s=Infinity", "dt_s = inf: must be finite"),
    ("disturbance.amplitudes_Nm=[NaN,0,0]", "disturbance.amplitudes_Nm[0] = nan"),
    ("integrator=euler", "integrator = 'euler': unknown"),
    ("substeps=-3", "substeps = -3: must be >= 1"),
    ("control.smc.KK=1", "KK"),
    ("duration_s=1e7", "would need about"),
    ("=3", "empty key"),
    ("K", "expected key=value"),
])
def test_bad_settings_are_one_line_naming_the_key(tmp_path, setting, fragment):
    r = run("rrr-report", *FAST["rrr-report"], "--set", setting, "--out", tmp_path / "o")
    assert r.returncode == 2, r.stderr
    assert fragment in one_line(r.stderr)
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("args, fragment", [
    (["--format", ""], "--format '': no format given"),
    (["--format", "docx"], "unknown format(s) ['docx']"),
    (["--case", "9"], "case '9': unknown"),
    (["--controllers", "PID"], "unknown controller(s) ['PID']"),
])
def test_bad_report_arguments_are_one_line(tmp_path, args, fragment):
    r = run("rrr-report", "--quiet", *args, "--out", tmp_path / "o")
    assert r.returncode == 2
    assert fragment in one_line(r.stderr)


@pytest.mark.parametrize("command, args, fragment", [
    ("rrr-workspace", ["--phi-deg", "nan"], "must be a finite number"),
    ("rrr-workspace", ["--tol", "0"], "--tol 0.0: must be positive"),
    ("rrr-smc-analysis", ["--dt", "-1"], "--dt -1.0"),
    ("rrr-smc-analysis", ["--dt", "inf"], "must be a finite number"),
    ("rrr-lyapunov", ["--case", "1", "--controller", "NONSYNC"], "invalid choice: 'NONSYNC'"),
    ("rrr-lyapunov", ["--case", "7"], "case '7'"),
])
def test_bad_arguments_of_the_other_commands(tmp_path, command, args, fragment):
    r = run(command, *args, "--out", tmp_path / "o")
    assert r.returncode == 2
    assert fragment in one_line(r.stderr)


@pytest.mark.parametrize("command", list(ENTRY))
def test_version_and_help_with_defaults(command):
    r = run(command, "--version")
    assert r.returncode == 0 and r.stdout.strip() == f"{command} 0.1.0"
    h = run(command, *HELP.get(command, []), "--help")
    assert h.returncode == 0 and "(default:" in h.stdout


def test_list_settings_names_every_setting_with_its_default_and_unit():
    from rrr_analysis.settings import SETTINGS

    r = run("rrr-report", "--list-settings")
    assert r.returncode == 0
    rows = {ln.split()[0]: ln for ln in r.stdout.splitlines()[1:]}
    for key, s in SETTINGS.items():
        if s.kind == "group" and key not in ("disturbance", "mismatch"):
            continue
        assert key in rows
        if s.unit:
            assert s.unit in rows[key]
    assert "0.01" in rows["dt_s"] and "(0, 1]" in rows["dt_s"]


def _strict(path):
    def bad(const):
        raise AssertionError(f"{path} holds {const}")

    return json.loads(Path(path).read_text(), parse_constant=bad)


def test_every_json_file_is_strict_json(tmp_path):
    out = tmp_path / "r"
    assert run("rrr-report", *FAST["rrr-report"], "--out", out).returncode == 0
    assert run("rrr-lyapunov", "--case", "1", "--out", out / "ly").returncode in (0, 1)
    files = sorted(str(p.relative_to(out)) for p in out.rglob("*.json"))
    assert files == [".rrr_analysis-rrr-report.json", "ly/.rrr_analysis-rrr-lyapunov.json",
                     "ly/lyapunov_case1.json", "metrics.json"]
    for f in files:
        _strict(out / f)


@pytest.mark.parametrize("command, args", [
    ("rrr-report", ["--case", "1"]),
    ("rrr-workspace", ["--check-trajectory"]),
    ("rrr-smc-analysis", []),
    ("rrr-lyapunov", ["--case", "2"]),
    ("rrr-ocp", ["bound"]),
])
@pytest.mark.parametrize("delay_s", [0.1, 0.8])
def test_ctrl_c_at_any_moment_is_one_line_and_exit_130(tmp_path, tmpenv, command, args,
                                                       delay_s):
    """Early (while the libraries import) and later (while the command computes)."""
    env, tmpdir = tmpenv
    out = tmp_path / "o"
    out.mkdir()
    (out / "mine.txt").write_text("m")
    p = subprocess.Popen(_cmd(command, *args, "--out", out),
                         env={**os.environ, "MPLBACKEND": "Agg", **env},
                         stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                         start_new_session=True, preexec_fn=_default_signals)
    time.sleep(delay_s)
    assert p.poll() is None, f"the command ended before the signal: {p.communicate()[1]}"
    os.killpg(p.pid, signal.SIGINT)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 130, err
    assert "interrupted" in one_line(err)
    assert [q.name for q in out.iterdir()] == ["mine.txt"]
    assert list(tmpdir.iterdir()) == []


def test_a_signal_surfacing_as_a_systemerror_in_c_code_is_still_an_interrupt(capsys):
    """CasADi can turn a KeyboardInterrupt raised in its C++ code into a SystemError whose
    cause is the interrupt: it is still Ctrl-C (exit 130), not a failure."""
    from rrr_analysis import cli

    def body(argv):
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as exc:
            raise SystemError("<function DM.__array__> returned a result with an exception "
                              "set") from exc

    assert cli._run("rrr-x")(body)([]) == 130
    assert "interrupted" in one_line(capsys.readouterr().err)

    def failing(argv):
        raise SystemError("a real one")

    assert cli._run("rrr-x")(failing)([]) == 1


def test_ctrl_c_inside_code_run_from_a_string_still_exits_130_under_python_m(tmp_path):
    """A Ctrl-C that lands while a dataclass or namedtuple is being built is raised inside
    code that CPython runs from a string; run with ``python -m``, CPython then ends the
    process by SIGINT (status -2) even though the command caught the interrupt and printed
    its line.  The command's status must still be 130."""
    (tmp_path / "cut_in_exec.py").write_text(
        "import sys\n"
        "from rrr_analysis.cli import _run\n"
        "@_run('rrr-x')\n"
        "def main(argv=None):\n"
        "    exec('raise KeyboardInterrupt')\n"
        "sys.exit(main())\n")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(Path(__file__).resolve().parents[1]), os.environ.get("PYTHONPATH", "")]))
    proc = subprocess.run([sys.executable, "-m", "cut_in_exec"], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 130, proc.stderr
    assert one_line(proc.stderr) == "rrr-x: interrupted; the output folder is as it was"


def test_an_interrupted_run_leaves_no_folder_it_created(tmp_path):
    out = tmp_path / "new" / "deeper"
    p = subprocess.Popen(_cmd("rrr-smc-analysis", "--out", out),
                         env={**os.environ, "MPLBACKEND": "Agg"}, stdout=subprocess.DEVNULL,
                         stderr=subprocess.PIPE, text=True, start_new_session=True,
                         preexec_fn=_default_signals)
    deadline = time.time() + 60
    while time.time() < deadline and not out.exists():
        time.sleep(0.02)
    assert out.exists(), "the run did not start"
    os.killpg(p.pid, signal.SIGINT)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 130, err
    assert list(tmp_path.iterdir()) == []  # neither new/ nor new/deeper/ is left


def test_a_users_entry_with_a_commands_name_is_never_replaced(tmp_path):
    out = tmp_path / "r"
    (out / "figures").mkdir(parents=True)
    (out / "figures" / "my_plot.png").write_text("mine")
    r = run("rrr-report", *FAST["rrr-report"], "--out", out)
    assert r.returncode == 2
    assert "figures exists and is not the one rrr-report wrote" in one_line(r.stderr)
    assert (out / "figures" / "my_plot.png").read_text() == "mine"
    assert sorted(p.name for p in out.iterdir()) == ["figures"]


@pytest.mark.slow  # three reports, about 13 s: CI runs it with -m slow
def test_a_file_deleted_and_written_anew_by_the_user_is_theirs(tmp_path):
    """Even when the file system gives the new file the old inode number."""
    out = tmp_path / "r"
    assert run("rrr-report", *FAST["rrr-report"], "--out", out).returncode == 0
    (out / "report.html").unlink()
    (out / "report.html").write_text("mine")
    args = [a if a != "html" else "pdf" for a in FAST["rrr-report"]]
    r = run("rrr-report", *args, "--out", out)  # would remove the old report.html
    assert r.returncode == 0, r.stderr
    assert (out / "report.html").read_text() == "mine"
    r = run("rrr-report", *FAST["rrr-report"], "--out", out)  # would replace it
    assert r.returncode == 2 and "report.html exists" in one_line(r.stderr)
    assert (out / "report.html").read_text() == "mine"


@pytest.mark.parametrize("command", list(ENTRY))
def test_an_empty_out_is_refused_by_every_command_and_nothing_is_written(tmp_path, command):
    """``--out ""`` is not "the default folder" (two commands took it so, with ``or``)."""
    r = run(command, *FAST[command], "--out", "", cwd=tmp_path)
    assert r.returncode == 2
    assert "--out '': empty path" in one_line(r.stderr)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("out, fragment", [("", "empty path"),
                                           ("/proc/rrr_no_such/x", "cannot create")])
def test_an_unusable_out_is_one_line(tmp_path, out, fragment):
    r = run("rrr-workspace", *FAST["rrr-workspace"], "--out", out, cwd=tmp_path)
    assert r.returncode == 2
    assert fragment in one_line(r.stderr)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("args, fragment", [
    (["--resolution", "100000"], "--resolution 100000"),
    (["--resolution", "30", "--orientation-resolution", "20000"],
     "--orientation-resolution 20000"),
    (["--resolution", "30", "--n-phi", "100000000"], "--n-phi 100000000"),
    (["--resolution", "1"], "--resolution 1: must be >= 2"),
])
def test_maps_too_large_for_memory_are_refused(tmp_path, args, fragment):
    r = run("rrr-workspace", *args, "--out", tmp_path / "o")
    assert r.returncode == 2
    line = one_line(r.stderr)
    assert fragment in line
    assert not (tmp_path / "o").exists()


def test_an_unreachable_start_or_trajectory_is_found_before_any_run(tmp_path):
    r = run("rrr-report", *FAST["rrr-report"], "--set", "initial_pose=[5,5,0]",
            "--out", tmp_path / "o")
    assert r.returncode == 2
    assert "initial_pose = [5.0, 5.0, 0.0]: chain 1 cannot reach" in one_line(r.stderr)
    cfg = tmp_path / "short.toml"
    cfg.write_text("[geometry]\nlink1 = [0.1, 0.1, 0.1]\nlink2 = [0.1, 0.1, 0.1]\n")
    for command, words in (("rrr-report", "reference trajectory is not inside this robot's"),
                           ("rrr-smc-analysis", "reference circle is not inside this robot's")):
        r = run(command, *FAST[command], "--config", cfg, "--out", tmp_path / "o")
        assert r.returncode == 2
        assert words in one_line(r.stderr)
    assert not (tmp_path / "o").exists()


def test_a_signal_swallowed_in_c_code_still_stops_the_command(tmp_path, capsys):
    """CasADi's C++ code can swallow the exception a signal handler raises: the signal is
    recorded, the output is not swapped in, and the command ends as interrupted."""
    from rrr_analysis import _interrupt, cli
    from rrr_analysis.report.output import atomic_output

    def body(argv):
        with atomic_output(tmp_path / "o", "rrr-x") as tmp:
            (tmp / "a.txt").write_text("new")
            try:
                _interrupt.request(signal.SIGTERM)
            except KeyboardInterrupt:
                pass  # what C++ code may do with it
        return 0

    assert cli._run("rrr-x")(body)([]) == 143
    assert "terminated" in one_line(capsys.readouterr().err)
    assert not (tmp_path / "o").exists()
    # the record does not outlive the command
    assert cli._run("rrr-x")(lambda argv: 0)([]) == 0


def test_a_signal_in_a_callback_python_cannot_raise_from_is_one_line(capsys, monkeypatch):
    """A signal landing in an import lock's weakref callback or a ``__del__`` is printed by
    Python as "Exception ignored in ..." with a traceback: the command still ends with its
    one line (the signal is recorded), and an unrelated unraisable error is still shown."""
    import gc

    from rrr_analysis import _interrupt, cli

    shown = []  # what Python's own hook would print
    monkeypatch.setattr(sys, "unraisablehook", lambda u: shown.append(u.exc_value))

    class SignalInDel:
        def __del__(self):
            _interrupt.request(signal.SIGINT)

    def body(argv):
        SignalInDel()
        gc.collect()
        return 0

    assert cli._run("rrr-x")(body)([]) == 130
    assert "interrupted" in one_line(capsys.readouterr().err)
    assert shown == []

    class OtherErrorInDel:
        def __del__(self):
            raise ValueError("not a signal")

    def other(argv):
        OtherErrorInDel()
        gc.collect()
        return 0

    assert cli._run("rrr-x")(other)([]) == 0
    assert [str(e) for e in shown] == ["not a signal"]


def test_a_failure_after_a_recorded_signal_is_the_interrupt(capsys):
    """Ctrl-C during an import can surface as an unchained ImportError: once the signal is
    recorded, the command ends as interrupted (130), not as failed (1)."""
    from rrr_analysis import _interrupt, cli

    def body(argv):
        try:
            _interrupt.request(signal.SIGINT)
        except KeyboardInterrupt:
            pass
        raise ImportError("cannot import name 'x' (most likely due to a circular import)")

    assert cli._run("rrr-x")(body)([]) == 130
    assert "interrupted" in one_line(capsys.readouterr().err)

    def failing(argv):
        raise ImportError("a real one")

    assert cli._run("rrr-x")(failing)([]) == 1


@pytest.mark.parametrize("quiet", [False, True])
def test_without_a_compiler_one_warning_and_none_under_quiet(tmp_path, quiet):
    """Everything runs on CasADi's virtual machine; the warning comes once per process."""
    env = {**os.environ, "MPLBACKEND": "Agg", "CC": str(tmp_path / "no-such-cc"),
           "RRR_ANALYSIS_CACHE": str(tmp_path / "cache")}
    args = ["--case", "1", "--out", tmp_path / "o"] + (["--quiet"] if quiet else [])
    p = subprocess.run(_cmd("rrr-lyapunov", *args), env=env, capture_output=True, text=True,
                       timeout=600)
    assert p.returncode == 0, p.stderr
    vm = json.loads((tmp_path / "o" / "lyapunov_case1.json").read_text())
    if quiet:
        assert p.stderr == "" and p.stdout == ""
        assert vm["case"] == "1" and vm["steps"] == 600
    else:  # one line, however many functions fell back
        assert one_line(p.stderr).startswith("rrr-lyapunov: warning: no C compiler")
        # the same numbers as with the compiled code (this process's, from the cache)
        assert run("rrr-lyapunov", "--case", "1", "--out", tmp_path / "c").returncode == 0
        native = json.loads((tmp_path / "c" / "lyapunov_case1.json").read_text())
        _assert_same_numbers(vm, native)


def _assert_same_numbers(a, b, where="", rel=1e-9):
    """``a`` and ``b`` equal, their floats within ``rel`` (and 1e-12 absolute)."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and sorted(a) == sorted(b), where
        for k in a:
            _assert_same_numbers(a[k], b[k], f"{where}.{k}", rel)
    elif isinstance(a, list):
        assert isinstance(b, list) and len(a) == len(b), where
        for k, (x, y) in enumerate(zip(a, b, strict=True)):
            _assert_same_numbers(x, y, f"{where}[{k}]", rel)
    elif isinstance(a, float):
        assert b == pytest.approx(a, rel=rel, abs=1e-12), where
    else:
        assert a == b, where


def test_a_report_with_a_diverged_run_says_so(tmp_path):
    """A diverged run is a result (in the report, exit 0), and the summary line says so."""
    r = run("rrr-report", "--case", "1", "--controllers", "NONSYNC", "--format", "html",
            "--set", "mismatch.Kb=0.9", "--set", "duration_s=1.0", "--out", tmp_path / "o")
    assert r.returncode == 0, r.stderr
    assert "1 run(s) diverged (see the report): case 1 NONSYNC at t = 0.58 s" in r.stdout
    r = run("rrr-report", *FAST["rrr-report"], "--set", "trajectory.kind=spiral",
            "--out", tmp_path / "p")
    assert r.returncode == 2
    assert "trajectory.kind = 'spiral': unknown" in one_line(r.stderr)
