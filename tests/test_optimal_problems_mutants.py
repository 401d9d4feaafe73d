"""The tracking bound's parts, each against a hand computation: the true plant it is posed
on, the rollout of the warm start, the joint-space QP, the start best_tracking hands the
solver, the orientation band and the errors it names.

The motors' exact ZOH is recomputed here from eqs. (5)-(6) (scipy's matrix exponential, not
the package's helper), so that the QP's optimum is an independent least-squares fit
(scipy.optimize.lsq_linear) and a rollout an independent recursion.  Horizons of a few
10 ms intervals on the decoupled plant: each solve takes a fraction of a second.
"""

import dataclasses

import numpy as np
import pytest
import scipy.linalg
import scipy.optimize
from numpy.testing import assert_allclose

import rrr_analysis as rrr
import rrr_analysis.optimal.problems as P
from rrr_analysis.optimal import ShootingProblem, best_tracking, resolve_limits

# -- hand computations -------------------------------------------------------------------


def hand_zoh(motor, dt):
    """Ad, Bd of one motor, eqs. (5)-(6): J w' = Kt i - b w - tau_L, La i' = V - Ra i - Kb w,
    on (theta_m, omega_m, i_a) and (V, tau_L), by the matrix exponential of the augmented
    system."""
    m = motor
    A = np.array([[0.0, 1.0, 0.0],
                  [0.0, -m.b / m.J, m.Kt / m.J],
                  [0.0, -m.Kb / m.La, -m.Ra / m.La]])
    B = np.array([[0.0, 0.0], [0.0, -1.0 / m.J], [1.0 / m.La, 0.0]])
    big = np.zeros((5, 5))
    big[:3, :3], big[:3, 3:] = A * dt, B * dt
    e = scipy.linalg.expm(big)
    return e[:3, :3], e[:3, 3:]


def hand_rollout(motor, dt, x0, voltages, tau):
    """States (n + 1, 9) of the three motors (angles, speeds, currents) under the voltages
    and load torques, by the recursion x+ = Ad x + Bd u, one motor at a time."""
    Ad, Bd = hand_zoh(motor, dt)
    n = len(voltages)
    xs = np.zeros((n + 1, 9))
    xs[0] = x0
    for j in range(3):
        x = np.array([x0[j], x0[3 + j], x0[6 + j]], dtype=float)
        for k in range(n):
            x = Ad @ x + Bd @ np.array([voltages[k][j], tau[k][j]])
            xs[k + 1, [j, 3 + j, 6 + j]] = x
    return xs


def hand_joint_space_qp(motor, gear_ratio, dt, x0, tau, theta_ref, v_max):
    """The joint-space problem without current and speed limits: per motor, the voltages
    (n,) within +/- v_max whose joint angles theta_m / N at the samples 0..n are the least
    squares fit of theta_ref, the angle being affine in the voltages (F v + g)."""
    Ad, Bd = hand_zoh(motor, dt)
    n = len(tau)
    V = np.zeros((n, 3))
    for j in range(3):
        F, g = np.zeros((n + 1, n)), np.zeros(n + 1)
        x = np.array([x0[j], x0[3 + j], x0[6 + j]], dtype=float)
        g[0] = x[0]
        for k in range(n):  # the response to the start and the load torques
            x = Ad @ x + Bd[:, 1] * tau[k][j]
            g[k + 1] = x[0]
        for i in range(n):  # the response to one volt over interval i
            x = Bd[:, 0].copy()
            F[i + 1, i] = x[0]
            for k in range(i + 1, n):
                x = Ad @ x
                F[k + 1, i] = x[0]
        fit = scipy.optimize.lsq_linear(F / gear_ratio, theta_ref[:, j] - g / gear_ratio,
                                        bounds=(-v_max, v_max), method="bvls", tol=1e-14)
        V[:, j] = fit.x
    return V


def problem_data(sc, plant, n):
    """What best_tracking poses on ``sc`` over n intervals: dt, x0, tau, the reference."""
    dt = sc.dt_s
    t = np.arange(n + 1) * dt
    tau = sc.disturbance.torques(t[:-1], np.random.default_rng(sc.seed))
    return dt, plant.rest_state(sc.initial_pose), tau, sc.trajectory.sample(t)[0]


#: a robot that is not the paper's: other first links, a stronger motor, and a plant on it
#: in another working mode (chain 2 elbow-right) than its geometry's, with a gear
OTHER = rrr.RobotParams(geometry=rrr.Geometry(link1=(0.42, 0.40, 0.41)),
                        motor=rrr.Motor(Kt=0.035))
OTHER_MODE = (1, -1, 1)


# -- _rollout -----------------------------------------------------------------------------


def test_the_rollout_is_the_motors_exact_zoh_from_the_given_state():
    plant = rrr.make_plant("decoupled")
    rng = np.random.default_rng(3)
    x0 = np.concatenate([[0.3, -0.2, 1.1], rng.normal(size=3), rng.normal(size=3)])
    V, tau = rng.uniform(-5, 5, (4, 3)), rng.uniform(-1e-3, 1e-3, (4, 3))
    xs = P._rollout(plant.symbolic_step(0.01), x0, V, tau)
    assert xs.shape == (5, 9)
    assert_allclose(xs, hand_rollout(plant.params.motor, 0.01, x0, V, tau), rtol=1e-10,
                    atol=1e-12)


def test_the_rollout_refuses_voltages_and_torques_of_different_lengths():
    plant = rrr.make_plant("decoupled")
    with pytest.raises(ValueError, match="zip"):
        P._rollout(plant.symbolic_step(0.01), np.zeros(9), np.zeros((4, 3)), np.zeros((3, 3)))


# -- _plants ------------------------------------------------------------------------------


def test_the_problem_takes_a_case_key_and_poses_it_without_its_mismatch():
    sc, _ = P._plants("4", None, None)
    assert sc == rrr.get_scenario("4").replace(mismatch=None)
    assert sc.mismatch is None and rrr.get_scenario("4").mismatch is not None


def test_the_true_plant_is_the_nominal_one_with_the_mismatch_on_its_motor():
    """Case 4: J x 1.2, Kt x 0.8, Ra x 1.2 on the given plant's motor (or the default
    plant's), the rest of the plant unchanged."""
    for nominal in (None, rrr.make_plant("decoupled", OTHER, gear_ratio=2.0, mode=OTHER_MODE)):
        _, true = P._plants(4, nominal, None)
        base = rrr.RobotParams.paper() if nominal is None else OTHER
        m = base.motor
        assert true.params.motor == dataclasses.replace(m, J=1.2 * m.J, Kt=0.8 * m.Kt,
                                                        Ra=1.2 * m.Ra)
        assert true.params.geometry == base.geometry
        if nominal is not None:
            assert true.gear_ratio == 2.0 and true.settings["mode"] == OTHER_MODE


def test_the_default_plant_is_the_scenarios_on_the_given_robot_with_its_gear_ratio():
    sc = rrr.get_scenario(1).replace(gear_ratio=3.0)
    _, true = P._plants(sc, None, OTHER)
    assert type(true).__name__ == "DecoupledPlant"
    assert true.params == OTHER and true.gear_ratio == 3.0
    assert true.settings["mode"] == OTHER.geometry.mode
    _, paper = P._plants(1, None, None)  # params left out: the paper's robot
    assert paper.params == rrr.RobotParams.paper() and paper.gear_ratio == 1.0
    given = rrr.make_plant("decoupled", OTHER)
    assert P._plants(1, given, rrr.RobotParams.paper())[1] is given  # params only for None


# -- _joint_space_voltages ----------------------------------------------------------------


@pytest.mark.parametrize("limits, atol", [
    (None, 1e-6),  # no limit active: the unconstrained least squares (to IPOPT's 1e-8)
    ({"v_max_V": 1.0, "i_max_A": 1e3, "omega_max_rad_s": 1e5}, 1e-4),  # +/- 1 V active
], ids=["free", "voltage-bound"])
def test_the_joint_space_qp_is_the_least_squares_fit_of_the_plants_inverse_kinematics(
        limits, atol):
    """On a robot, working mode and gear that are not the paper's (each enters the fit),
    case 2's disturbance known: the QP's voltages are the hand least-squares ones."""
    plant = rrr.make_plant("decoupled", OTHER, gear_ratio=2.0, mode=OTHER_MODE)
    sc, n = rrr.get_scenario(2), 5
    dt, x0, tau, ref = problem_data(sc, plant, n)
    lim = resolve_limits(limits, plant.params.motor, sc.control.v_max_V)
    V = P._joint_space_voltages(plant, sc, dt, n, x0, tau, lim, ref)
    theta_ref = np.unwrap(rrr.inverse_kinematics(ref, OTHER, OTHER_MODE), axis=0)
    mine = hand_joint_space_qp(OTHER.motor, 2.0, dt, x0, tau, theta_ref, lim["v_max_V"])
    if limits is not None:  # the bound is what shapes the fit
        assert np.sum(np.isclose(np.abs(mine), 1.0)) >= 3
    assert_allclose(V, mine, rtol=0, atol=atol)  # V


def test_the_joint_space_qp_is_none_when_it_has_no_solution():
    """A start at 10 A with a 6 A current limit: infeasible, so None (the caller falls
    back to a controller's run)."""
    plant = rrr.make_plant("decoupled")
    sc, n = rrr.get_scenario(1), 3
    dt, x0, tau, ref = problem_data(sc, plant, n)
    x0[6] = 10.0  # A
    lim = resolve_limits(None, plant.params.motor, 24.0)
    assert P._joint_space_voltages(plant, sc, dt, n, x0, tau, lim, ref) is None


# -- best_tracking: its errors ------------------------------------------------------------


@pytest.mark.parametrize("tol", [0.0, -0.05])
def test_a_non_positive_orientation_tolerance_is_refused_with_its_value(tol):
    with pytest.raises(rrr.ConfigError) as info:
        best_tracking(rrr.get_scenario(1).replace(duration_s=0.03), orientation_tol_rad=tol)
    assert str(info.value) == f"orientation_tol_rad = {tol!r}: must be positive"


def test_an_unknown_warm_start_is_refused_naming_the_choices():
    with pytest.raises(rrr.ConfigError) as info:
        best_tracking(rrr.get_scenario(1).replace(duration_s=0.03), warm_start="QP")
    assert str(info.value) == "warm_start = 'QP': choose from joint-space, NONSYNC"


# -- best_tracking: the plant, the orientation band ---------------------------------------


def test_the_bound_is_posed_on_the_given_plant_or_the_given_robot():
    sc = rrr.get_scenario(1).replace(duration_s=0.03)
    given = rrr.make_plant("decoupled", OTHER, gear_ratio=2.0)
    res = best_tracking(sc, plant=given)
    assert res.plant is given
    on_params = best_tracking(sc, params=OTHER)
    assert on_params.plant.params == OTHER
    # the played-back states are the given plant's: its gear turns the shafts twice as far
    assert_allclose(res.state[0, 0:3], 2.0 * rrr.inverse_kinematics(sc.initial_pose, OTHER),
                    rtol=1e-12)


def test_the_orientation_stays_within_its_tolerance_of_the_references():
    """A reference turned by 0.1 rad (and a start there): the platform's orientation stays
    within 0.02 rad of 0.1, not of -0.1."""
    sc = rrr.get_scenario(1).replace(duration_s=0.03, initial_pose=(0.5, 0.35, 0.1),
                                     trajectory=rrr.CircleTrajectory(phi_rad=0.1))
    res = best_tracking(sc, orientation_tol_rad=0.02)
    assert np.max(np.abs(res.pose[1:, 2] - 0.1)) <= 0.02 + 1e-8  # rad


# -- best_tracking: where the solver starts -----------------------------------------------


@pytest.fixture
def spies(monkeypatch):
    """Records of the QP's calls and results, the NONSYNC runs, and the guess handed to
    the solver (the originals still run)."""
    import rrr_analysis.simulation as simulation

    rec = {"qp": [], "simulate": [], "guess": []}
    qp, simulate, guess = P._joint_space_voltages, simulation.simulate, \
        ShootingProblem.initial_guess

    def qp_spy(*a):
        rec["qp"].append(qp(*a))
        return rec["qp"][-1]

    def simulate_spy(*a, **k):
        rec["simulate"].append(a)
        return simulate(*a, **k)

    def guess_spy(self, states, voltages, poses=None):
        rec["guess"].append((np.array(states), np.array(voltages),
                             None if poses is None else np.array(poses)))
        return guess(self, states, voltages, poses)

    monkeypatch.setattr(P, "_joint_space_voltages", qp_spy)
    monkeypatch.setattr(simulation, "simulate", simulate_spy)
    monkeypatch.setattr(ShootingProblem, "initial_guess", guess_spy)
    return rec


def mismatched_plant():
    """Case 4's true plant, built by hand: the paper's motor with J x 1.2, Kt x 0.8,
    Ra x 1.2."""
    m = rrr.RobotParams.paper().motor
    motor = dataclasses.replace(m, J=1.2 * m.J, Kt=0.8 * m.Kt, Ra=1.2 * m.Ra)
    return rrr.make_plant("decoupled", dataclasses.replace(rrr.RobotParams.paper(),
                                                           motor=motor))


def test_the_default_start_is_nonsync_on_the_true_plant_within_the_voltage_limit(spies):
    """Case 4 (mismatch, disturbance) under a 1 mV limit: the guess is the NONSYNC run on
    the true plant, its voltages clipped to +/- 1 mV, its poses, and the states those
    voltages give; no QP."""
    sc = rrr.get_scenario(4).replace(duration_s=0.05)
    true = mismatched_plant()
    best_tracking(sc, limits={"v_max_V": 1e-3})
    assert spies["qp"] == []
    run = rrr.simulate(sc.replace(mismatch=None), "NONSYNC", true)
    assert np.max(run.voltage) > 1e-3 and np.min(run.voltage) < -1e-3  # both sides clip
    (states, V, poses), = spies["guess"]
    assert_allclose(V, np.clip(run.voltage, -1e-3, 1e-3), rtol=0, atol=1e-12)
    assert poses is not None
    assert_allclose(poses, run.pose, rtol=0, atol=1e-12)
    dt, x0, tau, _ = problem_data(sc, true, len(V))
    assert_allclose(states, hand_rollout(true.params.motor, dt, x0, V, tau), rtol=1e-9,
                    atol=1e-12)


def assert_is_the_hand_joint_space_qp(V_qp, sc, n):
    """V_qp is the hand least-squares fit of the decoupled plant to the reference's inverse
    kinematics over n steps of ``sc``; returns the reference poses."""
    plant = rrr.make_plant("decoupled")
    dt, x0, tau, ref = problem_data(sc, plant, n)
    theta_ref = np.unwrap(rrr.inverse_kinematics(ref), axis=0)
    assert_allclose(V_qp, hand_joint_space_qp(plant.params.motor, 1.0, dt, x0, tau,
                                              theta_ref, 24.0), rtol=0, atol=1e-6)
    return ref


def test_the_joint_space_start_is_the_qp_and_the_reference_poses(spies):
    """warm_start='joint-space' on the decoupled plant: the QP once, no NONSYNC run, the
    QP's voltages (the hand least squares from the true start) and the reference's poses
    after the start's."""
    sc, n = rrr.get_scenario(2).replace(duration_s=0.05), 5
    best_tracking(sc, warm_start="joint-space")
    assert spies["simulate"] == []
    (V_qp,) = spies["qp"]
    ref = assert_is_the_hand_joint_space_qp(V_qp, sc, n)
    (states, V, poses), = spies["guess"]
    assert_allclose(V, V_qp, rtol=0, atol=0)
    assert poses is not None
    assert_allclose(poses, np.vstack([sc.initial_pose, ref[1:]]), rtol=0, atol=0)


def diverging(duration_s=0.1):
    """Case 1 with an SMC gain of 2000: NONSYNC diverges at 0.09 s."""
    return rrr.get_scenario(1).replace(duration_s=duration_s, **{"control.smc.K": 2000.0})


@pytest.fixture(scope="module")
def bound_from_the_qp():
    return best_tracking(diverging(), warm_start="joint-space")


def test_when_nonsync_diverges_the_start_is_the_joint_space_qp(spies, bound_from_the_qp):
    sc, n = diverging(), 10
    res = best_tracking(sc)
    assert len(spies["simulate"]) == 1  # NONSYNC tried, and diverged
    (V_qp,) = spies["qp"]
    assert_is_the_hand_joint_space_qp(V_qp, sc, n)
    assert res.cost == pytest.approx(bound_from_the_qp.cost, rel=1e-9)


def test_when_nonsync_diverges_and_the_qp_fails_the_start_is_zero_voltages(
        spies, monkeypatch, bound_from_the_qp):
    """The last resort: no voltage at all, the plant at rest where it starts; the solver
    still finds the bound."""
    monkeypatch.setattr(P, "_joint_space_voltages", lambda *a: spies["qp"].append(a))
    sc, n = diverging(), 10
    res = best_tracking(sc)
    assert len(spies["qp"]) == 1
    (states, V, poses), = spies["guess"]
    assert_allclose(V, np.zeros((n, 3)), rtol=0, atol=0)
    x0 = rrr.make_plant("decoupled").rest_state(sc.initial_pose)
    assert_allclose(states, np.tile(x0, (n + 1, 1)), rtol=0, atol=1e-15)  # no load torque
    assert res.cost == pytest.approx(bound_from_the_qp.cost, rel=1e-7)


def test_the_bound_on_the_multibody_plant_steps_with_the_scenarios_substeps():
    """16 RK4 substeps per 10 ms (not the default 20): the prediction is the playback's,
    which steps as the scenario says."""
    sc = rrr.get_scenario(3).replace(duration_s=0.02, substeps=16)
    res = best_tracking(sc)
    run = res.playback()
    assert np.max(np.abs(run.pose - res.pose)) < 1e-12  # m, rad
    assert_allclose(run.current, res.state[:, 6:9], rtol=0, atol=1e-9)  # A
