"""Settings of the optimal-feedback laws: the LQR/MPC cost weights, the linear MPC and the
nonlinear MPC.

The weights are on the errors at the joints (joint angle, rate and integral; motor current;
voltage), so they mean the same on the decoupled plant (N = 1) and the geared multibody
plant (N = 130).  ``LQR`` and ``MPC`` read them per actuator; ``SYNC-LQR`` and ``SYNC-MPC``
add ``sync_weight`` times each pairwise synchronization error (e_i - e_j)^2 to the stage
cost, the cross-coupled form of the paper's synchronization idea.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["LQRSettings", "MPCSettings", "NMPCSettings", "QP_SOLVERS", "NLP_SOLVERS"]

#: QP solvers of CasADi's conic interface the linear MPC may use
QP_SOLVERS = ("osqp", "qrqp", "hpipm", "daqp", "qpoases")
#: QP solvers that take only the sparse (multiple-shooting) QP, and only the condensed one
#: (measured: hpipm refuses a QP without its stage structure; daqp fails every sparse solve,
#: qpOASES and qrqp are dense active-set solvers)
SPARSE_ONLY = ("hpipm",)
DENSE_ONLY = ("daqp", "qpoases", "qrqp")
#: NLP solvers the nonlinear MPC may use
NLP_SOLVERS = ("ipopt", "fatrop", "sqpmethod")


def _positive(cls, **values):
    bad = {k: v for k, v in values.items() if not (v > 0)}
    if bad:
        raise ValueError(f"{cls} {', '.join(f'{k} = {v!r}' for k, v in bad.items())}: "
                         "must be positive")


def _whole_numbers(cls, **values):
    """Each of ``values`` a whole number >= 1 (a bool is not one)."""
    for k, v in values.items():
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            raise ValueError(f"{cls} {k} = {v!r}: must be a whole number >= 1")


def _non_negative(cls, **values):
    bad = {k: v for k, v in values.items() if not (v >= 0)}
    if bad:
        raise ValueError(f"{cls} {', '.join(f'{k} = {v!r}' for k, v in bad.items())}: "
                         "must be >= 0")


@dataclass(frozen=True)
class LQRSettings:
    """The quadratic cost of the LQR, SYNC-LQR, MPC and SYNC-MPC laws (per control period).

    The stage cost is the sum of each weight times its error squared, per actuator, at the
    joints (so the weights mean the same on both plants).  Frozen; the group ``lqr`` of
    :class:`ControlSettings` (``control.lqr`` of a scenario).

    Parameters
    ----------
    q_angle : float, optional
        Weight on the joint angle error squared [1/rad^2], > 0.  Default 1e6.
    q_rate : float, optional
        Weight on the joint rate error squared [1/(rad/s)^2], >= 0.  Default 1.0.
    q_current : float, optional
        Weight on the motor current error squared [1/A^2], >= 0.  Default 0.0.
    q_integral : float, optional
        Weight on the integral of the joint angle error squared [1/(rad s)^2], >= 0
        (integral action: 0 leaves a disturbance's steady error).  Default 1e8.
    r_voltage : float, optional
        Weight on the voltage (about its feedforward) squared [1/V^2], > 0.  Default 1e-2.
    sync_weight : float, optional
        Weight on each pairwise synchronization error (e_i - e_j)^2 at the joints
        [1/rad^2], >= 0 (SYNC-LQR and SYNC-MPC only; at 0 they are LQR and MPC).  Default
        1e6.
    anti_windup : bool, optional
        Stop integrating an actuator's error while its voltage is saturated in the
        direction the integral pushes.  Default True.

    Raises
    ------
    ValueError
        For a negative weight, or a ``q_angle`` or ``r_voltage`` that is not positive.

    Notes
    -----
    The defaults (measured with ``benchmarks/bench_mpc.py``; per 10 ms period).
    q_angle / r_voltage = 1e8 is the cheap-control end: the gain no longer grows with
    q_angle (12 V/rad at the motor on both plants), the angle and rate modes settle in one
    or two samples (closed-loop poles ~0, ~0 and -0.13..-0.15), and the 30 mm initial
    offset is down to 2.5 mm after one sample on the decoupled plant (the rest is the
    integral's overshoot, decaying with its 0.1 s) and to 0.6 mm after 6 samples (24 V
    saturated for 5) on the multibody one: RMS platform errors 1.03x (cases 1, 2), 1.02x
    (3) and 1.05x (4) the tracking bound, whose RMS is the first sample's offset.
    q_integral sets the integral mode's time constant, about sqrt(q_angle / q_integral) s:
    1e8 gives 0.1 s (the earlier 1e6, 1 s, left a 0.1 mm tail for seconds after the offset;
    1e9 raises the RMS error by the overshoot of a faster integral). q_rate and q_current
    stay small (a rate weight of 1e3 slows the approach and raises the RMS error by 40 %).
    sync_weight 1e6: with the per-actuator loops this fast the pairwise cost has little
    left to do (RMS sync error 5.77 against 5.84 mrad, NONSYNC's 70), and as it weighs the
    angles only it slows the integral of the differential modes: 1e7 leaves a 0.1 mm tail
    after the offset, 1e6 one of 0.01 mm.  With softer loops (q_angle 1e4,
    q_integral 1e2) sync_weight 1e7 halves the sync error under case 2's disturbance.

    Examples
    --------
    An LQR with a slower integral (time constant about sqrt(1e6 / 1e6) = 1 s), through
    :func:`rrr_analysis.make_law`, on case 1 for 0.3 s:

    >>> import rrr_analysis as rrr
    >>> law = rrr.make_law("LQR", {"lqr": {"q_integral": 1e6}})
    >>> law.settings.lqr.q_integral, law.settings.lqr.q_angle
    (1000000.0, 1000000.0)
    >>> result = rrr.simulate(1, law, duration_s=0.3)
    >>> print(f"{result.metrics()['rms_platform_error_mm']:.2f} mm")
    5.40 mm
    >>> rrr.LQRSettings(q_angle=0.0)
    Traceback (most recent call last):
    ...
    ValueError: LQR q_angle = 0.0: must be positive
    """

    q_angle: float = 1e6
    q_rate: float = 1.0
    q_current: float = 0.0
    q_integral: float = 1e8
    r_voltage: float = 1e-2
    sync_weight: float = 1e6
    anti_windup: bool = True

    def __post_init__(self):
        _non_negative("LQR", q_rate=self.q_rate, q_current=self.q_current,
                      q_integral=self.q_integral, sync_weight=self.sync_weight)
        _positive("LQR", q_angle=self.q_angle, r_voltage=self.r_voltage)


@dataclass(frozen=True)
class MPCSettings:
    """The linear MPC (MPC, SYNC-MPC) on the ZOH motor model.

    The cost is :class:`LQRSettings`' (group ``lqr``); these are the horizon, the
    constraints and the QP.  Frozen; the group ``mpc`` of :class:`ControlSettings`.

    Parameters
    ----------
    horizon : int, optional
        Prediction horizon, in control periods (>= 1).  Default 20 (0.2 s at 10 ms).
    solver : str, optional
        QP solver of CasADi's conic interface (one of
        :data:`~rrr_analysis.controllers.optimal_settings.QP_SOLVERS`).  Default
        ``'daqp'``.
    terminal : {'riccati', 'none'}, optional
        Terminal cost: the LQR's Riccati solution (the MPC equals the LQR where no
        constraint is active), or none.  Default ``'riccati'``.
    current_limit : bool, optional
        Constrain the predicted motor currents to +/- the motor's ``i_max_A``.  Default
        True.
    max_iter : int, optional
        Iteration limit of the QP solver (>= 1).  Default 200.
    condensed : bool, optional
        Build the QP in the inputs alone (3 x horizon variables, dense) rather than in
        states and inputs with the dynamics as equality rows (sparse).  Default True.
    model_defect : bool, optional
        Predict the reference's defect d = x_r[k+1] - Ad x_r[k] - Bd V_ff[k] from the
        preview (the MPC then predicts the reference's actual motion); False assumes the
        reference is one the model follows exactly (the LQR's assumption).  Default True.

    Raises
    ------
    ValueError
        For a horizon or ``max_iter`` that is not a whole number >= 1, an unknown solver
        or terminal cost, a flag that is not a bool, or a solver that cannot take the
        chosen QP form (hpipm needs ``condensed=False``; daqp, qpOASES and qrqp need
        ``condensed=True``).

    Notes
    -----
    The defaults (``benchmarks/bench_mpc.py``: SYNC-MPC, horizon 20, 600 steps of cases 2
    and 3, one BLAS thread, solver call wall clock): condensed daqp, median 0.26 ms, 99th
    percentile 0.50 ms, worst 0.6 ms, no failed solve.  qpOASES is as fast at the median
    (0.22-0.23 ms, p99 0.46-0.48 ms) but has 2.7-2.8 ms outliers and prints its banner on
    every reset; qrqp 0.48-0.49 ms; OSQP 0.70-0.73 ms and 5 failed solves (iteration
    limit) in case 3.  Sparse (300 variables, the dynamics as equality rows): hpipm
    0.73-0.93 ms with a 30 ms tail and 2-50 failed solves, OSQP 1-2.4 ms and failing in
    case 3, daqp fails every solve.  daqp, qpOASES and qrqp are exact active-set solvers:
    with no active constraint they give the LQR's voltage to 1e-13.

    Examples
    --------
    SYNC-MPC with a 10-period (0.1 s) horizon on case 1 for 0.3 s:

    >>> import rrr_analysis as rrr
    >>> law = rrr.make_law("SYNC-MPC", {"mpc": {"horizon": 10}})
    >>> result = rrr.simulate(1, law, duration_s=0.3)
    >>> print(f"{result.metrics()['rms_platform_error_mm']:.2f} mm")
    5.46 mm
    >>> rrr.MPCSettings(solver="hpipm")
    Traceback (most recent call last):
    ...
    ValueError: MPC solver = 'hpipm' with condensed = true: hpipm takes the sparse QP ...
    """

    horizon: int = 20
    solver: str = "daqp"
    terminal: str = "riccati"
    current_limit: bool = True
    max_iter: int = 200
    condensed: bool = True
    model_defect: bool = True

    def __post_init__(self):
        _whole_numbers("MPC", horizon=self.horizon, max_iter=self.max_iter)
        if self.solver not in QP_SOLVERS:
            raise ValueError(f"MPC solver = {self.solver!r}: choose from "
                             f"{', '.join(QP_SOLVERS)}")
        if self.terminal not in ("riccati", "none"):
            raise ValueError(f"MPC terminal = {self.terminal!r}: choose 'riccati' or 'none'")
        for name in ("current_limit", "condensed", "model_defect"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"MPC {name} = {getattr(self, name)!r}: must be true or false")
        if self.condensed and self.solver in SPARSE_ONLY:
            raise ValueError(f"MPC solver = {self.solver!r} with condensed = true: "
                             f"{self.solver} takes the sparse QP (set condensed = false)")
        if not self.condensed and self.solver in DENSE_ONLY:
            raise ValueError(f"MPC solver = {self.solver!r} with condensed = false: "
                             f"{self.solver} is a dense solver and fails the sparse QP (set "
                             "condensed = true)")


@dataclass(frozen=True)
class NMPCSettings:
    """The nonlinear MPC (NMPC) on the law's nominal plant.

    See :mod:`rrr_analysis.controllers.nmpc`; the cost is :class:`LQRSettings`' (group
    ``lqr``).  Frozen; the group ``nmpc`` of :class:`ControlSettings`.

    Parameters
    ----------
    horizon : int, optional
        Prediction horizon, in control periods (>= 1).  Default 5 (50 ms at the paper's
        10 ms): on case 3 10 tracks no better (the same RMS platform error to 4 digits
        over 6 s, voltages within 2 mV) at over twice the time per step (median 8-11 ms,
        over the budget).
    solver : str, optional
        NLP solver of the full solve (``rti`` false; one of :data:`NLP_SOLVERS`: IPOPT,
        fatrop on the decoupled plant only, or CasADi's sqpmethod).  The real-time
        iteration is an SQP iteration of the law's own and needs ``'sqpmethod'``.
        Default ``'sqpmethod'``.
    rti : bool, optional
        Real-time iteration: one Gauss-Newton SQP iteration per sample (one QP),
        warm-started from the shifted previous plan (False: the NLP solved to convergence
        by ``solver`` every sample).  Default True.
    max_iter : int, optional
        Iteration limit of the NLP solver when ``rti`` is false (default 50: IPOPT needs
        some 25 iterations in the first samples of case 3, where the voltages saturate).
    qp_solver : str, optional
        The QP solver of the real-time iteration's condensed, dense QP (CasADi's conic
        interface; one of :attr:`QP_SOLVERS`), and of the full solve's sqpmethod where it
        is a sparse one (``qrqp``, ``osqp``; else ``qrqp``).  Default ``'daqp'``.
    model_substeps : int or None, optional
        RK4 substeps per period of the multibody prediction model (None: the simulator's
        own, 20 at 10 ms, so the prediction is the simulator's arithmetic).  Fewer is
        faster (the step's Jacobian costs about 0.04 ms a substep) and less accurate:
        over 5 periods of +/-2 V voltage steps on case 3's circle the currents are off
        the simulator's by 5e-6 A with 18, 5e-5 A with 16 and 0.27 A (of 0.6 A) with
        14, where the electrical mode (``|lambda h|`` = 2.6) is barely resolved; below 14
        at 10 ms RK4 is unstable.  The law refuses a count with h Ra/La at or above
        RK4's real stability limit 2.785 (15 at 10 ms).  The decoupled plant's ZOH is exact
        and ignores it.  Default None.

    Attributes
    ----------
    QP_SOLVERS : tuple of str
        The QP solvers ``qp_solver`` may name (a class attribute, not a setting).

    Raises
    ------
    ValueError
        For a horizon or ``max_iter`` that is not a whole number >= 1, an unknown solver
        or QP solver, or a ``model_substeps`` that is neither None nor a whole number
        >= 1.

    Examples
    --------
    The real-time-iteration NMPC with a 3-period horizon on case 1 (decoupled plant,
    exact ZOH model) for 0.3 s:

    >>> import rrr_analysis as rrr
    >>> law = rrr.make_law("NMPC", {"nmpc": {"horizon": 3}})
    >>> law.settings.nmpc.rti, law.settings.nmpc.qp_solver
    (True, 'daqp')
    >>> result = rrr.simulate(1, law, duration_s=0.3)
    >>> print(f"{result.metrics()['rms_platform_error_mm']:.2f} mm")
    5.39 mm
    """

    #: the QP solvers of ``qp_solver`` (a class attribute, not a setting)
    QP_SOLVERS = ("daqp", "qpoases", "qrqp", "osqp")

    horizon: int = 5
    solver: str = "sqpmethod"
    rti: bool = True
    max_iter: int = 50
    qp_solver: str = "daqp"
    model_substeps: int | None = None

    def __post_init__(self):
        _whole_numbers("NMPC", horizon=self.horizon, max_iter=self.max_iter)
        if self.solver not in NLP_SOLVERS:
            raise ValueError(f"NMPC solver = {self.solver!r}: choose from "
                             f"{', '.join(NLP_SOLVERS)}")
        if self.qp_solver not in self.QP_SOLVERS:
            raise ValueError(f"NMPC qp_solver = {self.qp_solver!r}: choose from "
                             f"{', '.join(self.QP_SOLVERS)}")
        if self.model_substeps is not None and (
                isinstance(self.model_substeps, bool)
                or not isinstance(self.model_substeps, int) or self.model_substeps < 1):
            raise ValueError(f"NMPC model_substeps = {self.model_substeps!r}: must be null "
                             "or a whole number >= 1")
