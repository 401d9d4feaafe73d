import dataclasses
import re

import control
import numpy as np
import pytest
from numpy.testing import assert_allclose
from reference import kinetic_energy_fd
from scipy.integrate import solve_ivp

from rrr_analysis import dynamics as dyn
from rrr_analysis import kinematics as kin
from rrr_analysis.params import Masses, Motor, RobotParams
from rrr_analysis.scenarios import paper_trajectory

PAPER = RobotParams.paper()
POSES = np.array([[0.5, 0.35, 0.0], [0.45, 0.3, 0.2], [0.58, 0.41, -0.3], [0.52, 0.25, 0.1],
                  [0.4, 0.45, 0.4]])


def test_mass_matrix_symmetric_positive_definite_along_the_workspace():
    _, traj = paper_trajectory()
    rng = np.random.default_rng(5)
    rand = np.column_stack([rng.uniform(0.35, 0.65, 200), rng.uniform(0.2, 0.5, 200),
                            rng.uniform(-0.5, 0.5, 200)])
    cls = kin.classify_pose(rand, tol=5e-2)
    poses = np.vstack([traj, rand[cls == "regular"]])
    assert len(poses) > 700
    M = dyn.mass_matrix(poses)
    assert_allclose(M, np.transpose(M, (0, 2, 1)), rtol=0, atol=1e-13)
    assert np.all(np.linalg.eigvalsh(M) > 0)


@pytest.mark.parametrize("pose", POSES)
def test_mass_matrix_matches_energy_by_finite_differences(pose):
    mode = PAPER.geometry.mode
    M = dyn.mass_matrix(pose)
    E = np.eye(3)
    ref = np.empty((3, 3))
    for a in range(3):
        for b in range(3):
            # polarization: T(e_a + e_b) - T(e_a - e_b) = 2 M_ab
            ref[a, b] = 0.5 * (kinetic_energy_fd(PAPER, pose, E[a] + E[b], mode)
                               - kinetic_energy_fd(PAPER, pose, E[a] - E[b], mode))
    assert_allclose(M, ref, rtol=1e-8, atol=1e-8 * np.abs(M).max())


def test_config_inertias_enter_the_mass_matrix():
    heavy = dataclasses.replace(PAPER, masses=Masses(platform_inertia=1.0))
    dM = dyn.mass_matrix(POSES[0], heavy) - dyn.mass_matrix(POSES[0])
    expected = np.zeros((3, 3))
    expected[2, 2] = 1.0 - PAPER.inertias()[2]
    assert_allclose(dM, expected, atol=1e-12)


def _conservative(params):
    # Kt = Kb (SI), no friction, no resistance: the electromechanical system is lossless
    motor = dataclasses.replace(params.motor, Kb=params.motor.Kt, b=0.0, Ra=0.0)
    return dataclasses.replace(params, motor=motor)


@pytest.mark.parametrize("gravity", [(0.0, 0.0), (0.0, -9.81)])
def test_energy_is_conserved_in_free_motion(gravity):
    plant = dyn.make_plant("multibody", _conservative(PAPER), gravity_m_s2=gravity)
    x0 = plant.rest_state([0.5, 0.35, 0.0])
    x0[3:6] = [0.02, -0.015, 0.05]
    # a tight non-stiff multistep integrator over the whole 2 s
    F = plant.integrator(2.0, reltol=1e-13, abstol=1e-15, linear_multistep_method="adams",
                         max_num_steps=1_000_000)
    E0 = float(plant.energy(x0))
    # relative to the kinetic energy, not to a potential with an arbitrary zero
    scale = E0 - float(plant.energy(plant.rest_state([0.5, 0.35, 0.0])))
    x = np.asarray(F(x0=x0, u=np.zeros(6))["xf"]).ravel()
    assert abs(float(plant.energy(x)) - E0) < 1e-8 * scale
    # the motion is real: with shorted windings the motors act as inductive springs, so
    # the platform oscillates and energy moves between the bodies and the windings
    magnetic = 0.5 * plant.params.motor.La * np.sum(x[6:] ** 2)
    assert magnetic > 1e-3 * scale
    assert np.linalg.norm(x[:3] - x0[:3]) > 1e-5


def test_virtual_power():
    pose = POSES[1]
    rng = np.random.default_rng(2)
    tau, pose_dot = rng.normal(size=3), rng.normal(size=3)
    J = kin.inverse_jacobian(pose)
    h = 1e-6
    theta_dot = (kin.inverse_kinematics(pose + h * pose_dot)
                 - kin.inverse_kinematics(pose - h * pose_dot)) / (2 * h)
    assert_allclose(pose_dot @ J.T @ tau, tau @ theta_dot, rtol=1e-8)


def test_multibody_without_links_is_three_decoupled_motors():
    """With vanishing link and platform inertia and N = 1, each joint follows eqs. (5)-(6)."""
    light = dataclasses.replace(PAPER, masses=Masses(1e-14, 1e-14, 1e-14, 1e-16, 1e-16, 1e-16))
    mb = dyn.make_plant("multibody", light, gear_ratio=1.0)
    dec = dyn.make_plant("decoupled", light)
    pose = POSES[0]
    J = kin.inverse_jacobian(pose)
    x_mb = np.concatenate([pose, [0.01, -0.02, 0.03], [0.5, -0.2, 0.1]])
    theta_dot = J @ x_mb[3:6]
    x_dec = np.concatenate([kin.inverse_kinematics(pose), theta_dot, x_mb[6:]])
    u = np.array([1.0, -2.0, 0.5, 1e-3, 0.0, -2e-3])
    f_mb, f_dec = mb.evaluate_rhs(x_mb, u), dec.evaluate_rhs(x_dec, u)
    h = 1e-6
    J_dot = (kin.inverse_jacobian(pose + h * x_mb[3:6])
             - kin.inverse_jacobian(pose - h * x_mb[3:6])) / (2 * h)
    theta_ddot = J @ f_mb[3:6] + J_dot @ x_mb[3:6]
    assert_allclose(theta_ddot, f_dec[3:6], rtol=1e-5)
    assert_allclose(f_mb[6:], f_dec[6:], rtol=1e-12)


@pytest.mark.parametrize("name", dyn.PLANTS)
def test_linearization_matches_python_control_finite_differences(name):
    plant = dyn.make_plant(name)
    x0, u0 = dyn.trajectory_operating_point(plant, 1.3)
    lin = dyn.linearize(plant, x0, u0)
    fd = control.linearize(plant.nlsys(), x0, u0)
    for ours, theirs in ((lin.A, fd.A), (lin.B, fd.B), (lin.C, fd.C), (lin.D, fd.D)):
        scale = np.abs(ours).max(axis=1, keepdims=True) + 1e-300
        # forward differences with a 1e-6 step: agreement to ~1e-5 of each row's scale
        assert np.all(np.abs(ours - theirs) <= 1e-5 * scale + 1e-9)
    assert lin.state_labels == list(plant.state_names)
    assert lin.input_labels == list(plant.input_names)
    assert lin.output_labels == list(plant.output_names)


def test_motor_eigenvalues_are_the_analytic_ones():
    m = PAPER.motor
    A, _ = dyn.motor_matrices(m)
    a1 = m.b / m.J + m.Ra / m.La
    a0 = (m.b * m.Ra + m.Kt * m.Kb) / (m.J * m.La)
    analytic = np.sort(np.concatenate([[0.0], np.roots([1.0, a1, a0]).real]))
    assert_allclose(np.sort(np.linalg.eigvals(A).real), analytic, rtol=1e-10, atol=1e-9)
    lin = dyn.linearize(dyn.make_plant("decoupled"), np.zeros(9), np.zeros(6))
    assert_allclose(np.sort(np.linalg.eigvals(lin.A).real), np.sort(np.tile(analytic, 3)),
                    rtol=1e-10, atol=1e-9)
    # time constants quoted in the notes: La/Ra = 0.25 ms; mechanical J Ra/(Kt Kb) ~ 1.5 ms
    assert m.La / m.Ra == pytest.approx(2.53e-4, rel=1e-2)
    assert m.J * m.Ra / (m.Kt * m.Kb) == pytest.approx(1.48e-3, rel=1e-2)


def test_motor_matrices_are_eqs_5_6_and_the_decoupled_plants_own_motors():
    """A and B written out from eqs. (5)-(6) (J w' = Kt i - b w - tau_L,
    La i' = V - Ra i - Kb w), and the same numbers in the decoupled plant's linearization,
    which builds its motors separately (state (theta, omega, i) x 3, input (V, tau_L) x 3)."""
    m = PAPER.motor
    A, B = dyn.motor_matrices(m)
    assert_allclose(A, [[0, 1, 0], [0, -m.b / m.J, m.Kt / m.J], [0, -m.Kb / m.La, -m.Ra / m.La]],
                    rtol=1e-15)
    assert_allclose(B, [[0, 0], [0, -1 / m.J], [1 / m.La, 0]], rtol=1e-15)
    lin = dyn.linearize(dyn.make_plant("decoupled"), np.zeros(9), np.zeros(6))
    for k in range(3):
        rows = [k, 3 + k, 6 + k]
        assert_allclose(np.asarray(lin.A)[np.ix_(rows, rows)], A, rtol=1e-12)
        assert_allclose(np.asarray(lin.B)[np.ix_(rows, [k, 3 + k])], B, rtol=1e-12)
        others = [j for j in range(9) if j not in rows]
        assert not np.asarray(lin.A)[np.ix_(rows, others)].any()  # no coupling


@pytest.mark.parametrize("dt", [1e-3, 1e-2])
def test_motor_zoh_matches_stiff_integration(dt):
    m = PAPER.motor
    A, B = dyn.motor_matrices(m)
    Ad, Bd = dyn.motor_zoh(m, dt)
    rng = np.random.default_rng(4)
    for _ in range(3):
        x0, u = rng.normal(size=3) * [1, 10, 1], rng.normal(size=2) * [5, 1e-2]
        sol = solve_ivp(lambda t, x, u=u: A @ x + B @ u, (0, dt), x0, method="Radau", rtol=1e-13,
                        atol=1e-14, jac=A)
        xf = sol.y[:, -1]
        assert_allclose(Ad @ x0 + Bd @ u, xf, rtol=1e-9, atol=1e-9 * np.abs(xf).max())
    Ad9, Bd9 = dyn.make_plant("decoupled").zoh(dt)
    assert_allclose(Ad9[np.ix_([0, 3, 6], [0, 3, 6])], Ad, rtol=1e-12, atol=1e-15)
    assert_allclose(Bd9[np.ix_([0, 3, 6], [0, 3])], Bd, rtol=1e-12, atol=1e-15)


def test_default_gear_ratio_is_inertia_matching_on_the_trajectory():
    _, poses = paper_trajectory()
    M = dyn.mass_matrix(poses)
    Jinv = np.linalg.inv(kin.inverse_jacobian(poses))
    M_theta = np.einsum("nji,njk,nkl->nil", Jinv, M, Jinv)  # inertia at the joints
    diag = np.diagonal(M_theta, axis1=1, axis2=2)
    N = dyn.DEFAULT_GEAR_RATIO["multibody"]
    # rotor inertia N^2 J equals the mean reflected joint inertia within 5 %
    assert N**2 * PAPER.motor.J == pytest.approx(diag.mean(), rel=0.05)


def test_multibody_outputs():
    plant = dyn.make_plant("multibody", gear_ratio=100.0)
    pose = POSES[2]
    y = plant.evaluate_output(plant.rest_state(pose), np.zeros(6))
    theta = kin.inverse_kinematics(pose)
    i = plant.output_index
    assert_allclose(y[i("theta1"):i("theta3") + 1], theta, atol=1e-12)
    assert_allclose(y[i("theta_m1"):i("theta_m3") + 1], 100.0 * theta, atol=1e-10)
    assert_allclose(y[i("x"):i("phi") + 1], pose, atol=0)
    # motor speeds are N J pose_dot
    x = plant.rest_state(pose)
    x[3:6] = [0.01, -0.02, 0.05]
    y = plant.evaluate_output(x, np.zeros(6))
    assert_allclose(y[i("omega_m1"):i("omega_m3") + 1], 100.0 * kin.inverse_jacobian(pose)
                    @ x[3:6], rtol=1e-10)


def test_nlsys_simulates_like_the_integrator():
    plant = dyn.make_plant("decoupled")
    sys = plant.nlsys()
    x0 = plant.rest_state([0.5, 0.35, 0.0])
    u = np.array([1.0, -1.0, 0.5, 0.0, 0.0, 0.0])
    t = np.linspace(0, 0.01, 3)
    resp = control.input_output_response(sys, t, np.tile(u, (3, 1)).T, x0,
                                         solve_ivp_method="Radau",
                                         solve_ivp_kwargs={"rtol": 1e-10, "atol": 1e-12})
    xf = np.asarray(plant.integrator(0.01)(x0=x0, u=u)["xf"]).ravel()
    assert_allclose(resp.states[:, -1], xf, rtol=1e-6, atol=1e-8)


def test_bad_plant_arguments():
    with pytest.raises(ValueError, match="unknown"):
        dyn.make_plant("rigid")
    with pytest.raises(ValueError, match="gear_ratio"):
        dyn.make_plant("multibody", gear_ratio=0)
    with pytest.raises(ValueError, match="gravity"):
        dyn.make_plant("multibody", gravity_m_s2=(0, 0, -9.81))
    with pytest.raises(ValueError, match="x0 needs 9"):
        dyn.linearize(dyn.make_plant("decoupled"), np.zeros(3), np.zeros(6))
    with pytest.raises(ValueError, match="nonlinear"):
        dyn.make_plant("multibody").zoh(0.01)
    with pytest.raises(ValueError, match="dt_s"):
        dyn.motor_zoh(Motor(), 0.0)


def test_projection_equations_equal_lagranges_equations():
    """The plant's Kane-style velocity terms against Lagrange's equations by AD of T."""
    import casadi as ca

    params = PAPER
    N, mot = 130.0, params.motor
    plant = dyn.make_plant("multibody", params, gear_ratio=N, gravity_m_s2=(0.3, -9.81))
    X, Xd = ca.SX.sym("X", 3), ca.SX.sym("Xd", 3)
    theta, bodies, M = dyn._mass_matrix_sx(params, X, ca.DM([1, 1, 1]))
    Jth = ca.jacobian(theta, X)
    M = M + N**2 * mot.J * Jth.T @ Jth
    T = 0.5 * ca.dot(Xd, M @ Xd)
    V = -sum(m * ca.dot(ca.DM([0.3, -9.81]), com) for com, _, m, _ in bodies)
    lagrange = ca.jacobian(M @ Xd, X) @ Xd - ca.gradient(T, X) + ca.gradient(V, X)
    f = ca.Function("lagrange", [X, Xd], [M, lagrange, Jth])
    rng = np.random.default_rng(8)
    for pose in POSES:
        x = np.concatenate([pose, rng.normal(0, 0.1, 3), rng.normal(0, 1, 3)])
        u = rng.normal(0, 1, 6) * [1, 1, 1, 1e-3, 1e-3, 1e-3]
        Mv, lv, J = (np.asarray(a) for a in f(x[:3], x[3:6]))
        tau = N * (mot.Kt * x[6:] - u[3:]) - mot.b * N**2 * J @ x[3:6]
        expected = np.linalg.solve(Mv, J.T @ tau - lv.ravel())
        assert_allclose(plant.evaluate_rhs(x, u)[3:6], expected, rtol=1e-9,
                        atol=1e-12 * np.abs(expected).max())


def test_motor_function_is_eqs_5_and_6_with_the_gear():
    m = PAPER.motor
    f = dyn.motor_function(m, gear_ratio=50.0)
    x, u = np.array([3.0, 2.0, 0.5]), np.array([1.2, 1e-3])
    xdot, joint = (np.asarray(v).ravel() for v in f(x, u))
    assert_allclose(xdot, [2.0, (m.Kt * 0.5 - m.b * 2.0 - 1e-3) / m.J,
                           (1.2 - m.Ra * 0.5 - m.Kb * 2.0) / m.La], rtol=1e-14)
    assert joint[0] == pytest.approx(3.0 / 50.0)
    with pytest.raises(ValueError, match="gear_ratio"):
        dyn.motor_function(m, gear_ratio=-1.0)


@pytest.mark.parametrize("angle_deg", [0.0, 30.0, 65.0])
def test_mass_matrix_refuses_a_type_I_singular_pose(angle_deg):
    """Chain 1 stretched (|C1 - A1| = l1 + l2): M is unbounded; never a silent 1e14 or NaN."""
    from rrr_analysis.errors import SingularPoseError

    p = RobotParams.paper()
    a = np.radians(angle_deg)
    P = p.geometry.base_array[0] + 1.0 * np.array([np.cos(a), np.sin(a)]) \
        - p.geometry.platform_array[0]
    with pytest.raises(SingularPoseError, match="chain 1 is stretched or folded"):
        dyn.mass_matrix(np.array([*P, 0.0]), p)
    # a batch with one singular pose fails too, naming that pose
    with pytest.raises(SingularPoseError, match=re.escape(f"pose [{float(P[0])!r}")):
        dyn.mass_matrix(np.array([[0.5, 0.35, 0.0], [*P, 0.0]]), p)
    # just inside, M is large but finite and symmetric
    inside = np.array([*(P - 1e-4 * np.array([np.cos(a), np.sin(a)])), 0.0])
    M = dyn.mass_matrix(inside, p)
    assert np.all(np.isfinite(M)) and np.abs(M).max() > 10 * np.abs(
        dyn.mass_matrix(np.array([0.5, 0.35, 0.0]), p)).max()
    np.testing.assert_allclose(M, M.T, rtol=1e-9)


def test_multibody_substeps_follow_a_faster_motor_so_rk4_stays_stable():
    """The RK4 substep of the multibody plant is at most 2.5 La/Ra (the paper's motor keeps
    0.5 ms, 20 substeps at 10 ms): a motor twice as fast electrically as the paper's gets
    more substeps, and its step follows a tight CVODES integration instead of blowing up."""
    import dataclasses

    paper = dyn.make_plant("multibody")
    assert paper.default_substeps(0.01) == 20
    fast_motor = dataclasses.replace(PAPER.motor, Ra=1.2, La=2e-4, Kt=0.05, Kb=0.05)
    fast = dyn.make_plant("multibody", dataclasses.replace(PAPER, motor=fast_motor))
    n = fast.default_substeps(0.01)
    assert 0.01 / n <= 2.5 * 2e-4 / 1.2 + 1e-15
    x0 = fast.rest_state((0.5, 0.35, 0.0))
    u = np.array([2.0, -1.0, 0.5, 0.0, 0.0, 0.0])  # voltages [V], load torques [N m]
    reference = fast.integrator(0.01, abstol=1e-12, reltol=1e-10)
    for substeps, stable in ((n, True), (20, False)):
        sym = fast.symbolic_step(0.01, substeps)
        x, xr = x0, x0
        for _ in range(5):
            x = np.asarray(sym.step(x, u, sym.constants)).ravel()
            xr = np.asarray(reference(x0=xr, u=u)["xf"]).ravel()
        follows = bool(np.all(np.isfinite(x)) and np.allclose(x, xr, atol=1e-6))
        assert follows == stable, (substeps, x, xr)
