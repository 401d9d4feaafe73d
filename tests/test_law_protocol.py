"""The control-law protocol's data types (rrr_analysis.controllers.law): what a Reference
view shows of the run's arrays, its error for an unknown name, the Measurement, and the
structural ControlLaw check."""

import numpy as np
import pytest
from numpy.testing import assert_array_equal

import rrr_analysis as rrr
from rrr_analysis.controllers.law import ControlLaw, LawContext, Measurement, Reference
from rrr_analysis.params import RobotParams


def _arrays(rows=6):
    return {"theta_m": np.arange(3.0 * rows).reshape(rows, 3),
            "pose": -np.arange(3.0 * rows).reshape(rows, 3)}


@pytest.mark.parametrize("i, n", [(0, 0), (1, 2), (3, 2)])
def test_a_reference_shows_row_i_and_the_next_n_rows_as_its_preview(i, n):
    """Row i of each array, and rows i..i+n (n + 1 of them) under preview_<name>."""
    a = _arrays()
    ref = Reference(a, i, n)
    assert_array_equal(ref.theta_m, [3 * i, 3 * i + 1, 3 * i + 2])
    assert_array_equal(ref.pose, -np.array([3 * i, 3 * i + 1, 3 * i + 2]))
    want = np.array([[3 * r, 3 * r + 1, 3 * r + 2] for r in range(i, i + n + 1)], float)
    assert_array_equal(ref.preview_theta_m, want)


def test_an_unknown_reference_name_raises_attribute_error_naming_the_known_ones():
    ref = Reference(_arrays(), 0, 1)
    with pytest.raises(AttributeError, match=r"Reference has no 'omega' \(known: theta_m, "
                                             r"pose, and preview_<name>\)"):
        ref.omega  # noqa: B018
    with pytest.raises(AttributeError, match="no 'preview_omega'"):
        ref.preview_omega  # noqa: B018
    assert not hasattr(ref, "omega")  # getattr's default works: AttributeError, not KeyError


def test_a_reference_lists_its_names_and_says_which_step_it_shows():
    ref = Reference(_arrays(), 2, 1)
    assert dir(ref) == sorted(["theta_m", "pose", "preview_theta_m", "preview_pose"])
    assert repr(ref) == ("Reference(step 2, preview 1: pose, preview_pose, preview_theta_m, "
                         "theta_m)")


def test_a_measurement_keeps_what_it_is_given_and_shows_it():
    m = Measurement(np.array([1.0, 2.0, 3.0]), np.zeros(3), np.full(3, 0.5))
    assert m.pose is None  # the decoupled plant's: not measured
    assert repr(m) == ("Measurement(theta_m=array([1., 2., 3.]), omega_m=array([0., 0., 0.]), "
                       "current=array([0.5, 0.5, 0.5]), pose=None)")
    with pytest.raises(AttributeError):
        m.extra = 1  # slots: a typo in a law cannot add a field silently


def test_the_context_builds_its_plant_once_and_gives_the_nominal_motor():
    calls = []
    params = RobotParams.from_dict({"motor": {"Ra": 0.5}})

    def factory():
        calls.append(1)
        return object()

    ctx = LawContext(params=params, plant_name="decoupled", gear_ratio=1.0, dt_s=0.01,
                     control_period_s=0.01, substeps=1, v_max_V=24.0, trajectory=None,
                     settings=None, plant_factory=factory)
    assert calls == []  # not built until asked for
    assert ctx.plant is ctx.plant and calls == [1]
    assert ctx.motor.Ra == 0.5


class _Full:
    preview = 0

    def reset(self, context):
        pass

    def step(self, k, t, reference, measurement):
        return np.zeros(3), None


class _NoStep:
    preview = 0

    def reset(self, context):
        pass


def test_control_law_checks_for_the_members_the_engine_calls():
    assert isinstance(_Full(), ControlLaw)
    assert not isinstance(_NoStep(), ControlLaw)


def test_a_law_returning_no_record_runs_with_its_voltages_held():
    """A law that returns a constant 0.1 V and no record: the result's voltages are those,
    and the result has no internals."""

    class Constant(_Full):
        def step(self, k, t, reference, measurement):
            return np.array([0.1, -0.1, 0.0]), None

    r = rrr.simulate(1, Constant(), duration_s=0.05)
    assert_array_equal(r.voltage, np.tile([0.1, -0.1, 0.0], (5, 1)))
    assert len(r.internals) == 0



class _HalfVoltage(rrr.PaperLaw):
    """NONSYNC with half its voltage: a subclass whose own step is the law."""

    def __init__(self, settings=None):
        super().__init__("NONSYNC", settings)

    def step(self, k, t, reference, measurement):
        v, record = super().step(k, t, reference, measurement)
        return 0.5 * v, record


def test_a_paper_law_subclass_with_its_own_step_runs_that_step_in_every_engine():
    """The compiled loop has the paper's step only: a subclass that overrides step runs
    step by step whichever engine is asked for, or its step would be silently ignored."""
    sc = rrr.get_scenario(2).replace(duration_s=0.1)
    steps = rrr.simulate(sc, _HalfVoltage(), engine="python")
    paper = rrr.simulate(sc, "NONSYNC", engine="python")
    # the same first measurement (the run starts at rest on the reference): half the voltage
    assert_array_equal(steps.voltage[0], 0.5 * paper.voltage[0])
    assert not np.allclose(steps.voltage, paper.voltage)
    assert_array_equal(rrr.simulate(sc, _HalfVoltage()).voltage, steps.voltage)


def test_a_sync1_subclass_that_records_no_eps_finishes_with_its_own_records():
    """finish reshapes SYNC1's eps only where a run recorded one: a subclass that keeps
    only the ANFIS's u_sync_V of its record runs to the end with SYNC1's voltages."""

    class SyncOnly(rrr.PaperLaw):
        def step(self, k, t, reference, measurement):
            v, record = super().step(k, t, reference, measurement)
            return v, {"u_sync_V": record["u_sync_V"]}

    own = rrr.simulate(1, SyncOnly("SYNC1"), duration_s=0.05)
    paper = rrr.simulate(1, "SYNC1", duration_s=0.05, engine="python")
    assert sorted(own.internals) == ["u_sync_V"]
    assert_array_equal(own.voltage, paper.voltage)
    assert_array_equal(own.internals["u_sync_V"], paper.internals["u_sync_V"])


def test_an_open_loop_law_holds_its_own_read_only_float_copy_and_is_named():
    given = np.array([[1, 2, 3], [4, 5, 6]])  # integers: taken as volts, as floats
    law = rrr.OpenLoopLaw(given)
    assert law.name == "OPEN-LOOP"
    assert law.voltages.dtype == np.float64
    assert_array_equal(law.voltages, given)
    given[0, 0] = 99  # the caller's array is not the law's
    assert law.voltages[0, 0] == 1.0
    with pytest.raises(ValueError, match="read-only"):
        law.voltages[0, 0] = 7.0
