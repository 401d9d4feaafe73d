"""The simulator's divergence paths other than the forward kinematics' failure: a state that
becomes non-finite, a law voltage that does, a platform that leaves the workspace (the
multibody plant's measured pose) and joint angles that assemble only in another working
mode (the decoupled plant's forward kinematics).  Each run is provoked cheaply (a load
torque kick at a chosen period, a short run), diverges with the right reason at the right
sample, carries the run up to the sample before, and the compiled loop says the same as the
step-by-step one."""

import re
import warnings

import numpy as np
import pytest
from numpy.testing import assert_array_equal
from scipy.linalg import expm

import rrr_analysis as rrr
from rrr_analysis import kinematics as kin
from rrr_analysis.params import RobotParams
from rrr_analysis.scenarios import get_scenario
from rrr_analysis.trajectories import QuinticTrajectory

PAPER = RobotParams.paper()
DT = 0.01
ENGINES = ("auto", "python")


class Kick:
    """A load torque ``tau`` (3,) [N m] over the one control period ``k0``, zero elsewhere."""

    def __init__(self, tau, k0):
        self.tau, self.k0 = np.asarray(tau, dtype=float), k0

    def torques(self, t, rng):
        out = np.zeros((len(t), 3))
        if self.k0 < len(t):
            out[self.k0] = self.tau
        return out


def _diverge(scenario, engine, law="NONSYNC"):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # the overflows are the point
        with pytest.raises(rrr.SimulationDivergedError) as info:
            rrr.simulate(scenario, law, engine=engine)
    return info.value


def _check_truncated(err, scenario, k):
    """Diverged at sample k: its time, and the partial run is the run's samples 0 .. k - 1
    (with the voltages decided at each of them), exactly those of a run stopped there."""
    assert err.time_s == pytest.approx(k * DT, abs=1e-12)
    part = err.partial
    assert part is not None and len(part.t) == k and len(part.voltage) == k
    short = rrr.simulate(scenario.replace(duration_s=(k - 1) * DT), "NONSYNC",
                         engine="python")
    for name in ("t", "theta", "omega_m", "current", "pose"):
        assert_array_equal(getattr(part, name), getattr(short, name), err_msg=name)
    for name in ("voltage", "voltage_track", "saturated", "disturbance"):
        assert_array_equal(getattr(part, name)[:k - 1], getattr(short, name), err_msg=name)
    assert np.all(np.isfinite(part.theta)) and np.all(np.isfinite(part.pose))


def _same_partials(errors):
    """The compiled loop's error is the Python steps': words, time and the partial run."""
    a, b = errors
    assert str(a) == str(b)
    for name in a.partial._ARRAYS:
        assert_array_equal(getattr(a.partial, name), getattr(b.partial, name), err_msg=name)


def _motor_zoh_by_hand(dt):
    """One motor of eqs. (5)-(6), x = (theta, omega, i), u = (V, tau_L), discretized with
    the matrix exponential of the augmented system."""
    m = PAPER.motor
    A = np.array([[0, 1, 0], [0, -m.b / m.J, m.Kt / m.J], [0, -m.Kb / m.La, -m.Ra / m.La]])
    B = np.array([[0, 0], [0, -1 / m.J], [1 / m.La, 0]])
    M = expm(np.block([[A, B], [np.zeros((2, 5))]]) * dt)
    return M[:3, :3], M[:3, 3:]


# -- a non-finite state ---------------------------------------------------------------------------

K0 = 5  # the kick's period: the state after it, sample K0 + 1, is the first to see it


@pytest.mark.parametrize("motor", [1, 2])
def test_a_non_finite_state_is_named_at_the_first_sample_it_appears(motor):
    """A load torque of 1e307 N m on one motor for one period overflows that motor's speed
    (its ZOH gain from torque to speed is about 110 rad/s per N m) but not its angle (about
    1 rad per N m): the first non-finite state, in the state order, is omega_m<motor>."""
    _, Bd = _motor_zoh_by_hand(DT)
    tau = np.zeros(3)
    tau[motor - 1] = 1e307
    with np.errstate(over="ignore"):
        jump = Bd[:, 1] * 1e307  # theta, omega, i of that motor after the period (from rest)
    assert np.isfinite(jump[0]) and not np.isfinite(jump[1])
    want = f"state omega_m{motor} = {float(np.sign(Bd[1, 1]) * np.inf)!r}"
    sc = get_scenario(1).replace(disturbance=Kick(tau, K0), duration_s=0.2)
    errors = [_diverge(sc, engine) for engine in ENGINES]
    for err in errors:
        assert err.where == want
        _check_truncated(err, sc, K0 + 1)
    _same_partials(errors)


def test_a_nan_voltage_of_the_law_stops_the_run_in_both_loops_alike():
    """4.5e305 N m leaves the state finite (speed about -5e307 rad/s) but the SMC's
    bracket of eq. (12) is then (alpha - C) omega + K sigma = -inf + inf: the law returns
    NaN on motor 3 at sample K0 + 1, a divergence of the law there, not a saturated voltage
    the run goes on with."""
    sc = get_scenario(1).replace(disturbance=Kick([0.0, 0.0, 4.5e305], K0), duration_s=0.2)
    errors = [_diverge(sc, engine) for engine in ENGINES]
    for err in errors:
        assert re.fullmatch(r"the law 'NONSYNC' returned the voltage \[[-+0-9.e]+, "
                            r"[-+0-9.e]+, nan\] V", err.where), err.where
        _check_truncated(err, sc, K0 + 1)
    _same_partials(errors)


# -- leaving the workspace (the multibody plant) --------------------------------------------

HOME = (0.5, 0.35, 0.0)


def _margins_by_hand(pose):
    """Reach margin of each chain, min(d - |l1 - l2|, l1 + l2 - d), d = |C_i - A_i|."""
    g = PAPER.geometry
    A, c = np.asarray(g.base), np.asarray(g.platform)
    l1, l2 = np.asarray(g.link1), np.asarray(g.link2)
    x, y, phi = pose
    R = np.array([[np.cos(phi), -np.sin(phi)], [np.sin(phi), np.cos(phi)]])
    d = np.linalg.norm(np.array([x, y]) + c @ R.T - A, axis=1)
    return np.minimum(d - np.abs(l1 - l2), l1 + l2 - d)


def test_a_platform_that_leaves_the_workspace_is_named_with_its_chain():
    """The multibody plant held at rest at HOME (a still reference there), then a 40 N m
    kick over period 3 with one RK4 step per period (``substeps`` = 1): the pose after it
    is finite but out of chain 1's reach; the divergence is at sample 4, names that pose
    and the chain whose margin is negative, by the geometry."""
    still = QuinticTrajectory(HOME, HOME, 1.0)
    sc = get_scenario(3).replace(trajectory=still, initial_pose=list(HOME), substeps=1,
                                 duration_s=0.1, disturbance=Kick([-38.3, -18.9, 1.25], 3))
    errors = [_diverge(sc, engine) for engine in ENGINES]
    for err in errors:
        m = re.fullmatch(r"platform pose \[(.*)\] left the workspace \(chain (\d)\)", err.where)
        assert m, err.where
        pose = np.array([float(v) for v in m.group(1).split(",")])
        margins = _margins_by_hand(pose)
        assert np.all(np.isfinite(pose)) and margins.min() < -0.01
        assert int(m.group(2)) == int(np.argmin(margins)) + 1
        assert err.time_s == pytest.approx(4 * DT, abs=1e-12)
        part = err.partial
        assert len(part.t) == 4 and len(part.voltage) == 4
        assert all(_margins_by_hand(p).min() > 0 for p in part.pose)  # inside until then
        assert_array_equal(part.pose[:4], np.tile(part.pose[0], (4, 1)))  # at rest: kick last
    _same_partials(errors)


# -- another working mode (the decoupled plant) ----------------------------------------------

def _near_full_reach(d):
    """A pose at phi = 0 whose chain 1 spans d (of the full reach 1 m) towards 45 deg."""
    c1 = np.asarray(PAPER.geometry.platform[0])
    return tuple((d * np.array([np.sqrt(0.5), np.sqrt(0.5)]) - c1).tolist() + [0.0])


def _modes_by_hand(pose, theta):
    """mode_i = +1 when theta_i = atan2(C_i - A_i) + acos(...) (the elbow left of A_i C_i):
    the sign of theta_i - atan2(C_i - A_i), wrapped."""
    g = PAPER.geometry
    A, c = np.asarray(g.base), np.asarray(g.platform)
    x, y, phi = pose
    R = np.array([[np.cos(phi), -np.sin(phi)], [np.sin(phi), np.cos(phi)]])
    C = np.array([x, y]) + c @ R.T
    rel = np.angle(np.exp(1j * (theta - np.arctan2(C[:, 1] - A[:, 1], C[:, 0] - A[:, 0]))))
    return np.sign(rel).astype(int)


class _Spy(rrr.PaperLaw):
    """NONSYNC that keeps the joint angles it measures (the Python loop)."""

    def __init__(self):
        super().__init__("NONSYNC")
        self.seen = []

    def step(self, k, t, reference, measurement):
        self.seen.append(np.array(measurement.theta_m))
        return super().step(k, t, reference, measurement)


def test_joint_angles_that_assemble_only_in_another_working_mode_are_named():
    """Chain 1 nearly stretched (0.999 of its reach), a still reference, a 0.03 N m kick on
    motor 1 over period 2: the joint angles measured at sample 4 assemble (near the
    reference) only with chain 1's elbow flipped, by the geometry; every sample before is
    in the plant's mode (1, 1, 1)."""
    pose0 = _near_full_reach(0.999)
    still = QuinticTrajectory(pose0, pose0, 1.0)
    sc = get_scenario(1).replace(trajectory=still, initial_pose=list(pose0), duration_s=0.2,
                                 disturbance=Kick([0.03, 0.0, 0.0], 2))
    errors = [_diverge(sc, engine) for engine in ENGINES]
    for err in errors:
        assert err.where == ("the measured joint angles assemble only in working mode "
                             "[-1, 1, 1], not [1, 1, 1]")
        _check_truncated(err, sc, 4)
        part = err.partial
        for p, th in zip(part.pose, part.theta, strict=True):
            assert_array_equal(_modes_by_hand(p, th), [1, 1, 1])
            assert np.max(np.abs(kin.loop_closure(p, th))) < 1e-12
    _same_partials(errors)
    # the angles of sample 4, and the assembly near the reference they give
    spy = _Spy()
    with pytest.raises(rrr.SimulationDivergedError):
        rrr.simulate(sc, spy, engine="python")
    theta4 = spy.seen[4]
    pose4 = kin.forward_kinematics(theta4, np.array(pose0), PAPER)
    assert np.max(np.abs(kin.loop_closure(pose4, theta4))) < 1e-12
    assert np.linalg.norm(pose4[:2] - pose0[:2]) < 0.05
    assert_array_equal(_modes_by_hand(pose4, theta4), [-1, 1, 1])
