"""SYNC1 (the fuzzy PD tracking controller plus the ANFIS synchronization compensator of
:mod:`.anfis`) as a CasADi step, for the engine's compiled loop.

The step is :meth:`FuzzyPD.voltage`, :meth:`ANFIS.step` and the saturation of
:meth:`Controller.step` with numpy's arithmetic in numpy's order, so that the compiled loop
and the Python steps agree bitwise:

- ``np.sum`` over 4 (or 2) values adds them left to right; the fuzzy rule base's
  ``np.einsum("ki,kj,ij->k")`` adds its 9 products left to right from 0 with i outer (both
  measured: other orders differ on a few % of random inputs);
- ``a ** 2`` of an array is numpy's square, ``a * a`` (CasADi's constant power 2 is too);
- ``np.clip``, ``np.maximum`` and ``np.minimum`` are ``fmin`` / ``fmax`` (equal for
  every number; only NaN differs, and a NaN stops the run either way);
- ``np.exp`` of a float64 array is not libm's ``exp``: on a CPU with AVX512-SKX numpy's
  wheels call Intel's SVML kernel ``__svml_exp8_ha``, which differs from libm in the last
  bit on about 5 % of arguments.  :func:`svml_exp` is that kernel's arithmetic (table of
  2^(j/16), degree-6 polynomial, FMAs) in plain float64 operations, the FMAs emulated
  exactly with Dekker's product and Knuth's sum (see :func:`_fma`).  :data:`NUMPY_EXP`
  says, from a probe of numpy at import, which exp this numpy computes ('svml' or 'libm');
  it is part of the step's key.

state = per actuator k: the membership centres (2 inputs x 2 MFs), then the widths (same
layout), then the consequents (4 rules x (a, b, c)): 60 values, in the layout of
``ANFIS.centre``, ``ANFIS.width`` and ``ANFIS.conseq`` flattened row-major.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["sync1_step", "sync1_state0", "sync1_constants", "svml_exp", "SYNC1_CONSTANTS",
           "SYNC1_RECORDS", "NUMPY_EXP"]

#: the numbers of a SYNC1 step, in the order of the constants vector
SYNC1_CONSTANTS = ("fuzzy_gain_times_N", "e_scale", "de_scale", "Kb", "gear_ratio",
                   "eps_scale", "anfis_gain_V", "lr_consequent", "lr_premise", "v_max_V",
                   "one")
#: the record of a SYNC1 step: (name, width); ``eps`` is (3, 2) row-major
SYNC1_RECORDS = (("v_track_V", 3), ("saturated", 3), ("v_sync_V", 3), ("eps", 6),
                 ("u_sync_V", 3))
_N_STATE = 12 + 12 + 36

# -- numpy's exp: SVML's __svml_exp8_ha (the data of numpy's wheel, read from the binary) ---

_TOP = [float.fromhex(h) for h in (
    "0x1.0000000000000p+0", "0x1.0b5586cf9890fp+0", "0x1.172b83c7d517bp+0",
    "0x1.2387a6e756238p+0", "0x1.306fe0a31b715p+0", "0x1.3dea64c123422p+0",
    "0x1.4bfdad5362a27p+0", "0x1.5ab07dd485429p+0", "0x1.6a09e667f3bcdp+0",
    "0x1.7a11473eb0187p+0", "0x1.8ace5422aa0dbp+0", "0x1.9c49182a3f090p+0",
    "0x1.ae89f995ad3adp+0", "0x1.c199bdd85529cp+0", "0x1.d5818dcfba487p+0",
    "0x1.ea4afa2a490dap+0")]  # 2^(j/16) rounded
_TAIL = [float.fromhex(h) for h in (
    "0x0.0p+0", "0x1.79aa65d837b6dp-54", "-0x1.01b15eaa59348p-55", "0x1.68efde3a8a894p-54",
    "0x1.34d754db0abb6p-55", "0x1.59f48a72a4c6dp-55", "0x1.690cebb7aafb0p-56",
    "0x1.063e1e21c5409p-54", "-0x1.3b3efbf5e2228p-54", "-0x1.b32dcb94da51dp-56",
    "0x1.db72fc1f0eab4p-55", "0x1.1affc2b91ce27p-56", "0x1.c1a7792cb3387p-55",
    "0x1.36eae30af0cb3p-56", "0x1.4a385a63d07a7p-56", "-0x1.ff7128fd391f0p-55")]
_INV_LN2 = float.fromhex("0x1.71547652b82fep+0")
_LN2_HI = float.fromhex("0x1.62e42fefa39efp-1")
_LN2_LO = float.fromhex("0x1.abc9e3b39803fp-56")
_A = [float.fromhex(h) for h in (  # exp(r) - 1 = r (A0 + A1 r + ... + A5 r^5)
    "0x1.fffffffffff70p-1", "0x1.000000000d008p-1", "0x1.5555553939732p-3",
    "0x1.55557242d68fep-5", "0x1.1101cbbc265c0p-7", "0x1.7411836940c04p-10")]
#: |x| from which SVML leaves the main path for its scalar "rare" routine
_RARE = float.fromhex("0x1.61da04cbafe44p+9")  # 707.7
_SPLIT = 134217729.0  # 2^27 + 1 (Veltkamp)

# SVML's scalar routine for |x| >= 707.7 (__svml_dexp_ha_cout_rare_internal): k = rint(64 x /
# ln 2) by a shifter, no FMA, 2^(k/64) from a table of 64 (high, low) pairs, the scale built
# in the exponent bits (here exact products by powers of two)
_R = {name: float.fromhex(h) for name, h in (
    ("inv_ln2_64", "0x1.71547652b82fep+6"), ("shift", "0x1.8000000000000p+52"),
    ("c2", "0x1.0000000000000p-1"), ("c3", "0x1.55555555548f8p-3"),
    ("c4", "0x1.5555555558fccp-5"), ("c5", "0x1.111123aaf20d3p-7"),
    ("c6", "0x1.6c16a1c2a3ffdp-10"), ("over", "0x1.62e42fefa39efp+9"),
    ("subnormal", "-0x1.6232bdd7abcd2p+9"), ("under", "-0x1.74910d52d3051p+9"),
    ("ln2_64_hi", "0x1.62e42fefa0000p-7"), ("ln2_64_lo", "0x1.cf79abc9e3b3ap-46"),
    ("split", "0x1.8000000000000p+32"))}
_RARE_TABLE = [float.fromhex(h) for h in (  # (2^(j/64) high, low) pairs, j = 0 .. 63
    "0x1.0000000000000p+0", "0x0.0p+0", "0x1.02c9a3e778061p+0", "-0x1.160139cd8dc5dp-56",
    "0x1.059b0d3158574p+0", "0x1.cd2523567f613p-55", "0x1.0874518759bc8p+0",
    "0x1.0f74e61e6c861p-57", "0x1.0b5586cf9890fp+0", "0x1.79aa65d837b6dp-54",
    "0x1.0e3ec32d3d1a2p+0", "0x1.ebe3d702f9cd1p-60", "0x1.11301d0125b51p+0",
    "-0x1.556522a2fbd0ep-54", "0x1.1429aaea92de0p+0", "-0x1.1c923b9d5f416p-54",
    "0x1.172b83c7d517bp+0", "-0x1.01b15eaa59348p-55", "0x1.1a35beb6fcb75p+0",
    "0x1.b898c3f1353bfp-55", "0x1.1d4873168b9aap+0", "0x1.aecf73e3a2f60p-54",
    "0x1.2063b88628cd6p+0", "0x1.a6f4144a6c38dp-55", "0x1.2387a6e756238p+0",
    "0x1.68efde3a8a894p-54", "0x1.26b4565e27cddp+0", "0x1.0472b981fe7f2p-55",
    "0x1.29e9df51fdee1p+0", "0x1.2f7e16d09ab31p-55", "0x1.2d285a6e4030bp+0",
    "0x1.b3782720c0ab4p-55", "0x1.306fe0a31b715p+0", "0x1.34d754db0abb6p-55",
    "0x1.33c08b26416ffp+0", "0x1.fdd395dd3f84ap-55", "0x1.371a7373aa9cbp+0",
    "-0x1.24aedcc4b5068p-54", "0x1.3a7db34e59ff7p+0", "-0x1.1d1e83e9436d2p-56",
    "0x1.3dea64c123422p+0", "0x1.59f48a72a4c6dp-55", "0x1.4160a21f72e2ap+0",
    "-0x1.8a78f4817895bp-58", "0x1.44e086061892dp+0", "0x1.363ed60c2ac11p-59",
    "0x1.486a2b5c13cd0p+0", "0x1.ecce1daa10379p-57", "0x1.4bfdad5362a27p+0",
    "0x1.690cebb7aafb0p-56", "0x1.4f9b2769d2ca7p+0", "-0x1.f94340071a38ep-55",
    "0x1.5342b569d4f82p+0", "-0x1.8dec6bd0f385fp-56", "0x1.56f4736b527dap+0",
    "0x1.3350518fdd78ep-54", "0x1.5ab07dd485429p+0", "0x1.063e1e21c5409p-54",
    "0x1.5e76f15ad2148p+0", "0x1.432e62b64c035p-54", "0x1.6247eb03a5585p+0",
    "-0x1.c33c53bef4da8p-55", "0x1.6623882552225p+0", "-0x1.3cedd78565858p-54",
    "0x1.6a09e667f3bcdp+0", "-0x1.3b3efbf5e2228p-54", "0x1.6dfb23c651a2fp+0",
    "-0x1.367efb86da9eep-57", "0x1.71f75e8ec5f74p+0", "-0x1.81f647e5a3ecfp-56",
    "0x1.75feb564267c9p+0", "-0x1.619321e55e68ap-55", "0x1.7a11473eb0187p+0",
    "-0x1.b32dcb94da51dp-56", "0x1.7e2f336cf4e62p+0", "0x1.5ebe1abd66c55p-57",
    "0x1.82589994cce13p+0", "-0x1.369b6f13b3734p-54", "0x1.868d99b4492edp+0",
    "-0x1.4d450d872576ep-54", "0x1.8ace5422aa0dbp+0", "0x1.db72fc1f0eab4p-55",
    "0x1.8f1ae99157736p+0", "0x1.bf68359f35f44p-56", "0x1.93737b0cdc5e5p+0",
    "-0x1.da9b88b6c1e29p-58", "0x1.97d829fde4e50p+0", "-0x1.2434322f4f9aap-54",
    "0x1.9c49182a3f090p+0", "0x1.1affc2b91ce27p-56", "0x1.a0c667b5de565p+0",
    "-0x1.7c50422622263p-55", "0x1.a5503b23e255dp+0", "-0x1.1bbd1d3bcbb15p-54",
    "0x1.a9e6b5579fdbfp+0", "0x1.469846e735ab3p-55", "0x1.ae89f995ad3adp+0",
    "0x1.c1a7792cb3387p-55", "0x1.b33a2b84f15fbp+0", "-0x1.5c3d956dcaebap-58",
    "0x1.b7f76f2fb5e47p+0", "-0x1.8d6f438ad9334p-57", "0x1.bcc1e904bc1d2p+0",
    "0x1.4ffd70a5fddcdp-56", "0x1.c199bdd85529cp+0", "0x1.36eae30af0cb3p-56",
    "0x1.c67f12e57d14bp+0", "0x1.4e08fd10959acp-55", "0x1.cb720dcef9069p+0",
    "0x1.76b2c6c921968p-57", "0x1.d072d4a07897cp+0", "-0x1.fad5d3ffffa6fp-55",
    "0x1.d5818dcfba487p+0", "0x1.4a385a63d07a7p-56", "0x1.da9e603db3285p+0",
    "0x1.e5a50d5c192acp-55", "0x1.dfc97337b9b5fp+0", "-0x1.2d52107b43e1fp-55",
    "0x1.e502ee78b3ff6p+0", "0x1.4b604603a88d3p-56", "0x1.ea4afa2a490dap+0",
    "-0x1.ff7128fd391f0p-55", "0x1.efa1bee615a27p+0", "0x1.ec3bc41aa2008p-55",
    "0x1.f50765b6e4540p+0", "0x1.a64a931d185eep-55", "0x1.fa7c1819e90d8p+0",
    "0x1.7893b4d91cd9dp-56",)]


class _Ops:
    """The few operations :func:`svml_exp` needs beyond + - * /, for numpy or CasADi."""

    def __init__(self, floor, where, fabs, exp, pow2):
        self.floor, self.where, self.fabs, self.exp, self.pow2 = floor, where, fabs, exp, pow2


def _libm_exp(x: float) -> float:
    try:
        return math.exp(x)
    except OverflowError:
        return math.inf


#: the operations for numpy arrays (``exp``: libm's, elementwise)
NUMPY_OPS = _Ops(np.floor, np.where, np.abs, np.vectorize(_libm_exp, otypes=[float]),
                 lambda m: np.ldexp(1.0, np.asarray(m).astype(int)))


def _casadi_ops():
    import casadi as ca

    return _Ops(ca.floor, ca.if_else, ca.fabs, ca.exp, lambda m: 2.0 ** m)


def _split(a, one):
    """(hi, lo), a = hi + lo with 26-bit halves (Veltkamp)."""
    t = (_SPLIT * a) * one
    hi = (t - (t - a) * one) * one
    return hi, (a - hi) * one


def _two_prod(a, b, one, b_split=None):
    """(p, e) with p = fl(a b) and p + e = a b exactly (Dekker; no FMA)."""
    p = (a * b) * one
    ah, al = _split(a, one)
    bh, bl = b_split if b_split is not None else _split(b, one)
    e = (((ah * bh - p) * one + ah * bl) * one + al * bh) * one + al * bl
    return p, e * one


def _two_sum(a, b, one):
    """(s, t) with s = fl(a + b) and s + t = a + b exactly (Knuth)."""
    s = (a + b) * one
    bb = (s - a) * one
    return s, ((a - (s - bb) * one) * one + (b - bb) * one) * one


def _const_split(c):
    hi = (_SPLIT * c) - ((_SPLIT * c) - c)
    return hi, c - hi


def _fma(a, b, c, one, b_split=None):
    """fl(a b + c) with one rounding, emulated: a b + c = s + t + e exactly, returned as
    fl(s + fl(t + e)).  Exact unless s + (t + e) lies within 2^-53 relative of a midpoint
    between two doubles while t + e is inexact (a double rounding; not met in 10^7 random
    arguments of :func:`svml_exp`, see the tests)."""
    p, e = _two_prod(a, b, one, b_split)
    s, t = _two_sum(p, c, one)
    return s + (t + e) * one


def _svml_exp_rare(x, one, ops):
    """SVML's scalar routine (|x| >= 707.7, finite x)."""
    R = _R
    t = (R["inv_ln2_64"] * x + R["shift"]) * one
    k = (t - R["shift"]) * one  # rint(64 x / ln 2)
    m = ops.floor(k / 64.0)
    j = k - 64.0 * m
    hi, lo = 0.0, 0.0
    for i in range(64):
        hi = hi + ops.where(j == i, _RARE_TABLE[2 * i], 0.0)
        lo = lo + ops.where(j == i, _RARE_TABLE[2 * i + 1], 0.0)
    r = (x - k * R["ln2_64_hi"]) - k * R["ln2_64_lo"]
    p = R["c6"] * r
    for c in ("c5", "c4", "c3", "c2"):
        p = (p + R[c]) * r
    p = (((p * r) + r) + lo) * hi
    # a normal result: (hi + p) 2^m, the scale split in two beyond the exponent range
    big = m + 1023.0 > 2046.0
    normal = ((p + hi) * ops.pow2(ops.where(big, m - 1.0, m))) * ops.where(big, 2.0, 1.0)
    # a subnormal one: scaled by 2^(m + 60), then 2^-60, with a split of the sum when the
    # exponent field m + 1083 exceeds 50
    s = ops.pow2(ops.where(x < R["subnormal"], m + 60.0, 0.0))
    ps, hs = p * s, s * hi
    ys = hs + ps
    err = ((hs - ys) * one + ps) * one
    c = (ys * R["split"]) * one
    top = ((ys + c) * one - c) * one
    rest = ((ys - top) * one + err) * one
    tiny = 2.0 ** -60
    sub = ops.where(m + 1083.0 > 50.0, top * tiny + rest * tiny, ys * tiny)
    out = ops.where(x < R["subnormal"], sub, normal)
    out = ops.where(x < R["under"], 0.0, out)
    return ops.where(x > R["over"], math.inf, out)


def svml_exp(x, one=1.0, ops=NUMPY_OPS):
    """``__svml_exp8_ha(x)`` (numpy's float64 exp with AVX512-SKX), in float64 operations.

    ``one`` is 1.0; CasADi gets it as a symbol, so that it cannot simplify the error-free
    transformations away ((a + b) - a is not b in floating point).  Arguments with
    |x| >= 707.7 (results below 1e-307 or above 1e307) take SVML's scalar "rare" routine
    (:func:`_svml_exp_rare`), as in SVML."""
    # N = x / ln 2 rounded towards zero on the grid 1/16 (vfmadd {rz} with a shifter
    # 1.5 2^48): floor of the exact product, 16 x / ln2 = y + ey
    p, err = _two_prod(x, _INV_LN2, one, _const_split(_INV_LN2))
    y, ey = 16.0 * p, 16.0 * err
    fy = ops.floor(y)
    n16 = fy - ops.where(y == fy, ops.where(ey < 0.0, 1.0, 0.0), 0.0)
    m = ops.floor(n16 / 16.0)
    j = n16 - 16.0 * m  # 0 .. 15, the table index
    top, tail = 0.0, 0.0
    for i in range(16):
        top = top + ops.where(j == i, _TOP[i], 0.0)
        tail = tail + ops.where(j == i, _TAIL[i], 0.0)
    n = n16 / 16.0
    r = _fma(-n, _LN2_HI, x, one, _const_split(_LN2_HI))  # vfnmadd: x - n ln2_hi
    r = _fma(-n, _LN2_LO, r, one, _const_split(_LN2_LO))
    r2 = r * r
    p45 = _fma(r, _A[5], _A[4], one, _const_split(_A[5]))
    p23 = _fma(r, _A[3], _A[2], one, _const_split(_A[3]))
    p01 = _fma(r, _A[1], _A[0], one, _const_split(_A[1]))
    poly = _fma(r2, p45, p23, one)
    poly = _fma(r2, poly, p01, one)
    q = _fma(poly, r, tail, one)
    res = _fma(top, q, top, one)
    # vscalef: res 2^floor(n) = res 2^m, exact for |x| < 707.7 (m >= -1022, res in [1, 2))
    out = res * ops.pow2(ops.where(ops.fabs(x) >= _RARE, 0.0, m))
    return ops.where(ops.fabs(x) >= _RARE, _svml_exp_rare(x, one, ops), out)


# called at import only (for NUMPY_EXP), where mutmut cannot switch a mutant in
def _probe_numpy_exp() -> str:  # pragma: no mutate block
    """Which exp numpy computes for float64 arrays here: 'svml' when it is
    :func:`svml_exp` on 6000 arguments (on about 300 of which SVML and libm differ),
    'libm' when it is libm's exp (numpy without AVX512-SKX or without SVML), else
    'other'."""
    rng = np.random.default_rng(20261213)
    x = np.concatenate([rng.uniform(-20.0, 0.0, 4000), rng.uniform(-1.0, 1.0, 1000),
                        -0.5 * rng.uniform(0.0, 5.0, 1000) ** 2])
    ours = np.exp(x)
    if np.array_equal(ours, svml_exp(x)):
        return "svml"
    if np.array_equal(ours, NUMPY_OPS.exp(x)):
        return "libm"
    return "other"


#: the exp of numpy's float64 arrays on this machine: 'svml' (SVML's kernel, emulated),
#: 'libm' or 'other' (neither: the step then uses libm's exp, and the compiled loop agrees
#: with the Python steps to rounding only)
NUMPY_EXP = _probe_numpy_exp()


# -- the state, the constants, the step --------------------------------------------------------

def sync1_state0(anfis_settings) -> np.ndarray:
    """The ANFIS's state after ``reset`` in the layout of :func:`sync1_step`."""
    from .anfis import ANFIS

    net = ANFIS(anfis_settings)
    return np.concatenate([net.centre.ravel(), net.width.ravel(), net.conseq.ravel()])


def sync1_constants(fuzzy, anfis_settings, v_max_V) -> np.ndarray:
    """The numbers of a SYNC1 step (:data:`SYNC1_CONSTANTS`) from a :class:`FuzzyPD`
    ``fuzzy`` (its gain as it computes it) and the ANFIS settings."""
    a = anfis_settings
    return np.array([fuzzy.gain * fuzzy.gear_ratio, fuzzy.s.e_scale, fuzzy.s.de_scale,
                     fuzzy.m.Kb, fuzzy.gear_ratio, a.eps_scale, a.gain_V, a.lr_consequent,
                     a.lr_premise, v_max_V, 1.0], dtype=float)


def _tri3(x, ca):
    x = ca.fmin(ca.fmax(x, -1.0), 1.0)
    return [ca.fmax(-x, 0.0), 1.0 - ca.fabs(x), ca.fmax(x, 0.0)]


def _fuzzy(ref, meas, q, feedforward, ca):
    """:meth:`FuzzyPD.voltage` per actuator."""
    gain_n, e_scale, de_scale, kb, N = (q[i] for i in range(5))
    v = []
    for k in range(3):
        e, de = ref[k] - meas[k], ref[3 + k] - meas[3 + k]
        mu_e = _tri3((e / N) / e_scale, ca)
        mu_d = _tri3((de / N) / de_scale, ca)
        out = 0.0
        for i in range(3):  # einsum's order: from 0, i outer, j inner
            for j in range(3):
                c = min(max((i - 1 + j - 1) / 2.0, -1.0), 1.0)  # the rule table
                out = out + (mu_e[i] * mu_d[j]) * c
        vk = gain_n * out
        if feedforward:
            vk = vk + kb * ref[3 + k]
        v.append(vk)
    return v


def _anfis(state, e, q, premise, exp_impl, ca):
    """:meth:`ANFIS.step`: (u (3), eps (3 x 2), next state (60))."""
    from .pidnn import OTHERS

    eps_scale, gain, lr_c, lr_p, one = q[5], q[6], q[7], q[8], q[10]
    ops = _casadi_ops()
    exp = (lambda v: svml_exp(v, one, ops)) if exp_impl == "svml" else ca.exp
    centre = [[[state[4 * k + 2 * j + a] for a in range(2)] for j in range(2)]
              for k in range(3)]
    width = [[[state[12 + 4 * k + 2 * j + a] for a in range(2)] for j in range(2)]
             for k in range(3)]
    conseq = [[[state[24 + 12 * k + 3 * r + i] for i in range(3)] for r in range(4)]
              for k in range(3)]
    rules = [(0, 0), (0, 1), (1, 0), (1, 1)]
    u_all, eps_all, c_next, w_next, a_next = [], [], [], [], []
    for k, (m, n) in enumerate(OTHERS.tolist()):
        eps = [e[k] - e[m], e[k] - e[n]]
        x = [ca.fmin(ca.fmax(v / eps_scale, -4.0), 4.0) for v in eps]
        c, w, cq = centre[k], width[k], conseq[k]
        z = [[(x[j] - c[j][a]) / w[j][a] for a in range(2)] for j in range(2)]
        mu = [[exp(-0.5 * (z[j][a] * z[j][a])) for a in range(2)] for j in range(2)]
        wr = [mu[0][a] * mu[1][b] for a, b in rules]
        total = ((wr[0] + wr[1]) + wr[2]) + wr[3]
        safe = ca.fmax(total, 1e-300)
        wbar = [ca.if_else(total > 1e-300, v / safe, 0.25) for v in wr]
        f = [(cq[r][0] * x[0] + cq[r][1] * x[1]) + cq[r][2] for r in range(4)]
        u_norm = (((wbar[0] * f[0]) + wbar[1] * f[1]) + wbar[2] * f[2]) + wbar[3] * f[3]
        u = gain * u_norm
        g = -(x[0] + x[1])
        phi = [x[0], x[1], 1.0]
        lg = lr_c * g
        a_next.append([cq[r][i] - (lg * wbar[r]) * phi[i] for r in range(4) for i in range(3)])
        if premise:
            D = [[(f[2 * a + b] - u_norm) / safe for b in range(2)] for a in range(2)]
            du_dmu = [[D[a][0] * mu[1][0] + D[a][1] * mu[1][1] for a in range(2)],
                      [D[0][b] * mu[0][0] + D[1][b] * mu[0][1] for b in range(2)]]
            pg = lr_p * g
            grad = [[((pg * du_dmu[j][a]) * mu[j][a]) / w[j][a] for a in range(2)]
                    for j in range(2)]
            c_next.append([c[j][a] - grad[j][a] * z[j][a] for j in range(2) for a in range(2)])
            w_next.append([ca.fmax(w[j][a] - grad[j][a] * (z[j][a] * z[j][a]), 0.05)
                           for j in range(2) for a in range(2)])
        else:
            c_next.append([c[j][a] for j in range(2) for a in range(2)])
            w_next.append([w[j][a] for j in range(2) for a in range(2)])
        u_all.append(u)
        eps_all += eps
    nxt = [v for blk in (c_next, w_next, a_next) for row in blk for v in row]
    return u_all, eps_all, nxt


def sync1_step(feedforward: bool, premise: bool, exp_impl: str):
    """SYNC1: the fuzzy PD tracking law plus the ANFIS on the joint errors, saturated.

    ``feedforward``: the fuzzy law's back-EMF feedforward; ``premise``: the ANFIS learns
    its membership functions (``lr_premise`` non-zero); ``exp_impl``: numpy's exp
    (:data:`NUMPY_EXP`; 'svml' is :func:`svml_exp`, anything else libm's exp)."""
    import casadi as ca

    state, ref = ca.SX.sym("state", _N_STATE), ca.SX.sym("reference", 9)
    meas, q = ca.SX.sym("measurement", 9), ca.SX.sym("constants", len(SYNC1_CONSTANTS))
    v_track = _fuzzy(ref, meas, q, feedforward, ca)
    N, v_max = q[4], q[9]
    e = [(ref[i] - meas[i]) / N for i in range(3)]  # joint errors
    u, eps, nxt = _anfis(state, e, q, premise, exp_impl, ca)
    v_track, v_sync = ca.vertcat(*v_track), ca.vertcat(*u) * N
    v = v_track + v_sync
    record = ca.vertcat(v_track, ca.fabs(v) > v_max, v_sync, *eps, *u)
    return ca.Function("sync1_step", [state, ref, meas, q],
                       [ca.fmin(ca.fmax(v, -v_max), v_max), ca.vertcat(*nxt), record],
                       ["state", "reference", "measurement", "constants"],
                       ["voltage", "state_next", "record"])
