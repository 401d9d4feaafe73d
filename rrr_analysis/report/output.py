"""Safe output folders: every command writes its files this way, and only this way.

A run writes into a temporary folder *inside* the output folder.  When the run has
succeeded, each new entry replaces the entry of the same name, and the entries that this
command wrote last time but not this time are removed; every other entry of the folder (a
user's files, another command's output) is left alone.  On any failure, Ctrl-C or SIGTERM
the temporary folder is removed, and so are the folders the run created, and the output
folder is exactly as it was.

Which entries a command wrote is recorded in a small hidden manifest,
``.rrr_analysis-<command>.json``, with the identity of each entry (inode, size and
modification time).  An entry of the same name that is not recorded there, or has changed
since (a user's file, or another command's), is never replaced or removed: the run stops
with :class:`~rrr_analysis.errors.OutputError` naming it, before any work when the
command names its entries up front.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import tempfile
from pathlib import Path

from .. import _interrupt
from ..errors import OutputError

__all__ = ["atomic_output", "check_output_folder", "check_entries", "MANIFEST_PREFIX"]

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
        When ``out`` is empty, is an existing file, has a file among its parents, or the
        nearest existing parent is not writable.
    """
    if out is None or str(out).strip() == "":
        raise OutputError(f"--out {'' if out is None else str(out)!r}: empty path (use . for "
                          "the current folder)")
    out = Path(out)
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


def _identity(path: Path) -> list:
    st = os.lstat(path)
    return [st.st_ino, st.st_size if not path.is_dir() else 0, st.st_mtime_ns]


def _read_manifest(path: Path) -> dict:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        return {str(k): [int(x) for x in v] for k, v in data.get("entries", {}).items()}
    except (OSError, ValueError, AttributeError, TypeError):
        return {}


def _ours(path: Path, manifest: dict) -> bool:
    """Whether ``path`` is the entry this command recorded (the same inode, size and
    modification time: a file a user deleted and wrote anew is not)."""
    recorded = manifest.get(path.name)
    if recorded is None:
        return False
    try:
        return _identity(path) == recorded
    except OSError:
        return False


def _exists(path: Path) -> bool:
    return path.exists() or path.is_symlink()


def _check_names(out: Path, names, manifest: dict, command: str):
    for name in names:
        target = out / name
        if _exists(target) and not _ours(target, manifest):
            raise OutputError(
                f"--out {str(out)!r}: {name} exists and is not the one {command} wrote there "
                f"last (a file of yours, or changed since); move it away or choose another "
                f"--out: nothing was written")


def check_entries(out, command: str, names) -> None:
    """Check, before any work, that none of ``names`` in ``out`` is an entry that
    ``command`` did not write there (what :func:`atomic_output` checks again at the end:
    a command that writes its outputs only after a long computation calls this first).

    Raises
    ------
    OutputError
        Naming the first such entry.
    """
    out = check_output_folder(out)
    if out.is_dir():
        manifest_file = _manifest_path(out, command)
        previous = _read_manifest(manifest_file) if manifest_file.exists() else {}
        _check_names(out, names, previous, command)


@contextlib.contextmanager
def _signals_blocked():
    """Hold SIGINT and SIGTERM while the entries are swapped (a few renames), so that an
    interruption comes before or after the swap, never in the middle of it.

    The mask holds them in this thread only, and the kernel gives a signal sent to the
    process (Ctrl-C, ``kill``) to any thread that does not block it, such as numpy's and
    CasADi's, after which Python runs the handler here all the same: so the Python
    handlers are replaced too, by one that records the signal, raised again after the
    swap."""
    sigs = (signal.SIGINT, signal.SIGTERM)
    pending, handlers = [], {}
    try:
        for s in sigs:
            handlers[s] = signal.signal(s, lambda signum, frame: pending.append(signum))
    except ValueError:  # not the main thread, where Python handlers run
        pass
    try:
        old = signal.pthread_sigmask(signal.SIG_BLOCK, set(sigs))
    except (AttributeError, ValueError, OSError):  # no POSIX masks
        old = None
    try:
        yield
    finally:
        if old is not None:
            signal.pthread_sigmask(signal.SIG_SETMASK, old)
        for s, handler in handlers.items():
            signal.signal(s, signal.SIG_DFL if handler is None else handler)
        if pending:
            signal.raise_signal(pending[0])  # to the handler it was meant for


def _make_folder(out: Path) -> list:
    """Create ``out`` and its missing parents (mkdir applies the umask); returns the folders
    created, deepest last.  OSError becomes OutputError."""
    missing = []
    p = out
    while not _exists(p):
        missing.append(p)
        if p.parent == p:
            break
        p = p.parent
    created = []
    try:
        for d in reversed(missing):
            d.mkdir()
            created.append(d)
    except OSError as exc:
        _remove_created(created)
        raise OutputError(f"--out {str(out)!r}: cannot create {str(exc.filename or out)!r} "
                          f"({exc.strerror})") from None
    return created


def _remove_created(created):
    for d in reversed(created):
        with contextlib.suppress(OSError):
            d.rmdir()  # only if still empty


@contextlib.contextmanager
def atomic_output(out, command: str, names=()):
    """Yield a temporary folder inside ``out``; on success its entries become ``out``'s.

    Parameters
    ----------
    out : path
        The output folder; created (with the user's umask) if missing.  ``.`` works.
    command : str
        Who writes (``"rrr-report"``, ``"rrr-workspace"``, ...): names the manifest, so
        that an entry this command wrote last time and does not write now is removed, and
        nothing else.
    names : iterable of str
        Entries the run may write, checked before it starts (see the module docstring);
        every entry it does write is checked again before the swap.

    Raises
    ------
    OutputError
        When ``out`` cannot be created or written, or an entry of the same name as one of
        the run's is not this command's.

    On an exception (including KeyboardInterrupt and the SIGTERM that the command-line
    entry points turn into one) the temporary folder and the folders the run created are
    removed, and ``out`` is untouched.
    """
    out = check_output_folder(out)
    mask = _umask()
    manifest_file = _manifest_path(out, command)
    previous = _read_manifest(manifest_file) if manifest_file.exists() else {}
    if out.is_dir():
        _check_names(out, names, previous, command)
    created = _make_folder(out)
    try:
        tmp = Path(tempfile.mkdtemp(prefix=_TMP_PREFIX, dir=out))
    except OSError as exc:
        _remove_created(created)
        raise OutputError(f"--out {str(out)!r}: cannot write there ({exc.strerror})") from None
    try:
        os.chmod(tmp, 0o777 & ~mask)  # mkdtemp makes 0700; the output gets the umask's
        yield tmp
        _interrupt.check()  # a Ctrl-C that C code swallowed: do not write this output
        entries = sorted(tmp.iterdir())
        _check_names(out, [e.name for e in entries], previous, command)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        _remove_created(created)
        raise
    with _signals_blocked():
        old = Path(tempfile.mkdtemp(prefix=_OLD_PREFIX, dir=out))
        try:
            written = {}
            for entry in entries:
                target = out / entry.name
                if _exists(target):
                    target.rename(old / entry.name)
                entry.rename(target)
                written[entry.name] = _identity(target)
            for name in previous:
                stale = out / name
                if name in written or "/" in name or name.startswith(MANIFEST_PREFIX):
                    continue
                if _exists(stale) and _ours(stale, previous):
                    stale.rename(old / name)
            text = json.dumps({"command": command, "entries": written}, indent=1) + "\n"
            part = out / f"{_TMP_PREFIX}manifest"
            part.write_text(text, encoding="utf-8")
            part.replace(manifest_file)
        finally:
            shutil.rmtree(old, ignore_errors=True)
            shutil.rmtree(tmp, ignore_errors=True)
