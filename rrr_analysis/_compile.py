"""Compile a CasADi Function to native code for the simulator's hot loop.

The generated C is compiled with the system C compiler into a per-process temporary folder
(about 0.5 s for the multibody right-hand side, 5 times faster to evaluate than CasADi's
virtual machine).  Where no compiler works, the Function is used as it is, with a warning.
"""

from __future__ import annotations

import atexit
import os
import shutil
import subprocess
import tempfile
import warnings

import casadi as ca

__all__ = ["compiled"]

_DIR = None
_CACHE: dict = {}


def _workdir():
    global _DIR
    if _DIR is None:
        _DIR = tempfile.mkdtemp(prefix="rrr_analysis_cc_")
        atexit.register(shutil.rmtree, _DIR, ignore_errors=True)
    return _DIR


def compiled(f: ca.Function) -> ca.Function:
    """``f`` compiled to a shared library and loaded back (same name, inputs, outputs)."""
    key = (f.name(), f.serialize())
    if key in _CACHE:
        return _CACHE[key]
    cc = os.environ.get("CC", "gcc")
    out = f
    if shutil.which(cc) is not None:
        d = _workdir()
        stem = f"{f.name()}_{len(_CACHE)}"
        try:
            gen = ca.CodeGenerator(f"{stem}.c", {"with_header": False})
            gen.add(f)
            gen.generate(d + os.sep)
            lib = os.path.join(d, f"{stem}.so")
            subprocess.run([cc, "-shared", "-fPIC", "-O1", os.path.join(d, f"{stem}.c"), "-o",
                            lib], check=True, capture_output=True)
            out = ca.external(f.name(), lib)
        except (subprocess.CalledProcessError, RuntimeError, OSError) as exc:
            warnings.warn(f"could not compile {f.name()} ({exc}); using CasADi's virtual "
                          "machine, which is slower", RuntimeWarning, stacklevel=2)
            out = f
    else:
        warnings.warn(f"no C compiler ({cc}) found; {f.name()} runs on CasADi's virtual "
                      "machine, which is slower", RuntimeWarning, stacklevel=2)
    _CACHE[key] = out
    return out
