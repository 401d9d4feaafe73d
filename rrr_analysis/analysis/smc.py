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
from dataclasses import dataclass

import control
import numpy as np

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

__all__ = ["SMCLoop", "smc_loop", "closed_loop_poles", "loop_analysis", "dt_sweep",
           "mismatch_sweep", "coupling_along_trajectory", "full_analysis", "DESIGN_TOLERANCE"]

#: relative deviation of the slow closed-loop poles from -C and -K beyond which the design
#: intent counts as lost
DESIGN_TOLERANCE = 0.10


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
    """The loop of the SMC designed on ``nominal`` acting on the motor ``true``."""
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


def _design_deviation(loop, poles):
    """Relative distance of the two slowest non-zero poles from -C and -K."""
    slow = [p for p in poles if np.isfinite(p) and abs(p) > 1e-9][:2]
    design = np.sort(np.abs(loop.design_poles))
    if len(slow) < 2:
        return np.inf
    got = np.array(sorted(slow, key=abs))
    return float(np.max(np.abs(got - (-design)) / design))


def loop_analysis(loop: SMCLoop, dt=PAPER_DT_S) -> dict:
    """Poles, margins and the reference step of the continuous and sampled loops."""
    s = loop.settings
    L = control.ss(loop.A, loop.B, -loop.F, 0)  # loop broken at the plant input
    gm, pm, sm, wg, wp, ws = control.stability_margins(L)
    omega = np.logspace(-2, 6, 2000)
    dm, dgm, dpm = control.disk_margins(L, omega)
    # reference step: theta_r steps, its derivatives are zero, so r = K C theta_r
    ref = control.ss(loop.A + loop.B @ loop.F, loop.B * loop.G * s.K * s.C,
                     np.array([[1.0, 0.0, 0.0]]), 0)
    design = control.tf([s.K * s.C], [1, s.C + s.K, s.K * s.C])
    info, info_design = control.step_info(ref), control.step_info(design)
    Ad, Bd = _zoh(loop.A, loop.B, dt)
    Ld = control.ss(Ad, Bd, -loop.F, 0, dt)
    gm_d, pm_d, *_ = control.stability_margins(Ld)
    refd = control.ss(Ad + Bd @ loop.F, Bd * loop.G * s.K * s.C, np.array([[1.0, 0.0, 0.0]]),
                      0, dt)
    info_d = control.step_info(refd)
    cont = closed_loop_poles(loop)
    disc = {m: closed_loop_poles(loop, dt, m) for m in ("neglect", "measured")}
    return {
        "design_poles": loop.design_poles.tolist(),
        "continuous_poles": _c(cont),
        "continuous_design_deviation": _design_deviation(loop, cont),
        "continuous_didt_exact": "ill-posed: with eq. (6) substituted the voltage drops out "
                                 "of eq. (12)",
        "sampled_dt_s": dt,
        "sampled_poles_s_equivalent": _c(disc["neglect"]),
        "sampled_poles_z": _c(np.linalg.eigvals(_discrete(loop, dt))),
        "sampled_design_deviation": _design_deviation(loop, disc["neglect"]),
        "sampled_didt_measured_poles_s_equivalent": _c(disc["measured"]),
        "sampled_didt_measured_stable": bool(np.all(np.abs(np.linalg.eigvals(
            _discrete(loop, dt, "measured"))) < 1)),
        "margins": {"gain_margin": _f(gm), "phase_margin_deg": _f(pm),
                    "stability_margin": _f(sm), "gain_crossover_rad_s": _f(wp),
                    "phase_crossover_rad_s": _f(wg),
                    "disk_margin": _f(np.min(dm)), "disk_gain_margin": _f(np.min(dgm)),
                    "disk_phase_margin_deg": _f(np.min(dpm))},
        "sampled_margins": {"gain_margin": _f(gm_d), "phase_margin_deg": _f(pm_d)},
        "step_info": _info(info), "step_info_design": _info(info_design),
        "step_info_sampled": _info(info_d),
    }


def _f(v):
    v = float(v)
    return v if np.isfinite(v) else None


def _c(poles):
    return [[float(p.real), float(p.imag)] if np.isfinite(p) else None for p in poles]


def _info(info):
    return {k: _f(info[k]) for k in ("RiseTime", "SettlingTime", "Overshoot", "SteadyStateValue")}


def dt_sweep(nominal: Motor, settings=None, dts=None, simulate_dts=None, progress=False):
    """Closed-loop poles against the sample time, and the tracking error of the paper's
    trajectory (case 1, NONSYNC) at a few of them.

    Returns
    -------
    dict with ``dt_s``, ``poles`` (s-equivalents), ``design_deviation``,
    ``design_lost_beyond_dt_s`` (the smallest sampled dt whose slow poles deviate from
    -C, -K by more than :data:`DESIGN_TOLERANCE`), and ``tracking`` (per simulated dt: RMS
    and final platform error, mm).
    """
    from ..simulation import simulate

    loop = smc_loop(nominal, settings=settings)
    dts = np.logspace(-4, -2, 41) if dts is None else np.asarray(dts, float)
    poles = [closed_loop_poles(loop, dt) for dt in dts]
    dev = np.array([_design_deviation(loop, p) for p in poles])
    lost = dts[dev > DESIGN_TOLERANCE]
    sims = []
    for dt in (simulate_dts if simulate_dts is not None else (1e-4, 3e-4, 1e-3, 3e-3, 1e-2)):
        smc = dataclasses.asdict(settings) if settings is not None else {}
        m = simulate(1, "NONSYNC", dt_s=float(dt), control={"smc": smc}).metrics()
        sims.append({"dt_s": float(dt), "rms_platform_error_mm": m["rms_platform_error_mm"],
                     "final_platform_error_mm": m["final_platform_error_mm"],
                     "time_to_band_s": m["time_to_band_s"]})
    return {"dt_s": dts.tolist(), "poles": [_c(p) for p in poles],
            "design_deviation": dev.tolist(),
            "design_lost_beyond_dt_s": float(lost.min()) if lost.size else None,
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


def mismatch_sweep(params: RobotParams, dt=PAPER_DT_S, settings=None, n=41):
    """Closed-loop poles as the true J, Kt or Ra departs from the nominal value.

    J from 0.2 up to the reflected inertia of the multibody plant (default gear ratio),
    Kt and Ra from 0.2 to 5, and Kb from 0.5 to 2 (the law cancels the back-EMF with the
    nominal Kb, so the loop is most sensitive to it).  For each factor: continuous poles and
    the sampled poles z, and whether each loop is stable.
    """
    ranges = {"J": (0.2, reflected_inertia_factor(params)), "Kt": (0.2, 5.0),
              "Ra": (0.2, 5.0), "Kb": (0.5, 2.0)}
    out = {}
    for name, (lo, hi) in ranges.items():
        factors = np.logspace(np.log10(lo), np.log10(hi), n)
        rows = []
        for f in factors:
            true = dataclasses.replace(params.motor, **{name: getattr(params.motor, name) * f})
            loop = smc_loop(params.motor, true, settings)
            pc = closed_loop_poles(loop)
            z = np.linalg.eigvals(_discrete(loop, dt))
            rows.append({"factor": float(f), "continuous_poles": _c(pc),
                         "continuous_stable": bool(np.all(pc.real < 0)),
                         "sampled_poles_z": _c(z),
                         "sampled_stable": bool(np.all(np.abs(z) < 1))})
        stable = [r["factor"] for r in rows if r["sampled_stable"]]
        out[name] = {"range": [float(lo), float(hi)], "points": rows,
                     "sampled_stable_range": [min(stable), max(stable)] if stable else None,
                     "all_continuous_stable": all(r["continuous_stable"] for r in rows)}
    direct = reflected_inertia_factor(params, gear_ratio=1.0)
    loop = smc_loop(params.motor, dataclasses.replace(params.motor, J=params.motor.J * direct),
                    settings)
    out["direct_drive"] = {
        "inertia_factor": direct,
        "sampled_stable": bool(np.all(np.abs(np.linalg.eigvals(_discrete(loop, dt))) < 1)),
        "continuous_stable": bool(np.all(closed_loop_poles(loop).real < 0))}
    return out


def coupling_along_trajectory(params: RobotParams, n_points=12, freqs_hz=None):
    """How strongly each actuator's voltage drives the other actuators' motor angles.

    The multibody plant is linearized exactly at ``n_points`` operating points of the
    paper's circle; at each frequency the ratio |G_ij| / |G_ii| (V_j -> theta_m,i) is the
    coupling.  Returns the largest off-diagonal ratio over the trajectory per frequency,
    and the full ratio matrices at each point.

    Below about 1 Hz the ratio is dominated by the terms that linearizing about a *moving*
    point brings in (the pose-dependence of J, a slow drift independent of the masses);
    above it the coupling is inertial and scales with the mechanism's mass (tested).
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

    ``tracking=False`` skips the closed-loop simulations of the dt sweep (the slow part).
    """
    loop = smc_loop(params.motor, settings=settings)
    sims = None if tracking else ()
    return {"loop": loop_analysis(loop, dt),
            "dt_sweep": dt_sweep(params.motor, settings, simulate_dts=sims),
            "mismatch": mismatch_sweep(params, dt, settings),
            "coupling": coupling_along_trajectory(params)}
