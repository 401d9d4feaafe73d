"""Row-wise batched evaluation of CasADi Functions, and their compilation to native code.

A Function of one pose is evaluated on an (N, k) batch through ``casadi.Function.map`` in
chunks of at most ``rrr_analysis.kinematics.CHUNK`` rows.  The chunk size is read from the
package at every call, so that setting (or monkeypatching) ``kinematics.CHUNK`` changes
the chunking; this module keeps no copy of it.  Each chunk is padded to a power of two so
that only a few maps are ever built, and the maps are cached per :class:`BatchEvaluator`.

Call by name: ``evaluate(f, pose=P, mode=m)`` returns a dict keyed by the output names of
``f``, as ``f(pose=..., mode=...)`` does in CasADi, so that reordering the outputs of a
Function cannot swap results silently.  Positional inputs give a list in output order, for
the callers not yet moved to names.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from .. import kinematics as _package  # read at call time: the one place CHUNK lives

__all__ = ["THREADS", "BatchEvaluator", "chunk_size"]

#: threads used by mapped calls
THREADS = 2


def chunk_size() -> int:
    """The largest batch of one mapped call: ``rrr_analysis.kinematics.CHUNK``, read now."""
    return _package.CHUNK


class BatchEvaluator:
    """Evaluates CasADi Functions row-wise on batches, with the maps and native code cached.

    One per :class:`~rrr_analysis.kinematics.symbolic.KinematicModel` (one per geometry):
    the caches are keyed by the Function object (no state shared between models).
    """

    def __init__(self):
        self._maps: dict = {}
        self._native: dict = {}

    def mapped(self, f: ca.Function, n: int) -> ca.Function:
        """``f`` mapped over ``n`` rows (``f`` itself for one row), built once."""
        # by the Function itself: robots that share a geometry share this evaluator, and
        # their Functions of other parameters (a mass matrix) share a name; the entry keeps
        # ``f`` alive, so that its id stays its own
        key = (id(f), n)
        if key not in self._maps:
            self._maps[key] = (f.map(n, "thread", THREADS) if n > 1 else f, f)
        return self._maps[key][0]

    def compiled(self, f: ca.Function) -> ca.Function:
        """``f`` compiled to native code once (see :func:`rrr_analysis._compile.compiled`).

        Same name, inputs and outputs as ``f``; ``f`` itself where no C compiler works.
        """
        if id(f) not in self._native:
            from .._compile import compiled as native  # loads only when first needed

            self._native[id(f)] = (native(f), f)
        return self._native[id(f)][0]

    def evaluate(self, f: ca.Function, /, *args, **inputs):
        """Evaluate ``f`` row-wise on (N, k) input arrays.

        Inputs of shape (k,) are broadcast to every row.

        Parameters
        ----------
        f : casadi.Function
            A Function of column-vector inputs and outputs.
        *args : array_like
            The inputs in ``f``'s order (returns a list); or else
        **inputs : array_like
            Every input by its name in ``f.name_in()`` (returns a dict).

        Returns
        -------
        dict of str to ndarray, or list of ndarray
            (N, m) arrays: keyed by ``f.name_out()`` for named inputs, in output order for
            positional ones.

        Raises
        ------
        TypeError
            If named inputs miss or add to ``f.name_in()``, or both styles are mixed.

        Examples
        --------
        >>> from rrr_analysis import kinematics as kin
        >>> km = kin.model()
        >>> km.evaluate(km.reach, pose=[[0.5, 0.35, 0.0]])["margin"].shape
        (1, 3)
        """
        if not inputs:
            return self._rows(f, args)
        if args:
            raise TypeError(f"{f.name()}: give the inputs all by position or all by name")
        names = f.name_in()
        missing = [k for k in names if k not in inputs]
        unknown = [k for k in inputs if k not in names]
        if missing or unknown:
            raise TypeError(f"{f.name()} takes the inputs {names}: missing {missing}, "
                            f"unknown {unknown}")
        outs = self._rows(f, [inputs[k] for k in names])
        return dict(zip(f.name_out(), outs, strict=True))

    def _rows(self, f: ca.Function, inputs) -> list[np.ndarray]:
        rows = [np.atleast_2d(np.asarray(a, dtype=float)) for a in inputs]
        (n,) = np.broadcast_shapes(*(r.shape[:1] for r in rows))  # 1 row broadcasts
        cols = [np.broadcast_to(r, (n, r.shape[1])) for r in rows]
        outs = [np.empty((n, f.numel_out(i))) for i in range(f.n_out())]
        chunk = chunk_size()
        start = 0
        while start < n:
            size = min(chunk, n - start)
            # pad to a power of two (at most the chunk) so that only a few maps are ever built
            m = size if size == 1 else min(chunk, 1 << (size - 1).bit_length())
            block = [c[start:start + size] for c in cols]
            if size < m:
                block = [np.vstack([b, np.repeat(b[-1:], m - size, axis=0)]) for b in block]
            fm = self.mapped(f, m)
            if _dense(fm):
                # through a buffer of raw pointers: a (k, m) CasADi matrix is column-major,
                # the memory of the C-ordered (m, k) block; no conversion to DM and back
                args = [np.ascontiguousarray(b, dtype=float) for b in block]
                res = [np.empty((m, f.numel_out(i))) for i in range(f.n_out())]
                buf, trigger = fm.buffer()
                for i, a in enumerate(args):
                    buf.set_arg(i, memoryview(a))
                for i, a in enumerate(res):
                    buf.set_res(i, memoryview(a))
                trigger()
            else:
                res = [np.asarray(r).T for r in fm.call([ca.DM(b.T) for b in block])]
            for o, r in zip(outs, res, strict=True):
                o[start:start + size] = r[:size]
            start += size
        return outs


def _dense(f: ca.Function) -> bool:
    """Every input and output of ``f`` dense (a buffer holds their nonzeros only)."""
    return all(f.sparsity_in(i).is_dense() for i in range(f.n_in())) and \
        all(f.sparsity_out(i).is_dense() for i in range(f.n_out()))
