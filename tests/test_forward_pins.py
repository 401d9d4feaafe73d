"""The forward-kinematics functions against numpy references and hand-built robots.

The references: the pose that the circle-intersection inverse kinematics started from (every
forward solution must be one of the poses whose chains close, ``reference.residual``), the
dense sweep of the platform angle (``reference.forward_kinematics_dense``) for the number of
assemblies, and robots built by hand: one with three different links, platform joints and an
irregular base (so that no chain can stand in for another), one scaled down a hundredfold,
and one whose link-2 lines meet at a point while chain 1 is stretched (type III).
"""

import numpy as np
import pytest
from numpy.testing import assert_allclose
from reference import concurrent_link2_robot, forward_kinematics_dense, ik_circles, residual, rot

from rrr_analysis import kinematics as kin
from rrr_analysis.errors import ForwardKinematicsError
from rrr_analysis.kinematics import forward as fw
from rrr_analysis.params import Geometry, RobotParams

PAPER = RobotParams.paper()
HOME = np.array([0.5, 0.35, 0.0])
# three different chains, an asymmetric platform (c_1x != c_1y, c_1y != c_2y) and base
ODD = RobotParams(geometry=Geometry(
    base=((0.0, 0.0), (1.05, 0.05), (0.45, 0.9)), link1=(0.38, 0.42, 0.4),
    link2=(0.55, 0.6, 0.66), platform=((-0.15, -0.12), (0.19, -0.08), (0.02, 0.21))))
ODD_POSE = np.array([0.5, 0.33, 0.12])
# the paper's robot scaled by 1/100 (a 1 cm base): every polynomial coefficient is 1e-8 as large
SMALL = RobotParams(geometry=Geometry(
    base=tuple(tuple(0.01 * v for v in a) for a in PAPER.geometry.base),
    link1=tuple(0.01 * v for v in PAPER.geometry.link1),
    link2=tuple(0.01 * v for v in PAPER.geometry.link2),
    platform=tuple(tuple(0.01 * v for v in c) for c in PAPER.geometry.platform)))
THETA_SIX = np.array([1.60360446, -2.73067884, -2.0972948])  # six assemblies on PAPER
THETA_NONE = np.array([np.pi, 0.0, np.pi / 2])  # B1, B2 too far apart: no assembly
SHAPE_MESSAGE = r"^{} must have shape \(3,\) or \(N, 3\), got \(2,\)$"



def _distance(poses, pose):
    """Distance of each row of ``poses`` from ``pose``, with phi compared modulo 2 pi."""
    poses = np.atleast_2d(poses)
    return np.linalg.norm(poses[:, :2] - pose[:2], axis=1) + np.abs(
        np.angle(np.exp(1j * (poses[:, 2] - pose[2]))))


def _assert_assemblies(sols, params, theta, tol=1e-10):
    for p in sols:
        assert np.max(np.abs(residual(params, p, theta))) < tol, p


ODD_THETA = {mode: ik_circles(ODD_POSE, mode, ODD) for mode in [(1, 1, 1), (1, -1, 1), (-1, 1, -1)]}
DENSE = {mode: forward_kinematics_dense(ODD, th, n=2000) for mode, th in ODD_THETA.items()}


@pytest.mark.parametrize("mode", list(ODD_THETA))
def test_fk_all_of_a_robot_with_three_different_chains(mode):
    """Every assembly closes the loops of that robot, the IK's pose is one, and the count is
    that of the dense sweep."""
    theta = ODD_THETA[mode]
    assert_allclose(residual(ODD, ODD_POSE, theta), 0.0, atol=1e-12)
    sols = kin.forward_kinematics_all(theta, ODD)
    _assert_assemblies(sols, ODD, theta)
    assert np.min(_distance(sols, ODD_POSE)) < 1e-10
    assert len(sols) == len(DENSE[mode]) >= 2
    for p in DENSE[mode]:
        assert np.min(_distance(sols, p)) < 1e-8


@pytest.mark.parametrize("mode", list(ODD_THETA))
def test_candidates_are_assemblies_before_newton(mode):
    """The unit-circle roots of the platform-angle polynomial give, through C_1 = B_1 + l_12 u,
    one pose per assembly that already closes every loop (Newton only polishes them)."""
    theta = ODD_THETA[mode]
    cands = fw._fk_candidates(kin.model(ODD), theta)
    assert cands.shape == (len(DENSE[mode]), 3)
    _assert_assemblies(cands, ODD, theta, tol=1e-8)
    for p in DENSE[mode]:
        assert np.min(_distance(cands, p)) < 1e-6


def test_candidates_of_six_assemblies_and_of_none():
    km = kin.model(PAPER)
    cands = fw._fk_candidates(km, THETA_SIX)
    assert cands.shape == (6, 3)
    _assert_assemblies(cands, PAPER, THETA_SIX, tol=1e-8)
    assert fw._fk_candidates(km, THETA_NONE).shape == (0, 3)


def test_platform_angle_roots_solve_the_loop_closure_of_the_robot():
    """On the unit circle, P(z) = z^4 F(phi) vanishes where the three loops close: each root's
    phi carries an assembly of the dense sweep, and no other phi does."""
    theta = ODD_THETA[(1, 1, 1)]
    _, roots = fw._platform_angle_polynomial(kin.model(ODD), theta)
    phi = np.sort(np.angle(roots[np.abs(np.abs(roots) - 1) < 1e-6]))
    assert_allclose(phi, np.sort(DENSE[(1, 1, 1)][:, 2]), atol=1e-7)


def test_fk_all_of_a_robot_one_hundredth_the_size():
    """The polynomial is normalized by its largest coefficient before its negligible leading
    terms are dropped, so a small robot keeps its assemblies: those of the paper's robot,
    scaled."""
    theta = kin.inverse_kinematics(HOME)
    big = kin.forward_kinematics_all(theta)
    small = kin.forward_kinematics_all(theta, SMALL)
    assert small.shape == big.shape == (2, 3)
    _assert_assemblies(small, SMALL, theta, tol=1e-14)
    assert_allclose(small, big * [0.01, 0.01, 1.0], atol=1e-10)


def test_fk_all_of_a_batch_gives_each_row_its_list():
    """A row without assemblies gives an empty (0, 3) array and the next rows still come."""
    home_theta = kin.inverse_kinematics(HOME)
    out = kin.forward_kinematics_all(np.array([THETA_NONE, home_theta, THETA_SIX]))
    assert isinstance(out, list) and len(out) == 3
    assert out[0].shape == (0, 3)
    assert np.min(_distance(out[1], HOME)) < 1e-10
    assert out[2].shape == (6, 3)
    _assert_assemblies(out[2], PAPER, THETA_SIX)
    assert kin.forward_kinematics_all(THETA_NONE).shape == (0, 3)


def test_fk_and_fk_rows_use_the_robot_given():
    theta = ODD_THETA[(1, 1, 1)]
    guess = ODD_POSE + [0.01, -0.01, 0.03]
    assert_allclose(kin.forward_kinematics(theta, guess, ODD), ODD_POSE, atol=1e-10)
    pose, ok = kin.forward_kinematics_rows(np.array([theta, theta]), np.array([guess, guess]),
                                           ODD)
    assert ok.tolist() == [True, True]
    assert_allclose(pose, [ODD_POSE, ODD_POSE], atol=1e-10)


def test_fk_by_default_runs_newton_to_convergence_from_a_far_guess():
    """The rootfinder iterates until the residual is met, where a fixed number of Newton steps
    would not be enough from this guess (0.3 m and 0.5 rad away)."""
    theta = ik_circles(HOME, (1, 1, 1), PAPER)
    pose = kin.forward_kinematics(theta, [0.79, 0.32, -0.54])
    assert_allclose(pose, HOME, atol=1e-10)


@pytest.mark.parametrize("call, name", [
    (lambda bad: kin.forward_kinematics(bad, HOME), "theta"),
    (lambda bad: kin.forward_kinematics(np.zeros(3), bad), "guess"),
    (lambda bad: kin.forward_kinematics_all(bad), "theta"),
    (lambda bad: kin.forward_kinematics_rows(bad, HOME), "theta"),
    (lambda bad: kin.forward_kinematics_rows(np.zeros(3), bad), "guess"),
    (lambda bad: kin.classify_pose(bad), "pose"),
    (lambda bad: kin.working_mode(bad, np.zeros(3)), "pose"),
    (lambda bad: kin.working_mode(HOME, bad), "theta"),
])
def test_a_badly_shaped_argument_is_named(call, name):
    with pytest.raises(ValueError, match=SHAPE_MESSAGE.format(name)):
        call([0.5, 0.35])


def _type_III_robot():
    """A robot whose link-2 lines meet at Q (det A = 0) with chain 1 stretched (det B = 0)."""
    pose, robot, theta = concurrent_link2_robot(stretched=(0,))
    return pose, robot, tuple(kin.working_mode(pose, theta, robot))


def test_classify_pose_names_each_class_exactly():
    pose3, robot3, mode3 = _type_III_robot()
    C1 = pose3[:2] + rot(pose3[2]) @ robot3.geometry.platform_array[0]
    assert np.linalg.norm(C1 - robot3.geometry.base_array[0]) == pytest.approx(1.0)  # l1 + l2
    single = kin.classify_pose(pose3, robot3, mode3)
    assert type(single) is str and single == "type III"
    assert type(kin.classify_pose(HOME)) is str and kin.classify_pose(HOME) == "regular"
    assert kin.classify_pose([2.0, 0.3, 0.0]) == "unreachable"
    batch = kin.classify_pose([HOME, [2.0, 0.3, 0.0]])
    assert isinstance(batch, np.ndarray) and batch.tolist() == ["regular", "unreachable"]


def test_dedupe_merges_repeats_and_sorts_by_phi():
    """Poses closer than 1e-7 (|dP| + L |d phi|, phi modulo 2 pi) are one; the rest are kept,
    sorted by phi."""
    L = PAPER.geometry.characteristic_length_m
    p = np.array([0.5, 0.35, 0.7])
    q = np.array([0.47, 0.37, -1.06])
    edge = np.array([0.3, 0.2, np.pi - 1e-12])
    same_xy = p + [0.0, 0.0, 1e-3]  # another assembly at the same point, turned
    poses = np.array([p, edge, q, p + [1e-9, -1e-9, 0.0], p, same_xy,
                      [0.3, 0.2, -np.pi + 1e-12]])
    kept = fw._dedupe(poses, L)
    assert_allclose(kept, [q, p, same_xy, edge], atol=0)
    assert fw._dedupe(np.empty((0, 3)), L).shape == (0, 3)


MODES = [(a, b, c) for a in (1, -1) for b in (1, -1) for c in (1, -1)]


@pytest.mark.parametrize("pose", [ODD_POSE, np.array([0.48, 0.36, -0.45]),
                                  np.array([0.699, 0.131, 0.521])])
def test_working_mode_gives_back_the_mode_of_every_assembly_of_a_turned_platform(pose):
    """All eight modes of the robot with three different chains, its platform turned (so the
    platform joints' x and y enter both coordinates of C_i), single and as one batch.  At
    the last pose chain 2 is nearly stretched: an error in C_2 puts its elbow on the other
    side of the line A_2 -> C_2."""
    thetas = np.array([ik_circles(pose, mode, ODD) for mode in MODES])
    assert np.all(np.isfinite(thetas))
    for mode, theta in zip(MODES, thetas, strict=True):
        got = kin.working_mode(pose, theta, ODD)
        assert got.shape == (3,) and tuple(got.tolist()) == mode
    batch = kin.working_mode(np.broadcast_to(pose, thetas.shape), thetas, ODD)
    assert batch.tolist() == [list(m) for m in MODES]


def test_working_mode_broadcasts_one_pose_or_one_theta_to_the_rows_of_the_other():
    thetas = np.array([ik_circles(ODD_POSE, mode, ODD) for mode in MODES[:3]])
    one_pose = kin.working_mode(ODD_POSE, thetas, ODD)
    assert one_pose.shape == (3, 3) and one_pose.tolist() == [list(m) for m in MODES[:3]]
    one_theta = kin.working_mode(np.array([ODD_POSE, ODD_POSE]), thetas[1], ODD)
    assert one_theta.tolist() == [list(MODES[1])] * 2


def test_working_mode_of_an_elbow_on_the_line_a_to_c_is_plus_one():
    """Chain 1 stretched along the x axis (A_1, B_1 and C_1 on y = 0 exactly, theta_1 = 0):
    the elbow is neither left nor right of A_1 -> C_1, and the tie is +1, as documented."""
    c1 = PAPER.geometry.platform_array[0]
    pose = np.array([1.0 - c1[0], -c1[1], 0.0])
    assert pose[1] + c1[1] == 0.0  # C_1 exactly on the x axis
    for mode in [(1, 1, 1), (-1, -1, -1)]:
        theta = ik_circles(pose, mode, PAPER)
        theta[0] = 0.0
        assert_allclose(residual(PAPER, pose, theta), 0.0, atol=1e-12)
        assert kin.working_mode(pose, theta).tolist() == [1, *mode[1:]]


GOOD = ik_circles(HOME, (1, 1, 1), PAPER)
NEAR = HOME + [0.02, -0.02, 0.05]


def test_a_single_failure_names_theta_and_guess_and_no_row():
    with pytest.raises(ForwardKinematicsError) as err:
        kin.forward_kinematics(THETA_NONE, NEAR)
    message = str(err.value)
    assert err.value.index is None
    assert message.startswith(f"forward kinematics did not converge for theta = "
                              f"{THETA_NONE.tolist()} from guess {NEAR.tolist()}: ")
    assert message.endswith(f" m^2 > {kin.FK_RESIDUAL_TOL:g}")


@pytest.mark.parametrize("one_guess", [True, False])
def test_a_failing_row_of_a_batch_is_named_with_its_guess(one_guess):
    """Row 2 of three fails: the error names row 2, its theta and the guess it started from
    (the one guess, or row 2 of three distinct guesses)."""
    thetas = np.array([GOOD, GOOD, THETA_NONE])
    guesses = NEAR if one_guess else np.array([NEAR, HOME, NEAR + [0.01, 0.0, 0.0]])
    with pytest.raises(ForwardKinematicsError) as err:
        kin.forward_kinematics(thetas, guesses)
    row_guess = NEAR if one_guess else guesses[2]
    assert err.value.index == 2
    assert f"theta = {THETA_NONE.tolist()} from guess {row_guess.tolist()}: " in str(err.value)
    assert str(err.value).endswith(" (row 2)")


def test_a_batch_of_thetas_from_one_guess_gives_a_row_each():
    thetas = np.array([GOOD, ik_circles(HOME + [0.01, 0.0, 0.0], (1, 1, 1), PAPER)])
    pose = kin.forward_kinematics(thetas, NEAR)
    assert_allclose(pose, [HOME, HOME + [0.01, 0.0, 0.0]], atol=1e-10)
    assert_allclose(kin.forward_kinematics(GOOD, np.array([NEAR])), [HOME], atol=1e-10)


@pytest.mark.parametrize("compiled", [True, False])
def test_a_guess_from_which_newton_overflows_is_not_converged(compiled):
    """From x = 1e200 the squared distances overflow and Newton's pose is NaN: that row is
    reported as not converged (residual inf) and the others are solved."""
    far = [1e200, 0.3, 0.0]
    with pytest.raises(ForwardKinematicsError, match=r"residual inf m\^2 > .* \(row 1\)$"):
        kin.forward_kinematics(np.array([GOOD, GOOD]), np.array([NEAR, far]), compiled=compiled)
    pose, ok = kin.forward_kinematics_rows(np.array([GOOD, GOOD]), np.array([NEAR, far]))
    assert ok.tolist() == [True, False]
    assert_allclose(pose[0], HOME, atol=1e-10)


def test_the_default_forward_kinematics_compiles_nothing(monkeypatch):
    """``compiled=False`` is the rootfinder and the residual as CasADi evaluates them: no C
    compiler is needed (``BatchEvaluator.compiled`` is made to fail)."""
    from rrr_analysis.kinematics.batch import BatchEvaluator

    def no_compiler(self, f):
        raise AssertionError(f"compiled {f.name()}")

    monkeypatch.setattr(BatchEvaluator, "compiled", no_compiler)
    assert_allclose(kin.forward_kinematics(GOOD, NEAR), HOME, atol=1e-10)
    with pytest.raises(AssertionError, match="compiled"):
        kin.forward_kinematics(GOOD, NEAR, compiled=True)
