from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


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
