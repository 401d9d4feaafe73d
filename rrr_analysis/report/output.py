"""Atomic output folders: a run writes into a temporary folder that replaces the target
only when complete, so a failed run never leaves half a result in place of a good one."""

from __future__ import annotations

import contextlib
import shutil
import tempfile
from pathlib import Path

__all__ = ["atomic_output_dir", "atomic_output_entries"]


@contextlib.contextmanager
def atomic_output_dir(out):
    """Yield a fresh temporary folder beside ``out``; on success it becomes ``out``.

    On an exception (including KeyboardInterrupt) the temporary folder is removed and an
    existing ``out`` is left untouched.
    """
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.partial-", dir=out.parent))
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    old = None
    if out.exists():
        old = out.parent / f".{out.name}.old-{tmp.name.rsplit('-', 1)[-1]}"
        out.rename(old)
    tmp.rename(out)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


@contextlib.contextmanager
def atomic_output_entries(out):
    """Yield a temporary folder inside ``out``; on success its entries replace the entries
    of the same names in ``out``, leaving every other entry of ``out`` alone.

    For an output folder shared with other tools (``reports/``).  Each replacement is a
    rename on the same file system; on an exception nothing in ``out`` is touched.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=".partial-", dir=out))
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    old = Path(tempfile.mkdtemp(prefix=".old-", dir=out))
    try:
        for entry in sorted(tmp.iterdir()):
            target = out / entry.name
            if target.exists():
                target.rename(old / entry.name)
            entry.rename(target)
    finally:
        shutil.rmtree(old, ignore_errors=True)
        shutil.rmtree(tmp, ignore_errors=True)
