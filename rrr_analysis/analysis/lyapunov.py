"""Numerical verification of the Lyapunov learning-rate condition, eqs. (24)-(34).

For each step and actuator the PIDNNC records eps_j, S_j, q and eta.  With
A = sum_j eps_j K_j S_j and B = sum_j K_j^2 S_j^2, the predicted difference of eq. (25)
with eq. (33) is dV2(eta) = A q eta + B q^2 eta^2 / 2: non-positive exactly for eta between
0 and 2 eta*, eta* = -A / (B q) being eq. (34).

**The predicted check is an identity.**  Eq. (34) is the minimiser of that quadratic, so the
predicted dV2 is -A^2 / (2 B) <= 0 whatever the loop does; "predicted dV2 <= 0 at 100 % of
steps" can only catch coding errors, never a property of the closed loop.

**The realized check needs baselines.**  V2 = 1/2 (eps_1^2 + eps_2^2) of eq. (24), per
actuator k, with eps_1 = e_k - e_m, eps_2 = e_k - e_n the joint sync errors in rad (the
PIDNNC's own definition, before the scaling of eq. (16)), is formed from any run's
tracking errors (:func:`sync_lyapunov`), so the fraction of steps on which it does not grow
is reported beside the same fraction for NONSYNC (no sync law) and for SYNC2 with learning
switched off (eta = 0, ``control.pidnn.learning = False``).  Only a difference from those
says anything about eq. (34).

**Timing.**  At sample k the PIDNNC reads e(k), computes its output with the weights w(k)
(held over [t_k, t_k+1], it first moves e(k+1)) and eta(k), and writes w(k+1) = w(k) +
eta(k) p(k) w_i in_j (eq. 22).  w(k+1) enters the output at sample k+1, which moves e(k+2).
So eta(k) can first change V2(k+2), and the realized difference it is judged on is
dV2(k) = V2(k+2) - V2(k+1) (:func:`aligned_dV2`; n - 1 values for n steps).  A step k is
"after the transient" when t_k >= ``transient_s``: the difference it is judged on then
lies wholly after the transient.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from ..controllers.pidnn import OTHERS
from ..simulation import SimulationResult, simulate

__all__ = ["LyapunovReport", "lyapunov_check", "lyapunov_report", "sync_lyapunov",
           "aligned_dV2", "realized_fractions", "ROUNDING", "PREDICTED_IS_IDENTITY",
           "BASELINES"]

#: a dV2 up to ROUNDING * V2 counts as non-positive (floating-point rounding)
ROUNDING = 1e-10
#: tolerance on t_k >= transient_s, s (t = k dt in floating point)
_TIME_TOL_S = 1e-9

PREDICTED_IS_IDENTITY = (
    "identity of eq. (34): eta* minimises the quadratic dV2(eta) of eq. (25), whose minimum "
    "is -A^2/(2B) <= 0, so the predicted check holds by construction and can only catch "
    "coding errors, not a property of the closed loop")

#: name -> (controller, overrides) of the baseline runs of :func:`lyapunov_check`
BASELINES = {"NONSYNC": ("NONSYNC", {}),
             "SYNC2_no_learning": ("SYNC2", {"control.pidnn.learning": False})}


def sync_lyapunov(tracking_error) -> np.ndarray:
    """V2 of eq. (24) per sample and actuator, (n + 1, 3), from joint tracking errors (rad).

    V2_k = 1/2 (eps_1^2 + eps_2^2), eps_1 = e_k - e_m, eps_2 = e_k - e_n (eqs. 14-15): the
    definition and scaling the PIDNNC records as ``internals['V2']``, for any controller.
    """
    e = np.asarray(tracking_error, dtype=float)
    eps = e[:, :, None] - e[:, OTHERS]
    return 0.5 * np.sum(eps**2, axis=2)


def aligned_dV2(V2) -> np.ndarray:
    """dV2(k) = V2(k+2) - V2(k+1), (n - 1, 3) from V2 at n + 1 samples: the first difference
    eta(k) can change (see :mod:`rrr_analysis.analysis.lyapunov`)."""
    V2 = np.asarray(V2, dtype=float)
    return V2[2:] - V2[1:-1]


def realized_fractions(V2, t, transient_s=1.0):
    """Fractions of steps and actuators with the aligned dV2 <= ROUNDING * V2(k+1).

    Parameters
    ----------
    V2 : array (n + 1, 3)
        From :func:`sync_lyapunov`.
    t : array (n + 1,)
        Sample times, s; step k of dV2(k) is at t[k].
    transient_s : float

    Returns
    -------
    all_steps, after_transient : float
        ``after_transient`` over the steps with t_k >= transient_s (NaN when none).
    positive : int
        Number of (step, actuator) with dV2 above rounding.
    """
    V2 = np.asarray(V2, dtype=float)
    d = aligned_dV2(V2)
    nonpos = d <= ROUNDING * np.maximum(V2[1:-1], np.finfo(float).tiny)
    after = np.asarray(t)[:len(d)] >= transient_s - _TIME_TOL_S
    return (float(np.mean(nonpos)) if nonpos.size else float("nan"),
            float(np.mean(nonpos[after])) if after.any() else float("nan"),
            int(np.count_nonzero(~nonpos)))


def _finite_or_none(o):
    if isinstance(o, float) and not math.isfinite(o):
        return None
    if isinstance(o, dict):
        return {k: _finite_or_none(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_finite_or_none(v) for v in o]
    return o


@dataclass(frozen=True)
class LyapunovReport:
    """Summary of the Lyapunov learning-rate check of :func:`lyapunov_check`.

    ``ok`` when the predicted condition holds at every step (an identity of eq. (34): a
    failure is a coding error).  Fractions are over (step, actuator) pairs, in [0, 1].
    NaN values become None in :meth:`to_dict`.

    Parameters
    ----------
    case : str
        The run's case.
    controller : str
        The run's controller (SYNC2).
    steps : int
        Control periods checked.
    predicted_dV2_max : float
        Largest predicted dV2 of eq. (25) with eq. (34) [rad^2] (V2 is in rad^2).
    predicted_nonpositive_fraction : float
        Share with the predicted dV2 <= rounding [-].
    predicted_check : str
        Why the predicted check is an identity (:data:`PREDICTED_IS_IDENTITY`).
    realized_nonpositive_fraction : float
        Share with the realized dV2(k) = V2(k+2) - V2(k+1) <= rounding [-].
    realized_nonpositive_fraction_after_transient : float
        The same over the steps with t_k >= ``transient_s`` [-] (NaN when none).
    realized_alignment : str
        The timing argument for the realized difference.
    baselines : dict
        Name of :data:`BASELINES` -> ``{"controller", "realized_nonpositive_fraction",
        "realized_nonpositive_fraction_after_transient"}`` (empty without baseline runs).
    transient_s : float
        Start of the after-transient steps [s].
    eta_min : float
        Smallest learning rate eta of the run [-].
    eta_max : float
        Largest learning rate eta of the run [-].
    eta_in_interval_fraction : float
        Share with eta in [0, 2 eta*], where the predicted dV2 <= 0 [-].
    eta_interval_position_mean : float
        Mean position of eta in that interval, 0 at its lower end and 1 at its upper [-]
        (0.5 is eq. (34) exactly; NaN when the interval is empty throughout).
    guard_hits : dict
        The PIDNNC's guard counts (:attr:`rrr_analysis.PaperLaw.guard_hits`).
    guarded_fraction : float or None
        Share whose eta is not eq. (34) of the network's own weights (a w_ij replaced by
        +/- w_min in S_j, the q guard, or the eta_max clip) [-]; None for runs recorded
        without the guard records.
    guarded_fraction_after_transient : float or None
        The same after the transient [-].
    S_pinned_fraction : float or None
        Share of the S_j with a pinned weight [-].
    all_guarded_from_s : float or None
        The time from which every actuator's eta is guarded to the end of the run [s]
        (None: not at the end).
    realized_positive_steps : int
        Number of (step, actuator) pairs with the realized dV2 above rounding.

    Examples
    --------
    >>> import rrr_analysis as rrr
    >>> report, _ = rrr.lyapunov_check(1, transient_s=0.2, duration_s=0.5,
    ...                                baselines=False, engine="python")
    >>> report.ok, report.predicted_nonpositive_fraction
    (True, 1.0)
    >>> print(f"{report.guarded_fraction:.3f} {report.all_guarded_from_s:.2f} s")
    0.553 0.33 s
    """

    case: str
    controller: str
    steps: int
    predicted_dV2_max: float
    predicted_nonpositive_fraction: float
    predicted_check: str
    realized_nonpositive_fraction: float
    realized_nonpositive_fraction_after_transient: float
    realized_alignment: str
    baselines: dict
    transient_s: float
    eta_min: float
    eta_max: float
    eta_in_interval_fraction: float
    eta_interval_position_mean: float
    guard_hits: dict
    guarded_fraction: float | None
    guarded_fraction_after_transient: float | None
    S_pinned_fraction: float | None
    all_guarded_from_s: float | None
    realized_positive_steps: int

    @property
    def ok(self) -> bool:
        """Whether the predicted dV2 <= 0 held at every step (False only for a coding error)."""
        return self.predicted_nonpositive_fraction == 1.0

    def to_dict(self) -> dict:
        """Plain JSON data: no NaN or infinity (those become None).

        Returns
        -------
        dict
            Every field, plus ``ok`` and ``predicted_is_identity`` (True).
        """
        d = asdict(self)
        d["ok"] = self.ok
        d["predicted_is_identity"] = True
        return _finite_or_none(d)

    def verdict(self) -> str:
        """The report in words, one finding a line (percentages of steps and actuators).

        Returns
        -------
        str
            The predicted and realized checks, the baselines, the guards' share and, when
            the realized dV2 is positive at over 10 % of the steps after the transient, a
            line saying that eq. (34) does not make V2 decrease in the closed loop.
        """
        pct = lambda v: "n/a" if v is None or not math.isfinite(v) else f"{v:.1%}"  # noqa: E731
        lines = [f"predicted dV2 (eq. 25 with eq. 34) <= 0 at "
                 f"{pct(self.predicted_nonpositive_fraction)} of steps (max "
                 f"{self.predicted_dV2_max:.3g}): an identity of eq. (34) (its minimum is "
                 "-A^2/(2B)), so this checks the code only, not the closed loop"]
        r, ra = self.realized_nonpositive_fraction, \
            self.realized_nonpositive_fraction_after_transient
        lines.append(f"realized dV2 = V2(k+2) - V2(k+1) <= 0 at {pct(r)} of steps "
                     f"({pct(ra)} after the first {self.transient_s:g} s)")
        names = {"NONSYNC": "NONSYNC (no sync law)",
                 "SYNC2_no_learning": "SYNC2 with eta = 0"}
        for name, b in self.baselines.items():
            lines.append(f"  baseline {names.get(name, name)}: "
                         f"{pct(b['realized_nonpositive_fraction'])} "
                         f"({pct(b['realized_nonpositive_fraction_after_transient'])} after)")
        off = self.baselines.get("SYNC2_no_learning")
        if off is not None:
            diff = ra - off["realized_nonpositive_fraction_after_transient"]
            if math.isfinite(diff):
                lines.append(f"learning changes the after-transient fraction by "
                             f"{100 * diff:+.1f} percentage points against eta = 0")
        if self.guarded_fraction is not None:
            pinned = ("" if self.all_guarded_from_s is None else
                      f"; at every step from {self.all_guarded_from_s:g} s on")
            lines.append(f"eta from a guard, not eq. (34), at {pct(self.guarded_fraction)} of "
                         f"steps ({pct(self.guarded_fraction_after_transient)} after"
                         f"){pinned}")
        if math.isfinite(ra) and ra < 0.9:
            lines.append(f"The realized dV2 is positive at {1 - ra:.0%} of the steps after "
                         "the transient: eq. (34) does not make V2 decrease in the closed "
                         "loop.")
        return "\n".join(lines)


def lyapunov_check(case, controller="SYNC2", params=None, transient_s=1.0, baselines=True,
                   **overrides):
    """Run ``case`` and check the learning-rate condition of eq. (34) per step and actuator.

    Simulates SYNC2 and hands the run to :func:`lyapunov_report`: the predicted dV2 of
    eq. (25) with eq. (34) (an identity, see :mod:`rrr_analysis.analysis.lyapunov`), the realized
    dV2(k) = V2(k+2) - V2(k+1) of eq. (24) from the tracking errors, and where eta lies in
    the interval [0, 2 eta*] that makes the predicted dV2 non-positive.  With
    ``baselines`` the same case also runs as NONSYNC and as SYNC2 with ``learning =
    False`` (:data:`BASELINES`), with the same ``overrides``: only a difference from those
    says anything about eq. (34).  Three runs: the compiled engine (the default) compiles
    each of their three loops on first use, about a second each, and then takes
    milliseconds; step by step (``engine="python"``) the three 6 s cases take some 0.15 s.

    Parameters
    ----------
    case : Scenario, str or int
        The scenario, or the key of one of the paper's cases
        (:func:`rrr_analysis.get_scenario`).
    controller : str, optional
        Must be ``"SYNC2"`` (the default), the only controller with a PIDNNC.
    params : RobotParams or None, optional
        The nominal robot (the ``plant`` of :func:`rrr_analysis.simulate`).  Default None:
        the paper's.
    transient_s : float, optional
        Steps with t_k >= this count as after the transient [s], >= 0.  Default 1.0.
    baselines : bool, optional
        Also run the baselines of :data:`BASELINES`.  Default True.
    **overrides
        Passed to every run's :func:`rrr_analysis.simulate`: scenario settings
        (``duration_s=0.5``, dotted paths as a dict, ``**{"control.pidnn.eps_max":
        0.1}``) and its keywords (``engine="python"``).

    Returns
    -------
    report : LyapunovReport
        The fractions of steps and actuators at which each condition holds, for the run
        and the baselines (:meth:`LyapunovReport.verdict` words them).
    result : SimulationResult
        The SYNC2 run, with ``internals['eta_interval']``, shape (steps, 3, 2), the bounds
        [lo, hi] of the eta that make the predicted dV2 <= 0, added.

    Raises
    ------
    ValueError
        If ``controller`` has no PIDNNC (only SYNC2 has), or ``transient_s`` < 0.
    ConfigError
        For an unknown case or a bad setting.
    SimulationDivergedError
        When a run (SYNC2 or a baseline) diverges.

    Examples
    --------
    Case 1 cut to 0.5 s (50 steps) and run step by step (no compiling for three short
    runs), the transient taken as the first 0.2 s:

    >>> import rrr_analysis as rrr
    >>> report, result = rrr.lyapunov_check(1, transient_s=0.2, duration_s=0.5,
    ...                                     engine="python")
    >>> report.ok, report.steps, result.internals["eta_interval"].shape
    (True, 50, (50, 3, 2))
    >>> print(f"{report.realized_nonpositive_fraction_after_transient:.3f}")
    0.989
    >>> {name: round(b["realized_nonpositive_fraction_after_transient"], 3)
    ...  for name, b in report.baselines.items()}
    {'NONSYNC': 0.989, 'SYNC2_no_learning': 1.0}
    """
    if controller != "SYNC2":
        raise ValueError(f"controller {controller!r}: the Lyapunov learning rate belongs to "
                         "the PIDNNC of SYNC2")
    if not transient_s >= 0:
        raise ValueError(f"transient_s = {transient_s!r}: must be >= 0")
    result: SimulationResult = simulate(case, controller, params, **overrides)
    runs = {}
    if baselines:
        runs = {name: simulate(case, ctrl, params, **{**overrides, **extra})
                for name, (ctrl, extra) in BASELINES.items()}
    return lyapunov_report(result, transient_s, runs), result


def lyapunov_report(result: SimulationResult, transient_s=1.0, baselines=None) \
        -> LyapunovReport:
    """The check of :func:`lyapunov_check` on an existing SYNC2 run, without running anything.

    Reads the PIDNNC's records (``eps``, ``S``, ``q``, ``eta``, ``pred_dV2``, ``V2``, and
    the guard records where present) and the run's joint tracking errors; see the module
    docstring for the predicted and realized checks and their timing.

    Parameters
    ----------
    result : SimulationResult
        A SYNC2 run (its ``internals`` gain ``eta_interval``, shape (steps, 3, 2): the
        bounds [lo, hi] of the eta that make the predicted dV2 of eq. (25) <= 0).
    transient_s : float, optional
        Steps with t_k >= this count as after the transient [s], >= 0.  Default 1.0.
    baselines : dict or None, optional
        Name (see :data:`BASELINES`) -> a :class:`~rrr_analysis.SimulationResult` of the
        same case with another controller, whose realized fractions are reported beside.
        Default None: none.

    Returns
    -------
    LyapunovReport
        The fractions of steps and actuators at which each condition holds.

    Raises
    ------
    ValueError
        If ``result`` is not a SYNC2 run with the PIDNNC's records, or ``transient_s``
        < 0.

    Examples
    --------
    One SYNC2 run of case 1 cut to 0.5 s, and a NONSYNC baseline:

    >>> import rrr_analysis as rrr
    >>> run = rrr.simulate(1, "SYNC2", duration_s=0.5, engine="python")
    >>> base = rrr.simulate(1, "NONSYNC", duration_s=0.5, engine="python")
    >>> report = rrr.lyapunov_report(run, transient_s=0.2, baselines={"NONSYNC": base})
    >>> report.predicted_nonpositive_fraction  # the identity of eq. (34)
    1.0
    >>> print(f"{report.realized_nonpositive_fraction:.3f}")
    0.782
    >>> print(report.verdict().splitlines()[2])
      baseline NONSYNC (no sync law): 77.6% (98.9% after)
    """
    if result.controller != "SYNC2" or "pred_dV2" not in result.internals:
        raise ValueError(f"run of {result.controller!r}: the Lyapunov check needs a SYNC2 run")
    if not transient_s >= 0:
        raise ValueError(f"transient_s = {transient_s!r}: must be >= 0")
    I = result.internals  # noqa: E741
    s = result.settings["control"].get("pidnn", {})
    eps_min, eps_max = s.get("eps_min", -0.05), s.get("eps_max", 0.05)
    Kj = (eps_max - eps_min) / 2.0
    A = np.sum(I["eps"] * Kj * I["S"], axis=2)
    B = np.sum((Kj * I["S"]) ** 2, axis=2)
    q, eta, pred, V2 = I["q"], I["eta"], I["pred_dV2"], I["V2"]
    with np.errstate(divide="ignore", invalid="ignore"):
        edge = np.where((q != 0) & (B != 0), -2 * A / (B * q), 0.0)  # 2 eta*
    lo, hi = np.minimum(0, edge), np.maximum(0, edge)
    I["eta_interval"] = np.stack([lo, hi], axis=-1)
    width = hi - lo
    inside = (eta >= lo) & (eta <= hi)
    pos = np.where(width > 0, (eta - lo) / np.where(width > 0, width, 1), np.nan)
    tol = ROUNDING * np.maximum(V2, np.finfo(float).tiny)
    r_all, r_after, r_pos = realized_fractions(sync_lyapunov(result.tracking_error), result.t,
                                               transient_s)
    base = {}
    for name, run in (baselines or {}).items():
        b_all, b_after, _ = realized_fractions(sync_lyapunov(run.tracking_error), run.t,
                                               transient_s)
        base[name] = {"controller": run.controller,
                      "realized_nonpositive_fraction": b_all,
                      "realized_nonpositive_fraction_after_transient": b_after}
    guarded = guarded_after = pinned_frac = pinned_from = None
    if "w_pinned" in I and "eta_source" in I:  # runs recorded before these fields lack them
        S_pinned = I["w_pinned"] > 0  # (steps, 3, 2)
        g = np.any(S_pinned, axis=2) | np.isin(I["eta_source"], (1, 2))
        after = result.t[:len(g)] >= transient_s - _TIME_TOL_S
        guarded = float(np.mean(g))
        guarded_after = float(np.mean(g[after])) if after.any() else float("nan")
        pinned_frac = float(np.mean(S_pinned))
        every = np.all(g, axis=1)
        if every[-1]:
            not_all = np.flatnonzero(~every)
            pinned_from = float(result.t[not_all[-1] + 1 if not_all.size else 0])
    return LyapunovReport(
        case=result.case, controller=result.controller, steps=int(pred.shape[0]),
        predicted_dV2_max=float(np.max(pred)),
        predicted_nonpositive_fraction=float(np.mean(pred <= tol)),
        predicted_check=PREDICTED_IS_IDENTITY,
        realized_nonpositive_fraction=r_all,
        realized_nonpositive_fraction_after_transient=r_after,
        realized_alignment="dV2(k) = V2(k+2) - V2(k+1): eta(k) sets w(k+1), first used for "
                           "the output at sample k+1, which moves e(k+2)",
        baselines=base,
        transient_s=float(transient_s),
        eta_min=float(np.min(eta)), eta_max=float(np.max(eta)),
        eta_in_interval_fraction=float(np.mean(inside)),
        eta_interval_position_mean=float(np.nanmean(pos)) if np.any(np.isfinite(pos))
        else float("nan"),
        guard_hits=dict(result.guard_hits),
        guarded_fraction=guarded, guarded_fraction_after_transient=guarded_after,
        S_pinned_fraction=pinned_frac, all_guarded_from_s=pinned_from,
        realized_positive_steps=r_pos,
    )
