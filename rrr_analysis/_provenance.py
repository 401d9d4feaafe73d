"""Where the running package came from: the git commit of its source.

A built package (``pip install .``, a wheel) carries ``_build_info.json``, written by the
``build_py`` command of ``setup.py`` from the source tree's git checkout.  An editable
install or a checkout on ``sys.path`` has no such file, and git is asked in the package's
folder instead.
"""

from __future__ import annotations

import importlib.metadata
import json
import subprocess
from importlib import resources
from pathlib import Path

__all__ = ["build_info", "package_versions", "BUILD_INFO_NAME"]

BUILD_INFO_NAME = "_build_info.json"


def _from_file(package="rrr_analysis"):
    try:
        data = resources.files(package).joinpath(BUILD_INFO_NAME).read_text(encoding="utf-8")
    except (FileNotFoundError, ModuleNotFoundError, NotADirectoryError, OSError):
        return None
    try:
        info = json.loads(data)
    except json.JSONDecodeError:
        return None
    return info if isinstance(info, dict) and info.get("commit") else None


def _git(folder, *args):
    try:
        out = subprocess.run(["git", *args], cwd=folder, capture_output=True, text=True,
                             timeout=5)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout if out.returncode == 0 else None


def git_info(folder) -> dict | None:
    """``{"commit", "dirty"}`` of the git checkout holding ``folder``, or None.

    ``dirty``: tracked files differ from the commit (untracked files do not count).
    """
    commit = _git(folder, "rev-parse", "HEAD")
    if not commit:
        return None
    status = _git(folder, "status", "--porcelain", "--untracked-files=no")
    return {"commit": commit.strip(), "dirty": bool(status.strip()) if status is not None
            else None}


def build_info() -> dict:
    """``{"commit", "dirty", "source"}`` of the running package.

    ``source`` is ``"build"`` (recorded when the package was built), ``"git"`` (the
    checkout the package runs from) or ``"unknown"`` (commit and dirty None).
    """
    info = _from_file()
    if info is not None:
        return {"commit": info["commit"], "dirty": info.get("dirty"), "source": "build"}
    info = git_info(Path(__file__).resolve().parent)
    if info is not None:
        return {**info, "source": "git"}
    return {"commit": None, "dirty": None, "source": "unknown"}


def package_versions(names) -> dict:
    """``{name: version}`` of the installed distributions ``names`` (None where one is not
    installed)."""
    out = {}
    for name in names:
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            out[name] = None
    return out
