import ast
import re
import subprocess
import sys
from pathlib import Path

import pytest

DERIVATIONS = Path(__file__).resolve().parents[1] / "derivations"
SCRIPTS = sorted(p for p in DERIVATIONS.glob("*.py") if not p.name.startswith("_"))


def _declared(script):
    """The ERRATA tuple a script declares (read without running it)."""
    for node in ast.parse(script.read_text()).body:
        if isinstance(node, ast.Assign) and any(getattr(t, "id", None) == "ERRATA"
                                                for t in node.targets):
            return set(ast.literal_eval(node.value))
    raise AssertionError(f"{script.name} declares no ERRATA")


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: p.name)
def test_derivation_script_passes(script):
    proc = subprocess.run([sys.executable, script.name], cwd=DERIVATIONS, capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "all checks passed" in proc.stdout


def test_errata_table_is_in_step_with_the_scripts():
    rows = [line for line in (DERIVATIONS / "ERRATA.md").read_text().splitlines()
            if re.match(r"\| eq\. \(\d+\)", line)]
    table = {}
    for row in rows:
        cells = [c.strip() for c in row.strip("|").split("|")]
        assert len(cells) == 5, row
        table[cells[0]] = cells[4]
    for script in SCRIPTS:
        claimed = {eq for eq, s in table.items() if s == script.name}
        assert claimed == _declared(script), script.name
    named = {s for s in table.values() if s != "-"}
    assert named <= {s.name for s in SCRIPTS}


def test_a_failing_check_fails_the_script(tmp_path):
    (tmp_path / "_check.py").write_text((DERIVATIONS / "_check.py").read_text())
    (tmp_path / "bad.py").write_text("from _check import check, finish\n"
                                     "check('one and one', 1 + 1 == 3)\nfinish()\n")
    proc = subprocess.run([sys.executable, "bad.py"], cwd=tmp_path, capture_output=True,
                          text=True)
    assert proc.returncode == 1 and "[FAIL] one and one" in proc.stdout
