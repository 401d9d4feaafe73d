"""Safe output folders: every command writes its files this way, and only this way.

A run writes into a temporary folder *inside* the output folder.  When the run has
succeeded, each new entry replaces the entry of the same name, and the entries that this
command wrote last time but not this time are removed; every other entry of the folder (a
user's files, another command's output) is left alone.  On any failure, Ctrl-C or SIGTERM
the temporary folder is removed and the folder is exactly as it was.

Which entries a command wrote is recorded in a small hidden manifest,
``.rrr_analysis-<command>.json``, with the inode of each entry: an entry that has been
replaced since (by a user, or by another command) is no longer this command's and is never
removed.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import tempfile
from pathlib import Path

from ..errors import OutputError

__all__ = ["atomic_output", "check_output_folder", "MANIFEST_PREFIX"]

MANIFEST_PREFIX = ".rrr_analysis-"
_TMP_PREFIX = ".rrr_analysis-partial-"
_OLD_PREFIX = ".rrr_analysis-old-"


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def check_output_folder(out) -> Path:
    """Check, before any work, that ``out`` is or can be made a folder.

    Raises
    ------
    OutputError
        When ``out`` (or one of its parents) is an existing file, or the nearest existing
        parent is not writable.
    """
    out = Path(out)
    if str(out) == "":
        raise OutputError("--out '': empty path")
    if out.exists() and not out.is_dir():
        raise OutputError(f"--out {str(out)!r}: is an existing file, not a folder (it was "
                          "left untouched)")
    probe = out
    while not probe.exists():
        if probe.parent == probe:
            break
        probe = probe.parent
    if probe.exists() and not probe.is_dir():
        raise OutputError(f"--out {str(out)!r}: {str(probe)!r} is a file, not a folder")
    if probe.exists() and not os.access(probe, os.W_OK | os.X_OK):
        raise OutputError(f"--out {str(out)!r}: {str(probe)!r} is not writable")
    return out


def _manifest_path(out: Path, command: str) -> Path:
    return out / f"{MANIFEST_PREFIX}{command}.json"


def _read_manifest(path: Path) -> dict:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        entries = data.get("entries", {})
        return {str(k): int(v) for k, v in entries.items()}
    except (OSError, ValueError, AttributeError, TypeError):
        return {}


def _remove(path: Path):
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
    else:
        with contextlib.suppress(OSError):
            path.unlink()


@contextlib.contextmanager
def _signals_blocked():
    """Hold SIGINT and SIGTERM while the entries are swapped (a few renames), so that an
    interruption comes before or after the swap, never in the middle of it."""
    sigs = {signal.SIGINT, signal.SIGTERM}
    try:
        old = signal.pthread_sigmask(signal.SIG_BLOCK, sigs)
    except (AttributeError, ValueError, OSError):  # not the main thread, or no POSIX masks
        old = None
    try:
        yield
    finally:
        if old is not None:
            signal.pthread_sigmask(signal.SIG_SETMASK, old)


@contextlib.contextmanager
def atomic_output(out, command: str):
    """Yield a temporary folder inside ``out``; on success its entries become ``out``'s.

    Parameters
    ----------
    out : path
        The output folder; created (with the user's umask) if missing.  ``.`` works.
    command : str
        Who writes (``"rrr-report"``, ``"rrr-workspace"``, ...): names the manifest, so
        that an entry this command wrote last time and does not write now is removed, and
        nothing else.

    On an exception (including KeyboardInterrupt and the SIGTERM that the command-line
    entry points turn into one) the temporary folder is removed and ``out`` is untouched.
    """
    out = check_output_folder(out)
    mask = _umask()
    out.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=_TMP_PREFIX, dir=out))
    try:
        os.chmod(tmp, 0o777 & ~mask)  # mkdtemp makes 0700; the output gets the umask's
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    manifest = _manifest_path(out, command)
    previous = _read_manifest(manifest)
    with _signals_blocked():
        old = Path(tempfile.mkdtemp(prefix=_OLD_PREFIX, dir=out))
        try:
            written = {}
            for entry in sorted(tmp.iterdir()):
                target = out / entry.name
                if target.exists() or target.is_symlink():
                    target.rename(old / entry.name)
                entry.rename(target)
                written[entry.name] = os.lstat(target).st_ino
            for name, inode in previous.items():
                stale = out / name
                if name in written or "/" in name or name.startswith(MANIFEST_PREFIX):
                    continue
                with contextlib.suppress(OSError):
                    if os.lstat(stale).st_ino == inode:  # still the one this command wrote
                        stale.rename(old / name)
            text = json.dumps({"command": command, "entries": written}, indent=1) + "\n"
            part = out / f"{_TMP_PREFIX}manifest"
            part.write_text(text, encoding="utf-8")
            part.replace(manifest)
        finally:
            shutil.rmtree(old, ignore_errors=True)
            shutil.rmtree(tmp, ignore_errors=True)
