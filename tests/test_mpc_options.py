"""The options of the linear MPC (rrr_analysis.controllers.mpc): every QP form and solver,
the terminal cost, the iteration limit, against independent references (the LQR gain, a
finite-horizon Riccati recursion written here, the other QP form), at law level on the
exact ZOH model."""

import dataclasses

import numpy as np
import pytest
from numpy.testing import assert_allclose

from rrr_analysis.controllers import ControlSettings, Measurement, MPCSettings
from rrr_analysis.controllers.law import LawContext, Reference
from rrr_analysis.controllers.lqr import reference_state
from rrr_analysis.controllers.mpc import QP_OPTIONS, MPCLaw
from rrr_analysis.params import RobotParams

PAPER = RobotParams.paper()
DT = 0.01


def _context(s, params=PAPER, v_max=24.0):
    return LawContext(params=params, plant_name="decoupled", gear_ratio=1.0, dt_s=DT,
                      control_period_s=DT, substeps=1, v_max_V=v_max, trajectory=None,
                      settings=s)


def _law(sync=False, params=PAPER, v_max=24.0, **mpc):
    s = ControlSettings(mpc=dataclasses.replace(MPCSettings(), **mpc))
    law = MPCLaw(s, sync=sync)
    law.reset(_context(s, params, v_max))
    return law


def _constant_speed(n):
    """A constant-speed reference (zero defect on the model), n samples."""
    speed = np.array([3.0, -1.0, 0.5])
    t = np.arange(n) * DT
    return {"theta_m": 0.2 + np.outer(t, speed), "dtheta_m": np.tile(speed, (n, 1)),
            "ddtheta_m": np.zeros((n, 3))}


def _first_step(law, arrays, offset, z=(0.0, 0.0, 0.0)):
    """The law's first step from the reference's first state plus ``offset`` (3, 3), the
    integral at ``z``: (voltage, record, error state x~_0, V_ff[0])."""
    law.z = np.array(z)
    H = law.settings.mpc.horizon
    x_r, v_ff = reference_state(PAPER.motor, arrays["theta_m"], arrays["dtheta_m"],
                                arrays["ddtheta_m"])
    x = x_r[0] + offset
    v, rec = law.step(0, 0.0, Reference(arrays, 0, H), Measurement(*x.T))
    xe = np.concatenate([np.append(row, zi) for row, zi in zip(offset, z, strict=True)])
    return v, rec, xe, v_ff[0]


# the exact active-set solvers to 1e-9 V, OSQP (a first-order method, eps 1e-6) and hpipm
# (interior point) to 1e-4 V; a non-zero integral so that its columns of K count, except for
# hpipm, which stops at its iteration limit (status 1) on this sparse QP with any non-zero
# integral (1e-3 already) and solves it in 8 iterations with none
Z = (0.01, -0.01, 5e-3)


@pytest.mark.parametrize("solver, condensed, atol, z", [
    ("daqp", True, 1e-9, Z), ("qrqp", True, 1e-9, Z), ("qpoases", True, 1e-9, Z),
    ("osqp", True, 1e-4, Z), ("osqp", False, 1e-4, Z), ("hpipm", False, 1e-4, (0, 0, 0))])
@pytest.mark.parametrize("sync", [False, True])
def test_every_qp_form_and_solver_gives_the_lqr_voltage_where_no_constraint_binds(
        solver, condensed, atol, z, sync):
    """With the Riccati terminal cost and no active constraint, u_0 = -K x~_0 (the LQR's
    gain, solved by a Riccati equation, not by the QP) in either QP form."""
    law = _law(sync, solver=solver, condensed=condensed, horizon=6)
    offset = np.array([[2e-3, 0.1, 0.0], [-1e-3, 0.0, 1e-3], [5e-4, -0.2, 0.0]])
    v, rec, xe, v_ff = _first_step(law, _constant_speed(20), offset, z=z)
    assert not rec["fallback"]
    assert np.abs(v).max() < 5.0  # far from the 24 V limit: nothing binds
    assert_allclose(v, v_ff - law.K @ xe, rtol=0, atol=atol)


def _finite_horizon_gain(A, B, Q, R, H):
    """u_0 = -K_0 x_0 of min sum_{j<H} x'Qx + u'Ru with no terminal cost (P_H = 0): the
    backward Riccati recursion."""
    P = np.zeros_like(A)
    for _ in range(H):
        K = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
        P = Q + A.T @ P @ (A - B @ K)
    return K


@pytest.mark.parametrize("solver, condensed, atol", [("daqp", True, 1e-9),
                                                      ("osqp", False, 1e-4)])
def test_terminal_none_is_the_finite_horizon_lqr_without_terminal_cost(solver, condensed,
                                                                       atol):
    """terminal = 'none', horizon 3: the first input is the finite-horizon gain of a
    backward Riccati recursion from P_3 = 0, which differs from the infinite-horizon LQR's
    (so a Riccati terminal cost left in by mistake fails)."""
    H = 3
    law = _law(True, solver=solver, condensed=condensed, horizon=H, terminal="none")
    K3 = _finite_horizon_gain(law.A, law.B, law.Q, law.R, H)
    offset = np.array([[2e-3, 0.1, 0.0], [-1e-3, 0.0, 1e-3], [5e-4, -0.2, 0.0]])
    v, rec, xe, v_ff = _first_step(law, _constant_speed(10), offset, z=Z)
    assert not rec["fallback"]
    assert np.abs((law.K - K3) @ xe).max() > 1e-2  # the two gains differ here
    assert_allclose(v, v_ff - K3 @ xe, rtol=0, atol=atol)


def _jerk_problem(sync, solver, condensed, max_iter=200, i_max=8e-3, v_max=1.5, behind=0.05):
    """A constant-jerk reference, ``behind`` rad behind, v_max 1.5 V, i_max 8 mA, horizon 8
    (as in test_mpc): the law after its first step, and that step's record
    and unconstrained LQR voltage."""
    params = dataclasses.replace(PAPER, motor=dataclasses.replace(PAPER.motor, i_max_A=i_max))
    H = 8
    t = np.arange(H + 1) * DT
    jerk = np.array([60.0, -40.0, 20.0])
    arrays = {"theta_m": np.outer(t**3, jerk) / 6, "dtheta_m": np.outer(t**2, jerk) / 2,
              "ddtheta_m": np.outer(t, jerk)}
    x = np.zeros((3, 3)) + np.array([behind, 0.0, 0.0])
    law = _law(sync, params, v_max, solver=solver, condensed=condensed, horizon=H,
               max_iter=max_iter)
    _, rec = law.step(0, 0.0, Reference(arrays, 0, H), Measurement(*x.T))
    x_r, v_ff = reference_state(PAPER.motor, arrays["theta_m"][:1], arrays["dtheta_m"][:1],
                                arrays["ddtheta_m"][:1])
    xe = np.concatenate([np.append(row, 0.0) for row in x - x_r[0]])
    return law, rec, v_ff[0] - law.K @ xe


def test_sparse_and_condensed_forms_give_the_same_plan_where_a_limit_binds():
    """The condensed QP (daqp) and the sparse one (OSQP) are the same problem, so their
    plans agree, although the voltage limit binds (the plan is not the one without
    limits).  0.3 rad behind, the current limit lifted: with it binding, the sparse QP
    stops at the iteration limit in OSQP (20000) and hpipm (1000) alike."""
    dense, rec_d, _ = _jerk_problem(True, "daqp", True, i_max=1.0, behind=0.3)
    sparse, rec_s, _ = _jerk_problem(True, "osqp", False, max_iter=20000, i_max=1.0,
                                     behind=0.3)
    free, _, _ = _jerk_problem(True, "daqp", True, i_max=1.0, v_max=24.0, behind=0.3)
    assert not rec_d["fallback"] and not rec_s["fallback"]
    assert np.abs(dense.prediction["voltages"] - free.prediction["voltages"]).max() > 1.0
    assert_allclose(sparse.prediction["voltages"], dense.prediction["voltages"], rtol=0,
                    atol=1e-4)


@pytest.mark.parametrize("solver, condensed", [("osqp", True), ("osqp", False),
                                               ("qpoases", True), ("daqp", True)])
def test_max_iter_reaches_every_solver(solver, condensed):
    """max_iter = 1: one iteration cannot solve the QP (qrqp's first iteration does, so it
    is not here), so the solver reports a failure and the law falls back, with no plan
    yet, to the LQR's voltage; with a generous limit the same step solves."""
    law, rec, v_lqr = _jerk_problem(False, solver, condensed, max_iter=1)
    assert rec["fallback"] and law.fallbacks == 1
    assert_allclose(rec["v_track_V"], np.clip(v_lqr, -1.5, 1.5), rtol=0, atol=1e-12)
    _, rec, _ = _jerk_problem(False, solver, condensed, max_iter=20000)
    assert not rec["fallback"], rec["solver_status"]


def test_hpipm_gets_its_iteration_limit():
    """hpipm (sparse) on the unconstrained problem: 8 iterations solve it, 1 does not."""
    offset = np.array([[2e-3, 0.1, 0.0], [-1e-3, 0.0, 1e-3], [5e-4, -0.2, 0.0]])
    for max_iter, fails in ((1, True), (200, False)):
        law = _law(False, solver="hpipm", condensed=False, horizon=6, max_iter=max_iter)
        _, rec, _, _ = _first_step(law, _constant_speed(20), offset)
        assert rec["fallback"] == fails


def test_an_unknown_qp_solver_is_refused_by_name():
    with pytest.raises(ValueError, match=r"MPC solver = 'gurobi': unknown"):
        QP_OPTIONS("gurobi", 10)



@pytest.mark.parametrize("condensed", [True, False])
def test_the_qp_matrices_solved_exactly_give_the_lqr_gain(condensed):
    """The QP of either form, solved here exactly with numpy (its KKT system: the dynamics
    rows and x~_0 fixed as equalities; no inequality), gives u_0 = -K x~_0 (Riccati
    terminal cost, zero defect), independent of any QP solver's tolerance."""
    law = _law(True, condensed=condensed, solver="daqp" if condensed else "osqp", horizon=4)
    qp = law.qp
    rng = np.random.default_rng(0)
    x0 = rng.normal(size=12) * 1e-2
    inf = np.full((4, 3), np.inf)
    g, lbx, ubx, lba, uba = qp.problem(x0, np.zeros((4, 12)), -inf, inf, -inf, inf)
    if condensed:
        w = np.linalg.solve(qp.hess, -g)
    else:
        fixed = np.flatnonzero(lbx == ubx)  # x~_0
        E = np.vstack([qp.a, np.eye(qp.nw)[fixed]])
        f = np.concatenate([lba, lbx[fixed]])
        n = qp.nw
        kkt = np.block([[qp.hess, E.T], [E, np.zeros((len(E), len(E)))]])
        w = np.linalg.solve(kkt, np.concatenate([-g, f]))[:n]
    assert_allclose(qp.inputs(w)[0], -law.K @ x0, rtol=1e-8, atol=1e-12)
