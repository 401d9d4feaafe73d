"""The closed loop as one CasADi expression of a law's settings, for the gradient search of
:func:`rrr_analysis.optimal.tune` (:func:`~rrr_analysis.optimal.tuning.rollout_function`).

The law's own CasADi step (:mod:`rrr_analysis.controllers.symbolic`), the plant's own step
with its constants, the load torques sampled as :func:`~rrr_analysis.simulate` samples them,
and the platform pose by the simulator's unrolled Newton forward kinematics, ``mapaccum``
over the run: the engine's compiled loop, with some of its constants symbolic.
"""

from __future__ import annotations

import numpy as np

__all__ = ["GRADIENT_PARAMETERS"]

#: law -> the settings the gradient search can differentiate the closed loop by
GRADIENT_PARAMETERS = {"NONSYNC": ("control.smc.K", "control.smc.C")}


def _gradient_unavailable(law, scenarios, keys, user_cost):
    """Why the gradient search cannot run (None when it can)."""
    from ..controllers import LAWS, PaperLaw

    if user_cost:
        return "a user's cost function has no symbolic form"
    supported = GRADIENT_PARAMETERS.get(law)
    if supported is None:
        return (f"law {law!r} has no differentiable closed loop (the gradient search "
                f"covers {', '.join(GRADIENT_PARAMETERS)})")
    probe = LAWS[law](scenarios[0].control)
    if not (isinstance(probe, PaperLaw) and probe.name == law):
        return f"law {law!r} is registered anew and has no symbolic closed loop here"
    bad = [k for k in keys if k not in supported]
    if bad:
        return (f"law {law!r}: the gradient search differentiates by "
                f"{', '.join(supported)}, not {', '.join(bad)}")
    for sc in scenarios:
        if sc.plant != "decoupled":
            return (f"scenario {sc.key!r}: the {sc.plant} plant's rollout is searched without "
                    "derivatives (the gradient search covers the decoupled plant)")
        if sc.smc_substeps != 1:
            return f"scenario {sc.key!r}: smc_substeps = {sc.smc_substeps} (multirate)"
    return None


def _smc_constants(q, context, values):
    """NONSYNC's constants (:data:`~rrr_analysis.controllers.symbolic.SMC_CONSTANTS`) with
    K and C symbolic, in the arithmetic of :class:`~rrr_analysis.controllers.smc.SMC`."""
    import casadi as ca

    from ..controllers.symbolic import SMC_CONSTANTS

    m = context.motor
    q = [ca.MX(float(v)) for v in q]
    if "control.smc.K" in values:
        q[SMC_CONSTANTS.index("K")] = values["control.smc.K"]
    if "control.smc.C" in values:
        C = values["control.smc.C"]
        q[SMC_CONSTANTS.index("C")] = C
        q[SMC_CONSTANTS.index("w_coeff")] = (m.Ra * m.b + m.Kb * m.Kt) / (m.Ra * m.J) - C
    return ca.vertcat(*q)


_LAW_CONSTANTS = {"NONSYNC": _smc_constants}


def _plants(sc, params):
    from ..params import RobotParams
    from ..simulation import _cached_plant, _true_plant

    params = params if params is not None else RobotParams.paper()
    nominal = _cached_plant(sc.plant, params, sc.gear_ratio, tuple(params.geometry.mode))
    true = nominal if sc.mismatch is None else _true_plant(nominal, sc.mismatch)
    return nominal, true


def _rollout_terms(law, sc, values, params):
    """The rollout's sums for one scenario: (sum of squared platform errors over the
    samples, mm^2; sum of squared sync errors, rad^2; sum of squared voltages, V^2; the
    number of samples n + 1), as MX expressions of the settings ``values`` (dict of MX)."""
    import casadi as ca

    from .. import kinematics as kin
    from ..controllers import LawContext, make_law
    from ..simulation import _reference, check_run_size

    nominal, true = _plants(sc, params)
    dt = sc.dt_s
    n = check_run_size(dt, sc.duration_s, 1)
    t = np.arange(n + 1) * dt
    tau = sc.disturbance.torques(t[:-1], np.random.default_rng(sc.seed))  # as simulate does
    robot, N = nominal.params, true.gear_ratio
    mode = tuple(true.settings["mode"])
    pose_ref, _, _, th_r, dth_r, ddth_r = _reference(sc.trajectory, n + 1, dt, robot, mode)
    x0 = true.rest_state(sc.initial_pose)
    th_r = th_r + 2 * np.pi * np.round((x0[:3] / N - th_r[0]) / (2 * np.pi))  # its branch
    context = LawContext(params=robot, plant_name=nominal.name, gear_ratio=N, dt_s=dt,
                         control_period_s=dt, substeps=1, v_max_V=sc.control.v_max_V,
                         trajectory=sc.trajectory, settings=sc.control,
                         plant_factory=lambda: nominal, n_steps=n)
    law_obj = make_law(law, sc.control)
    law_obj.reset(context)
    sym = law_obj.symbolic(context)
    law_step = sym.build()
    symp = true.symbolic_step(dt, sc.substeps)
    fk = kin.model(robot).fk_unrolled
    v_max = sc.control.v_max_V

    def sample_terms(x, last, pr, thr):
        meas = symp.measure(x=x, last=last)
        theta = meas["measurement"][0:3] / N
        pose = fk(pose0=pr, theta=theta)["pose"]
        e = thr - theta
        sync = e - ca.vertcat(e[1], e[2], e[0])
        return meas, ca.sumsqr((pose[0:2] - pr[0:2]) * 1e3), ca.sumsqr(sync)

    x, last = ca.SX.sym("x", len(x0)), ca.SX.sym("last", 3)
    s = ca.SX.sym("state", len(sym.state0))
    acc = ca.SX.sym("sums", 3)
    ref, tk = ca.SX.sym("reference", 9), ca.SX.sym("torque", 3)
    pr, thr = ca.SX.sym("pose_ref", 3), ca.SX.sym("theta_ref", 3)
    q = ca.SX.sym("q", len(sym.constants))
    pc = ca.SX.sym("p", len(symp.constants))
    meas, e2, s2 = sample_terms(x, last, pr, thr)
    out = law_step(state=s, reference=ref, measurement=meas["measurement"], constants=q)
    v = ca.fmin(ca.fmax(out["voltage"], -v_max), v_max)  # the amplifier, as the engine
    x_next = symp.step(x=x, u=ca.vertcat(v, tk), constants=pc)["x_next"]
    period = ca.Function("tuning_period", [x, s, last, acc, ref, tk, pr, thr, q, pc],
                         [x_next, out["state_next"], meas["last_next"],
                          acc + ca.vertcat(e2, s2, ca.sumsqr(v))],
                         ["x", "state", "last", "sums", "reference", "torque", "pose_ref",
                          "theta_ref", "q", "p"],
                         ["x_next", "state_next", "last_next", "sums_next"])
    last_sample = ca.Function("tuning_last_sample", [x, last, pr, thr],
                              list(sample_terms(x, last, pr, thr)[1:]),
                              ["x", "last", "pose_ref", "theta_ref"], ["e2", "s2"])
    loop = period.mapaccum("tuning_rollout_loop", n, 4)

    refs = np.hstack([N * th_r, N * dth_r, N * ddth_r])[:n].T
    q_expr = _LAW_CONSTANTS[law](sym.constants, context, values)
    raw0 = np.asarray(symp.measure(x=x0, last=np.zeros(3))["theta_raw"]).ravel()
    res = loop(x0, sym.state0, raw0, ca.DM.zeros(3), ca.DM(refs), ca.DM(tau.T),
               ca.DM(pose_ref[:n].T), ca.DM(th_r[:n].T), ca.repmat(q_expr, 1, n),
               ca.repmat(ca.DM(symp.constants), 1, n))
    sums = res[3][:, -1]
    e2n, s2n = last_sample(res[0][:, -1], res[2][:, -1], pose_ref[n], th_r[n])
    return sums[0] + e2n, sums[1] + s2n, sums[2], n + 1


