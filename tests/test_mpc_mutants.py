"""The linear MPC's building blocks (rrr_analysis.controllers.mpc) against independent
references: the QP plugins' options, the condensed and the sparse QP against a prediction
rolled out step by step here, the law's reset, its plan inputs, its step (the plan against
the QP written and solved here, the saturation flag, the records, the warm start passed to
the solver, the fallback after failed solves), all without a simulation."""

import ctypes
import dataclasses

import casadi as ca
import numpy as np
import pytest
import scipy.signal
import scipy.sparse
from numpy.testing import assert_allclose, assert_array_equal

from rrr_analysis.controllers import ControlSettings, LQRSettings, Measurement, MPCSettings
from rrr_analysis.controllers.law import LawContext, Reference
from rrr_analysis.controllers.lqr import NX, reference_defect
from rrr_analysis.controllers.mpc import QP_OPTIONS, MPCLaw, _Condensed, _Sparse
from rrr_analysis.dynamics import motor_matrices
from rrr_analysis.params import RobotParams

PAPER = RobotParams.paper()
MOTOR = PAPER.motor
DT = 0.01

# ---------------------------------------------------------------------------------------
# independent references: a small random system, its prediction and cost step by step


def small_system(seed=0, nx=3, nu=2):
    """Random (A, B, Q, R, P): Q, R, P symmetric positive definite, P unlike Q."""
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(nx, nx)) * 0.6
    B = rng.normal(size=(nx, nu))

    def spd(n):
        M = rng.normal(size=(n, n))
        return M @ M.T + n * np.eye(n)

    return A, B, spd(nx), spd(nu), 3.0 * spd(nx)


def rollout(A, B, x0, U, D):
    """x~_0..x~_H of x~_{j+1} = A x~_j + B u_j - d_j, one step at a time: (H + 1, nx)."""
    X = [np.asarray(x0, dtype=float)]
    for u, d in zip(U, D, strict=True):
        X.append(A @ X[-1] + B @ u - d)
    return np.array(X)


def rollout_cost(A, B, Q, R, P, x0, U, D):
    """sum_{j<H} (x~_j' Q x~_j + u_j' R u_j) + x~_H' P x~_H along the rollout."""
    X = rollout(A, B, x0, U, D)
    stages = sum(x @ Q @ x + u @ R @ u for x, u in zip(X[:-1], U, strict=True))
    return stages + X[-1] @ P @ X[-1]


def prediction_matrices(A, B, H):
    """(Phi, Gam, Gd) with (x~_1..x~_H) = Phi x0 + Gam U - Gd D, column by column from
    rollouts of unit vectors."""
    nx, nu = B.shape
    zu, zd = np.zeros((H, nu)), np.zeros((H, nx))
    Phi = np.column_stack([rollout(A, B, e, zu, zd)[1:].ravel() for e in np.eye(nx)])
    Gam = np.column_stack([rollout(A, B, np.zeros(nx), e.reshape(H, nu), zd)[1:].ravel()
                           for e in np.eye(nu * H)])
    Gd = -np.column_stack([rollout(A, B, np.zeros(nx), zu, e.reshape(H, nx))[1:].ravel()
                           for e in np.eye(nx * H)])
    return Phi, Gam, Gd


def sparse_w(X, U):
    """w = (x~_0, u_0, x~_1, u_1, ..., u_{H-1}, x~_H)."""
    parts = []
    for x, u in zip(X[:-1], U, strict=True):
        parts += [x, u]
    return np.concatenate([*parts, X[-1]])


def solve_qp_exactly(hess, g, a, lbx, ubx, lba, uba):
    """An exact active-set solve with CasADi's qrqp, options written here."""
    h, am = ca.DM(hess), ca.DM(a) if a.size else ca.DM(0, len(g))
    solver = ca.conic("ref", "qrqp", {"h": h.sparsity(), "a": am.sparsity()},
                      {"print_iter": False, "print_header": False, "max_iter": 1000})
    sol = solver(h=h, g=g, a=am, lbx=lbx, ubx=ubx, lba=lba, uba=uba)
    assert solver.stats()["success"]
    return np.asarray(sol["x"]).ravel()


H3 = 3
ROWS = [0, 2]  # the "currents": two of the three states


def random_problem(seed=1, H=H3, nx=3, nu=2, n_rows=2):
    rng = np.random.default_rng(seed)
    return (rng.normal(size=nx), rng.normal(size=(H, nx)),
            -1.0 - rng.random((H, nu)), 1.0 + rng.random((H, nu)),
            -2.0 - rng.random((H, n_rows)), 2.0 + rng.random((H, n_rows)))


# ---------------------------------------------------------------------------------------
# QP_OPTIONS


def _flush_c_stdout():
    """The C libraries print through stdio's buffer: flush it before reading fd 1."""
    try:
        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):  # no C library by that name (not on Linux/macOS)
        pass


@pytest.mark.parametrize("solver, expected", [
    ("osqp", {"error_on_fail": False, "print_time": False, "warm_start_primal": True,
              "warm_start_dual": True,
              "osqp": {"verbose": False, "max_iter": 17, "eps_abs": 1e-6, "eps_rel": 1e-6,
                       "polish": False}}),
    ("qpoases", {"error_on_fail": False, "print_time": False, "printLevel": "none",
                 "nWSR": 17, "sparse": False}),
    ("daqp", {"error_on_fail": False, "print_time": False, "daqp": {"iter_limit": 17}}),
    ("qrqp", {"error_on_fail": False, "print_time": False, "max_iter": 17,
              "print_iter": False, "print_header": False, "print_info": False}),
    ("hpipm", {"error_on_fail": False, "print_time": False,
               "hpipm": {"iter_max": 17, "warm_start": 1}}),
])
def test_qp_options_route_the_iteration_limit_to_each_plugins_own_option(solver, expected):
    """The iteration limit under each plugin's own name (OSQP max_iter, qpOASES nWSR, daqp
    iter_limit, qrqp max_iter, hpipm iter_max), OSQP to 1e-6 unpolished and warm-started
    in both primal and dual, hpipm warm-started in the primal, no plugin raising on a
    failed solve, none printing."""
    assert QP_OPTIONS(solver, 17) == expected


def test_an_unknown_qp_solver_is_refused_with_exactly_its_name():
    with pytest.raises(ValueError) as info:
        QP_OPTIONS("gurobi", 10)
    assert str(info.value) == "MPC solver = 'gurobi': unknown"


def _box_qp(seed=3, n=6, cond=None):
    """A random strictly convex QP with |x| <= 1 and two rows |a x| <= 1, several bounds
    active at its solution (an active-set solver needs several iterations)."""
    rng = np.random.default_rng(seed)
    if cond is None:
        M = rng.normal(size=(n, n))
        hess = M @ M.T + n * np.eye(n)
        g = rng.normal(size=n) * 20
    else:  # ill-conditioned: the iterates of a first-order method converge slowly
        V, _ = np.linalg.qr(rng.normal(size=(n, n)))
        hess = V @ np.diag(np.logspace(0, np.log10(cond), n)) @ V.T
        g = rng.normal(size=n) * 5
    a = rng.normal(size=(2 if cond is None else 3, n))
    return hess, g, a


def _conic(solver, hess, a, opts):
    return ca.conic("t", solver, {"h": ca.DM(hess).sparsity(), "a": ca.DM(a).sparsity()},
                    opts)


def _solve_box(solver_fn, hess, g, a, **warm):
    sol = solver_fn(h=ca.DM(hess), g=g, a=ca.DM(a), lbx=-1, ubx=1, lba=-1, uba=1, **warm)
    return np.asarray(sol["x"]).ravel(), solver_fn.stats()


def _hpipm_qp(max_iter, opts=None):
    """hpipm on the sparse QP of a small system (it reads the stage structure)."""
    A, B, Q, R, P = small_system(4, nx=2, nu=1)
    qp = _Sparse(A, B, Q, R, P, H3, [1])
    x0, D, u_lo, u_hi, i_lo, i_hi = random_problem(5, nx=2, nu=1, n_rows=1)
    g, lbx, ubx, lba, uba = qp.problem(x0, D, 0.3 * u_lo, 0.3 * u_hi, i_lo, i_hi)
    opts = {**(opts or QP_OPTIONS("hpipm", max_iter)), **qp.structure}
    # the structural zeros dropped, as hpipm reads the stages from the sparsity
    hess = ca.DM(scipy.sparse.csc_matrix(qp.hess))
    a = ca.DM(scipy.sparse.csc_matrix(qp.a))
    solver = ca.conic("t", "hpipm", {"h": hess.sparsity(), "a": a.sparsity()}, opts)
    sol = solver(h=hess, g=g, a=a, lbx=lbx, ubx=ubx, lba=lba, uba=uba)
    exact = solve_qp_exactly(qp.hess, g, qp.a, lbx, ubx, lba, uba)
    return np.asarray(sol["x"]).ravel(), solver.stats(), exact


@pytest.mark.parametrize("solver", ["osqp", "qpoases", "daqp", "qrqp", "hpipm"])
def test_every_plugin_takes_its_options_and_solves_without_printing(solver, capfd):
    """CasADi refuses an option name it does not know: each plugin is built with its
    options, solves the QP (the exact solution, qrqp's with options of its own), and its
    solve prints nothing (qpOASES prints its banner when built, nothing when solving)."""
    _flush_c_stdout()  # what earlier tests left in stdio's buffer is not this test's
    capfd.readouterr()
    if solver == "hpipm":
        x, stats, exact = _hpipm_qp(200)
        atol = 1e-6
    else:
        hess, g, a = _box_qp()
        fn = _conic(solver, hess, a, QP_OPTIONS(solver, 200))
        _flush_c_stdout()
        built = capfd.readouterr().out
        assert solver == "qpoases" or built == ""
        x, stats = _solve_box(fn, hess, g, a)
        exact = solve_qp_exactly(hess, g, a, -1, 1, -1, 1)
        atol = 1e-5 if solver == "osqp" else 1e-9
    _flush_c_stdout()
    assert capfd.readouterr().out == ""
    assert stats["success"]
    assert_allclose(x, exact, rtol=0, atol=atol)


@pytest.mark.parametrize("solver", ["osqp", "qpoases", "daqp", "qrqp", "hpipm"])
def test_every_plugin_stops_at_the_iteration_limit_and_reports_it_without_raising(solver):
    """max_iter = 1 cannot solve a QP with several active bounds: the plugin returns
    (error_on_fail off) and reports the failure; 200 iterations solve it."""
    for max_iter, success in ((1, False), (200, True)):
        if solver == "hpipm":
            _, stats, _ = _hpipm_qp(max_iter)
        else:
            hess, g, a = _box_qp()
            _, stats = _solve_box(_conic(solver, hess, a, QP_OPTIONS(solver, max_iter)),
                                  hess, g, a)
        assert stats["success"] == success, (max_iter, stats.get("return_status"))


def test_osqp_solves_an_ill_conditioned_qp_to_its_tolerance():
    """OSQP (eps 1e-6 absolute and relative) on a QP of condition 1e4: within 1e-6 of the
    exact solution (its default 1e-3 tolerances stop 3e-4 away)."""
    hess, g, a = _box_qp(seed=0, n=8, cond=1e4)
    x, stats = _solve_box(_conic("osqp", hess, a, QP_OPTIONS("osqp", 4000)), hess, g, a)
    assert stats["success"]
    assert_allclose(x, solve_qp_exactly(hess, g, a, -1, 1, -1, 1), rtol=0, atol=1e-6)


def test_osqp_starts_from_the_primal_and_dual_guess():
    """Given the exact solution and its multipliers as the guess, OSQP has converged after
    one iteration; a cold primal or dual start does not."""
    hess, g, a = _box_qp()
    exact = ca.conic("ref", "qrqp", {"h": ca.DM(hess).sparsity(),
                                     "a": ca.DM(a).sparsity()},
                     {"print_iter": False, "print_header": False})
    ref = exact(h=ca.DM(hess), g=g, a=ca.DM(a), lbx=-1, ubx=1, lba=-1, uba=1)
    warm = {"x0": ref["x"], "lam_x0": ref["lam_x"], "lam_a0": ref["lam_a"]}
    x, stats = _solve_box(_conic("osqp", hess, a, QP_OPTIONS("osqp", 1)), hess, g, a, **warm)
    assert stats["success"]
    assert_allclose(x, np.asarray(ref["x"]).ravel(), rtol=0, atol=1e-9)


# ---------------------------------------------------------------------------------------
# _Condensed


def test_condensed_prediction_matrices_are_the_step_by_step_rollout():
    A, B, Q, R, P = small_system()
    qp = _Condensed(A, B, Q, R, P, H3, ROWS)
    Phi, Gam, Gd = prediction_matrices(A, B, H3)
    # not attributes of the QP: they enter through its linear terms and constraint rows
    free = np.eye(3 * H3)[[3 * j + r for j in range(H3) for r in ROWS]]
    assert_allclose(qp.a, free @ Gam, rtol=1e-12, atol=1e-12)
    assert_allclose(qp.a_x0, free @ Phi, rtol=1e-12, atol=1e-12)
    assert_allclose(qp.a_d, -free @ Gd, rtol=1e-12, atol=1e-12)
    Qbar = np.kron(np.eye(H3), Q)
    Qbar[-3:, -3:] = P
    assert_allclose(qp.g_x0, 2 * Gam.T @ Qbar @ Phi, rtol=1e-12, atol=1e-10)
    assert_allclose(qp.g_d, -2 * Gam.T @ Qbar @ Gd, rtol=1e-12, atol=1e-10)


def test_condensed_cost_is_the_rollouts_cost():
    """The rollout's cost of any U is 0.5 U' hess U + g' U + (its cost at U = 0), g the
    problem's linear term for the measured x0 and the defects D."""
    A, B, Q, R, P = small_system()
    qp = _Condensed(A, B, Q, R, P, H3, ROWS)
    x0, D, *bounds = random_problem()
    g = qp.problem(x0, D, *bounds)[0]
    assert_array_equal(qp.hess, qp.hess.T)
    c = rollout_cost(A, B, Q, R, P, x0, np.zeros((H3, 2)), D)
    rng = np.random.default_rng(7)
    for _ in range(4):
        U = rng.normal(size=(H3, 2))
        w = U.ravel()
        assert_allclose(0.5 * w @ qp.hess @ w + g @ w + c,
                        rollout_cost(A, B, Q, R, P, x0, U, D), rtol=1e-11)


def test_condensed_current_rows_are_the_predicted_currents_of_x1_to_xH():
    """a U + a_x0 x0 + a_d d = the chosen state rows of x~_1..x~_H, step by step."""
    A, B, Q, R, P = small_system()
    qp = _Condensed(A, B, Q, R, P, H3, ROWS)
    x0, D, *_ = random_problem()
    U = np.random.default_rng(8).normal(size=(H3, 2))
    currents = rollout(A, B, x0, U, D)[1:, ROWS].ravel()
    assert_allclose(qp.a @ U.ravel() + qp.a_x0 @ x0 + qp.a_d @ D.ravel(), currents,
                    rtol=1e-12, atol=1e-12)
    assert (qp.nu, qp.H, qp.nw, qp.block_u, qp.block_a) == (2, H3, 2 * H3, 2, 2)


def test_condensed_problem_shifts_the_current_bounds_by_the_free_response():
    """The current bounds on x~_1..x~_H become bounds on a U: minus the currents of the
    rollout with U = 0 (x0 and the defects alone); the input bounds pass as they are."""
    A, B, Q, R, P = small_system()
    qp = _Condensed(A, B, Q, R, P, H3, ROWS)
    x0, D, u_lo, u_hi, i_lo, i_hi = random_problem()
    g, lbx, ubx, lba, uba = qp.problem(x0, D, u_lo, u_hi, i_lo, i_hi)
    off = rollout(A, B, x0, np.zeros((H3, 2)), D)[1:, ROWS].ravel()
    assert_array_equal(lbx, u_lo.ravel())
    assert_array_equal(ubx, u_hi.ravel())
    assert_allclose(lba, i_lo.ravel() - off, rtol=1e-12, atol=1e-12)
    assert_allclose(uba, i_hi.ravel() - off, rtol=1e-12, atol=1e-12)


def test_condensed_problem_without_current_rows_has_no_constraint_rows():
    A, B, Q, R, P = small_system()
    qp = _Condensed(A, B, Q, R, P, H3, [])
    with_rows = _Condensed(A, B, Q, R, P, H3, ROWS)
    x0, D, u_lo, u_hi, i_lo, i_hi = random_problem()
    g, lbx, ubx, lba, uba = qp.problem(x0, D, u_lo, u_hi, i_lo[:, :0], i_hi[:, :0])
    assert qp.a.shape == (0, 2 * H3) and qp.block_a == 0
    assert lba.shape == uba.shape == (0,)
    assert_array_equal(lbx, u_lo.ravel())
    assert_array_equal(ubx, u_hi.ravel())
    assert_allclose(g, with_rows.problem(x0, D, u_lo, u_hi, i_lo, i_hi)[0], rtol=1e-14)


def test_condensed_inputs_are_the_variables_one_step_per_row():
    A, B, Q, R, P = small_system()
    qp = _Condensed(A, B, Q, R, P, H3, ROWS)
    assert_array_equal(qp.inputs(np.arange(6.0)), [[0.0, 1.0], [2.0, 3.0], [4.0, 5.0]])


# ---------------------------------------------------------------------------------------
# _Sparse


def test_sparse_hessian_is_the_stage_and_terminal_cost_of_the_variables():
    A, B, Q, R, P = small_system()
    qp = _Sparse(A, B, Q, R, P, H3, ROWS)
    assert qp.nw == 5 * H3 + 3
    assert_array_equal(qp.hess, qp.hess.T)
    rng = np.random.default_rng(9)
    for _ in range(3):
        X, U = rng.normal(size=(H3 + 1, 3)), rng.normal(size=(H3, 2))
        w = sparse_w(X, U)
        cost = sum(x @ Q @ x + u @ R @ u for x, u in zip(X[:-1], U, strict=True))
        assert_allclose(0.5 * w @ qp.hess @ w, cost + X[-1] @ P @ X[-1], rtol=1e-12)
        assert_array_equal(qp.inputs(w), U)


def test_sparse_equality_rows_are_the_dynamics_and_equal_the_defects():
    """a w = (A x~_j + B u_j - x~_{j+1})_j for any w; on the rollout with the defects D the
    rows are D, the problem's equality bounds."""
    A, B, Q, R, P = small_system()
    qp = _Sparse(A, B, Q, R, P, H3, ROWS)
    rng = np.random.default_rng(10)
    X, U = rng.normal(size=(H3 + 1, 3)), rng.normal(size=(H3, 2))
    rows = np.concatenate([A @ X[j] + B @ U[j] - X[j + 1] for j in range(H3)])
    assert_allclose(qp.a @ sparse_w(X, U), rows, rtol=1e-12, atol=1e-12)
    x0, D, *bounds = random_problem()
    g, lbx, ubx, lba, uba = qp.problem(x0, D, *bounds)
    assert_array_equal(g, np.zeros(qp.nw))
    assert_array_equal(lba, D.ravel())
    assert_array_equal(uba, D.ravel())
    assert_allclose(qp.a @ sparse_w(rollout(A, B, x0, U, D), U), D.ravel(), rtol=1e-12,
                    atol=1e-12)


@pytest.mark.parametrize("rows", [ROWS, []])
def test_sparse_bounds_pin_x0_and_bound_the_inputs_and_the_currents_of_x1_to_xH(rows):
    A, B, Q, R, P = small_system()
    qp = _Sparse(A, B, Q, R, P, H3, rows)
    x0, D, u_lo, u_hi, i_lo, i_hi = random_problem()
    _, lbx, ubx, _, _ = qp.problem(x0, D, u_lo, u_hi, i_lo, i_hi)

    def states(i_bound, inf):
        X = np.full((H3 + 1, 3), inf)
        X[0] = x0
        for j in range(H3):
            X[j + 1, rows] = i_bound[j, :len(rows)]
        return X

    assert_array_equal(lbx, sparse_w(states(i_lo, -np.inf), u_lo))
    assert_array_equal(ubx, sparse_w(states(i_hi, np.inf), u_hi))


def test_sparse_structure_is_hpipms_stage_wise_problem():
    """N stages, nx states at each of the N + 1, nu inputs at the first N, no general
    rows; one step of w is a state and an input, the dynamics rows nx per step."""
    A, B, Q, R, P = small_system()
    qp = _Sparse(A, B, Q, R, P, 4, ROWS)
    assert qp.structure == {"N": 4, "nx": [3, 3, 3, 3, 3], "nu": [2, 2, 2, 2, 0],
                            "ng": [0, 0, 0, 0, 0]}
    assert (qp.block_u, qp.block_a, qp.current_rows) == (5, 3, ROWS)


def test_sparse_and_condensed_qps_give_the_same_inputs_where_limits_bind():
    """The same problem in either form, solved exactly: the same inputs, with input and
    current bounds active (the inputs differ from the unconstrained ones)."""
    A, B, Q, R, P = small_system()
    x0, D, u_lo, u_hi, i_lo, i_hi = random_problem()
    x0, u_lo, u_hi = 4.0 * x0, 0.5 * u_lo, 0.5 * u_hi  # the bounds bind
    plans = []
    for form in (_Condensed, _Sparse):
        qp = form(A, B, Q, R, P, H3, ROWS)
        g, *bounds = qp.problem(x0, D, u_lo, u_hi, i_lo, i_hi)
        w = solve_qp_exactly(qp.hess, g, qp.a, *bounds)
        plans.append(qp.inputs(w))
    assert_allclose(plans[1], plans[0], rtol=0, atol=1e-8)
    free = _Condensed(A, B, Q, R, P, H3, [])
    inf = np.full((H3, 2), np.inf)
    g = free.problem(x0, D, -inf, inf, None, None)[0]
    assert np.abs(np.linalg.solve(free.hess, -g).reshape(H3, 2) - plans[0]).max() > 0.1
    assert np.any(np.isclose(plans[0], u_lo) | np.isclose(plans[0], u_hi))


# ---------------------------------------------------------------------------------------
# MPCLaw: the model, the context, references


def zoh():
    """(Ad (3, 3), Bd (3,)) of the motor by scipy's ZOH, not the package's."""
    A, B = motor_matrices(MOTOR)
    Ad, Bd, *_ = scipy.signal.cont2discrete((A, B, np.eye(3), np.zeros((3, 2))), DT,
                                            method="zoh")
    return Ad, Bd[:, 0]


def settings(lqr=None, **mpc):
    return ControlSettings(lqr=dataclasses.replace(LQRSettings(), **(lqr or {})),
                           mpc=dataclasses.replace(MPCSettings(), **mpc))


def context(s, i_max=None, v_max=24.0):
    params = PAPER if i_max is None else dataclasses.replace(
        PAPER, motor=dataclasses.replace(MOTOR, i_max_A=i_max))
    return LawContext(params=params, plant_name="decoupled", gear_ratio=1.0, dt_s=DT,
                      control_period_s=DT, substeps=1, v_max_V=v_max, trajectory=None,
                      settings=s)


def make_law(sync=False, i_max=None, v_max=24.0, lqr=None, **mpc):
    s = settings(lqr, **mpc)
    law = MPCLaw(s, sync=sync)
    law.reset(context(s, i_max, v_max))
    return law


def jerk_reference(n):
    """A constant-jerk reference from rest (a non-zero defect; the feedforward voltage and
    current change at every step), n samples."""
    t = np.arange(n) * DT
    jerk = np.array([60.0, -40.0, 20.0])
    return {"theta_m": np.outer(t**3, jerk) / 6, "dtheta_m": np.outer(t**2, jerk) / 2,
            "ddtheta_m": np.outer(t, jerk)}


def rest_reference(n, theta=(0.3, -0.2, 0.1)):
    """At rest: zero feedforward voltage and current, zero defect."""
    return {"theta_m": np.tile(theta, (n, 1)), "dtheta_m": np.zeros((n, 3)),
            "ddtheta_m": np.zeros((n, 3))}


def by_hand_state(arrays, k):
    """(x_r (3, 3), V_ff (3,)) at sample k by the torque balance written here."""
    th, w, a = (arrays[n][k] for n in ("theta_m", "dtheta_m", "ddtheta_m"))
    i_r = (MOTOR.J * a + MOTOR.b * w) / MOTOR.Kt
    return np.stack([th, w, i_r], axis=1), MOTOR.Ra * i_r + MOTOR.Kb * w


def error_state(arrays, k, x, z):
    """x~ (12,): per actuator (x - x_r, z)."""
    x_r, _ = by_hand_state(arrays, k)
    return np.concatenate([np.append(row, zi) for row, zi in zip(x - x_r, z, strict=True)])


class FakeConic:
    """Stands in for the CasADi conic: records each call's arguments and returns a given
    solution, multipliers and stats."""

    def __init__(self, w, lam_x, lam_a, stats):
        self.w, self.lam_x, self.lam_a, self._stats = w, lam_x, lam_a, stats
        self.calls = []

    def __call__(self, **kw):
        self.calls.append({k: (v.full() if isinstance(v, ca.DM) else np.array(v, float))
                           for k, v in kw.items()})
        return {"x": ca.DM(self.w), "lam_x": ca.DM(self.lam_x), "lam_a": ca.DM(self.lam_a)}

    def stats(self):
        return dict(self._stats)


def fake_solver(law, w, stats=None, seed=0):
    rng = np.random.default_rng(seed)
    fake = FakeConic(w, rng.normal(size=law.qp.nw), rng.normal(size=law.qp.a.shape[0]),
                     {"success": True, "return_status": "Solved", "iter_count": 7}
                     if stats is None else stats)
    law.solver = fake
    return fake


# ---------------------------------------------------------------------------------------
# MPCLaw: name, reset, plan inputs


@pytest.mark.parametrize("sync, name", [(False, "MPC"), (True, "SYNC-MPC")])
def test_law_name_preview_and_repr(sync, name):
    law = MPCLaw(settings(horizon=7), sync=sync)
    assert (law.name, law.preview, law.fallbacks) == (name, 7, 0)
    assert repr(law) == f"MPCLaw(sync={sync})"


@pytest.mark.parametrize("terminal", ["riccati", "none"])
def test_reset_builds_the_condensed_qp_of_the_lqr_cost_and_the_terminal_cost(terminal):
    """The condensed QP's Hessian is the rollout's cost with the LQR's (A, B, Q, R) and the
    Riccati solution P as terminal cost (none: zero); its rows are the currents (state 2 of
    each actuator) of x~_1..x~_H."""
    H = 3
    law = make_law(True, horizon=H, terminal=terminal)
    assert isinstance(law.qp, _Condensed)
    P = law.P if terminal == "riccati" else np.zeros((12, 12))
    assert np.abs(law.P).max() > 1.0  # the terminal cost counts
    Phi, Gam, Gd = prediction_matrices(law.A, law.B, H)
    Qbar = np.kron(np.eye(H), law.Q)
    Qbar[-12:, -12:] = P
    hess = 2 * (Gam.T @ Qbar @ Gam + np.kron(np.eye(H), law.R))
    assert_allclose(law.qp.hess, hess, rtol=1e-9, atol=1e-9 * np.abs(hess).max())
    currents = np.eye(12 * H)[[12 * j + 4 * m + 2 for j in range(H) for m in range(3)]]
    assert_allclose(law.qp.a, currents @ Gam, rtol=1e-12, atol=1e-15)
    assert law.i_max == MOTOR.i_max_A


@pytest.mark.parametrize("solver", ["daqp", "qrqp"])
def test_reset_without_the_current_limit_builds_no_rows_and_the_law_solves(solver):
    """No constraint row at all (qrqp fails on a row of zeros left without bounds); at
    rest, nothing binding, the LQR's voltage."""
    law = make_law(False, horizon=3, current_limit=False, solver=solver)
    assert law.qp.a.shape == (0, 9)
    arrays = rest_reference(6)
    x = by_hand_state(arrays, 0)[0] + np.array([1e-3, 0.0, 0.0])
    v, rec = law.step(0, 0.0, Reference(arrays, 0, 3), Measurement(*x.T))
    assert not rec["fallback"]
    assert_allclose(v, -law.K @ error_state(arrays, 0, x, np.zeros(3)), rtol=1e-8)


@pytest.mark.parametrize("solver", ["osqp", "hpipm"])
def test_reset_builds_the_sparse_qp_that_osqp_and_hpipm_solve(solver):
    """condensed = False: the sparse QP (the currents at state 2 of each actuator, the
    Riccati terminal cost), which OSQP and hpipm (a stage-wise solver) both solve to the
    LQR's voltage where nothing binds."""
    law = make_law(True, horizon=3, solver=solver, condensed=False)
    assert isinstance(law.qp, _Sparse)
    assert law.qp.current_rows == [2, 6, 10]
    assert_allclose(law.qp.hess[-12:, -12:], 2 * law.P, rtol=1e-15)
    arrays = rest_reference(6)
    x = by_hand_state(arrays, 0)[0] + np.array([1e-3, 0.0, 0.0])
    v, rec = law.step(0, 0.0, Reference(arrays, 0, 3), Measurement(*x.T))
    assert not rec["fallback"], rec["solver_status"]
    assert_allclose(v, -law.K @ error_state(arrays, 0, x, np.zeros(3)), rtol=1e-3)


@pytest.mark.parametrize("model_defect", [True, False])
def test_plan_inputs_are_the_previews_state_feedforward_and_defects(model_defect):
    """Over the preview rows k..k+H: x_r and V_ff by the torque balance, and per actuator
    the one-step defect of scipy's ZOH model (zero for the integral; all zero without
    the defect term)."""
    H, k = 4, 2
    law = make_law(horizon=H, model_defect=model_defect)
    arrays = jerk_reference(k + H + 1)
    x_r, v_ff, D = law.plan_inputs(Reference(arrays, k, H))
    ref = [by_hand_state(arrays, j) for j in range(k, k + H + 1)]
    assert_allclose(x_r, np.array([r[0] for r in ref]), rtol=1e-12, atol=1e-15)
    assert_allclose(v_ff, np.array([r[1] for r in ref]), rtol=1e-12, atol=1e-15)
    Ad, Bd = zoh()
    expected = np.zeros((H, 3, NX))
    if model_defect:
        for m in range(3):
            expected[:, m, :3] = reference_defect(Ad, Bd[:, None], x_r[:, m], v_ff[:, m])
    assert D.shape == (H, 12)
    if model_defect:
        assert np.abs(D).max() > 1e-6  # the reference accelerates: the defect counts
    assert_allclose(D, expected.reshape(H, 12), rtol=1e-7, atol=1e-12)


# ---------------------------------------------------------------------------------------
# MPCLaw: the step


def reference_plan(law, arrays, k, x, z, H, v_max, i_max):
    """The law's QP written here: the rollout's matrices of the law's model, the cost with
    the Riccati terminal cost, |V_ff + u| <= v_max and |i_r + i~| <= i_max on x~_1..x~_H,
    the defects of scipy's ZOH; solved exactly.  Returns the planned voltages (H, 3), the
    predicted currents (H, 3) and the step's x~_0, defects, x_r and V_ff."""
    x0 = error_state(arrays, k, x, z)
    states = [by_hand_state(arrays, j) for j in range(k, k + H + 1)]
    x_r, v_ff = np.array([s[0] for s in states]), np.array([s[1] for s in states])
    Ad, Bd = zoh()
    D = np.zeros((H, 3, NX))
    for m in range(3):
        D[:, m, :3] = reference_defect(Ad, Bd[:, None], x_r[:, m], v_ff[:, m])
    D = D.reshape(H, 12)
    Phi, Gam, Gd = prediction_matrices(law.A, law.B, H)
    Qbar = np.kron(np.eye(H), law.Q)
    Qbar[-12:, -12:] = law.P
    free = rollout(law.A, law.B, x0, np.zeros((H, 3)), D)[1:].ravel()
    hess = 2 * (Gam.T @ Qbar @ Gam + np.kron(np.eye(H), law.R))
    g = 2 * Gam.T @ Qbar @ free
    rows = [12 * j + 4 * m + 2 for j in range(H) for m in range(3)]
    i_r = x_r[1:, :, 2].ravel()
    u = solve_qp_exactly(hess, g, Gam[rows], (-v_max - v_ff[:-1]).ravel(),
                         (v_max - v_ff[:-1]).ravel(), -i_max - i_r - free[rows],
                         i_max - i_r - free[rows])
    plan = v_ff[:-1] + u.reshape(H, 3)
    currents = (free + Gam @ u)[rows].reshape(H, 3) + x_r[1:, :, 2]
    return plan, currents, x0, D, x_r, v_ff


@pytest.mark.parametrize("sync", [False, True])
def test_step_plans_the_qp_written_here_with_both_limits_binding(sync):
    """A constant-jerk reference 0.5 rad behind, v_max 1.5 V, i_max 8 mA, two steps: the
    law's plan is the QP's exact solution (voltage and current limits both reached), the
    applied voltage its first row, the prediction the step's data."""
    H, v_max, i_max = 6, 1.5, 8e-3
    law = make_law(sync, i_max=i_max, v_max=v_max, horizon=H)
    arrays = jerk_reference(H + 3)
    for k in range(2):
        x = by_hand_state(arrays, k)[0] + np.array([0.5, 0.0, 0.0])
        z = law.z.copy()
        plan, currents, x0, D, x_r, v_ff = reference_plan(law, arrays, k, x, z, H, v_max,
                                                              i_max)
        v, rec = law.step(k, k * DT, Reference(arrays, k, H), Measurement(*x.T))
        assert not rec["fallback"]
        assert np.isclose(np.abs(plan).max(), v_max, rtol=0, atol=1e-9)
        assert np.isclose(np.abs(currents).max(), i_max, rtol=0, atol=1e-9)
        p = law.prediction
        assert_allclose(p["voltages"], plan, rtol=0, atol=1e-7)
        assert_allclose(v, np.clip(plan[0], -v_max, v_max), rtol=0, atol=1e-7)
        assert_allclose(p["x0"], x0, rtol=1e-12, atol=1e-15)
        assert_allclose(p["defects"], D, rtol=1e-7, atol=1e-12)
        assert_allclose(p["x_r"], x_r, rtol=1e-12, atol=1e-15)
        assert_allclose(p["v_ff"], v_ff, rtol=1e-12, atol=1e-15)


def test_step_clips_the_plan_and_flags_saturation_within_1e_9_of_the_limit():
    """At rest (V_ff = 0) the plan is the solver's u: a first row of (30, v_max (1 -
    1.5e-9), -v_max (1 - 1e-9)) applies (v_max, as is, as is), saturated (yes, no, yes:
    within 1e-9 of the limit counts); the prediction keeps the solver's plan unclipped."""
    H, v_max = 3, 24.0
    law = make_law(horizon=H, v_max=v_max)
    U = np.array([[30.0, v_max * (1 - 1.5e-9), -v_max * (1 - 1e-9)],
                  [1.0, -2.0, 3.0], [-30.0, 0.5, 0.0]])
    fake_solver(law, U.ravel())
    arrays = rest_reference(H + 1)
    x = by_hand_state(arrays, 0)[0]
    v, rec = law.step(0, 0.0, Reference(arrays, 0, H), Measurement(*x.T))
    assert_array_equal(v, [v_max, v_max * (1 - 1.5e-9), -v_max * (1 - 1e-9)])
    assert_array_equal(rec["saturated"], [True, False, True])
    assert_array_equal(law.prediction["voltages"], U)


def test_step_passes_the_problem_and_a_zero_guess_and_records_the_solvers_report():
    """The first step's call: the law's Hessian and rows, the linear term of the rollout's
    cost, the input bounds about V_ff, the current bounds about i_r and the free response,
    a zero guess; the record: the applied voltage, no sync part, V_ff of this step, the
    integral advanced by dt (theta - theta_r) / N, the solver's status and iterations."""
    H, v_max, i_max = 3, 24.0, 6.0
    law = make_law(horizon=H, v_max=v_max, i_max=i_max)
    U = np.array([[0.5, -0.25, 0.125], [1.0, -2.0, 3.0], [0.0, 0.5, 0.0]])
    fake = fake_solver(law, U.ravel())
    k = 1
    arrays = jerk_reference(k + H + 1)
    x = by_hand_state(arrays, k)[0] + np.array([2e-3, 0.1, 1e-3])
    law.z = np.array([1e-3, -2e-3, 5e-4])
    z = law.z.copy()
    x0 = error_state(arrays, k, x, z)
    v, rec = law.step(k, k * DT, Reference(arrays, k, H), Measurement(*x.T))

    (call,) = fake.calls
    assert_allclose(call["h"], law.qp.hess, rtol=1e-15)
    assert_allclose(call["a"], law.qp.a, rtol=1e-15)
    _, v_ff = by_hand_state(arrays, k)
    v_ffs = np.array([by_hand_state(arrays, j)[1] for j in range(k, k + H)])
    i_rs = np.array([by_hand_state(arrays, j)[0][:, 2] for j in range(k + 1, k + H + 1)])
    Ad, Bd = zoh()
    x_r = np.array([by_hand_state(arrays, j)[0] for j in range(k, k + H + 1)])
    v_all = np.array([by_hand_state(arrays, j)[1] for j in range(k, k + H + 1)])
    D = np.zeros((H, 3, NX))
    for m in range(3):
        D[:, m, :3] = reference_defect(Ad, Bd[:, None], x_r[:, m], v_all[:, m])
    D = D.reshape(H, 12)
    # the linear term: the gradient at U = 0 of the rollout's cost, exact for a quadratic
    def cost(w):
        return rollout_cost(law.A, law.B, law.Q, law.R, law.P, x0, w.reshape(H, 3), D)

    g = np.array([(cost(e) - cost(-e)) / 2 for e in np.eye(3 * H)])
    assert_allclose(call["g"].ravel(), g, rtol=1e-6, atol=1e-9 * np.abs(g).max())
    assert_allclose(call["lbx"].ravel(), (-v_max - v_ffs).ravel(), rtol=1e-14)
    assert_allclose(call["ubx"].ravel(), (v_max - v_ffs).ravel(), rtol=1e-14)
    off = rollout(law.A, law.B, x0, np.zeros((H, 3)), D)[1:, 2::4].ravel()
    assert_allclose(call["lba"].ravel(), (-i_max - i_rs).ravel() - off, rtol=1e-12)
    assert_allclose(call["uba"].ravel(), (i_max - i_rs).ravel() - off, rtol=1e-12)
    for name in ("x0", "lam_x0", "lam_a0"):
        assert_array_equal(call[name].ravel(), np.zeros(9))

    assert set(rec) == {"v_track_V", "v_sync_V", "saturated", "v_ff_V", "integral",
                        "solve_time_s", "solve_cpu_s", "step_time_s", "solver_status",
                        "iterations", "fallback"}
    assert_allclose(v, v_ff + U[0], rtol=1e-14)
    assert_array_equal(rec["v_track_V"], v)
    assert_array_equal(rec["v_sync_V"], np.zeros(3))
    assert_array_equal(rec["saturated"], [False, False, False])
    assert_allclose(rec["v_ff_V"], v_ff, rtol=1e-14)
    assert_allclose(rec["integral"], z + DT * (x - x_r[0])[:, 0], rtol=1e-12)
    law.z[:] = 0.0  # the record keeps its own copy
    assert np.all(rec["integral"] != 0.0)
    assert rec["solver_status"] == "Solved" and rec["iterations"] == 7
    assert rec["fallback"] is False
    assert 0.0 <= rec["solve_time_s"] <= rec["step_time_s"] < 1.0
    assert 0.0 <= rec["solve_cpu_s"] <= rec["solve_time_s"] + 5e-3


@pytest.mark.parametrize("condensed, block_u, block_a", [(True, 3, 3), (False, 15, 12)])
def test_the_next_guess_is_the_solution_shifted_by_one_step(condensed, block_u, block_a):
    """The second call's guess: w shifted by one step (3 inputs; sparse: a state and an
    input) with the last step repeated, the multipliers shifted with zeros appended (the
    current rows, 3 per step; sparse: the bounds of w, and 12 dynamics rows per step)."""
    H = 3
    law = make_law(horizon=H, solver="daqp" if condensed else "osqp", condensed=condensed)
    w = np.random.default_rng(11).normal(size=law.qp.nw) * 0.1
    fake = fake_solver(law, w, seed=12)
    arrays = rest_reference(H + 2)
    x = by_hand_state(arrays, 0)[0]
    for k in range(2):
        law.step(k, k * DT, Reference(arrays, k, H), Measurement(*x.T))
    first, second = fake.calls
    assert_array_equal(first["x0"].ravel(), np.zeros(law.qp.nw))
    assert_array_equal(first["lam_a0"].ravel(), np.zeros(block_a * H))
    assert_array_equal(second["x0"].ravel(),
                       np.concatenate([w[block_u:], w[-block_u:]]))
    assert_array_equal(second["lam_x0"].ravel(),
                       np.concatenate([fake.lam_x[block_u:], np.zeros(block_u)]))
    assert_array_equal(second["lam_a0"].ravel(),
                       np.concatenate([fake.lam_a[block_a:], np.zeros(block_a)]))


@pytest.mark.parametrize("stats, w_bad", [
    ({}, False),  # a plugin that reports nothing: no success, no status, no iterations
    ({"success": False, "return_status": "stopped", "iter_count": 3}, False),
    ({"success": True, "return_status": "Solved", "iter_count": 3}, True),  # NaN in w
])
def test_a_solve_that_reports_no_success_or_returns_nan_falls_back(stats, w_bad):
    """No plan yet: the LQR's voltage; counted and recorded; the prediction not kept."""
    H = 3
    law = make_law(horizon=H)
    w = np.full(9, 0.5)
    if w_bad:
        w[4] = np.nan
    fake_solver(law, w, stats=stats)
    arrays = jerk_reference(H + 2)
    x = by_hand_state(arrays, 1)[0] + np.array([1e-3, 0.0, 0.0])
    v, rec = law.step(1, DT, Reference(arrays, 1, H), Measurement(*x.T))
    xe = error_state(arrays, 1, x, np.zeros(3))
    assert_allclose(v, by_hand_state(arrays, 1)[1] - law.K @ xe, rtol=1e-12)
    assert rec["fallback"] is True and law.fallbacks == 1
    assert law.prediction is None
    assert rec["solver_status"] == stats.get("return_status", "")
    assert rec["iterations"] == stats.get("iter_count", -1)


def test_failed_solves_apply_the_plan_for_h_minus_1_steps_then_the_lqr():
    """Horizon 4, a constant-jerk reference 0.3 rad behind (the LQR's voltage beyond
    v_max), steps 1-5 and 7 failing: steps 1-3 apply the step-0 plan's rows 1-3, steps 4
    and 5 the LQR's voltage clipped (saturated), step 6 a new plan, step 7 its row 1; six
    fallbacks, recorded; the prediction stays the last solve's."""
    H, v_max = 4, 1.5
    law = make_law(True, v_max=v_max, i_max=1.0, horizon=H)
    failing = {1, 2, 3, 4, 5, 7}
    original = law._solve
    state = {"k": 0}

    def solve(*args):
        w, ok, status, iters = original(*args)
        return w, ok and state["k"] not in failing, status, iters

    law._solve = solve
    arrays = jerk_reference(8 + H + 1)
    offset = np.array([[0.3, 0.0, 0.0], [-0.01, 0.0, 0.0], [0.0, 0.0, 0.0]])
    fallbacks = 0
    for k in range(8):
        state["k"] = k
        x = by_hand_state(arrays, k)[0] + offset
        xe = error_state(arrays, k, x, law.z)
        v, rec = law.step(k, k * DT, Reference(arrays, k, H), Measurement(*x.T))
        fallbacks += k in failing
        assert rec["fallback"] == (k in failing) and law.fallbacks == fallbacks
        if k in (0, 6):
            plan = np.clip(law.prediction["voltages"], -v_max, v_max)
            prediction = law.prediction
            assert_allclose(v, plan[0], rtol=0, atol=0)
        elif k in (1, 2, 3, 7):
            assert_allclose(v, plan[k % 6 if k == 7 else k], rtol=0, atol=0)
        else:  # 4, 5: the plan used up
            lqr = by_hand_state(arrays, k)[1] - law.K @ xe
            assert np.abs(lqr).max() > v_max
            assert_allclose(v, np.clip(lqr, -v_max, v_max), rtol=1e-12)
            assert_array_equal(rec["saturated"], np.abs(lqr) > v_max)
        assert law.prediction is prediction
    assert law.fallbacks == 6


def test_reset_clears_the_plan_the_prediction_and_the_count():
    """After a run with a plan and a failed solve, reset: no prediction, no fallbacks; a
    first step that fails applies the LQR's voltage (no plan from the previous run)."""
    H = 3
    s = settings(horizon=H)
    law = MPCLaw(s, sync=False)
    ctx = context(s, v_max=24.0)
    law.reset(ctx)
    arrays = jerk_reference(H + 3)
    fail = {"now": False}
    original = law._solve

    def solve(*args):
        w, ok, status, iters = original(*args)
        return w, ok and not fail["now"], status, iters

    law._solve = solve
    x = by_hand_state(arrays, 0)[0] + np.array([0.01, 0.0, 0.0])
    law.step(0, 0.0, Reference(arrays, 0, H), Measurement(*x.T))
    fail["now"] = True
    law.step(1, DT, Reference(arrays, 1, H), Measurement(*x.T))
    assert law.fallbacks == 1 and law.prediction is not None
    law.reset(ctx)
    assert law.fallbacks == 0 and law.prediction is None
    assert_array_equal(law.z, np.zeros(3))
    v, rec = law.step(0, 0.0, Reference(arrays, 0, H), Measurement(*x.T))
    lqr = by_hand_state(arrays, 0)[1] - law.K @ error_state(arrays, 0, x, np.zeros(3))
    assert rec["fallback"] and law.fallbacks == 1
    assert_allclose(v, lqr, rtol=1e-12)
