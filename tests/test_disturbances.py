"""The load-torque disturbances against their definitions: the waveform recomputed by hand
(amplitude, frequency in Hz, phase, per-joint values, the noise's seed and distribution),
the disturbance each of the paper's cases carries (Table 2 and NOTES.md), and the torque the
simulator applies (the right joint, the right sign, held over each sample) on the decoupled
motors, whose response is computed here independently by the matrix exponential."""

import dataclasses
import math

import numpy as np
import pytest
import scipy.linalg
from numpy.testing import assert_allclose, assert_array_equal

import rrr_analysis as rrr
from rrr_analysis.scenarios import _NO_TABLE, _disturbance_table, disturbance_torques
from rrr_analysis.trajectories import NoDisturbance, SinusoidDisturbance

# one sinusoid per joint, every field different per joint, so a swapped index shows
AMP = (2.0e-5, 3.0e-5, 5.0e-5)  # N m
FREQ = (1.0, 0.25, 2.0)  # Hz
PHASE = (0.0, 0.5, -1.0)  # rad
NO_NOISE = (0.0, 0.0, 0.0)

# the toolkit's choice for case 2 (the paper gives neither amplitudes nor frequencies;
# NOTES.md asks to choose them: the values the README and SinusoidDisturbance document)
CASE2_AMP = (1.0e-5, 0.75e-5, 0.5e-5)
CASE2_FREQ = (0.5, 0.8, 1.3)
CASE2_PHASE = (0.0, 0.0, 0.0)
CASE2_NOISE = (2.5e-6, 0.0, 0.0)


def by_hand(t, amp, freq, phase):
    """a_i sin(2 pi f_i t + phase_i), one scalar at a time with math (not numpy's
    broadcasting), shape (len(t), 3)."""
    return np.array([[amp[i] * math.sin(2.0 * math.pi * freq[i] * tk + phase[i])
                      for i in range(3)] for tk in t])


@pytest.mark.parametrize("t", [0.0, 0.125, 0.25, 0.3, 1.7, 5.99])
def test_sinusoid_torque_at_chosen_times_is_its_definition(t):
    d = SinusoidDisturbance(amplitudes_Nm=AMP, frequencies_Hz=FREQ, phases_rad=PHASE,
                            noise_std_Nm=NO_NOISE)
    tau = d.torques([t], np.random.default_rng(0))
    assert tau.shape == (1, 3)
    assert_allclose(tau[0], by_hand([t], AMP, FREQ, PHASE)[0], rtol=1e-12, atol=1e-20)


def test_disturbance_frequency_is_in_hertz():
    """At t = 1/4 s a 1 Hz sine is at its peak (2 pi f t = pi/2); a frequency taken as
    rad/s would give sin(0.25) = 0.25 of it.  A 0.25 Hz sine repeats after 4 s."""
    d = SinusoidDisturbance(amplitudes_Nm=(1.0, 1.0, 1.0), frequencies_Hz=(1.0, 0.25, 0.0),
                            phases_rad=(0.0, 0.0, math.pi / 2), noise_std_Nm=NO_NOISE)
    rng = np.random.default_rng(0)
    assert_allclose(d.torques([0.25], rng)[0], [1.0, math.sin(math.pi / 8), 1.0],
                    rtol=1e-12)
    # f = 0.25 Hz: a quarter period is 1 s, a full period 4 s
    assert_allclose(d.torques([1.0, 4.0, 0.6], rng)[:, 1],
                    [1.0, 0.0, math.sin(2 * math.pi * 0.25 * 0.6)], atol=1e-12)


def test_noise_is_the_generators_standard_normals_times_each_joints_std():
    """noise_i = std_i z, z the n x 3 standard normals of the run's generator (in that
    order), so a seed fixes them; another seed gives other noise."""
    std = (1.0e-6, 4.0e-6, 0.0)
    t = np.arange(50) * 0.01
    d = SinusoidDisturbance(amplitudes_Nm=AMP, frequencies_Hz=FREQ, phases_rad=PHASE,
                            noise_std_Nm=std)
    z = np.random.default_rng(42).standard_normal((len(t), 3))
    expected = by_hand(t, AMP, FREQ, PHASE) + z * np.array(std)
    assert_allclose(d.torques(t, np.random.default_rng(42)), expected, rtol=1e-12, atol=1e-20)
    other = d.torques(t, np.random.default_rng(43)) - by_hand(t, AMP, FREQ, PHASE)
    assert np.abs(other[:, 0] - z[:, 0] * std[0]).max() > 0.1 * std[0]


def test_noise_is_white_gaussian_with_its_std():
    """The statistics of 40 000 samples: zero mean, the set standard deviation, the
    Gaussian's 68.3 % within one sigma (a uniform noise of that std has 57.7 %), no
    correlation between neighbouring samples (white)."""
    d = SinusoidDisturbance(amplitudes_Nm=(0.0, 0.0, 0.0), noise_std_Nm=(3.0e-6, 0.0, 1.0e-6))
    e = d.torques(np.zeros(40000), np.random.default_rng(5))
    for i, s in ((0, 3.0e-6), (2, 1.0e-6)):
        x = e[:, i]
        assert abs(x.mean()) < 4 * s / math.sqrt(len(x))  # 4 standard errors
        assert_allclose(x.std(), s, rtol=0.02)
        assert_allclose(np.mean(np.abs(x) < s), 0.6827, atol=0.01)
        assert abs(np.corrcoef(x[:-1], x[1:])[0, 1]) < 0.02
    assert_array_equal(e[:, 1], 0.0)


def test_no_disturbance_is_zero_torque_at_every_time():
    t = np.linspace(0.0, 6.0, 7)
    assert_array_equal(NoDisturbance().torques(t), np.zeros((7, 3)))


@pytest.mark.parametrize("key", ["2", "3", "4"])
def test_disturbed_paper_cases_carry_case_2s_disturbance(key):
    """Table 2, case 2 (and cases 3, 4, case 2 on another plant): three sinusoids of
    different frequencies, one on each actuator, white noise on the first source only;
    with the toolkit's documented amplitudes and frequencies."""
    d = rrr.get_scenario(key).disturbance
    assert type(d) is SinusoidDisturbance
    assert d.amplitudes_Nm == CASE2_AMP
    assert d.frequencies_Hz == CASE2_FREQ
    assert d.phases_rad == CASE2_PHASE
    assert d.noise_std_Nm == CASE2_NOISE
    # the paper's words: every actuator disturbed, three different frequencies, noise on
    # the first source only
    assert all(a > 0 for a in d.amplitudes_Nm)
    assert len(set(d.frequencies_Hz)) == 3 and min(d.frequencies_Hz) > 0
    assert d.noise_std_Nm[0] > 0 and d.noise_std_Nm[1:] == (0.0, 0.0)
    # and the waveform is that definition, noise included (seed 7)
    t = np.array([0.0, 0.37, 1.25, 4.1])
    z = np.random.default_rng(7).standard_normal((4, 3))
    assert_allclose(d.torques(t, np.random.default_rng(7)),
                    by_hand(t, CASE2_AMP, CASE2_FREQ, CASE2_PHASE) + z * np.array(CASE2_NOISE),
                    rtol=1e-12, atol=1e-20)
    assert rrr.get_scenario(key).settings()["disturbance"] == {
        "amplitudes_Nm": list(CASE2_AMP), "frequencies_Hz": list(CASE2_FREQ),
        "phases_rad": list(CASE2_PHASE), "noise_std_Nm": list(CASE2_NOISE)}


def test_case_1_has_no_disturbance():
    sc = rrr.get_scenario("1")
    assert type(sc.disturbance) is NoDisturbance
    assert sc.settings()["disturbance"] is None
    assert_array_equal(sc.disturbance.torques(np.arange(5) * 0.01, None), np.zeros((5, 3)))


def test_disturbance_torques_of_settings_is_the_definition():
    """The settings' form: None is no torque; a partial table takes case 2's values for the
    fields it leaves out."""
    t = np.array([0.0, 0.1, 0.77])
    assert_array_equal(disturbance_torques({"disturbance": None}, t, None), np.zeros((3, 3)))
    assert_array_equal(disturbance_torques({}, t, None), np.zeros((3, 3)))
    tau = disturbance_torques({"disturbance": {"amplitudes_Nm": list(AMP),
                                               "noise_std_Nm": [0.0, 0.0, 0.0]}},
                              t, np.random.default_rng(0))
    assert_allclose(tau, by_hand(t, AMP, CASE2_FREQ, CASE2_PHASE), rtol=1e-12, atol=1e-20)
    tau = disturbance_torques({"disturbance": {"frequencies_Hz": list(FREQ),
                                               "phases_rad": list(PHASE)}},
                              t, np.random.default_rng(3))
    z = np.random.default_rng(3).standard_normal((3, 3))
    assert_allclose(tau, by_hand(t, CASE2_AMP, FREQ, PHASE) + z * np.array(CASE2_NOISE),
                    rtol=1e-12, atol=1e-20)


def test_disturbance_table_is_the_objects_fields_and_reads_back():
    d = SinusoidDisturbance(amplitudes_Nm=AMP, frequencies_Hz=FREQ, phases_rad=PHASE,
                            noise_std_Nm=(1e-6, 2e-6, 3e-6))
    table = _disturbance_table(d)
    assert table == {"amplitudes_Nm": list(AMP), "frequencies_Hz": list(FREQ),
                     "phases_rad": list(PHASE), "noise_std_Nm": [1e-6, 2e-6, 3e-6]}
    assert SinusoidDisturbance(**table) == d
    assert _disturbance_table(NoDisturbance()) is None

    class Kick:
        def torques(self, t, rng):
            return np.ones((len(t), 3))

    assert _disturbance_table(Kick()) is _NO_TABLE
    sc = rrr.get_scenario("1").replace(disturbance=d)
    assert rrr.Scenario.from_json(sc.to_json()).disturbance == d


def test_replacing_one_disturbance_field_keeps_case_2s_others():
    sc = rrr.get_scenario("2").replace(**{"disturbance.frequencies_Hz": list(FREQ)})
    d = sc.disturbance
    assert (d.amplitudes_Nm, d.frequencies_Hz, d.phases_rad, d.noise_std_Nm) == \
        (CASE2_AMP, FREQ, CASE2_PHASE, CASE2_NOISE)
    # a table on case 1 (no disturbance) starts from case 2's values too
    d1 = rrr.get_scenario("1").replace(disturbance={"amplitudes_Nm": list(AMP)}).disturbance
    assert (d1.amplitudes_Nm, d1.frequencies_Hz, d1.phases_rad, d1.noise_std_Nm) == \
        (AMP, CASE2_FREQ, CASE2_PHASE, CASE2_NOISE)


class _ZeroVolts:
    """Zero volts whatever is measured: the motors move only under the load torque."""

    preview = 0

    def reset(self, context):
        pass

    def step(self, k, t, reference, measurement):
        return np.zeros(3), None


def _motor_zoh_by_hand(m, dt):
    """The exact discretization of one motor, x = (theta, omega, i), input tau_L, V = 0:
    J w' = Kt i - b w - tau_L, La i' = -Ra i - Kb w (eqs. (5)-(6)), by expm of the
    augmented matrix."""
    A = np.array([[0.0, 1.0, 0.0],
                  [0.0, -m.b / m.J, m.Kt / m.J],
                  [0.0, -m.Kb / m.La, -m.Ra / m.La]])
    B = np.array([[0.0], [-1.0 / m.J], [0.0]])
    E = scipy.linalg.expm(np.block([[A, B], [np.zeros((1, 4))]]) * dt)
    return E[:3, :3], E[:3, 3]


@pytest.mark.parametrize("joint", [0, 1, 2])
def test_simulator_applies_the_load_torque_to_its_joint_with_its_sign(joint):
    """A load torque on one motor of the decoupled plant under zero volts: that motor
    turns against the torque exactly as eq. (5) with the torque held over each sample
    (t_k = k dt) predicts; the other two stay at rest."""
    amp, freq, phase = [0.0] * 3, [0.0] * 3, [0.0] * 3
    amp[joint], freq[joint], phase[joint] = 1e-3, 2.0, 0.3  # N m, Hz, rad
    d = SinusoidDisturbance(amplitudes_Nm=tuple(amp), frequencies_Hz=tuple(freq),
                            phases_rad=tuple(phase), noise_std_Nm=NO_NOISE)
    sc = rrr.get_scenario("1").replace(duration_s=0.5, disturbance=d)
    r = rrr.simulate(sc, _ZeroVolts())
    calm = rrr.simulate(sc.replace(disturbance=None), _ZeroVolts())
    n, dt = len(r.t) - 1, sc.dt_s
    tau = np.array([1e-3 * math.sin(2 * math.pi * 2.0 * k * dt + 0.3) for k in range(n)])
    assert_allclose(r.disturbance[:, joint], tau, rtol=1e-12, atol=1e-18)
    Ad, Bd = _motor_zoh_by_hand(rrr.RobotParams.paper().motor, dt)
    x, xs = np.zeros(3), [np.zeros(3)]
    for k in range(n):
        x = Ad @ x + Bd * tau[k]
        xs.append(x)
    xs = np.array(xs)
    # the loaded motor: angle change, speed and current (the decoupled plant: N = 1)
    assert_allclose(r.theta[:, joint] - calm.theta[:, joint], xs[:, 0], rtol=1e-6,
                    atol=1e-12)
    assert_allclose(r.omega_m[:, joint] - calm.omega_m[:, joint], xs[:, 1], rtol=1e-6,
                    atol=1e-10)
    assert_allclose(r.current[:, joint] - calm.current[:, joint], xs[:, 2], rtol=1e-6,
                    atol=1e-10)
    # against the torque: it starts positive (sin 0.3 > 0), so the motor first turns back
    assert r.omega_m[1, joint] < 0
    others = [j for j in range(3) if j != joint]
    assert_array_equal(r.theta[:, others], calm.theta[:, others])
    assert_array_equal(r.omega_m[:, others], 0.0)


@pytest.mark.parametrize("seed", [0, 11])
def test_simulated_case_2_records_its_disturbance_with_the_scenarios_seed(seed):
    """The compiled loop of NONSYNC on case 2 draws the noise from the scenario's seed and
    holds a_i sin(2 pi f_i t_k) + noise over the sample starting at t_k = k dt."""
    r = rrr.simulate(rrr.get_scenario("2").replace(duration_s=0.2, seed=seed), "NONSYNC")
    t = np.arange(20) * 0.01
    z = np.random.default_rng(seed).standard_normal((20, 3))
    assert_allclose(r.disturbance,
                    by_hand(t, CASE2_AMP, CASE2_FREQ, CASE2_PHASE) + z * np.array(CASE2_NOISE),
                    rtol=1e-12, atol=1e-20)


def _joint_response_to_shaft_torques(params, gear_ratio, pose):
    """R[j, k]: the joint acceleration theta_j'' [rad/s^2] per N m of load torque on motor
    shaft k, the multibody plant at rest at ``pose`` (zero voltage, speed and current).
    At rest theta'' = J_theta X'' (no velocity term); J_theta = d theta / d X by central
    differences of the inverse kinematics."""
    from rrr_analysis import kinematics as kin
    from rrr_analysis.dynamics import make_plant

    plant = make_plant("multibody", params, gear_ratio=gear_ratio)
    pose = np.asarray(pose, dtype=float)
    x = plant.rest_state(pose)
    h = 1e-7
    jac = np.column_stack([(kin.inverse_kinematics(pose + h * e, params)
                            - kin.inverse_kinematics(pose - h * e, params)) / (2 * h)
                           for e in np.eye(3)])
    tau = 1e-3  # N m
    R = np.zeros((3, 3))
    for k in range(3):
        u = np.zeros(6)
        u[3 + k] = tau
        R[:, k] = jac @ plant.evaluate_rhs(x, u)[3:6] / tau
    return R


def test_multibody_load_torque_on_massless_links_decelerates_only_its_own_rotor():
    """With (nearly) massless links and platform only the rotors have inertia: a load
    torque tau on shaft k gives theta_m,k'' = -tau / J at that shaft, theta_k'' =
    -tau / (N J) at its joint, and nothing at the other two joints."""
    tiny = rrr.Masses(link1=1e-9, link2=1e-9, platform=1e-9)
    params = dataclasses.replace(rrr.RobotParams.paper(), masses=tiny)
    N = 130.0
    R = _joint_response_to_shaft_torques(params, N, (0.5, 0.35, 0.0))
    assert_allclose(R * N * params.motor.J, -np.eye(3), atol=1e-6)


def test_multibody_load_torque_response_is_reciprocal_and_opposes_the_torque():
    """The paper's masses: R = -N J_theta M^-1 J_theta^T is symmetric (Maxwell
    reciprocity) and negative definite (each torque slows its shaft), and the links only
    add inertia, so no eigenvalue of -R exceeds the bare rotor's 1 / (N J)."""
    params = rrr.RobotParams.paper()
    N = 130.0
    R = _joint_response_to_shaft_torques(params, N, (0.51, 0.36, 0.02))
    assert_allclose(R, R.T, rtol=0, atol=1e-6 * np.abs(R).max())
    lam = np.linalg.eigvalsh(-(R + R.T) / 2)
    bound = 1.0 / (N * params.motor.J)
    assert lam.min() > 0.05 * bound and lam.max() <= bound * (1 + 1e-9), lam / bound
    assert not np.allclose(R, np.diag(np.diag(R)), atol=0.01 * bound)  # coupled: not trivial
