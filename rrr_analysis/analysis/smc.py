"""The SMC loop of one motor, analysed with python-control.

With the reference terms moved into a feedforward, the voltage law of eq. (12) (di/dt
neglected) is a static state feedback on the motor state x = (theta, w, i)::

    V = F x + G r,   F = G [-K C, alpha - C - K, 0],   G = Ra J / Kt,
    alpha = (Ra b + Kb Kt) / (Ra J),   r = theta_r'' + (C + K) theta_r' + K C theta_r,

so the closed loop is x' = (A + B F) x + B G r for the *true* motor (A, B) and the
*nominal* gains F, G.  The design intent is the error dynamics e'' + (C + K) e' + C K e = 0:
poles -C and -K.  Sampled with a zero-order hold at dt, the loop is
x[k+1] = (Ad + Bd F) x[k]; its poles z map to s = ln(z) / dt for comparison.  With di/dt
"measured" (backward difference over dt) the law gains a state i[k-1].

With di/dt exact in continuous time the law is ill-posed: substituting eq. (6), the
coefficient of V in eq. (12) is 1 - (Ra J / Kt)(La Kt / (Ra J)) / La = 0, so V drops out.
"""

from __future__ import annotations

import dataclasses
import warnings
from dataclasses import dataclass

import control
import numpy as np
from scipy.optimize import brentq

from .. import kinematics as kin
from ..controllers.smc import SMCSettings
from ..dynamics import (
    DEFAULT_GEAR_RATIO,
    _zoh,
    linearize,
    make_plant,
    mass_matrix,
    motor_matrices,
    trajectory_operating_point,
)
from ..params import Motor, RobotParams
from ..scenarios import PAPER_DT_S, paper_trajectory

__all__ = ["SMCLoop", "smc_loop", "closed_loop_poles", "continuous_spectral_abscissa_per_s",
           "sampled_spectral_radius", "design_deviation", "loop_analysis", "dt_sweep",
           "mismatch_loop", "mismatch_sweep", "mismatch_stability_limits",
           "coupling_along_trajectory", "full_analysis",
           "motor_power_balance", "DESIGN_TOLERANCE", "LIMIT_RTOL"]

#: relative deviation of the slow closed-loop poles from -C and -K beyond which the design
#: intent counts as lost
DESIGN_TOLERANCE = 0.10

#: relative tolerance to which stability limits and the dt threshold are bisected
LIMIT_RTOL = 1e-4


@dataclass(frozen=True)
class SMCLoop:
    """One motor under the SMC: the true plant and the nominal feedback."""

    A: np.ndarray  # true motor, states (theta, w, i)
    B: np.ndarray  # input V
    F: np.ndarray  # (1, 3) feedback gain, V per state
    G: float  # feedforward gain, V per rad/s^2
    beta: float  # di/dt coefficient inside the bracket of eq. (12)
    settings: SMCSettings

    @property
    def design_poles(self) -> np.ndarray:
        return np.array([-self.settings.C, -self.settings.K])


def smc_loop(nominal: Motor, true: Motor | None = None,
             settings: SMCSettings | None = None) -> SMCLoop:
    """The loop of the SMC designed on ``nominal`` acting on the motor ``true``.

    The voltage law of eq. (12) with di/dt neglected as the state feedback V = F x + G r
    on x = (theta [rad], w [rad/s], i [A]) (see the module docstring).

    Parameters
    ----------
    nominal : Motor
        The motor the gains are designed on.
    true : Motor or None, optional
        The motor the law acts on (A, B).  Default None: ``nominal`` itself.
    settings : SMCSettings or None, optional
        The SMC's gains K, C [1/s].  Default None: the paper's K = 10, C = 2.

    Returns
    -------
    SMCLoop
        ``A`` (3, 3) and ``B`` (3, 1) of the true motor, the feedback ``F`` (1, 3) [V per
        state unit], the feedforward gain ``G`` [V s^2/rad], ``beta`` and the settings.

    Examples
    --------
    The continuous loop has the design poles -C, -K and the fast electrical pole; a true
    back-EMF constant 10 % below the nominal one makes the loop sampled at 10 ms unstable:

    >>> import dataclasses
    >>> import numpy as np
    >>> import rrr_analysis as rrr
    >>> from rrr_analysis.analysis import closed_loop_poles, smc_loop
    >>> motor = rrr.RobotParams().motor
    >>> [round(float(p.real), 2) for p in closed_loop_poles(smc_loop(motor))]  # 1/s
    [-2.0, -10.03, -3938.97]
    >>> low_kb = dataclasses.replace(motor, Kb=0.9 * motor.Kb)
    >>> poles = closed_loop_poles(smc_loop(motor, low_kb), dt=0.01)  # ln(z)/dt, 1/s
    >>> bool(np.any(poles.real > 0))
    True
    """
    s = settings or SMCSettings()
    true = true or nominal
    A, B = motor_matrices(true)
    m = nominal
    G = m.Ra * m.J / m.Kt
    alpha = (m.Ra * m.b + m.Kb * m.Kt) / (m.Ra * m.J)
    F = G * np.array([[-s.K * s.C, alpha - s.C - s.K, 0.0]])
    return SMCLoop(A, B[:, :1], F, G, m.La * m.Kt / (m.Ra * m.J), s)


def _discrete(loop: SMCLoop, dt, didt="neglect"):
    Ad, Bd = _zoh(loop.A, loop.B, dt)
    Phi = Ad + Bd @ loop.F
    if didt == "neglect":
        return Phi
    # V_k = F x_k + G beta (i_k - i_{k-1}) / dt: augment with i_{k-1}
    g = loop.G * loop.beta / dt
    e_i = np.array([[0.0, 0.0, 1.0]])
    top = np.hstack([Phi + g * Bd @ e_i, -g * Bd])
    return np.vstack([top, np.hstack([e_i, np.zeros((1, 1))])])


def closed_loop_poles(loop: SMCLoop, dt=None, didt="neglect") -> np.ndarray:
    """Closed-loop poles: continuous (``dt`` None) or the s-equivalents ln(z)/dt of the
    ZOH-sampled loop, sorted by magnitude.  A pole z = 0 (from the delayed current of
    ``didt='measured'``) maps to -inf."""
    if dt is None:
        if didt != "neglect":
            raise ValueError("with di/dt exact the continuous law is ill-posed (V drops out)")
        p = np.linalg.eigvals(loop.A + loop.B @ loop.F)
    else:
        z = np.linalg.eigvals(_discrete(loop, dt, didt))
        with np.errstate(divide="ignore"):
            p = np.log(z.astype(complex)) / dt
    return p[np.argsort(np.abs(p))]


def continuous_spectral_abscissa_per_s(loop: SMCLoop) -> float:
    """Largest real part of the continuous closed-loop poles, 1/s (< 0: stable).

    A continuous function of the plant parameters, so its sign changes can be bisected.
    """
    return float(np.max(np.linalg.eigvals(loop.A + loop.B @ loop.F).real))


def sampled_spectral_radius(loop: SMCLoop, dt, didt="neglect") -> float:
    """Largest |z| of the ZOH-sampled closed loop at the sample time ``dt`` s (< 1: stable)."""
    return float(np.max(np.abs(np.linalg.eigvals(_discrete(loop, dt, didt)))))


def design_deviation(loop: SMCLoop, dt=None) -> float:
    """Relative deviation of the two slowest closed-loop poles from -C and -K: continuous
    (``dt`` None) or the s-equivalents of the loop sampled at ``dt`` s."""
    return _design_deviation(loop, closed_loop_poles(loop, dt))


def _design_deviation(loop, poles):
    """Relative distance of the two slowest non-zero poles from -C and -K."""
    slow = [p for p in poles if np.isfinite(p) and abs(p) > 1e-9][:2]
    design = np.sort(np.abs(loop.design_poles))
    if len(slow) < 2:
        return np.inf
    got = np.array(sorted(slow, key=abs))
    return float(np.max(np.abs(got - (-design)) / design))


def loop_analysis(loop: SMCLoop, dt=PAPER_DT_S) -> dict:
    """Poles, margins and the reference step of the continuous and sampled loops.

    The loop is broken at the plant input: L(s) = -F (sI - A)^-1 B (sampled: the ZOH
    plant at ``dt`` s), unity negative feedback.

    Parameters
    ----------
    loop : SMCLoop
        From :func:`smc_loop`.
    dt : float, optional
        Sample time of the sampled loop [s].  Default the paper's 0.01.

    Returns
    -------
    dict
        Poles as [Re, Im] pairs, in 1/s (``_per_s``; ``sampled_poles_z`` dimensionless).
        ``margins``: ``gain_margin`` (linear factor, also ``gain_margin_dB``),
        ``phase_margin_deg``, ``stability_margin`` (least distance of L(jw) from -1),
        ``gain_crossover_rad_s`` (|L| = 1, where the phase margin is read),
        ``phase_crossover_rad_s`` (arg L = -180 deg, where the gain margin is read),
        ``disk_margin`` (alpha of the balanced disk, skew 0), ``disk_gain_margin_dB``
        (python-control's DGM, in dB), ``disk_gain_interval`` (the linear gain factors
        [gamma_min, gamma_max] the disk guarantees), ``disk_phase_margin_deg``.
        ``sampled_margins``: the same classical margins of the ZOH loop.  ``step_info*``:
        the step of theta_r by 1 rad, ``rise_time_s`` (10 to 90 %), ``settling_time_s``
        (2 %), ``overshoot_percent``, ``steady_state_value_rad``.
    """
    s = loop.settings
    L = control.ss(loop.A, loop.B, -loop.F, 0)  # loop broken at the plant input
    # python-control returns (gm, pm, sm, w_phase_crossover, w_gain_crossover, w_sm)
    gm, pm, sm, w_pc, w_gc, w_sm = control.stability_margins(L)
    omega = np.logspace(-2, 6, 2000)
    dm, dgm_dB, dpm = control.disk_margins(L, omega)  # alpha, dB, deg (skew 0)
    dm = float(dm)
    # reference step: theta_r steps, its derivatives are zero, so r = K C theta_r
    ref = control.ss(loop.A + loop.B @ loop.F, loop.B * loop.G * s.K * s.C,
                     np.array([[1.0, 0.0, 0.0]]), 0)
    design = control.tf([s.K * s.C], [1, s.C + s.K, s.K * s.C])
    info, info_design = control.step_info(ref), control.step_info(design)
    Ad, Bd = _zoh(loop.A, loop.B, dt)
    Ld = control.ss(Ad, Bd, -loop.F, 0, dt)  # the *open* sampled loop
    with warnings.catch_warnings():
        # python-control says when it switches from its polynomial to its frequency-response
        # method, which it does for the sampled loop at short dt: a note, not a problem
        warnings.filterwarnings("ignore", message="stability_margins: Falling back",
                                category=UserWarning)
        gm_d, pm_d, sm_d, w_pc_d, w_gc_d, _ = control.stability_margins(Ld)
    refd = control.ss(Ad + Bd @ loop.F, Bd * loop.G * s.K * s.C, np.array([[1.0, 0.0, 0.0]]),
                      0, dt)
    info_d = _sampled_step_info(refd)
    cont = closed_loop_poles(loop)
    disc = {m: closed_loop_poles(loop, dt, m) for m in ("neglect", "measured")}
    return {
        "design_poles_per_s": loop.design_poles.tolist(),
        "continuous_poles_per_s": _c(cont),
        "continuous_design_deviation": _design_deviation(loop, cont),
        "continuous_didt_exact": "ill-posed: with eq. (6) substituted the voltage drops out "
                                 "of eq. (12)",
        "sampled_dt_s": dt,
        "sampled_poles_s_equivalent_per_s": _c(disc["neglect"]),
        "sampled_poles_z": _c(np.linalg.eigvals(_discrete(loop, dt))),
        "sampled_design_deviation": _design_deviation(loop, disc["neglect"]),
        "sampled_didt_measured_poles_s_equivalent_per_s": _c(disc["measured"]),
        "sampled_didt_measured_stable": bool(sampled_spectral_radius(loop, dt, "measured") < 1),
        "margins": {"gain_margin": _f(gm), "gain_margin_dB": _dB(gm),
                    "phase_margin_deg": _f(pm), "stability_margin": _f(sm),
                    "gain_crossover_rad_s": _f(w_gc), "phase_crossover_rad_s": _f(w_pc),
                    "stability_margin_frequency_rad_s": _f(w_sm),
                    "disk_margin": _f(dm), "disk_gain_margin_dB": _f(dgm_dB),
                    "disk_gain_interval": _disk_gain_interval(dm),
                    "disk_phase_margin_deg": _f(dpm)},
        "sampled_margins": {"gain_margin": _f(gm_d), "gain_margin_dB": _dB(gm_d),
                            "phase_margin_deg": _f(pm_d), "stability_margin": _f(sm_d),
                            "gain_crossover_rad_s": _f(w_gc_d),
                            "phase_crossover_rad_s": _f(w_pc_d)},
        "step_info": _info(info), "step_info_design": _info(info_design),
        "step_info_sampled": _info(info_d),
    }


def _disk_gain_interval(alpha):
    """Real-axis intercepts [gamma_min, gamma_max] of the balanced (skew 0) disk."""
    if not alpha < 2:
        return [_f((1 - alpha / 2) / (1 + alpha / 2)), None]
    return [(1 - alpha / 2) / (1 + alpha / 2), (1 + alpha / 2) / (1 - alpha / 2)]


def _dB(gain):
    gain = float(gain)
    return _f(20 * np.log10(gain)) if gain > 0 else None


#: longest sampled step response simulated sample by sample; beyond it the response is
#: evaluated in closed form on this many samples of the horizon
_STEP_SAMPLES_MAX = 20000


def _sampled_step_info(sysd, t_final_s=None):
    """``control.step_info`` of a discrete system at any sample time.

    python-control picks the horizon itself and, for short sample times, one too short to
    see the response settle (it then fails inside ``step_info``).  Here the horizon is
    ten times the slowest time constant (s-equivalents of the poles), and the response is
    y_k = C (I - Phi)^-1 (I - Phi^k) Gamma: simulated when the horizon has at most
    :data:`_STEP_SAMPLES_MAX` samples, evaluated in closed form on that many samples of it
    otherwise (the times are then resolved to horizon / 20000).
    """
    Phi, Gam, C, dt = np.asarray(sysd.A), np.asarray(sysd.B), np.asarray(sysd.C), sysd.dt
    z = np.linalg.eigvals(Phi)
    if np.any(np.abs(z) >= 1):
        return control.step_info(sysd)  # unstable: python-control reports what it can
    with np.errstate(divide="ignore"):
        rates = -np.log(np.abs(z)) / dt
    slow = np.min(rates[np.isfinite(rates) & (rates > 0)])
    t_final = t_final_s if t_final_s is not None else 10.0 / slow
    n = int(np.ceil(t_final / dt))
    yfinal = float((C @ np.linalg.solve(np.eye(len(Phi)) - Phi, Gam)).item())
    if n <= _STEP_SAMPLES_MAX:
        return control.step_info(sysd, T=np.arange(n + 1) * dt, yfinal=yfinal)
    k = np.unique(np.round(np.linspace(0, n, _STEP_SAMPLES_MAX + 1)).astype(int))
    w, V = np.linalg.eig(Phi)
    Vinv_G = np.linalg.solve(V, Gam)[:, 0]
    CV = (C @ V)[0]
    # x_k = (I - Phi)^-1 (I - Phi^k) Gamma, with Phi = V diag(w) V^-1
    y = np.real(((1 - w[None, :] ** k[:, None]) / (1 - w[None, :])) @ (CV * Vinv_G))
    return control.step_info(y, T=k * dt, yfinal=yfinal)


def _f(v):
    v = float(v)
    return v if np.isfinite(v) else None


def _c(poles):
    return [[float(p.real), float(p.imag)] if np.isfinite(p) else None for p in poles]


_STEP_KEYS = {"RiseTime": "rise_time_s", "SettlingTime": "settling_time_s",
              "Overshoot": "overshoot_percent", "SteadyStateValue": "steady_state_value_rad"}


def _info(info):
    return {new: _f(info[old]) for old, new in _STEP_KEYS.items()}


def _roots_on_grid(fn, xs, values, rtol=LIMIT_RTOL):
    """Every sign change of ``fn`` between adjacent grid points ``xs`` (``values`` =
    fn(xs)), refined by Brent's method to ``rtol`` relative.  A pair of sign changes
    between two adjacent grid points is not seen."""
    neg = np.asarray(values) < 0
    return [float(brentq(fn, xs[k], xs[k + 1], rtol=rtol, xtol=1e-15))
            for k in np.nonzero(neg[:-1] != neg[1:])[0]]


def dt_sweep(nominal: Motor, settings=None, dts=None, simulate_dts=None, progress=False):
    """Closed-loop poles against the sample time, and the tracking error of the paper's
    trajectory (case 1, NONSYNC) at a few of them.

    Parameters
    ----------
    nominal : Motor
        The motor (design and truth).
    settings : SMCSettings or None, optional
        The SMC's settings (also those of the simulations).  Default None: the paper's.
    dts : array_like or None, optional
        Sample times to sweep [s].  Default None: 41 log-spaced from 0.1 ms to 10 ms.
    simulate_dts : array_like or None, optional
        Sample times at which case 1 is simulated for ``tracking`` [s] (each a 6 s run of
        the paper's robot).  Default None: 0.1, 0.3, 1, 3 and 10 ms; an empty sequence
        simulates nothing.
    progress : bool, optional
        Not used.  Default False.

    Returns
    -------
    dict with ``dt_s``, ``poles_per_s`` (s-equivalents ln(z)/dt, [Re, Im] in 1/s),
    ``design_deviation``, ``design_lost_beyond_dt_s`` (the dt at which the deviation of the
    slow poles from -C, -K first rises through :data:`DESIGN_TOLERANCE`: bracketed on the
    sweep, bisected to :data:`LIMIT_RTOL`; None if it does not within the sweep),
    ``design_within_tolerance_over_whole_range``, ``tolerance``, and ``tracking`` (per
    simulated dt: RMS and final platform error, mm).
    """
    from ..simulation import simulate

    loop = smc_loop(nominal, settings=settings)
    dts = np.logspace(-4, -2, 41) if dts is None else np.asarray(dts, float)
    poles = [closed_loop_poles(loop, dt) for dt in dts]
    dev = np.array([_design_deviation(loop, p) for p in poles])
    excess = dev - DESIGN_TOLERANCE
    up = np.nonzero((excess[:-1] <= 0) & (excess[1:] > 0))[0]
    lost = None
    if up.size:
        k = up[0]
        lost = float(brentq(lambda dt: design_deviation(loop, dt) - DESIGN_TOLERANCE,
                            dts[k], dts[k + 1], rtol=LIMIT_RTOL, xtol=1e-15))
    sims = []
    for dt in (simulate_dts if simulate_dts is not None else (1e-4, 3e-4, 1e-3, 3e-3, 1e-2)):
        smc = dataclasses.asdict(settings) if settings is not None else {}
        m = simulate(1, "NONSYNC", dt_s=float(dt), control={"smc": smc}).metrics()
        sims.append({"dt_s": float(dt), "rms_platform_error_mm": m["rms_platform_error_mm"],
                     "final_platform_error_mm": m["final_platform_error_mm"],
                     "time_to_band_s": m["time_to_band_s"]})
    return {"dt_s": dts.tolist(), "poles_per_s": [_c(p) for p in poles],
            "design_deviation": dev.tolist(), "design_lost_beyond_dt_s": lost,
            "design_within_tolerance_over_whole_range": bool(np.all(excess <= 0)),
            "tolerance": DESIGN_TOLERANCE, "tracking": sims}


def reflected_inertia_factor(params: RobotParams, gear_ratio=None) -> float:
    """Largest true shaft inertia along the paper's circle as a multiple of J:
    1 + max_i (J^-T M_x J^-1)_ii / (N^2 J)."""
    N = DEFAULT_GEAR_RATIO["multibody"] if gear_ratio is None else gear_ratio
    _, poses = paper_trajectory()
    M = mass_matrix(poses, params)
    Jinv = np.linalg.inv(kin.inverse_jacobian(poses, params=params))
    diag = np.diagonal(np.einsum("nji,njk,nkl->nil", Jinv, M, Jinv), axis1=1, axis2=2)
    return float(1 + diag.max() / (N**2 * params.motor.J))


def _stability_limits(margin, factors, values, span=None, nominal=1.0):
    """Stability boundaries of ``margin`` (< 0: stable) on the sweep ``factors`` (``values``
    = margin(factors)), the limits next to ``nominal``, and the stable range around it
    within ``span`` (default: the first and last factor)."""
    roots = _roots_on_grid(margin, factors, values)
    lower = max((r for r in roots if r < nominal), default=None)
    upper = min((r for r in roots if r > nominal), default=None)
    lo, hi = (float(factors[0]), float(factors[-1])) if span is None else span
    return {"boundaries": roots, "stable_limits": [lower, upper],
            "stable_range": ([lo if lower is None else lower, hi if upper is None else upper]
                             if margin(nominal) < 0 else None),
            "all_stable": bool(not roots and np.all(np.asarray(values) < 0))}


def mismatch_loop(params: RobotParams, name, factor, settings=None) -> SMCLoop:
    """The SMC designed on ``params.motor`` acting on a motor whose ``name`` (J, Kt, Kb,
    Ra, ...) is ``factor`` times the nominal value."""
    true = dataclasses.replace(params.motor, **{name: getattr(params.motor, name) * factor})
    return smc_loop(params.motor, true, settings)


def mismatch_sweep(params: RobotParams, dt=PAPER_DT_S, settings=None, n=41):
    """Closed-loop poles and stability limits as the true J, Kt, Kb or Ra departs from the
    nominal value.

    J from 0.2 up to the reflected inertia of the multibody plant (default gear ratio),
    Kt and Ra from 0.2 to 5, and Kb from 0.5 to 2 (the law cancels the back-EMF with the
    nominal Kb, so the loop is most sensitive to it), ``n`` factors log-spaced.

    Parameters
    ----------
    params : RobotParams
        The robot: its motor is the design (nominal) motor.
    dt : float, optional
        Sample time of the sampled loop [s].  Default the paper's 0.01.
    settings : SMCSettings or None, optional
        The SMC's settings.  Default None: the paper's.
    n : int, optional
        Factors per parameter.  Default 41.

    Returns
    -------
    dict
        Per parameter: ``range`` (true/nominal), ``points`` (per factor: poles, the
        continuous spectral abscissa in 1/s, the sampled spectral radius, stability), and
        for ``kind`` in continuous, sampled (at ``dt`` s):

        - ``{kind}_boundaries``: every factor where stability changes, bracketed between
          adjacent sweep points and bisected (Brent) to :data:`LIMIT_RTOL` relative on the
          spectral abscissa / radius - 1;
        - ``{kind}_stable_limits``: [lower, upper], the boundaries next below and above the
          nominal factor 1, None where there is none within the sweep;
        - ``{kind}_stable_range``: the stable interval around the nominal, the limits with
          the sweep ends where there is none; None if the nominal loop is unstable;
        - ``{kind}_all_stable``: stable over the whole sweep.

        ``direct_drive``: stability at the inertia of the plant without gears.
    """
    ranges = {"J": (0.2, reflected_inertia_factor(params)), "Kt": (0.2, 5.0),
              "Ra": (0.2, 5.0), "Kb": (0.5, 2.0)}
    margins = {
        "continuous": lambda name, f: continuous_spectral_abscissa_per_s(
            mismatch_loop(params, name, f, settings)),
        "sampled": lambda name, f: sampled_spectral_radius(
            mismatch_loop(params, name, f, settings), dt) - 1.0}
    out = {}
    for name, (lo, hi) in ranges.items():
        factors = np.logspace(np.log10(lo), np.log10(hi), n)
        rows = []
        for f in factors:
            loop = mismatch_loop(params, name, f, settings)
            pc = closed_loop_poles(loop)
            z = np.linalg.eigvals(_discrete(loop, dt))
            rows.append({"factor": float(f), "continuous_poles_per_s": _c(pc),
                         "continuous_spectral_abscissa_per_s": float(np.max(pc.real)),
                         "continuous_stable": bool(np.all(pc.real < 0)),
                         "sampled_poles_z": _c(z),
                         "sampled_spectral_radius": float(np.max(np.abs(z))),
                         "sampled_stable": bool(np.all(np.abs(z) < 1))})
        entry = {"range": [float(lo), float(hi)], "points": rows}
        for kind, margin in margins.items():
            values = [r[f"{kind}_spectral_abscissa_per_s"] if kind == "continuous"
                      else r["sampled_spectral_radius"] - 1.0 for r in rows]
            limits = _stability_limits(lambda f, m=margin, p=name: m(p, f), factors, values,
                                       entry["range"])
            entry.update({f"{kind}_{key}": v for key, v in limits.items()})
        out[name] = entry
    direct = reflected_inertia_factor(params, gear_ratio=1.0)
    loop = mismatch_loop(params, "J", direct, settings)
    out["direct_drive"] = {
        "inertia_factor": direct,
        "sampled_stable": bool(sampled_spectral_radius(loop, dt) < 1),
        "continuous_stable": bool(continuous_spectral_abscissa_per_s(loop) < 0)}
    return out


def mismatch_stability_limits(params: RobotParams, name, others=None, dt=PAPER_DT_S,
                              settings=None, lo=0.5, hi=2.0, n=41, didt=None,
                              rtol=LIMIT_RTOL) -> dict:
    """Stability limits of the sampled SMC loop in the true ``name`` factor, with other
    motor parameters off their nominal values too.

    The SMC is designed on ``params.motor``; the true motor has ``name`` scaled by the
    swept factor and each parameter of ``others`` by its factor.  The margin is the sampled
    spectral radius - 1 at ``dt`` (< 0: stable), scanned on ``n`` log-spaced factors from
    ``lo`` to ``hi`` and bisected like :func:`mismatch_sweep` (Brent's method, to ``rtol``):
    with ``others`` empty, the same range and the default ``rtol`` it gives that sweep's
    sampled limits.

    Parameters
    ----------
    params : RobotParams
        The nominal robot (its motor is the controller's).
    name : str
        The swept motor parameter: ``J``, ``Kt``, ``Kb``, ``Ra``, ``b`` or ``La``.
    others : mapping of str to float, optional
        Fixed true/nominal factors of other motor parameters (e.g. ``{"J": 1.2}``).
    dt : float
        Sample time of the law, s (the control period over the SMC substeps).
    settings : SMCSettings, optional
        The SMC gains; default the paper's.
    lo, hi : float
        The factor range scanned, 0 < lo < hi.
    n : int
        Factors scanned (>= 2); two sign changes between adjacent ones are not seen.
    didt : {'neglect', 'measured'}, optional
        The law's di/dt term; default that of ``settings``.
    rtol : float
        Relative tolerance of the limits (the sweep's :data:`LIMIT_RTOL` by default, which
        hides how little the limits move with some factors: the lower Kb limit moves by
        about 1e-4 from J x 1 to J x 20).

    Returns
    -------
    dict
        ``boundaries`` (every factor in [lo, hi] where stability changes),
        ``stable_limits`` ([lower, upper]: the boundaries next below and above the factor
        1, None where there is none in the range), ``stable_range`` (the stable interval
        around 1, the range ends where there is no boundary; None if the loop is unstable
        at factor 1) and ``all_stable`` (stable over the whole range).

    Raises
    ------
    ValueError
        For an unknown parameter name, a non-positive factor or range, or n < 2.
    """
    others = dict(others or {})
    known = {f.name for f in dataclasses.fields(params.motor)}
    for key in (name, *others):
        if key not in known:
            raise ValueError(f"motor parameter {key!r}: unknown (choose from "
                             f"{', '.join(sorted(known))})")
    if name in others:
        raise ValueError(f"motor parameter {name!r}: both swept and fixed in others")
    if not 0 < lo < hi or any(not f > 0 for f in others.values()) or n < 2:
        raise ValueError(f"range [{lo!r}, {hi!r}], n = {n!r}, others = {others!r}: factors "
                         "must be > 0 with lo < hi, and n >= 2")
    s = settings or SMCSettings()
    mode = s.didt if didt is None else didt
    fixed = {k: getattr(params.motor, k) * f for k, f in others.items()}
    nominal_value = getattr(params.motor, name)

    def margin(f):
        true = dataclasses.replace(params.motor, **fixed, **{name: nominal_value * f})
        return sampled_spectral_radius(smc_loop(params.motor, true, s), dt, mode) - 1.0

    factors = np.logspace(np.log10(lo), np.log10(hi), int(n))
    values = [margin(f) for f in factors]
    if rtol == LIMIT_RTOL:
        return _stability_limits(margin, factors, values, (lo, hi))
    # _stability_limits bisects to LIMIT_RTOL only; the same result to another tolerance
    roots = _roots_on_grid(margin, factors, values, rtol)
    lower = max((r for r in roots if r < 1.0), default=None)
    upper = min((r for r in roots if r > 1.0), default=None)
    return {"boundaries": roots, "stable_limits": [lower, upper],
            "stable_range": ([lo if lower is None else lower, hi if upper is None else upper]
                             if margin(1.0) < 0 else None),
            "all_stable": bool(not roots and np.all(np.asarray(values) < 0))}


def coupling_along_trajectory(params: RobotParams, n_points=12, freqs_hz=None):
    """How strongly each actuator's voltage drives the other actuators' motor angles.

    The multibody plant is linearized exactly at ``n_points`` operating points of the
    paper's circle; at each frequency the ratio ``|G_ij| / |G_ii|`` (V_j -> theta_m,i) is the
    coupling.  Returns the largest off-diagonal ratio over the trajectory per frequency,
    and the full ratio matrices at each point.

    Below about 1 Hz the ratio is dominated by the terms that linearizing about a *moving*
    point brings in (the pose-dependence of J, a slow drift independent of the masses);
    above it the coupling is inertial and scales with the mechanism's mass (tested).

    Parameters
    ----------
    params : RobotParams
        The robot (its multibody plant, default gear ratio).
    n_points : int, optional
        Operating points, equally spaced over the circle's 6 s.  Default 12.
    freqs_hz : array_like or None, optional
        Frequencies [Hz].  Default None: 31 log-spaced from 0.1 to 100 Hz.

    Returns
    -------
    dict
        ``freqs_hz``, ``t_s`` (the operating points' times [s]),
        ``max_offdiagonal_ratio`` (per frequency [-]), ``ratio`` (point, output, input,
        frequency) [-] and ``gear_ratio``.
    """
    plant = make_plant("multibody", params)
    freqs = np.logspace(-1, 2, 31) if freqs_hz is None else np.asarray(freqs_hz, float)
    ts = np.linspace(0, 6, n_points, endpoint=False)
    outs = [plant.output_index(f"theta_m{k + 1}") for k in range(3)]
    ratios = []
    for t in ts:
        x0, u0 = trajectory_operating_point(plant, float(t))
        lin = linearize(plant, x0, u0)
        sys = control.ss(lin.A, lin.B[:, :3], lin.C[outs, :], 0)
        resp = sys.frequency_response(2 * np.pi * freqs)
        mag = np.abs(resp.frdata)  # (out, in, freq)
        diag = np.stack([mag[i, i] for i in range(3)])
        ratios.append(mag / diag[:, None, :])
    ratios = np.array(ratios)  # (point, out, in, freq)
    off = ratios.copy()
    for i in range(3):
        off[:, i, i, :] = 0.0
    return {"freqs_hz": freqs.tolist(), "t_s": ts.tolist(),
            "max_offdiagonal_ratio": off.max(axis=(0, 1, 2)).tolist(),
            "ratio": ratios.tolist(), "gear_ratio": plant.gear_ratio}


def full_analysis(params: RobotParams, settings=None, dt=PAPER_DT_S, tracking=True) -> dict:
    """Every SMC analysis of this module, as one JSON-ready dict.

    The SMC of eq. (12) designed on ``params.motor``: its loop analysis (poles against the
    design -C, -K; classical and disk margins; step responses), the sample-time sweep,
    the motor-parameter mismatch sweep and the multibody plant's cross-coupling along the
    paper's circle.  Takes seconds (the mismatch sweep's 4 x 41 loops and bisections, 12
    linearizations of the multibody plant, and with ``tracking`` five 6 s simulations of
    case 1 at dt down to 0.1 ms).

    Parameters
    ----------
    params : RobotParams
        The robot: its motor is both the design and the true motor of the loop analyses.
    settings : SMCSettings or None, optional
        The SMC's settings (gains K, C [1/s], di/dt handling).  Default None: the paper's.
    dt : float, optional
        Sample time of the sampled loop and the mismatch sweep [s].  Default the paper's
        0.01.
    tracking : bool, optional
        Simulate case 1 with NONSYNC at five sample times for the dt sweep's ``tracking``
        table (the slow part; it runs the paper's robot, not ``params``).  Default True;
        False leaves the table empty.

    Returns
    -------
    dict
        ``loop``: :func:`loop_analysis` at ``dt``; ``dt_sweep``: :func:`dt_sweep` (poles
        against dt from 0.1 to 10 ms, where the design intent is lost, and the tracking
        table, RMS and final platform error in mm); ``mismatch``: :func:`mismatch_sweep`
        (stability limits in the true/nominal factor of J, Kt, Ra, Kb); ``coupling``:
        :func:`coupling_along_trajectory` (largest off-diagonal ``|G_ij| / |G_ii|`` [-] per
        frequency [Hz]).  Poles are [Re, Im] pairs in 1/s.

    Examples
    --------
    The whole analysis takes seconds, so it is not run here:

    >>> import rrr_analysis as rrr
    >>> out = rrr.full_analysis(rrr.RobotParams(), tracking=False)  # doctest: +SKIP
    >>> sorted(out)  # doctest: +SKIP
    ['coupling', 'dt_sweep', 'loop', 'mismatch']

    Its ``loop`` part alone is fast: at the paper's 10 ms the sampled loop's slow poles
    (s-equivalents ln(z)/dt) are far from the design's -C = -2 and -K = -10 per second:

    >>> import numpy as np
    >>> from rrr_analysis.analysis import loop_analysis, smc_loop
    >>> loop = loop_analysis(smc_loop(rrr.RobotParams().motor), dt=0.01)
    >>> loop["design_poles_per_s"]
    [-2.0, -10.0]
    >>> print(np.round(loop["sampled_poles_s_equivalent_per_s"][:2], 3))
    [[-0.894  1.479]
     [-0.894 -1.479]]
    """
    loop = smc_loop(params.motor, settings=settings)
    sims = None if tracking else ()
    return {"loop": loop_analysis(loop, dt),
            "dt_sweep": dt_sweep(params.motor, settings, simulate_dts=sims),
            "mismatch": mismatch_sweep(params, dt, settings),
            "coupling": coupling_along_trajectory(params)}


def motor_power_balance(motor: Motor) -> np.ndarray:
    """The unforced power balance of one motor of eqs. (5)-(6) as a quadratic form.

    With the stored energy E = 1/2 J w^2 + 1/2 La i^2 (J),

        dE/dt = (Kt - Kb) i w - b w^2 - Ra i^2 + V i - w tau_L   (W),

    so for V = tau_L = 0, dE/dt = [w, i] Q [w, i]^T with the returned Q.  The motor is
    passive (dE/dt <= V i - w tau_L for every state) iff Q is negative semidefinite, i.e.
    iff (Kb - Kt)^2 / 4 <= Ra b: with Table 1's Kt (0.0302 N m/A) != Kb (0.0946 V s/rad)
    it is not, and the conversion between the mechanical and the electrical side creates
    energy for states with i w < 0 and a large enough product.

    Parameters
    ----------
    motor : Motor

    Returns
    -------
    ndarray (2, 2)
        Q = [[-b, (Kt - Kb)/2], [(Kt - Kb)/2, -Ra]] on (w rad/s, i A): the entries in
        W/(rad/s)^2, W/(A rad/s) and W/A^2 (N m s, N m/A, ohm).
    """
    c = 0.5 * (motor.Kt - motor.Kb)
    return np.array([[-motor.b, c], [c, -motor.Ra]])
