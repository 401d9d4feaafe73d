"""The open engine: Scenario, the ControlLaw protocol, the law registry and plant classes."""

import json

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

import rrr_analysis as rrr
from rrr_analysis import kinematics as kin
from rrr_analysis.controllers import LAWS, ControlSettings, make_law, register_law
from rrr_analysis.dynamics import DecoupledPlant, MultibodyPlant, make_plant
from rrr_analysis.errors import ConfigError
from rrr_analysis.scenarios import Mismatch, Scenario, get_scenario
from rrr_analysis.trajectories import (
    CircleTrajectory,
    NoDisturbance,
    QuinticTrajectory,
    SampledTrajectory,
    SinusoidDisturbance,
)


class MySMC:
    """NONSYNC written from the paper's eq. (12) through the protocol alone: no toolkit
    controller code, only the context's nominal motor and limits."""

    preview = 0

    def reset(self, context):
        m, s = context.motor, context.settings.smc
        self.gain = m.Ra * m.J / m.Kt
        self.w_coeff = (m.Ra * m.b + m.Kb * m.Kt) / (m.Ra * m.J) - s.C
        self.K, self.C, self.v_max = s.K, s.C, context.v_max_V

    def step(self, k, t, reference, measurement):
        e = reference.theta_m - measurement.theta_m
        sigma = reference.dtheta_m - measurement.omega_m + self.C * e  # eq. (7)
        v = self.gain * (reference.ddtheta_m + self.C * reference.dtheta_m
                         + self.w_coeff * measurement.omega_m + self.K * sigma)  # eq. (12)
        return np.clip(v, -self.v_max, self.v_max), {"sigma": sigma}


@pytest.mark.parametrize("case, duration", [("2", 6.0), ("3", 0.5), ("4", 6.0)])
def test_a_users_law_reproduces_nonsync(case, duration):
    ours = rrr.simulate(case, MySMC(), duration_s=duration)
    built_in = rrr.simulate(case, "NONSYNC", duration_s=duration)
    assert ours.controller == "MySMC"
    scale = np.max(np.abs(built_in.theta))
    assert np.max(np.abs(ours.theta - built_in.theta)) <= 1e-12 * scale
    assert_allclose(ours.voltage, built_in.voltage, rtol=0, atol=1e-12)
    assert_allclose(ours.pose, built_in.pose, rtol=0, atol=1e-12)
    # the record is collected per control period
    assert ours.internals["sigma"].shape == (len(ours.t) - 1, 3)


def test_records_are_stacked_whatever_the_law():
    class Counter:
        preview = 0

        def reset(self, context):
            self.dt = context.dt_s

        def step(self, k, t, reference, measurement):
            v = 1e-3 * (k + 1) * np.array([1.0, -1.0, 0.5])
            return v, {"k": k, "t": t, "pose_given": measurement.pose is not None}

    r = rrr.simulate(1, Counter(), duration_s=0.2)
    assert_array_equal(r.internals["k"], np.arange(20))
    assert_allclose(r.internals["t"], r.t[:-1], atol=1e-15)
    assert not r.internals["pose_given"].any()
    want = 1e-3 * (np.arange(20)[:, None] + 1) * np.array([1.0, -1.0, 0.5])
    assert_array_equal(r.voltage, want)
    assert_array_equal(r.voltage_track, want)  # no tracking part named: the voltage
    assert_array_equal(r.voltage_sync, 0.0)
    assert not r.saturated.any()


def test_a_preview_law_sees_the_next_samples_even_past_the_end():
    seen = {}

    class Looker:
        preview = 5

        def reset(self, context):
            seen["dt"] = context.dt_s

        def step(self, k, t, reference, measurement):
            seen[k] = (reference.preview_theta_m.copy(), reference.preview_pose.copy())
            assert_array_equal(reference.preview_theta_m[0], reference.theta_m)
            return np.zeros(3), {}

    traj = QuinticTrajectory((0.5, 0.35, 0.0), (0.51, 0.36, 0.05), 0.3)
    sc = get_scenario(1).replace(trajectory=traj, duration_s=0.3, initial_pose=[0.5, 0.35, 0])
    r = rrr.simulate(sc, Looker())
    n = len(r.t) - 1
    for k in (0, 7, n - 1):
        th, pose = seen[k]
        assert th.shape == pose.shape == (6, 3)
        t = (k + np.arange(6)) * seen["dt"]
        assert_allclose(pose, traj.sample(t)[0], atol=1e-15)
        want = kin.actuator_trajectory(*traj.sample(t), rrr.RobotParams.paper())[0]
        assert_allclose(th, want + 2 * np.pi * np.round((th[0] - want[0]) / (2 * np.pi)),
                        atol=1e-12)
    # past the end of the run the quintic is held at its goal
    assert_allclose(seen[n - 1][1][-1], traj.goal, atol=1e-15)


def test_the_reference_is_the_scenarios_trajectory():
    traj = QuinticTrajectory((0.5, 0.35, 0.0), (0.52, 0.34, -0.05), 1.0, t_start_s=0.2)
    r = rrr.simulate(get_scenario(1).replace(trajectory=traj, duration_s=3.0), "NONSYNC")
    assert_allclose(r.pose_ref, traj.sample(r.t)[0], atol=1e-15)
    # the controller follows it to the goal: the error shrinks while the goal is held
    err = np.linalg.norm(r.pose[:, :2] - np.asarray(traj.goal[:2]), axis=1)
    assert err[-1] < 0.5 * err[np.searchsorted(r.t, 1.2)] and err[-1] < 5e-3


def test_the_amplifier_limits_any_law_and_a_bad_voltage_is_an_error():
    class Shouting:
        preview = 0

        def reset(self, context):
            pass

        def step(self, k, t, reference, measurement):
            return np.array([100.0, -100.0, 1e-4]), {}

    r = rrr.simulate(1, Shouting(), duration_s=0.05, **{"control.v_max_V": 1e-3})
    assert_array_equal(r.voltage[0], [1e-3, -1e-3, 1e-4])
    assert_array_equal(r.saturated[0], [True, True, False])

    class Wrong(Shouting):
        def step(self, k, t, reference, measurement):
            return np.zeros(2), {}

    with pytest.raises(ConfigError, match="shape"):
        rrr.simulate(1, Wrong(), duration_s=0.05)
    with pytest.raises(ConfigError, match="not a ControlLaw"):
        rrr.simulate(1, object(), duration_s=0.05)


def test_the_registry_builds_paper_laws_and_users_laws():
    assert {"NONSYNC", "SYNC1", "SYNC2"} <= set(LAWS)
    law = make_law("SYNC2", {"smc": {"K": 20.0}})
    assert law.settings.smc.K == 20.0
    with pytest.raises(ConfigError, match="NOPE"):
        make_law("NOPE")
    with pytest.raises(ConfigError, match="K"):
        make_law("NONSYNC", {"smc": {"K": -1.0}})
    register_law("TEST-MYSMC", lambda settings: MySMC())
    try:
        with pytest.raises(ValueError, match="registered already"):
            register_law("TEST-MYSMC", lambda settings: MySMC())
        a = rrr.simulate(2, "TEST-MYSMC", duration_s=0.5)
        b = rrr.simulate(2, MySMC(), duration_s=0.5)
        assert_array_equal(a.theta, b.theta)
        assert a.controller == "TEST-MYSMC"
    finally:
        del LAWS["TEST-MYSMC"]


def test_a_scenario_object_runs_exactly_like_a_case_key_with_overrides():
    over = {"control.smc.K": 20.0, "dt_s": 0.005, "seed": 3}
    a = rrr.simulate(2, "SYNC2", **over)
    b = rrr.simulate(get_scenario("2").replace(**over), "SYNC2")
    for name in a._ARRAYS:
        assert_array_equal(getattr(a, name), getattr(b, name))
    assert_array_equal(a.internals["eta"], b.internals["eta"])


# -- Scenario ---------------------------------------------------------------------------------

def _scenarios():
    base = [get_scenario(k) for k in "1234"]
    traj = SampledTrajectory((0.0, 0.5, 1.0), ((0.5, 0.35, 0.0), (0.51, 0.35, 0.01),
                                                (0.5, 0.36, 0.0)))
    base.append(base[1].replace(trajectory=traj, **{"control.pidnn.eta_max": 0.5,
                                                      "mismatch.Kb": 0.98, "gear_ratio": 7.3}))
    base.append(base[0].replace(trajectory=QuinticTrajectory((0.5, 0.35, 0), (0.5, 0.36, 0.1),
                                                             2.0), substeps=3))
    return base


@pytest.mark.parametrize("sc", _scenarios(), ids=lambda s: s.key + s.trajectory.__class__.__name__)
def test_scenario_round_trips_through_dict_json_and_toml(sc):
    d = sc.to_dict()
    assert Scenario.from_dict(d) == sc
    assert Scenario.from_dict(json.loads(json.dumps(d))) == sc
    assert Scenario.from_json(sc.to_json()) == sc
    assert Scenario.from_toml(sc.to_toml()) == sc
    assert Scenario.from_dict(d).to_dict() == d


def test_get_scenario_is_the_paper_case():
    sc = get_scenario(4)
    assert sc.key == "4" and sc.dt_s == 0.01 and sc.duration_s == 6.0
    assert isinstance(sc.disturbance, SinusoidDisturbance)
    assert sc.mismatch == Mismatch(J=1.2, Kt=0.8, Ra=1.2)
    assert sc.trajectory == CircleTrajectory()
    assert isinstance(get_scenario(1).disturbance, NoDisturbance)
    assert get_scenario(3).plant == "multibody"
    with pytest.raises(ConfigError, match="case 9"):
        get_scenario(9)


def test_replace_is_validated_and_leaves_the_original():
    sc = get_scenario(2)
    new = sc.replace(**{"control.smc.K": 20, "dt_s": 1e-3, "trajectory.radius_m": 0.02})
    assert new.control.smc.K == 20.0 and isinstance(new.dt_s, float)
    assert new.trajectory.radius_m == 0.02 and sc.trajectory.radius_m == 0.03
    assert sc.control.smc.K == 10.0
    with pytest.raises(AttributeError):
        sc.dt_s = 1.0  # frozen
    for key, value, fragment in [
        ("dt_s", -1.0, "dt_s"),
        ("dt_s", "fast", "dt_s"),
        ("control.smc.K", "abc", "control.smc.K"),
        ("control.smc.nope", 1.0, "control.smc.nope"),
        ("nope", 1, "nope"),
        ("disturbance.amplitudes_Nm", [float("nan"), 0, 0], "amplitudes_Nm"),
        ("trajectory.radius_m", -0.01, "radius_m"),
        ("trajectory.nope", 1.0, "trajectory.nope"),
        ("trajectory", {"kind": "spiral"}, "spiral"),
        ("mismatch.Kb", 0.0, "mismatch.Kb"),
        ("plant", "rigid", "plant"),
    ]:
        with pytest.raises(ConfigError, match=fragment.replace(".", r"\.")):
            sc.replace(**{key: value})


def test_user_objects_in_a_scenario():
    class Kick:
        def torques(self, t, rng):
            return np.where(np.asarray(t)[:, None] > 0.1, 1e-5, 0.0) * np.ones((1, 3))

    sc = get_scenario(1).replace(disturbance=Kick(), duration_s=0.3)
    r = rrr.simulate(sc, "NONSYNC")
    assert_array_equal(r.disturbance[:11], 0.0)
    assert_array_equal(r.disturbance[11:], 1e-5)
    # the torque loads the motors from period 11 on: the run is the undisturbed one through
    # sample 11, and at sample 12 it lags by the motor's ZOH response to 1e-5 N m (by hand)
    from scipy.linalg import expm

    m = rrr.RobotParams.paper().motor
    A = np.array([[0, 1, 0], [0, -m.b / m.J, m.Kt / m.J], [0, -m.Kb / m.La, -m.Ra / m.La]])
    B = np.array([[0.0], [-1 / m.J], [0.0]])  # the load torque's column
    Bd = expm(np.block([[A, B], [np.zeros((1, 4))]]) * 0.01)[:3, 3]
    assert Bd[0] < 0  # a positive load torque holds the shaft back
    for engine in ("auto", "python"):
        kicked = rrr.simulate(sc, "NONSYNC", engine=engine)
        free = rrr.simulate(sc.replace(disturbance=None), "NONSYNC", engine=engine)
        assert_array_equal(kicked.theta[:12], free.theta[:12])
        assert_allclose(kicked.theta[12] - free.theta[12], np.full(3, Bd[0] * 1e-5), rtol=1e-6)
        assert_allclose(kicked.omega_m[12] - free.omega_m[12], np.full(3, Bd[1] * 1e-5),
                        rtol=1e-6)
    with pytest.raises(ConfigError, match="no dict form"):
        sc.to_dict()
    assert sc.replace(dt_s=0.005).disturbance is sc.disturbance
    with pytest.raises(ConfigError, match="disturbance"):
        sc.replace(**{"disturbance.amplitudes_Nm": [1, 2, 3]})
    assert isinstance(sc.replace(disturbance=None).disturbance, NoDisturbance)
    sc2 = sc.replace(control=ControlSettings(v_max_V=12.0), mismatch=Mismatch(J=1.1))
    assert sc2.control.v_max_V == 12.0 and sc2.mismatch.J == 1.1


# -- plants -------------------------------------------------------------------------------------

def test_plants_are_classes_and_a_plant_can_be_passed():
    assert isinstance(make_plant("decoupled"), DecoupledPlant)
    assert isinstance(make_plant("multibody"), MultibodyPlant)
    plant = make_plant("decoupled", gear_ratio=2.0)
    a = rrr.simulate(2, "NONSYNC", plant, duration_s=1.0)
    b = rrr.simulate(2, "NONSYNC", gear_ratio=2.0, duration_s=1.0)
    assert_array_equal(a.theta, b.theta)
    assert a.settings["gear_ratio"] == 2.0


def test_the_operating_point_follows_any_trajectory():
    traj = QuinticTrajectory((0.5, 0.35, 0.0), (0.52, 0.36, 0.05), 1.0)
    for name in ("decoupled", "multibody"):
        plant = make_plant(name)
        x0, u0 = rrr.trajectory_operating_point(plant, 0.4, trajectory=traj)
        pose, vel, acc = (a[0] for a in traj.sample([0.4]))
        if name == "multibody":
            assert_allclose(x0[:6], np.concatenate([pose, vel]), atol=1e-15)
            # the currents give the trajectory's acceleration
            assert_allclose(plant.evaluate_rhs(x0, np.zeros(6))[3:6], acc, atol=1e-9)
        else:
            th, dth, ddth = kin.actuator_trajectory(pose, vel, acc, rrr.RobotParams.paper())
            assert_allclose(x0[3:6], dth[0], atol=1e-12)
            # the motors' inverse dynamics by hand: i = (J th'' + b th') / Kt, V = Ra i + Kb w
            m = rrr.RobotParams.paper().motor
            i = (m.J * ddth[0] + m.b * dth[0]) / m.Kt
            assert_allclose(np.angle(np.exp(1j * (x0[:3] - th[0]))), 0.0, atol=1e-12)
            assert_allclose(x0[6:9], i, rtol=1e-12, atol=1e-15)
            assert_allclose(u0, np.r_[m.Ra * i + m.Kb * dth[0], 0, 0, 0], rtol=1e-12,
                            atol=1e-15)
            # so the motors accelerate as the trajectory does, at a steady current
            assert_allclose(plant.evaluate_rhs(x0, u0)[3:9], np.r_[ddth[0], 0, 0, 0],
                            rtol=1e-9, atol=1e-9)


# -- the compiled loop ------------------------------------------------------------------------

@pytest.mark.parametrize("law, settings", [
    ("NONSYNC", {}),
    ("NONSYNC", {"control.smc.didt": "measured", "control.smc.switching_gain": 0.5}),
    ("NONSYNC", {"control.v_max_V": 0.005, "control.smc.K": 40.0}),  # saturates
    ("SYNC2", {}),
    ("SYNC2", {"control.pidnn.eta_max": 1e-3, "mismatch.J": 1.2}),  # clips eta
    ("SYNC2", {"control.pidnn.learning": False, "control.pidnn.clip_inputs": False}),
    ("SYNC2", {"control.v_max_V": 0.003, "control.pidnn.output_gain_V": 1e-4,
               "duration_s": 1.0, "control.smc.didt": "measured"}),  # anti-windup acts
    ("SYNC2", {"control.pidnn.w_min": 0.2, "control.pidnn.q_min": 1e-3,
               "control.pidnn.du_min": 1e-6, "control.pidnn.sign0": -1}),  # guards fire
])
def test_the_compiled_loop_gives_the_python_steps_results(law, settings):
    """Bitwise: the compiled step is the Python law's arithmetic in the same order."""
    a = rrr.simulate(2, law, **settings)
    b = rrr.simulate(2, law, engine="python", **settings)
    for name in a._ARRAYS:
        assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert sorted(a.internals) == sorted(b.internals)
    for name in b.internals:
        assert_array_equal(a.internals[name], b.internals[name], err_msg=name)
    assert a.guard_hits == b.guard_hits
    if "control.v_max_V" in settings:
        assert a.saturated.any() and not a.saturated.all()
    if "control.pidnn.eta_max" in settings:
        assert a.guard_hits["eta_clipped"] > 0
    if "control.pidnn.w_min" in settings:
        assert a.guard_hits["q_small"] > 0 and a.guard_hits["w_small"] > 0


@pytest.mark.parametrize("law", ["NONSYNC", "SYNC2"])
@pytest.mark.parametrize("settings", [
    {"duration_s": 1.0},
    {"duration_s": 1.0, "mismatch.J": 1.05, "gear_ratio": 7.3},
    {"duration_s": 0.5, "substeps": 40},
])
def test_the_compiled_multibody_loop_gives_the_python_steps_results(law, settings):
    a = rrr.simulate(3, law, **settings)
    b = rrr.simulate(3, law, engine="python", **settings)
    for name in a._ARRAYS:
        assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    for name in b.internals:
        assert_array_equal(a.internals[name], b.internals[name], err_msg=name)


def test_the_compiled_multibody_loop_stops_where_the_python_steps_do():
    # a constant 0.05 N m on one shaft drives the chain through a singularity
    over = {"disturbance.amplitudes_Nm": [0.05, 0, 0], "disturbance.frequencies_Hz": [0, 0, 0],
            "disturbance.phases_rad": [np.pi / 2] * 3, "duration_s": 3.0}
    errors = []
    for engine in ("auto", "python"):
        with pytest.raises(rrr.SimulationDivergedError) as info:
            rrr.simulate(get_scenario(3).replace(**over), "NONSYNC", engine=engine)
        errors.append(info.value)
    assert str(errors[0]) == str(errors[1])
    assert errors[0].partial is not None
    assert_array_equal(errors[0].partial.pose, errors[1].partial.pose)


def test_the_compiled_loop_reports_a_divergence_like_the_python_steps():
    over = {"control.smc.K": 1e4, "duration_s": 2.0}
    errors = []
    for engine in ("auto", "python"):
        with pytest.raises(rrr.SimulationDivergedError) as info:
            rrr.simulate(1, "NONSYNC", engine=engine, **over)
        errors.append(info.value)
    assert errors[0].time_s == errors[1].time_s
    assert str(errors[0]) == str(errors[1])
    assert errors[0].partial is not None
    assert_allclose(errors[0].partial.theta, errors[1].partial.theta, rtol=0, atol=1e-12)


def test_engine_must_be_known():
    with pytest.raises(ConfigError, match="engine = 'fast'"):
        rrr.simulate(1, "NONSYNC", engine="fast")


def test_the_workspace_check_takes_the_scenarios_trajectory():
    paper = get_scenario(1).check_workspace()
    t, poses = rrr.paper_trajectory()
    assert_allclose(paper.min_distance_m, rrr.check_trajectory(t, poses).min_distance_m)
    # a quintic that runs out of the reachable workspace fails the check
    out = get_scenario(1).replace(trajectory=QuinticTrajectory((0.5, 0.35, 0), (2.0, 0.35, 0),
                                                               2.0), duration_s=2.0)
    assert paper.ok and not out.check_workspace().ok


# -- what a law can get wrong, and what the engine says --------------------------------------

class _Law:
    preview = 0

    def __init__(self, out=None, preview=0, record=None):
        self.out, self.preview, self.record = out, preview, record

    def reset(self, context):
        pass

    def step(self, k, t, reference, measurement):
        if self.record is not None:
            return np.zeros(3), self.record(k)
        return self.out


@pytest.mark.parametrize("law, fragment", [
    (_Law(out=np.zeros(3)), "must return \\(voltage, record\\)"),
    (_Law(out=None), "must return \\(voltage, record\\)"),
    (_Law(out=("abc", {})), "expected 3 numbers"),
    (_Law(out=(np.zeros(3) + 1j, {})), "complex voltage"),
    (_Law(out=(np.zeros(3), [1, 2])), "expected a dict"),
    (_Law(out=(np.zeros(3), {"v_track_V": np.zeros(4)})), "v_track_V, v_sync_V or saturated"),
    (_Law(out=(np.zeros(3), {}), preview=2.5), "preview = 2.5"),
    (_Law(out=(np.zeros(3), {}), preview=True), "preview = True"),
    (_Law(record=lambda k: {"a": np.zeros(3 if k < 5 else 4)}), "record 'a' has shape"),
    (_Law(record=lambda k: {"a": 1.0} if k >= 10 else {}), "every step must record the "),
    (_Law, "is a class: pass an instance"),
])
def test_a_law_that_breaks_the_protocol_is_named(law, fragment):
    with pytest.raises(ConfigError, match=fragment):
        rrr.simulate(1, law, duration_s=0.2)


def test_a_huge_preview_is_refused_before_any_allocation():
    with pytest.raises(rrr.RunTooLargeError):
        rrr.simulate(1, _Law(out=(np.zeros(3), {}), preview=10**12), duration_s=0.2)


def test_a_law_that_raises_says_where_and_a_nan_voltage_is_the_laws():
    class Raises(_Law):
        def step(self, k, t, reference, measurement):
            if k == 7:
                raise ZeroDivisionError("boom")
            return np.zeros(3), {}

    with pytest.raises(ZeroDivisionError) as info:
        rrr.simulate(1, Raises(), duration_s=0.2)
    assert "in the law 'Raises' at step k = 7, t = 0.07 s" in info.value.__notes__[0]
    with pytest.raises(rrr.SimulationDivergedError, match="the law '_Law' returned the "
                                                          "voltage \\[nan"):
        rrr.simulate(1, _Law(out=(np.full(3, np.nan), {})), duration_s=0.2)


def test_a_registered_factory_must_make_a_law_and_a_plant_must_be_a_plant():
    register_law("TEST-NOT-A-LAW", lambda settings: 42)
    try:
        with pytest.raises(ConfigError, match="not a ControlLaw"):
            rrr.simulate(1, "TEST-NOT-A-LAW", duration_s=0.2)
    finally:
        del LAWS["TEST-NOT-A-LAW"]
    with pytest.raises(ConfigError, match="plant = 3"):
        rrr.simulate(1, "NONSYNC", 3, duration_s=0.2)
    with pytest.raises(ValueError, match="without commas"):
        register_law("A,B", lambda settings: MySMC())


def test_trajectory_settings_are_listed_and_their_errors_named(tmp_path):
    text = rrr.describe_settings()
    for key in ("trajectory.kind", "trajectory.radius_m", "trajectory.csv",
                "trajectory.duration_s"):
        assert key in text
    from rrr_analysis.settings import TRAJECTORY_SETTINGS

    circle = CircleTrajectory()
    for s in TRAJECTORY_SETTINGS:  # the documented defaults are the class's
        field = s.key.split(".")[1]
        if hasattr(circle, field):
            assert list(np.atleast_1d(getattr(circle, field))) == \
                list(np.atleast_1d(s.default)), s.key
    sc = get_scenario(1)
    for key, value, fragment in [
        ("trajectory.radius_m", "x", "trajectory.radius_m = 'x': expected a number"),
        ("trajectory.omega_rad_s", float("inf"), "trajectory.omega_rad_s = inf"),
        ("trajectory.kind", "spiral", "trajectory.kind = 'spiral': unknown"),
        ("trajectory.kind", "quintic", "give the whole table"),
        ("trajectory", {"kind": "quintic"}, "needs trajectory.start, trajectory.goal"),
        ("foo", 1, "unknown setting 'foo' = 1 .*trajectory"),
    ]:
        with pytest.raises(ConfigError, match=fragment):
            sc.replace(**{key: value})
    csv = tmp_path / "t.csv"
    csv.write_text("t,x,y,phi\n0,0.5,0.35,0\n1,0.51,0.35,0\n2,0.51,0.36,0.02\n")
    traj = sc.replace(trajectory={"kind": "sampled", "csv": str(csv)}).trajectory
    assert traj == SampledTrajectory.from_csv(csv)
    with pytest.raises(ConfigError, match="scenario JSON"):
        Scenario.from_json("{")


def test_energy_is_the_integral_of_voltage_times_current():
    """``energy_J`` against the exact integral of V i for constant voltages on the
    decoupled motors: the motor ODE with the energy as a fourth state, solved to 1e-12
    (an independent reference: the electrical balance, not the metric's trapezoid)."""
    from scipy.integrate import solve_ivp

    from rrr_analysis.controllers import OpenLoopLaw
    from rrr_analysis.dynamics import motor_matrices

    V = np.array([1.0, -2.0, 0.5])
    dt, T = 2e-5, 0.05  # the trapezoid resolves the 0.25 ms electrical time constant
    n = int(round(T / dt))
    # geared, so the motors' turns move the joints only a little
    r = rrr.simulate("1", OpenLoopLaw(np.tile(V, (n, 1))), dt_s=dt, duration_s=T,
                     gear_ratio=130.0)
    A, B = motor_matrices(rrr.RobotParams.paper().motor)
    exact = 0.0
    for v in V:
        def f(_, s, v=v):
            return np.r_[A @ s[:3] + B[:, 0] * v, v * s[2]]
        exact += solve_ivp(f, (0, T), np.zeros(4), method="Radau", rtol=1e-12,
                           atol=1e-14).y[3, -1]
    assert exact > 0
    assert r.metrics()["energy_J"] == pytest.approx(exact, rel=5e-4)
