"""Trajectory and disturbance objects against their definitions: derivatives by finite
differences, boundary conditions, continuity, and the disturbance waveform."""

import numpy as np
import pytest

from rrr_analysis.errors import ConfigError, TrajectoryError
from rrr_analysis.scenarios import PAPER_DISTURBANCE, disturbance_torques, reference_circle
from rrr_analysis.trajectories import (
    CircleTrajectory,
    NoDisturbance,
    QuinticTrajectory,
    SampledTrajectory,
    SinusoidDisturbance,
)


def _check_derivatives(traj, t, h=1e-5, rtol=1e-6, atol=1e-9):
    """pose_dot and pose_ddot equal central differences of pose and pose_dot."""
    p, v, a = traj.sample(t)
    pp, vp, _ = traj.sample(t + h)
    pm, vm, _ = traj.sample(t - h)
    np.testing.assert_allclose(v, (pp - pm) / (2 * h), rtol=rtol, atol=atol)
    np.testing.assert_allclose(a, (vp - vm) / (2 * h), rtol=rtol, atol=atol)
    return p, v, a


def test_the_circle_is_the_papers_and_its_derivatives_are_exact():
    t = np.linspace(0.1, 5.9, 37)
    c = CircleTrajectory()
    p, v, a = _check_derivatives(c, t)
    np.testing.assert_allclose(p[:, 0], 0.5 + 0.03 * np.cos(np.pi * t / 3), rtol=1e-15)
    np.testing.assert_allclose(p[:, 1], 0.35 + 0.03 * np.sin(np.pi * t / 3), rtol=1e-15)
    assert np.all(p[:, 2] == 0.0)
    # reference_circle is the same object's output, bit for bit
    for mine, old in zip(c.sample(t), reference_circle(t), strict=True):
        assert np.array_equal(mine, old)
    other = CircleTrajectory((0.45, 0.3), 0.02, 1.5, 0.1)
    p, _, _ = _check_derivatives(other, t)
    np.testing.assert_allclose(np.hypot(p[:, 0] - 0.45, p[:, 1] - 0.3), 0.02, rtol=1e-12)
    assert np.all(p[:, 2] == 0.1)


def test_the_quintic_starts_and_ends_at_rest_on_its_poses():
    q = QuinticTrajectory((0.5, 0.35, 0.0), (0.55, 0.30, 0.2), 2.0, t_start_s=0.5)
    p, v, a = q.sample([0.0, 0.5, 1.5, 2.5, 3.0])
    np.testing.assert_allclose(p[0], q.start)
    np.testing.assert_allclose(p[1], q.start)
    np.testing.assert_allclose(p[2], (np.array(q.start) + q.goal) / 2, atol=1e-15)  # midway
    np.testing.assert_allclose(p[3], q.goal, atol=1e-15)
    np.testing.assert_allclose(p[4], q.goal)
    assert np.all(v[[0, 1, 3, 4]] == 0) and np.all(np.abs(a[[1, 3]]) < 1e-12)
    _check_derivatives(q, np.linspace(0.6, 2.4, 19))
    # the peak speed of a quintic is 15/8 of the mean speed
    _, v, _ = q.sample([1.5])
    np.testing.assert_allclose(v[0], 15 / 8 * (np.array(q.goal) - q.start) / 2.0)


def test_a_sampled_trajectory_interpolates_with_continuous_derivatives(tmp_path):
    t = np.linspace(0, 6, 61)
    poses = reference_circle(t)[0]
    s = SampledTrajectory(tuple(t), tuple(map(tuple, poses)))
    tt = np.linspace(0.3, 5.7, 41)
    p, v, a = s.sample(tt)
    ref = reference_circle(tt)
    np.testing.assert_allclose(p, ref[0], atol=1e-6)  # a cubic spline of a smooth circle
    np.testing.assert_allclose(v, ref[1], atol=2e-5)
    np.testing.assert_allclose(a, ref[2], atol=2e-3)
    # velocity and acceleration are continuous across the knots
    knots = t[5:-5]
    for k in (1, 2):
        left, right = s.sample(knots - 1e-9)[k], s.sample(knots + 1e-9)[k]
        np.testing.assert_allclose(left, right, atol=1e-6)
    # from a CSV, with the toolkit's checks; held outside the samples
    path = tmp_path / "traj.csv"
    path.write_text("t,x,y,phi\n" + "\n".join(f"{a},{b},{c},{d}" for a, (b, c, d)
                                               in zip(t, poses, strict=True)))
    from_csv = SampledTrajectory.from_csv(path)
    np.testing.assert_allclose(from_csv.sample(tt)[0], p, rtol=1e-12)
    p, v, a = s.sample([-1.0, 7.0])
    np.testing.assert_allclose(p, poses[[0, -1]])
    assert np.all(v == 0) and np.all(a == 0)


def test_bad_trajectories_name_the_input():
    with pytest.raises(TrajectoryError, match="t_s must increase"):
        SampledTrajectory((0.0, 1.0, 1.0), ((0, 0, 0),) * 3)
    with pytest.raises(TrajectoryError, match="at least 2"):
        SampledTrajectory((0.0,), ((0, 0, 0),))
    with pytest.raises(ConfigError, match="duration_s = 0"):
        QuinticTrajectory((0, 0, 0), (1, 1, 0), 0)
    with pytest.raises(ConfigError, match="goal"):
        QuinticTrajectory((0, 0, 0), (1, np.nan, 0), 1.0)
    with pytest.raises(ConfigError, match="radius_m"):
        CircleTrajectory(radius_m=-1.0)


def test_the_disturbance_is_its_definition_with_frequencies_in_hertz():
    t = np.arange(0, 3, 0.01)
    d = SinusoidDisturbance(noise_std_Nm=(0.0, 0.0, 0.0))
    tau = d.torques(t, np.random.default_rng(0))
    for i in range(3):
        expected = d.amplitudes_Nm[i] * np.sin(2 * np.pi * d.frequencies_Hz[i] * t)
        np.testing.assert_allclose(tau[:, i], expected, rtol=1e-12, atol=1e-20)
    # the period of actuator 1 is 1 / 0.5 Hz = 2 s (a frequency taken as rad/s would not be)
    later = d.torques(t + 2.0, np.random.default_rng(0))
    np.testing.assert_allclose(later[:, 0], tau[:, 0], atol=1e-18)
    # the noise: the run's generator, on the first source only, with its standard deviation
    noisy = SinusoidDisturbance().torques(np.zeros(20000), np.random.default_rng(1))
    assert np.std(noisy[:, 0]) == pytest.approx(2.5e-6, rel=0.03)
    assert np.all(noisy[:, 1:] == 0)
    # case 2's settings give exactly this object's torques
    rng1, rng2 = np.random.default_rng(3), np.random.default_rng(3)
    assert np.array_equal(disturbance_torques({"disturbance": dict(PAPER_DISTURBANCE)}, t, rng1),
                          SinusoidDisturbance().torques(t, rng2))
    assert np.all(NoDisturbance().torques(t) == 0)
    with pytest.raises(ConfigError, match="frequencies_Hz"):
        SinusoidDisturbance(frequencies_Hz=(1.0, -1.0, 0.0))
