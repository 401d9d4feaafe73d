"""Tiny helper shared by the derivation scripts: record checks, exit non-zero on failure."""

import sys

_failures = []


def check(name, ok, detail=""):
    """Print one check; remember it when it fails."""
    print(f"[{'ok' if ok else 'FAIL'}] {name}" + (f": {detail}" if detail else ""))
    if not ok:
        _failures.append(name)


def finish():
    """Exit with status 1 if any check failed."""
    if _failures:
        print(f"{len(_failures)} check(s) failed: {', '.join(_failures)}")
        sys.exit(1)
    print("all checks passed")
