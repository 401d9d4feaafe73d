"""rrr-sweep from the command line: one line and exit status 2 for bad input, a user's files
never touched, the outputs written."""

import json
import subprocess
import sys

import pytest

pytest.importorskip("distributed")
pd = pytest.importorskip("pandas")

from rrr_analysis import cli  # noqa: E402

STUDY = """
[study]
name = "tiny"
case = "1"
laws = ["NONSYNC"]
design = "lhs"
n = 6
seed = 3
chunk_size = 3
[study.overrides]
duration_s = 1.0
[vary."mismatch.Ra"]
distribution = "uniform"
low = 0.9
high = 1.1
"""


@pytest.fixture
def study(tmp_path):
    path = tmp_path / "tiny.toml"
    path.write_text(STUDY)
    return path


def _sweep(args, capsys):
    rc = cli.sweep_main([str(a) for a in args])
    return rc, capsys.readouterr()


def test_writes_every_output_and_prints_the_success_rates(study, tmp_path, capsys):
    out = tmp_path / "out"
    (out).mkdir()
    (out / "thesis.tex").write_text("mine")
    rc, cap = _sweep([study, "--out", out, "--workers", "0"], capsys)
    assert rc == 0, cap.err
    assert "NONSYNC: 6 ok, 0 diverged, 0 failed (100.0 % ok)" in cap.out
    names = {p.name for p in out.iterdir()}
    assert {"runs.parquet", "runs.csv", "summary.json", "figures", "study.html", "study.toml",
            "chunks", "thesis.tex"} <= names
    assert (out / "thesis.tex").read_text() == "mine"
    runs = pd.read_csv(out / "runs.csv", dtype={"error": str}).fillna({"error": ""})
    assert len(runs) == 6 and list(runs.run_id) == list(range(6))
    pd.testing.assert_frame_equal(pd.read_parquet(out / "runs.parquet"), runs,
                                  check_dtype=False)
    from rrr_analysis.study import Study, run_study

    # the table is the library's run of the same study, value for value
    lib = run_study(Study.from_toml(study), workers=0, progress=False)
    want = lib.runs.astype({"law": str, "status": str}).fillna({"error": ""})
    pd.testing.assert_frame_equal(runs.astype({"law": str, "status": str}), want,
                                  check_dtype=False, check_exact=True)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["laws"]["NONSYNC"]["ok"] == 6
    assert summary["laws"] == json.loads(json.dumps(lib.summary["laws"]))
    # a one-law LHS study has the distributions figure alone, embedded in the page
    assert sorted(p.name for p in (out / "figures").iterdir()) == ["distributions.png",
                                                                   "distributions.svg"]
    assert (out / "study.html").read_text().count("<svg") == 1
    assert Study.from_toml(out / "study.toml") == Study.from_toml(study)


@pytest.mark.parametrize("text, fragment", [
    ('[study]\ncase = "1"\nlaws = ["NONSYNC"]\ndesign = "sobol"\nn = 4\nseed = 0\n'
     '[vary."mismatch.J"]\ndistribution = "uniform"\nlow = 0.9\nhigh = 1.1\n', "design"),
    ('[study]\ncase = "1"\nlaws = ["NOPE"]\ndesign = "random"\nn = 4\nseed = 0\n'
     '[vary."mismatch.J"]\ndistribution = "uniform"\nlow = 0.9\nhigh = 1.1\n', "NOPE"),
    ('[study]\ncase = "1"\nlaws = ["NONSYNC"]\ndesign = "random"\nn = 4\nseed = 0\n'
     '[vary."mismatch.JJ"]\ndistribution = "uniform"\nlow = 0.9\nhigh = 1.1\n',
     "mismatch.JJ"),
    ('[study]\ncase = "1"\nlaws = ["NONSYNC"]\ndesign = "random"\nn = 4\nseed = 0\n'
     '[vary."mismatch.J"]\ndistribution = "uniform"\nlow = 1.1\nhigh = 0.9\n', "low"),
    ("[study\n", "TOML"),
])
def test_a_bad_study_is_one_line_and_status_2(tmp_path, capsys, text, fragment):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    rc, cap = _sweep([path, "--out", tmp_path / "out", "--workers", "0"], capsys)
    assert rc == 2
    line = cap.err.strip()
    assert "\n" not in line and "Traceback" not in line and fragment in line
    assert not (tmp_path / "out").exists()


def test_bad_command_lines_are_refused_before_any_work(study, tmp_path, capsys):
    rc, cap = _sweep([tmp_path / "missing.toml", "--out", tmp_path / "o"], capsys)
    assert rc == 2 and "missing.toml" in cap.err
    afile = tmp_path / "afile"
    afile.write_text("mine")
    rc, cap = _sweep([study, "--out", afile, "--workers", "0"], capsys)
    assert rc == 2 and "existing file" in cap.err and afile.read_text() == "mine"
    rc, cap = _sweep([study, "--out", tmp_path / "o", "--workers", "-1"], capsys)
    assert rc == 2 and "--workers -1" in cap.err
    rc, cap = _sweep([study, "--out", tmp_path / "o", "--resume", "--workers", "0"], capsys)
    assert rc == 2 and "nothing to resume" in cap.err
    with pytest.raises(SystemExit) as info:  # argparse: one of the two
        cli.sweep_main([str(study), "--out", "o", "--workers", "0", "--scheduler", "tcp://x:1"])
    assert info.value.code == 2


def test_a_users_file_under_an_outputs_name_is_never_replaced(study, tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "runs.csv").write_text("my own table")
    rc, cap = _sweep([study, "--out", out, "--workers", "0"], capsys)
    assert rc == 2 and "runs.csv" in cap.err
    assert (out / "runs.csv").read_text() == "my own table"


def test_help_and_version():
    done = subprocess.run([sys.executable, "-m", "rrr_analysis.cli_sweep", "--help"],
                          capture_output=True, text=True)
    assert done.returncode == 0 and "--resume" in done.stdout and "--scheduler" in done.stdout
    done = subprocess.run([sys.executable, "-m", "rrr_analysis.cli_sweep", "--version"],
                          capture_output=True, text=True)
    assert done.returncode == 0 and "rrr-sweep" in done.stdout
