import re
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"


def _bash_blocks(text):
    blocks, inside = [], None
    for line in text.splitlines():
        if line.startswith("```bash"):
            inside = []
        elif line.startswith("```") and inside is not None:
            blocks.append("\n".join(inside).strip())
            inside = None
        elif inside is not None:
            inside.append(line)
    return blocks


def test_readme_opens_with_the_main_job_and_the_test_command():
    blocks = _bash_blocks((ROOT / "README.md").read_text())
    main_job, tests = blocks[0], blocks[1]
    assert main_job == "pip install . && rrr-report --case all"
    assert "pytest" in tests
    # CI runs exactly the README's test command
    ci = (ROOT / ".ci" / "run").read_text().splitlines()
    assert tests in ci


def _tables():
    import importlib.util

    spec = importlib.util.spec_from_file_location("readme_tables",
                                                  ROOT / "scripts" / "readme_tables.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


T = _tables()
_FAST = [n for n in T.BLOCKS if n not in T.SLOW]


def test_every_generated_block_is_in_the_readme():
    assert set(T.readme_blocks()) == set(T.BLOCKS)


@pytest.mark.parametrize("name", _FAST)
def test_readme_numbers_are_what_the_code_gives(name):
    """Every result number of the README is generated (scripts/readme_tables.py --write)."""
    assert T.readme_blocks()[name] == T.BLOCKS[name](), (
        f"README block {name!r} is stale: run python scripts/readme_tables.py --write {name}")


@pytest.mark.slow
@pytest.mark.parametrize("name", T.SLOW)
def test_slow_readme_numbers_are_what_the_code_gives(name):
    assert T.readme_blocks()[name] == T.BLOCKS[name]()


def _python_blocks(after, before):
    text = README.read_text(encoding="utf-8")
    part = text[text.index(after):text.index(before, text.index(after))]
    return re.findall(r"```python\n(.*?)```", part, flags=re.S)


def test_the_readmes_own_controller_runs_as_written(tmp_path, monkeypatch):
    """The README's "Writing your own controller" code, run as it stands."""
    from rrr_analysis.controllers import LAWS

    monkeypatch.chdir(tmp_path)
    (block,) = _python_blocks("### Writing your own controller", "- `context`")
    scope = {}
    try:
        exec(compile(block, "README.md", "exec"), scope)
        mine, built_in = scope["r"], __import__("rrr_analysis").simulate(2, "NONSYNC")
        assert np.max(np.abs(mine.theta - built_in.theta)) < 1e-12
        assert scope["r"].internals["sigma"].shape == (600, 3)
    finally:
        LAWS.pop("MYSMC", None)


def test_the_readmes_engine_tour_runs_as_written(tmp_path, monkeypatch):
    """The README's engine block (without the report build at its end)."""
    monkeypatch.chdir(tmp_path)
    blocks = _python_blocks("The closed-loop engine runs a control law", "A `Scenario` holds")
    code = blocks[0].split("from rrr_analysis.report.build import build_report")[0]
    scope = {"params": __import__("rrr_analysis").RobotParams.paper()}
    exec(compile("import rrr_analysis as rrr\n" + code, "README.md", "exec"), scope)
    assert (tmp_path / "run.npz").exists() and (tmp_path / "run.csv").exists()
