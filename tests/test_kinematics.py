import re

import casadi as ca
import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose
from reference import concurrent_link2_robot, forward_kinematics_dense, residual, rot

from rrr_analysis import kinematics as kin
from rrr_analysis.errors import ForwardKinematicsError, SingularPoseError, UnreachablePoseError
from rrr_analysis.params import RobotParams

PAPER = RobotParams.paper()
MODES = [(a, b, c) for a in (1, -1) for b in (1, -1) for c in (1, -1)]

poses = st.tuples(st.floats(0.1, 0.9), st.floats(0.0, 0.7), st.floats(-1.0, 1.0))


def _regular(pose, mode, margin=2e-2):
    try:
        m = kin.singularity_measures(pose, mode=mode)
    except UnreachablePoseError:
        return False
    return abs(m.det_A_normalized) > margin and abs(m.det_B_normalized) > margin


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(pose=poses, mode=st.sampled_from(MODES), seed=st.integers(0, 2**16))
def test_ik_then_fk_returns_the_pose(pose, mode, seed):
    pose = np.array(pose)
    assume(_regular(pose, mode))
    theta = kin.inverse_kinematics(pose, mode=mode)
    assert_allclose(residual(PAPER, pose, theta), 0.0, atol=1e-12)
    assert tuple(kin.working_mode(pose, theta)) == mode
    guess = pose + np.random.default_rng(seed).normal(0, 1e-3, 3)
    assert_allclose(kin.forward_kinematics(theta, guess), pose, atol=1e-9)
    every = kin.forward_kinematics_all(theta)
    assert np.min(np.linalg.norm(every - pose, axis=1)) < 1e-9


def test_ik_matches_eq_1_of_the_paper():
    """Both roots of eq. (1) are the two working modes of each chain."""
    g = PAPER.geometry
    rng = np.random.default_rng(0)
    checked = 0
    for _ in range(50):
        pose = np.array([rng.uniform(0.3, 0.7), rng.uniform(0.15, 0.5), rng.uniform(-0.5, 0.5)])
        C = pose[:2] + (rot(pose[2]) @ g.platform_array.T).T
        dx, dy = (C - g.base_array).T
        l1, l2 = np.array(g.link1), np.array(g.link2)
        D = l2**2 - l1**2 - dx**2 - dy**2
        E, F = 2 * l1 * dx, 2 * l1 * dy
        disc = E**2 + F**2 - D**2
        if np.any(disc < 0):
            continue
        roots = [2 * np.arctan((-F + s * np.sqrt(disc)) / (D - E)) for s in (1, -1)]
        ours = [kin.inverse_kinematics(pose, mode=(m, m, m)) for m in (1, -1)]
        for i in range(3):
            paper = sorted(np.mod([r[i] for r in roots], 2 * np.pi))
            mine = sorted(np.mod([o[i] for o in ours], 2 * np.pi))
            assert_allclose(paper, mine, atol=1e-10)
        checked += 1
    assert checked > 30


def test_passive_angles_close_the_chain():
    pose = np.array([0.52, 0.33, 0.2])
    s = kin.inverse_kinematics_full(pose)
    g = PAPER.geometry
    for i in range(3):
        B = g.base_array[i] + g.link1[i] * np.array([np.cos(s.theta[i]), np.sin(s.theta[i])])
        alpha = s.theta[i] + s.link2_relative[i]  # eq. (2)
        C = B + g.link2[i] * np.array([np.cos(alpha), np.sin(alpha)])
        assert_allclose(C, pose[:2] + rot(pose[2]) @ g.platform_array[i], atol=1e-12)
        psi = np.arctan2(g.platform_array[i, 1], g.platform_array[i, 0])
        gamma = pose[2] + psi - s.theta[i] - s.link2_relative[i] - np.pi  # eq. (3)
        assert_allclose(np.angle(np.exp(1j * (gamma - s.platform_relative[i]))), 0, atol=1e-12)


def _central_jac(f, x, h=1e-6):
    cols = []
    for k in range(len(x)):
        e = np.zeros(len(x))
        e[k] = h
        cols.append((f(x + e) - f(x - e)) / (2 * h))
    return np.array(cols).T


@pytest.mark.parametrize("pose", [[0.5, 0.35, 0.0], [0.42, 0.25, 0.3], [0.6, 0.4, -0.4]])
@pytest.mark.parametrize("mode", [(1, 1, 1), (-1, 1, -1)])
def test_jacobians_match_finite_differences(pose, mode):
    pose = np.array(pose)
    theta = kin.inverse_kinematics(pose, mode=mode)
    A, B = kin.jacobians(pose, theta)
    assert_allclose(A, _central_jac(lambda p: residual(PAPER, p, theta), pose), rtol=1e-7,
                    atol=1e-9)
    assert_allclose(B, _central_jac(lambda t: residual(PAPER, pose, t), theta), rtol=1e-7,
                    atol=1e-9)
    assert_allclose(B, np.diag(np.diag(B)), atol=0)
    J = kin.inverse_jacobian(pose, mode=mode)
    assert_allclose(J, _central_jac(lambda p: kin.inverse_kinematics(p, mode=mode), pose),
                    rtol=1e-6, atol=1e-8)


def test_batches_equal_single_calls():
    rng = np.random.default_rng(3)
    P = np.column_stack([rng.uniform(0.4, 0.6, 50), rng.uniform(0.25, 0.45, 50),
                         rng.uniform(-0.3, 0.3, 50)])
    theta = kin.inverse_kinematics(P)
    assert theta.shape == (50, 3)
    for k in (0, 17, 49):
        assert_allclose(theta[k], kin.inverse_kinematics(P[k]), atol=0)
    A, B = kin.jacobians(P, theta)
    assert A.shape == (50, 3, 3)
    assert_allclose(A[17], kin.jacobians(P[17], theta[17])[0], atol=0)
    assert_allclose(kin.forward_kinematics(theta, P + 1e-4), P, atol=1e-9)
    m = kin.singularity_measures(P)
    assert_allclose(m.condition_number[5], kin.singularity_measures(P[5]).condition_number)


def _count_mapped_rows(monkeypatch):
    """Record the rows of every mapped call (one entry per chunk)."""
    rows, mapped = [], kin.batch.BatchEvaluator.mapped

    def spy(self, f, n):
        rows.append(n)
        return mapped(self, f, n)

    monkeypatch.setattr(kin.batch.BatchEvaluator, "mapped", spy)
    return rows


def test_batches_longer_than_a_chunk(monkeypatch):
    P = np.column_stack([np.linspace(0.45, 0.55, 40), np.full(40, 0.35), np.zeros(40)])
    rows = _count_mapped_rows(monkeypatch)
    kin.inverse_kinematics(P)
    assert rows == [64]  # one chunk (padded to a power of two) at the default CHUNK
    monkeypatch.setattr(kin, "CHUNK", 16)  # the package's setting is the one batching reads
    rows.clear()
    theta = kin.inverse_kinematics(P)
    assert rows == [16, 16, 8]  # 40 rows: two chunks of 16 and the last 8
    assert_allclose(theta[33], kin.inverse_kinematics(P[33]), atol=0)


def test_every_function_is_named_and_evaluates_by_name():
    km = kin.model(PAPER)
    functions = [f for f in vars(km).values() if isinstance(f, ca.Function)]
    assert len(functions) == 10
    for f in functions:  # CasADi's defaults are i0, i1, ... and o0, o1, ...
        names = f.name_in() + f.name_out()
        assert not any(re.fullmatch(r"[io]\d+", n) for n in names), (f.name(), names)
    P = np.array([[0.5, 0.35, 0.0], [0.45, 0.3, 0.1], [0.55, 0.4, -0.1]])
    mode = np.ones(3)
    by_name = km.evaluate(km.ik, pose=P, mode=mode)
    assert list(by_name) == km.ik.name_out()
    for name, value in zip(km.ik.name_out(), km.evaluate(km.ik, P, mode), strict=True):
        np.testing.assert_array_equal(by_name[name], value)
    assert km.evaluate(km.ik, pose=np.empty((0, 3)), mode=mode)["theta"].shape == (0, 3)
    with pytest.raises(TypeError, match=r"missing \['mode'\]"):
        km.evaluate(km.ik, pose=P)
    with pytest.raises(TypeError, match=r"unknown \['guess'\]"):
        km.evaluate(km.ik, pose=P, mode=mode, guess=P)
    with pytest.raises(TypeError, match="all by position or all by name"):
        km.evaluate(km.ik, P, mode=mode)


def test_type_II_singularity_at_concurrent_link2_lines():
    """Build a robot whose three link-2 lines meet at one point Q: det A = 0 there."""
    pose, params, theta = concurrent_link2_robot()
    assert_allclose(residual(params, pose, theta), 0, atol=1e-12)
    mode = tuple(kin.working_mode(pose, theta, params))
    m = kin.singularity_measures(pose, params, mode)
    assert abs(m.det_A_normalized) < 1e-12
    assert abs(m.det_B_normalized) > 0.1
    assert kin.classify_pose(pose, params, mode) == "type II"
    # away from the concurrent configuration the measure is clearly non-zero
    far = kin.singularity_measures(pose + [0.0, 0.0, 0.05], params, mode)
    assert abs(far.det_A_normalized) > 1e-2
    assert np.isinf(m.condition_number) or m.condition_number > 1e10


def _stretched_pose(chain, length):
    g = PAPER.geometry
    for ang in np.linspace(0, 2 * np.pi, 720, endpoint=False):
        P = g.base_array[chain] - g.platform_array[chain] + length * np.array(
            [np.cos(ang), np.sin(ang)])
        pose = np.array([P[0], P[1], 0.0])
        km = kin.model(PAPER)
        margin = km.evaluate(km.reach, pose=pose)["margin"][0]
        others = [i for i in range(3) if i != chain]
        if np.all(margin[others] > 0.05):
            return pose
    raise AssertionError("no test pose found")


@pytest.mark.parametrize("length", [1.0, 0.2])  # stretched l1 + l2, folded |l1 - l2|
def test_type_I_singularity_at_stretched_or_folded_leg(length):
    pose = _stretched_pose(0, length)
    m = kin.singularity_measures(pose)
    assert abs(m.det_B_normalized) < 1e-7
    assert abs(m.det_B) < 1e-7
    assert kin.classify_pose(pose) in ("type I", "type III")
    with pytest.raises(SingularPoseError, match="chain 1 is stretched or folded"):
        kin.inverse_jacobian(pose)
    # a millimetre inside, the leg is no longer singular
    g = PAPER.geometry
    inward = (g.base_array[0] - g.platform_array[0]) - pose[:2]
    inward *= (1 if length > 0.5 else -1) * 1e-3 / np.linalg.norm(inward)
    assert abs(kin.singularity_measures(pose + [*inward, 0.0]).det_B_normalized) > 1e-3


def test_fk_all_against_dense_search():
    rng = np.random.default_rng(11)
    counts = []
    for _ in range(12):
        theta = rng.uniform(-np.pi, np.pi, 3)
        ours = kin.forward_kinematics_all(theta)
        dense = forward_kinematics_dense(PAPER, theta, n=2500)
        assert len(ours) == len(dense), theta
        for p in dense:
            d = np.linalg.norm(ours[:, :2] - p[:2], axis=1) + np.abs(
                np.angle(np.exp(1j * (ours[:, 2] - p[2]))))
            assert d.min() < 1e-8
        counts.append(len(ours))
    assert len(set(counts)) > 1  # the sample exercises more than one count


def test_fk_all_known_cases():
    # six real assemblies (found once by search; the dense sweep confirms the count)
    theta6 = np.array([1.60360446, -2.73067884, -2.0972948])
    six = kin.forward_kinematics_all(theta6)
    assert len(six) == 6 == len(forward_kinematics_dense(PAPER, theta6, n=3000))
    # solutions close every loop and are distinct
    for p in six:
        assert_allclose(residual(PAPER, p, theta6), 0, atol=1e-10)
    gaps = [np.linalg.norm(six[i] - six[j]) for i in range(6) for j in range(i)]
    assert min(gaps) > 1e-6
    # links pointing away from each other: B1, B2 too far apart for any platform
    assert len(kin.forward_kinematics_all([np.pi, 0.0, np.pi / 2])) == 0
    # the paper's start pose is among the assemblies of its own IK
    home = np.array([0.5, 0.35, 0.0])
    sols = kin.forward_kinematics_all(kin.inverse_kinematics(home))
    assert np.min(np.linalg.norm(sols - home, axis=1)) < 1e-10


def test_fk_all_reduction_is_degree_four():
    """The elimination polynomial F(phi) has no harmonics above 4 (the FFT is exact)."""
    km = kin.model(PAPER)
    terms, _ = kin._platform_angle_polynomial(km, np.array([0.3, 1.0, 2.0]))
    phi = 2 * np.pi * np.arange(64) / 64
    _, _, _, D, nx, ny = terms(phi)
    spec = np.abs(np.fft.fft(nx**2 + ny**2 - D**2)) / 64
    assert np.max(spec[5:60]) < 1e-12 * np.max(spec)


def test_unreachable_pose_error_names_chain_and_range():
    with pytest.raises(UnreachablePoseError) as err:
        kin.inverse_kinematics([2.0, 0.3, 0.0])
    e = err.value
    assert isinstance(e, ValueError)
    assert e.chain == 1 and e.distance_m > 1.0
    assert e.reach_m == pytest.approx((0.2, 1.0))
    assert "chain 1" in str(e) and "[0.2, 1] m" in str(e)
    with pytest.raises(UnreachablePoseError) as err:
        kin.inverse_kinematics([[0.5, 0.35, 0.0], [0.5, 0.35, 0.0], [0.5, -0.9, 0.0]])
    assert err.value.index == 2


def test_fk_failure_is_an_error_not_a_pose():
    with pytest.raises(ForwardKinematicsError, match="did not converge"):
        kin.forward_kinematics([np.pi, 0.0, np.pi / 2], [0.5, 0.35, 0.0])


@pytest.mark.parametrize("bad", [[0.5, 0.35], [[0.5, 0.3, 0.1, 0.0]], [np.nan, 0.3, 0.0]])
def test_bad_pose_shapes(bad):
    with pytest.raises(ValueError, match="pose"):
        kin.inverse_kinematics(bad)


def test_bad_mode():
    with pytest.raises(ValueError, match="mode"):
        kin.inverse_kinematics([0.5, 0.35, 0.0], mode=(1, 0, 1))


def test_condition_number_is_that_of_the_homogenized_jacobian():
    pose = np.array([0.47, 0.31, 0.15])
    J = kin.inverse_jacobian(pose)
    L = PAPER.geometry.characteristic_length_m
    expected = np.linalg.cond(J @ np.diag([1, 1, 1 / L]))
    assert_allclose(kin.singularity_measures(pose).condition_number, expected, rtol=1e-10)


@pytest.mark.slow
def test_fk_all_against_dense_search_many():
    """The same as test_fk_all_against_dense_search on 150 random actuator angles."""
    rng = np.random.default_rng(123)
    for _ in range(150):
        theta = rng.uniform(-np.pi, np.pi, 3)
        assert len(kin.forward_kinematics_all(theta)) == len(
            forward_kinematics_dense(PAPER, theta, n=4000)), theta
