"""Build hook only: the metadata lives in pyproject.toml.

``build_py`` also writes ``rrr_analysis/_build_info.json`` into the build directory, with
the commit of the source tree (``git rev-parse HEAD``) and whether its tracked files were
modified, so that a non-editable install can report which source it was built from.
Editable installs write nothing: they read git at run time (rrr_analysis._provenance).
"""

import json
import os
import subprocess

from setuptools import setup
from setuptools.command.build_py import build_py


def _git(*args):
    try:
        out = subprocess.run(["git", *args], cwd=os.path.dirname(os.path.abspath(__file__)),
                             capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout if out.returncode == 0 else None


class build_py_with_info(build_py):
    def run(self):
        super().run()
        if getattr(self, "editable_mode", False):
            return
        commit = _git("rev-parse", "HEAD")
        if not commit:  # not a checkout (an sdist): the run time says "unknown"
            return
        status = _git("status", "--porcelain", "--untracked-files=no")
        info = {"commit": commit.strip(),
                "dirty": bool(status.strip()) if status is not None else None}
        target = os.path.join(self.build_lib, "rrr_analysis", "_build_info.json")
        os.makedirs(os.path.dirname(target), exist_ok=True)
        with open(target, "w", encoding="utf-8") as f:
            json.dump(info, f)
            f.write("\n")


setup(cmdclass={"build_py": build_py_with_info})
