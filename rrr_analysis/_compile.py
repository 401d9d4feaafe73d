"""Compile a CasADi Function to native code for the simulator's hot loop.

The generated C is compiled with the system C compiler (about 0.5 s for the multibody
right-hand side, which then evaluates 5 times faster than on CasADi's virtual machine) and
kept in an on-disk cache shared by all processes of the user, so that only the first process
to need a Function pays for the compiler.

The cache folder is ``$RRR_ANALYSIS_CACHE``, else ``$XDG_CACHE_HOME/rrr_analysis``, else
``~/.cache/rrr_analysis``; the libraries live in a versioned subfolder of it, one file per
sha256 of the generated C, the compiler command and flags, the CasADi version and the
platform.  A library is built in a private folder beside its final name and moved there with
``os.replace``, so that no process ever loads a half-written file; it ends with a checksum,
and one that is damaged (truncated, overwritten) or does not load is built again.  Where the
cache folder cannot be created or written, the libraries go to a per-process temporary
folder, removed at exit.  Where no compiler works, the Function is used as it is, with one
warning per process (none after :func:`quiet`, or with ``RRR_ANALYSIS_QUIET=1``).  The least
recently used libraries go when the cache passes :data:`MAX_CACHE_BYTES`.
"""

from __future__ import annotations

import atexit
import hashlib
import os
import platform
import shlex
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import casadi as ca

__all__ = ["compiled", "cache_folder", "quiet"]

#: bump when the layout or the build changes: old libraries are then never loaded
CACHE_VERSION = "v1"
#: what the compiler is given besides the source, the output and the optimization level
CFLAGS = ("-shared", "-fPIC", "-pipe")
#: the optimization level of :func:`compiled` unless told
OPT_LEVEL = 1
#: the cache's size beyond which the least recently used libraries are removed, bytes
#: (a multibody plant is about 50 kB; every mismatch factor or robot is a plant of its own)
MAX_CACHE_BYTES = 256 * 2**20
#: a build folder older than this was left by a killed process, s
STALE_BUILD_S = 24 * 3600
#: ends every cached library, followed by the sha256 of the bytes before it (the dynamic
#: loader ignores bytes past the ELF data)
SEAL = b"\0rrr_analysis-sha256:"

# Per-process state, as a compiler cache needs: what this process has loaded, its fallback
# folder, and whether the one warning has been given.
_LOADED: dict = {}
_DIR = None
_WARNED = False
_QUIET = False


class _CompileError(RuntimeError):
    pass


def quiet(flag: bool = True) -> None:
    """Give no warning when a Function has to run on CasADi's virtual machine.

    For the command-line tools' ``--quiet``; ``RRR_ANALYSIS_QUIET=1`` does the same.
    """
    global _QUIET
    _QUIET = bool(flag)


def _warn_once(message):
    global _WARNED
    if _WARNED or _QUIET or os.environ.get("RRR_ANALYSIS_QUIET", "") not in ("", "0"):
        return
    _WARNED = True
    warnings.warn(message, RuntimeWarning, stacklevel=4)


def cache_folder() -> Path:
    """The folder of this version's compiled libraries (it may not exist yet).

    Raises
    ------
    RuntimeError
        If no cache folder is set and the home folder cannot be determined.
    """
    root = os.environ.get("RRR_ANALYSIS_CACHE")
    if not root:
        xdg = os.environ.get("XDG_CACHE_HOME")
        # the XDG spec: a relative XDG_CACHE_HOME is invalid and is ignored
        base = Path(xdg) if xdg and os.path.isabs(xdg) else Path.home() / ".cache"
        root = base / "rrr_analysis"
    return Path(os.path.abspath(root)) / f"compiled-{CACHE_VERSION}"


def _workdir():
    global _DIR
    if _DIR is None:
        _DIR = tempfile.mkdtemp(prefix="rrr_analysis_cc_")
        atexit.register(shutil.rmtree, _DIR, ignore_errors=True)
    return Path(_DIR)


def _compiler():
    """The compiler's command (``$CC`` may hold arguments, as in ``ccache gcc``), or None."""
    try:
        argv = shlex.split(os.environ.get("CC") or "gcc")
    except ValueError:
        return None
    return argv if argv and shutil.which(argv[0]) is not None else None


def _flags(opt_level) -> tuple:
    return (*CFLAGS, f"-O{int(opt_level)}")


def _key(code: str, argv, opt_level=OPT_LEVEL) -> str:
    h = hashlib.sha256()
    for part in (CACHE_VERSION, ca.__version__, sys.platform, platform.machine(),
                 shlex.join([*argv, *_flags(opt_level)]), code):
        h.update(part.encode())
        h.update(b"\0")
    return h.hexdigest()


def _seal(lib: Path):
    data = lib.read_bytes()
    with open(lib, "ab") as fh:
        fh.write(SEAL + hashlib.sha256(data).digest())


def _intact(lib: Path) -> bool:
    """Whether ``lib`` is whole: a truncated or damaged library can crash the process that
    loads it (SIGBUS), so it is checked before it is loaded."""
    try:
        data = lib.read_bytes()
    except OSError:
        return False
    n = len(SEAL) + hashlib.sha256().digest_size
    body, seal = data[:-n], data[-n:]
    return len(data) > n and seal == SEAL + hashlib.sha256(body).digest()


def _load(name, lib: Path):
    """The library's Function, or None if it is missing, damaged or does not load."""
    if not _intact(lib):
        return None
    try:
        out = ca.external(name, str(lib))
    except RuntimeError:  # not a library, or without the Function
        return None
    try:
        os.utime(lib)  # recently used: the last to be evicted
    except OSError:
        pass
    return out


def _run(cmd, scratch):
    """Run the compiler in ``scratch``, with its own temporary files there too.

    In a session of its own, so that on Ctrl-C or any error the whole compiler (driver,
    cc1, as, ld) is killed before its folder is removed: nothing can write there after.
    """
    proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, env={**os.environ, "TMPDIR": str(scratch)},
                            cwd=scratch, start_new_session=True)
    try:
        _, err = proc.communicate()
    except BaseException:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except OSError:
            pass
        proc.wait()
        raise
    if proc.returncode != 0:
        lines = err.decode(errors="replace").strip().splitlines()
        raise _CompileError(f"{shlex.join(cmd[:1])} exited with status {proc.returncode}"
                            + (f": {lines[0]}" if lines else ""))


def _build(name, code, argv, folder: Path, filename, opt_level=OPT_LEVEL) -> Path:
    """Compile ``code`` to ``folder/filename``, never leaving anything else behind.

    Raises
    ------
    OSError
        If ``folder`` cannot be created or written.
    _CompileError
        If the compiler fails.
    """
    folder.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix=".build-", dir=folder) as build:
        (Path(build) / f"{name}.c").write_text(code, encoding="utf-8")
        # relative names: the same library, byte for byte, whichever folder it is built in
        _run([*argv, *_flags(opt_level), f"{name}.c", "-o", f"{name}.so"], build)
        _seal(Path(build) / f"{name}.so")
        os.replace(Path(build) / f"{name}.so", folder / filename)  # the old or the new, never half
    return folder / filename


def _prune(folder: Path, keep: Path):
    """Remove the least recently used libraries past :data:`MAX_CACHE_BYTES`, and build
    folders a killed process left.  Best effort: another process may be doing the same."""
    now = time.time()
    libs = []
    try:
        entries = list(os.scandir(folder))
        total = keep.stat().st_size
    except OSError:
        return
    for e in entries:
        try:
            st = e.stat(follow_symlinks=False)
            if e.name.startswith(".build-") and now - st.st_mtime > STALE_BUILD_S:
                shutil.rmtree(e.path, ignore_errors=True)
            elif e.name.endswith(".so") and e.path != str(keep):
                libs.append((st.st_mtime, st.st_size, e.path))
        except OSError:
            continue
    total += sum(size for _, size, _ in libs)
    for _, size, path in sorted(libs):
        if total <= MAX_CACHE_BYTES:
            break
        try:
            os.unlink(path)
        except OSError:
            continue
        total -= size


def _native(f: ca.Function, derivatives=(), opt_level=OPT_LEVEL) -> ca.Function:
    argv = _compiler()
    if argv is None:
        _warn_once(f"no C compiler ({os.environ.get('CC') or 'gcc'}) found: CasADi Functions "
                   "run on CasADi's virtual machine, which is slower (set CC to a C compiler)")
        return f
    name = f.name()
    gen = ca.CodeGenerator(f"{name}.c", {"with_header": False})
    gen.add(f)
    for d in derivatives:
        gen.add(d)
    code = gen.dump()
    filename = f"{name}-{_key(code, argv, opt_level)}.so"
    try:
        folder = cache_folder()
    except RuntimeError:  # no home folder
        folder = None
    for seen in (folder, _DIR):  # built before, by any process or by this one
        out = _load(name, Path(seen) / filename) if seen is not None else None
        if out is not None:
            return out
    try:
        try:
            if folder is None:
                raise OSError("no cache folder")
            lib = _build(name, code, argv, folder, filename, opt_level)
            _prune(folder, lib)
        except OSError:  # read-only or unusable cache: this process's own folder
            lib = _build(name, code, argv, _workdir(), filename, opt_level)
        out = _load(name, lib)
        if out is None:
            try:  # not left in the cache, where every process would load it in vain
                lib.unlink()
            except OSError:
                pass
            raise _CompileError(f"the compiled library {lib} does not load")
        return out
    except (_CompileError, OSError) as exc:
        _warn_once(f"could not compile {name} ({exc}): it and any other Function that fails "
                   "to compile run on CasADi's virtual machine, which is slower")
        return f


def compiled(f: ca.Function, *derivatives: ca.Function, opt_level=OPT_LEVEL) -> ca.Function:
    """``f`` compiled to a shared library and loaded back (same name, inputs, outputs).

    ``derivatives`` go into the same library, named as CasADi looks them up there
    (``jac_<name>``: the Jacobian, with the signature of ``f.jacobian()``), so that the
    loaded Function differentiates by compiled code of one's own rather than not at all.
    The library comes from the on-disk cache when a process has built it before; ``f``
    itself is returned (and one warning given per process) where no compiler works.
    ``opt_level`` is the compiler's ``-O`` level (0 for a large function whose build at
    -O1 would cost more than its faster code saves).
    """
    key = (f.name(), f.serialize(), *(d.serialize() for d in derivatives), opt_level)
    if key not in _LOADED:
        _LOADED[key] = _native(f, derivatives, opt_level)
    return _LOADED[key]
