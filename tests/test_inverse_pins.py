"""The inverse-kinematics functions against numpy references and hand-built poses.

The references: the elbow as a circle intersection (the working mode: +1 when B_i lies left
of the line A_i -> C_i), finite differences of that pose -> angle map, the loop-closure
residual of ``reference.residual`` and its finite differences, the Jacobian rows written out
from the geometry, ``np.linalg.cond`` and determinants recomputed from them; poses built so
that a chain is stretched to a known elbow angle or every link 2 is parallel.
"""

import re
import warnings

import numpy as np
import pytest
from numpy.testing import assert_allclose
from reference import ik_circles, residual, rot

from rrr_analysis import kinematics as kin
from rrr_analysis.errors import SingularPoseError, UnreachablePoseError
from rrr_analysis.params import Geometry, RobotParams

PAPER = RobotParams.paper()
HOME = np.array([0.5, 0.35, 0.0])
FAR = np.array([2.0, 0.3, 0.0])  # |C1 - A1| > l1 + l2: chain 1 cannot reach
SHAPE_MESSAGE = r"^{} must have shape \(3,\) or \(N, 3\), got \(2,\)$"
TYPE_I_MESSAGE = ("pose {}: chain {} is stretched or folded (type I singularity), "
                  "J = -B^-1 A is unbounded")


def _e(angle):
    return np.array([np.cos(angle), np.sin(angle)])



def _wrapped(a):
    return np.angle(np.exp(1j * a))


def _central_jac(f, x, h=1e-6, diff=lambda a, b: a - b):
    cols = []
    for k in range(len(x)):
        e = np.zeros(len(x))
        e[k] = h
        cols.append(diff(f(x + e), f(x - e)) / (2 * h))
    return np.array(cols).T


def _angle_jac(pose, mode=(1, 1, 1)):
    """d theta / d pose by central differences of the circle-intersection IK."""
    return _central_jac(lambda p: ik_circles(p, mode), pose, diff=lambda a, b: _wrapped(a - b))


def _rows_by_hand(pose, theta, params=PAPER):
    """Rows of A and the diagonal of B of the residual |C - B|^2 - l2^2, written out."""
    g = params.geometry
    R, dR = rot(pose[2]), rot(pose[2] + np.pi / 2)  # dR/dphi = R(phi + pi/2)
    A, b = np.empty((3, 3)), np.empty(3)
    for i in range(3):
        C = pose[:2] + R @ g.platform_array[i]
        B = g.base_array[i] + g.link1[i] * _e(theta[i])
        A[i] = 2 * (C - B) @ np.column_stack([np.eye(2), dR @ g.platform_array[i]])
        b[i] = -2 * (C - B) @ (g.link1[i] * _e(theta[i] + np.pi / 2))
    return A, b


def _with_elbow(chain, theta_c, varphi, phi=0.0):
    """A pose whose chain ``chain`` has actuated angle theta_c and elbow angle varphi
    (link 2 at theta_c + varphi), with the other chains from the reference IK."""
    g = PAPER.geometry
    C = (g.base_array[chain] + g.link1[chain] * _e(theta_c)
         + g.link2[chain] * _e(theta_c + varphi))
    pose = np.array([*(C - rot(phi) @ g.platform_array[chain]), phi])
    theta = ik_circles(pose, chains=[i for i in range(3) if i != chain])
    theta[chain] = theta_c
    assert_allclose(residual(PAPER, pose, theta), 0.0, atol=1e-14)
    return pose, theta


def _stretched_along_x():
    """Chain 1 stretched along the base x axis: C1 = A1 + (l1 + l2, 0) = (1, 0) exactly."""
    c1 = PAPER.geometry.platform_array[0]
    pose = np.array([1.0 - c1[0], -c1[1], 0.0])
    assert pose[0] + c1[0] == 1.0 and pose[1] + c1[1] == 0.0
    assert PAPER.geometry.link1[0] + PAPER.geometry.link2[0] == 1.0
    return pose


# -- argument names in the messages ------------------------------------------------------------

THETA_HOME = ik_circles(HOME)
BAD = [0.5, 0.35]


@pytest.mark.parametrize("name, call", [
    ("pose", lambda: kin.loop_closure(BAD, THETA_HOME)),
    ("theta", lambda: kin.loop_closure(HOME, BAD)),
    ("pose", lambda: kin.jacobians(BAD, THETA_HOME)),
    ("theta", lambda: kin.jacobians(HOME, BAD)),
    ("pose", lambda: kin.singularity_measures(BAD)),
    ("pose", lambda: kin.actuator_trajectory(BAD, np.zeros(3), np.zeros(3))),
    ("pose", lambda: kin.inverse_kinematics_full(BAD)),
], ids=["loop_closure-pose", "loop_closure-theta", "jacobians-pose", "jacobians-theta",
        "singularity_measures", "actuator_trajectory", "inverse_kinematics_full"])
def test_a_misshapen_argument_is_named_in_the_message(name, call):
    with pytest.raises(ValueError, match=SHAPE_MESSAGE.format(name)):
        call()


# -- inverse_kinematics_full ---------------------------------------------------------------------


@pytest.mark.parametrize("mode", [(1, 1, 1), (1, -1, 1), (-1, 1, -1)])
def test_every_field_of_the_full_solution_is_the_geometry_of_its_pose_and_mode(mode):
    """theta from the circle intersection; link 2's absolute direction B -> C, the distance
    |C - A| and the mode recomputed from the points, for one pose and for a batch of two."""
    g = PAPER.geometry
    poses = np.array([HOME, [0.53, 0.33, 0.1]])
    for pose, single in ((poses[0], True), (poses, False)):
        ik = kin.inverse_kinematics_full(pose, mode=mode)
        assert ik.mode == mode and all(type(v) is int for v in ik.mode)
        rows = np.atleast_2d(pose)
        fields = (ik.theta, ik.link2_absolute, ik.distance_m)
        assert all(f.shape == ((3,) if single else (2, 3)) for f in fields)
        for k, p in enumerate(rows):
            theta = ik_circles(p, mode)
            C = np.array([p[:2] + rot(p[2]) @ g.platform_array[i] for i in range(3)])
            B = g.base_array + np.array(g.link1)[:, None] * np.column_stack([np.cos(theta),
                                                                   np.sin(theta)])
            want = {"theta": theta,
                    "link2_absolute": np.arctan2(C[:, 1] - B[:, 1], C[:, 0] - B[:, 0]),
                    "distance_m": np.linalg.norm(C - g.base_array, axis=1)}
            for name, got in zip(want, fields, strict=True):
                got = got if single else got[k]
                assert_allclose(_wrapped(got - want[name]), 0, atol=1e-9, err_msg=name)


# -- jacobians ---------------------------------------------------------------------------------


def test_jacobians_of_one_pose_and_several_angles_are_a_batch():
    """One pose with two rows of angles (the two elbows of chain 2), and two poses with one
    row: each a batch of (2, 3, 3), row k the finite differences of the residual at row k."""
    thetas = np.array([ik_circles(HOME, (1, 1, 1)), ik_circles(HOME, (1, -1, 1))])
    A, B = kin.jacobians(HOME, thetas)
    assert A.shape == B.shape == (2, 3, 3)
    for k, th in enumerate(thetas):
        assert_allclose(A[k], _central_jac(lambda p, th=th: residual(PAPER, p, th), HOME),
                        rtol=1e-7, atol=1e-9)
        assert_allclose(B[k], _central_jac(lambda t: residual(PAPER, HOME, t), th),
                        rtol=1e-7, atol=1e-9)
    poses = np.array([HOME, HOME])
    A, B = kin.jacobians(poses, thetas[0])
    assert A.shape == B.shape == (2, 3, 3)
    assert_allclose(A[1], _central_jac(lambda p: residual(PAPER, p, thetas[0]), HOME),
                    rtol=1e-7, atol=1e-9)


# -- actuator_trajectory -----------------------------------------------------------------------


def test_actuator_trajectory_follows_the_mode_it_is_given():
    """Chain 2's elbow flipped: theta, theta' and theta'' of the circle-intersection IK in that
    mode, by central differences along pose(t) = pose + v t + a t^2 / 2."""
    mode = (1, -1, 1)
    v, a = np.array([0.1, -0.05, 0.3]), np.array([0.2, 0.1, -0.5])
    theta, theta_dot, theta_ddot = kin.actuator_trajectory(HOME, v, a, PAPER, mode)
    assert_allclose(_wrapped(theta[0] - ik_circles(HOME, mode)), 0.0, atol=1e-12)
    assert abs(_wrapped(ik_circles(HOME, mode)[1] - ik_circles(HOME)[1])) > 1.0  # a different elbow
    h = 1e-6
    dot = _wrapped(ik_circles(HOME + h * v, mode) - ik_circles(HOME - h * v, mode)) / (2 * h)
    assert_allclose(theta_dot[0], dot, rtol=1e-6, atol=1e-9)
    h = 1e-4
    ahead = ik_circles(HOME + h * v + h**2 / 2 * a, mode)
    back = ik_circles(HOME - h * v + h**2 / 2 * a, mode)
    here = ik_circles(HOME, mode)
    ddot = (_wrapped(ahead - here) + _wrapped(back - here)) / h**2
    assert_allclose(theta_ddot[0], ddot, rtol=1e-5, atol=1e-6)


def test_actuator_trajectory_refuses_an_unreachable_sample_by_its_row():
    poses = np.array([HOME, HOME + [0.01, 0.0, 0.0], FAR])
    with pytest.raises(UnreachablePoseError) as err:
        kin.actuator_trajectory(poses, np.zeros((3, 3)), np.zeros((3, 3)), PAPER)
    assert err.value.index == 2 and err.value.chain == 1
    assert err.value.distance_m == pytest.approx(np.linalg.norm(
        FAR[:2] + PAPER.geometry.platform_array[0] - PAPER.geometry.base_array[0]))


def test_actuator_trajectory_compiles_only_when_asked(monkeypatch):
    """compiled=False (the default) evaluates the CasADi Function; compiled=True asks the
    model's evaluator for its native copy (here handed back uncompiled, to stay fast)."""
    km = kin.model(PAPER)
    asked = []

    def spy(f):
        asked.append(f)
        return f

    monkeypatch.setattr(km.batch, "compiled", spy)
    args = (HOME, np.zeros(3), np.zeros(3), PAPER)
    kin.actuator_trajectory(*args)
    kin.actuator_trajectory(*args, compiled=False)
    assert asked == []
    theta, _, _ = kin.actuator_trajectory(*args, compiled=True)
    assert asked == [km.ik_rates]
    assert_allclose(_wrapped(theta[0] - THETA_HOME), 0.0, atol=1e-12)


# -- singularity_measures ----------------------------------------------------------------------


def test_singularity_measures_refuse_an_unreachable_pose_by_its_row():
    with pytest.raises(UnreachablePoseError) as err:
        kin.singularity_measures(FAR)
    assert err.value.index is None and err.value.chain == 1
    with pytest.raises(UnreachablePoseError) as err:
        kin.singularity_measures(np.array([HOME, HOME, FAR]))
    assert err.value.index == 2 and err.value.chain == 1


def test_singularity_measures_of_one_pose_are_scalars_of_the_hand_formulas():
    pose = np.array([0.47, 0.31, 0.15])
    g = PAPER.geometry
    L = float(np.mean(np.hypot(g.platform_array[:, 0], g.platform_array[:, 1])))
    theta = ik_circles(pose)
    A, b = _rows_by_hand(pose, theta)
    assert_allclose(A, _central_jac(lambda p: residual(PAPER, p, theta), pose), rtol=1e-7)
    l1, l2 = np.array(g.link1), np.array(g.link2)
    m = kin.singularity_measures(pose)
    for value in (m.det_A, m.det_B, m.det_A_normalized, m.det_B_normalized,
                  m.condition_number, m.dexterity):
        assert np.ndim(value) == 0
    assert m.characteristic_length_m == pytest.approx(L, rel=1e-15)
    assert_allclose(m.det_A, np.linalg.det(A), rtol=1e-10)
    assert_allclose(m.det_B, np.prod(b), rtol=1e-10)
    H = np.diag([1, 1, 1 / L])
    assert_allclose(m.det_A_normalized, np.linalg.det(np.diag(1 / (2 * l2)) @ A @ H),
                    rtol=1e-10)
    assert_allclose(m.det_B_normalized, np.prod(b / (2 * l1 * l2)), rtol=1e-10)
    assert_allclose(m.condition_number, np.linalg.cond(_angle_jac(pose) @ H), rtol=1e-6)


def test_condition_number_where_the_smallest_singular_value_is_below_one():
    """Near a type II pose J's least singular value drops below 1: the ratio is still
    sigma_max / sigma_min, finite, for that pose alone and within a batch."""
    pose = np.array([0.76, 0.57, 0.25])
    H = np.diag([1, 1, 1 / PAPER.geometry.characteristic_length_m])
    s = np.linalg.svd(_angle_jac(pose) @ H, compute_uv=False)
    assert s[-1] < 0.5
    assert_allclose(kin.singularity_measures(pose).condition_number, s[0] / s[-1], rtol=1e-5)
    both = kin.singularity_measures(np.array([HOME, pose])).condition_number
    assert_allclose(both, [np.linalg.cond(_angle_jac(HOME) @ H), s[0] / s[-1]], rtol=1e-5)


def test_a_stretched_chain_gives_an_infinite_condition_number_without_warnings():
    """Chain 1 stretched exactly along the x axis: theta_1 = 0, link 2 horizontal, so B_11
    and A's y entry of row 1 are both exactly 0 (0/0 in -B^-1 A): the promised inf, quietly."""
    pose = _stretched_along_x()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        m = kin.singularity_measures(pose)
        raw = kin.singularity_measures(np.array([pose, HOME]))
    assert m.det_B == 0.0 and m.det_B_normalized == 0.0
    assert m.condition_number == np.inf and m.dexterity == 0.0
    assert raw.condition_number[0] == np.inf and np.isfinite(raw.condition_number[1])
    with pytest.raises(SingularPoseError, match=re.escape(TYPE_I_MESSAGE.format(
            pose.tolist(), 1))):
        kin.inverse_jacobian(pose)


def _type_ii_robot():
    """Every chain with link 1 horizontal and link 2 vertical at P = (1/2, 1/2, 0), all
    numbers binary fractions: A's x column is exactly zero (the platform can slide along x
    with the actuators locked), a type II singularity with J's least singular value 0."""
    P = np.array([0.5, 0.5, 0.0])
    c = ((-0.25, -0.125), (0.25, -0.125), (0.0, 0.25))
    l1, l2 = 0.375, 0.5
    link = [(l1, l2), (-l1, l2), (l1, -l2)]  # C_i - A_i: link 1 along +-x, link 2 along +-y
    base = tuple(tuple(P[:2] + ci - d) for ci, d in zip(c, link, strict=True))
    params = RobotParams(geometry=Geometry(base=base, platform=c, link1=(l1,) * 3,
                                           link2=(l2,) * 3))
    # B_1 right of A_1 -> C_1, B_2 and B_3 left of theirs
    return params, P, (-1, 1, 1), np.array([0.0, np.pi, 0.0])


def test_parallel_links_2_give_an_exact_type_II_singularity_with_infinite_condition():
    params, pose, mode, theta = _type_ii_robot()
    assert_allclose(residual(params, pose, theta), 0.0, atol=1e-15)
    assert_allclose(_wrapped(ik_circles(pose, mode, params) - theta), 0.0, atol=1e-15)
    A, _ = kin.jacobians(pose, kin.inverse_kinematics(pose, params, mode), params)
    assert np.all(A[:, 0] == 0.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        m = kin.singularity_measures(pose, params, mode)
    assert m.det_A == 0.0 and m.det_A_normalized == 0.0
    assert abs(m.det_B_normalized) == pytest.approx(1.0)  # every elbow at a right angle
    assert m.condition_number == np.inf and m.dexterity == 0.0


# -- inverse_jacobian's type I test ------------------------------------------------------------


@pytest.mark.parametrize("varphi", [1.25e-7, -1.25e-7, np.pi - 1.25e-7])
def test_an_elbow_sine_just_above_the_1e_7_floor_still_has_a_jacobian(varphi):
    """|B_ii| / (2 l1 l2) = |sin varphi| = 1.25e-7, above the floor of 1e-7: J = -B^-1 A is
    returned, the hand rows divided by the hand B_ii (about 10^7 rad/m)."""
    pose, theta = _with_elbow(0, 0.3, varphi)
    A, b = _rows_by_hand(pose, theta)
    g = PAPER.geometry
    assert_allclose(abs(b[0]) / (2 * g.link1[0] * g.link2[0]), 1.25e-7, rtol=1e-6)
    J = kin.inverse_jacobian(pose, theta)
    assert_allclose(J, -A / b[:, None], rtol=1e-6)
    assert np.max(np.abs(J[0])) > 1e6


@pytest.mark.parametrize("varphi", [0.8e-7, -0.8e-7, np.pi - 0.8e-7])
def test_an_elbow_sine_below_the_1e_7_floor_is_a_type_I_singularity(varphi):
    pose, theta = _with_elbow(0, 0.3, varphi)
    with pytest.raises(SingularPoseError, match=re.escape(TYPE_I_MESSAGE.format(
            pose.tolist(), 1))):
        kin.inverse_jacobian(pose, theta)


def test_the_type_I_message_gives_the_pose_and_chain_at_fault():
    """Chain 3 at an elbow sine of 0.8e-7: alone, and as row 1 of a batch behind HOME."""
    pose, theta = _with_elbow(2, -1.2, 0.8e-7)
    message = re.escape(TYPE_I_MESSAGE.format(pose.tolist(), 3))
    with pytest.raises(SingularPoseError, match=message):
        kin.inverse_jacobian(pose, theta)
    with pytest.raises(SingularPoseError, match=message):
        kin.inverse_jacobian(np.array([HOME, pose]), np.array([THETA_HOME, theta]))
