"""An on-disk cache of the report's sections that depend on their inputs alone.

The workspace check and the SMC analysis do not depend on the case, and each case's
tracking bound (an optimal-control solve) only on that case's settings and the robot: a
second ``rrr-report`` with the same inputs takes them from here instead of computing them
again.

An entry is keyed by the sha256 of everything its value depends on: the section's name,
its inputs (settings, robot parameters: plain JSON), the versions of the numerical
packages and a hash of the package's own source (any edit of ``rrr_analysis`` misses the
cache).  Entries live in ``report-v1/`` inside the folder of the compiled code
(:func:`rrr_analysis._compile.cache_folder`, so ``RRR_ANALYSIS_CACHE`` moves both), never
in a report's ``--out``.  Each is a pickle followed by its sha256, written to a private
file and moved into place with ``os.replace`` (no reader ever sees half an entry); an entry
that is unreadable, damaged or does not unpickle is ignored, computed again and replaced.
Where the folder cannot be written, the value is computed and simply not kept.
"""

from __future__ import annotations

import hashlib
import json
import os
import pickle
import tempfile
from pathlib import Path

from .._provenance import package_versions

__all__ = ["cached", "entry_path", "source_hash"]

#: bump when the layout of an entry changes: old entries are then never read
CACHE_VERSION = "report-v1"
#: after the pickle of every entry, followed by the sha256 of the bytes before it
SEAL = b"\0rrr_analysis-section-sha256:"
#: the packages whose versions are part of every key (the numbers they compute)
PACKAGES = ("casadi", "control", "numpy", "scipy")
#: set to 0 (or "no") to compute every section, never reading or writing the cache
ENV_SWITCH = "RRR_ANALYSIS_SECTION_CACHE"

_SOURCE_HASH = None


def source_hash() -> str:
    """sha256 of every ``.py`` file of the package (paths and bytes), computed once."""
    global _SOURCE_HASH
    if _SOURCE_HASH is None:
        root = Path(__file__).resolve().parents[1]
        h = hashlib.sha256()
        for path in sorted(root.rglob("*.py")):
            h.update(str(path.relative_to(root)).encode())
            h.update(b"\0")
            h.update(path.read_bytes())
            h.update(b"\0")
        _SOURCE_HASH = h.hexdigest()
    return _SOURCE_HASH


def _key(section: str, inputs) -> str:
    text = json.dumps({"version": CACHE_VERSION, "section": section, "inputs": inputs,
                       "packages": package_versions(PACKAGES), "source": source_hash()},
                      sort_keys=True, default=repr, allow_nan=True)
    return hashlib.sha256(text.encode()).hexdigest()


def _folder() -> Path | None:
    from .._compile import cache_folder

    try:
        return cache_folder() / CACHE_VERSION
    except RuntimeError:  # no home folder
        return None


def _enabled() -> bool:
    return os.environ.get(ENV_SWITCH, "1").strip().lower() not in ("0", "no", "false", "off")


def entry_path(section: str, inputs) -> Path | None:
    """Where the entry of ``section`` with ``inputs`` is (or would be) kept; None without a
    cache folder."""
    folder = _folder()
    return None if folder is None else folder / f"{section}-{_key(section, inputs)}.pkl"


def _read(path: Path):
    """``(True, value)`` of an intact entry; ``(False, None)`` if missing or damaged."""
    try:
        data = path.read_bytes()
    except OSError:
        return False, None
    n = len(SEAL) + hashlib.sha256().digest_size
    body, seal = data[:-n], data[-n:]
    if len(data) <= n or seal != SEAL + hashlib.sha256(body).digest():
        return False, None
    try:
        return True, pickle.loads(body)
    except Exception:  # noqa: BLE001 - an entry of another layout: compute it again
        return False, None


def _write(path: Path, value) -> None:
    """Write the entry atomically; best effort (a read-only cache keeps nothing)."""
    try:
        body = pickle.dumps(value, protocol=pickle.HIGHEST_PROTOCOL)
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=".part-", suffix=".pkl", dir=path.parent)
        try:
            with os.fdopen(fd, "wb") as f:
                f.write(body + SEAL + hashlib.sha256(body).digest())
            os.replace(tmp, path)
        except BaseException:
            try:
                os.unlink(tmp)
            except OSError:
                pass
            raise
    except (OSError, pickle.PicklingError, TypeError, AttributeError):
        pass


def cached(section: str, inputs, compute):
    """``compute()``, or its value kept from an earlier call with the same ``section`` and
    ``inputs`` (plain JSON data: every input the value depends on besides the package's
    source and the numerical packages' versions, which the key holds anyway)."""
    path = entry_path(section, inputs) if _enabled() else None
    if path is not None:
        ok, value = _read(path)
        if ok:
            return value
    value = compute()
    if path is not None:
        _write(path, value)
    return value
