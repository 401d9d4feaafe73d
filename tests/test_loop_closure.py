"""``loop_closure(pose, theta, params)`` against the residual |C_i - B_i|^2 - l_i2^2 written
out from the geometry: base points A_i, link lengths, platform points c_i."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from rrr_analysis.kinematics import inverse_kinematics
from rrr_analysis.kinematics.inverse import loop_closure
from rrr_analysis.params import Geometry, RobotParams

#: the paper's robot, and one whose chains all differ (a swapped chain index shows)
ROBOTS = {
    "paper": RobotParams.paper(),
    "uneven": RobotParams(geometry=Geometry(
        base=((0.0, 0.0), (1.05, 0.02), (0.48, 0.9)), link1=(0.40, 0.43, 0.37),
        link2=(0.60, 0.57, 0.63),
        platform=((-0.18, -0.09), (0.16, -0.11), (0.01, 0.21)), mode=(1, -1, 1))),
}


def _residual_by_hand(pose, theta, params):
    g = params.geometry
    A, c = np.asarray(g.base, float), np.asarray(g.platform, float)
    l1, l2 = np.asarray(g.link1), np.asarray(g.link2)
    pose, theta = np.atleast_2d(pose), np.atleast_2d(theta)
    x, y, phi = pose[:, 0:1], pose[:, 1:2], pose[:, 2:3]
    Cx = x + np.cos(phi) * c[:, 0] - np.sin(phi) * c[:, 1]  # C_i = P + R(phi) c_i
    Cy = y + np.sin(phi) * c[:, 0] + np.cos(phi) * c[:, 1]
    Bx = A[:, 0] + l1 * np.cos(theta)  # B_i = A_i + l_i1 (cos, sin) theta_i
    By = A[:, 1] + l1 * np.sin(theta)
    return (Cx - Bx) ** 2 + (Cy - By) ** 2 - l2**2


def _reachable_poses(params, n, seed):
    """Random poses around the workspace centre that the inverse kinematics accepts."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        pose = np.array([0.5, 0.35, 0.0]) + rng.uniform([-0.08, -0.08, -0.3],
                                                        [0.08, 0.08, 0.3])
        try:
            inverse_kinematics(pose, params)
        except ValueError:
            continue
        out.append(pose)
    return np.array(out)


@pytest.mark.parametrize("name", ROBOTS)
def test_the_inverse_kinematics_angles_close_every_loop(name):
    params = ROBOTS[name]
    poses = _reachable_poses(params, 20, seed=1)
    theta = inverse_kinematics(poses, params)
    res = loop_closure(poses, theta, params)
    assert res.shape == (20, 3)
    assert np.max(np.abs(res)) < 1e-13
    # and the hand formula agrees that these are assembled
    assert np.max(np.abs(_residual_by_hand(poses, theta, params))) < 1e-13


@pytest.mark.parametrize("name", ROBOTS)
def test_perturbed_angles_give_the_residual_of_the_geometry(name):
    params = ROBOTS[name]
    poses = _reachable_poses(params, 20, seed=2)
    rng = np.random.default_rng(3)
    theta = inverse_kinematics(poses, params) + rng.uniform(-0.3, 0.3, size=(20, 3))
    res = loop_closure(poses, theta, params)
    want = _residual_by_hand(poses, theta, params)
    assert np.min(np.abs(want)) > 1e-6  # the perturbation opens every loop
    assert_allclose(res, want, rtol=1e-12, atol=1e-15)


def test_one_pose_one_theta_is_one_row_and_one_theta_broadcasts():
    params = ROBOTS["uneven"]
    poses = _reachable_poses(params, 5, seed=4)
    theta = np.array([0.9, 2.6, -1.4])
    one = loop_closure(poses[0], theta, params)
    assert one.shape == (3,)
    assert_allclose(one, _residual_by_hand(poses[0], theta, params)[0], rtol=1e-12, atol=1e-15)
    rows = loop_closure(poses, theta, params)
    assert_allclose(rows, _residual_by_hand(poses, np.tile(theta, (5, 1)), params),
                    rtol=1e-12, atol=1e-15)


def test_the_default_robot_is_the_papers():
    pose, theta = np.array([0.52, 0.33, 0.1]), np.array([1.0, 2.5, -1.5])
    assert_allclose(loop_closure(pose, theta), _residual_by_hand(pose, theta, ROBOTS["paper"])[0],
                    rtol=1e-12, atol=1e-15)
