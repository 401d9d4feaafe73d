"""Options and error paths of point-to-point motion (rrr_analysis.optimal.point_to_point):
the minimum-time search's bracket and its two failures (on a stand-in problem whose
feasible durations are known), the copper loss of one step on either plant against an
adaptive ODE solve, the default duration, and the inputs refused by name."""

import importlib

import numpy as np
import pytest
import scipy.integrate

import rrr_analysis as rrr
from rrr_analysis.optimal import DEMO_GOAL, DEMO_START, OCPInfeasibleError, point_to_point
from rrr_analysis.optimal.ocp import OCPSolveError

# the module (its name in rrr_analysis.optimal is the function's)
p2p = importlib.import_module("rrr_analysis.optimal.point_to_point")


class _Threshold:
    """A stand-in move: feasible from ``t_min`` s on (its pose, the duration)."""

    def __init__(self, t_min):
        self.t_min, self.calls = t_min, []

    def solve(self, T, poses=None):
        self.calls.append(T)
        if T < self.t_min:
            raise OCPSolveError("too short", "Infeasible_Problem_Detected", {"iterations": 3})

        class R:
            pose = np.full((2, 3), T)
            stats = {"status": "Solve_Succeeded", "iterations": 5}
        return R()


@pytest.mark.parametrize("first", [0.01, 0.29, 0.31, 5.0])  # grow from below, or shrink
def test_the_minimum_time_search_brackets_the_threshold_within_rtol(first):
    move, rtol = _Threshold(0.3), 1e-3
    best, lo, hi, log = p2p._minimum_time(move, first, rtol)
    assert lo < 0.3 <= hi and hi - lo <= rtol * hi
    assert best.pose[0, 0] == hi  # the result is the shortest feasible duration's
    assert [e["duration_s"] for e in log] == move.calls
    assert all(e["feasible"] == (e["duration_s"] >= 0.3) for e in log)
    assert {e["status"] for e in log if not e["feasible"]} == {"Infeasible_Problem_Detected"}


def test_no_feasible_duration_is_an_infeasible_error_with_the_statuses():
    move = _Threshold(np.inf)
    with pytest.raises(OCPInfeasibleError, match=r"no feasible duration up to 2560 s \(the "
                                                 r"solver's statuses: \['Infeasible_Problem"):
        p2p._minimum_time(move, 1.0, 1e-3)
    assert len(move.calls) == 1 + p2p._MAX_HALVINGS  # 1 s, 1.25 s, then doubled: 1.25 * 2**11 s


def test_a_duration_feasible_however_short_is_a_solve_error():
    move = _Threshold(0.0)
    with pytest.raises(OCPSolveError, match=rf"still feasible at .* s after "
                                            rf"{p2p._MAX_HALVINGS} halvings") as info:
        p2p._minimum_time(move, 1.0, 1e-3)
    assert info.value.status == "no bracket"
    assert not isinstance(info.value, OCPInfeasibleError)  # it is not the limits' doing
    assert move.calls[-1] == pytest.approx(1.0 / 1.25 / 2.0 ** (p2p._MAX_HALVINGS - 1))


def _reference_loss(plant, x0, u, dt):
    """int_0^dt Ra |i|^2 of the plant's ODE from x0 under held u, by an adaptive solver
    (not the package's integrator)."""
    ix = plant.state_index("i1")
    Ra = plant.params.motor.Ra
    rhs = plant.rhs

    def f(t, z):
        dx = np.asarray(rhs(z[:-1], u)).ravel()
        return np.append(dx, Ra * np.sum(z[ix:ix + 3] ** 2))

    sol = scipy.integrate.solve_ivp(f, (0, dt), np.append(x0, 0.0), method="Radau",
                                    rtol=1e-11, atol=1e-14)
    return sol.y[-1, -1]


@pytest.mark.parametrize("name, rtol", [
    ("decoupled", 1e-8),  # Van Loan: exact up to rounding
    ("multibody", 1e-4)])  # RK4 at four times the plant's substeps (the docstring: 5e-5)
def test_the_copper_loss_of_a_step_is_the_integral_of_Ra_i2(name, rtol):
    plant = rrr.make_plant(name)
    dt = 0.01
    x0 = np.array(plant.rest_state(DEMO_START), dtype=float)
    ix = plant.state_index("i1")
    x0[ix:ix + 3] = [0.2, -0.1, 0.05]  # A: currents to dissipate
    u = np.array([0.5, -0.3, 0.2] + [0.0] * (plant.nu - 3))
    got = float(p2p.energy_step(plant, dt)(x0, u))
    want = _reference_loss(plant, x0, u, dt)
    assert want > 1e-5
    assert got == pytest.approx(want, rel=rtol)


def test_the_default_duration_is_twice_the_minimum_with_the_coarser_tolerance(monkeypatch):
    """Without a duration, ``'energy'`` solves at DEFAULT_DURATION_FACTOR (2) times the
    minimum time, searched to DEFAULT_DURATION_RTOL (1e-2) at least (the search stubbed:
    it is point_to_point's other test's, slow)."""
    seen = {}

    def fake_minimum_time(move, first, rtol):
        seen["rtol"] = rtol
        best = move.solve(0.2)
        return best, 0.09, 0.1, [{"duration_s": 0.1}]

    monkeypatch.setattr(p2p, "_minimum_time", fake_minimum_time)
    res = point_to_point(DEMO_START, DEMO_GOAL, intervals=10, rtol=1e-4)
    assert seen["rtol"] == 1e-2
    assert res.duration_s == pytest.approx(0.2) and res.t[-1] == pytest.approx(0.2)
    assert res.stats["minimum_duration_s"] == 0.1 and res.stats["bracket_s"] == (0.09, 0.1)
    assert res.stats["objective"] == "energy" and res.name == "P2P-ENERGY"


@pytest.mark.parametrize("kwargs, match", [
    ({"intervals": 1}, r"intervals = 1: must be a whole number >= 2"),
    ({"intervals": 2.5}, r"intervals = 2.5: must be a whole number >= 2"),
    ({"intervals": True}, r"intervals = True: must be a whole number >= 2"),
    ({"rtol": 0.0}, r"rtol = 0.0: must be a number in \(0, 1\)"),
    ({"rtol": 1}, r"rtol = 1: must be a number in \(0, 1\)"),
    ({"rtol": True}, r"rtol = True: must be a number in \(0, 1\)"),
    ({"start": "here"}, r"start = 'here': expected 3 finite numbers"),
    ({"start": (0.5, "y", 0.0)}, r"start = \(0.5, 'y', 0.0\): expected 3 finite numbers"),
    ({"goal": (0.5, np.nan, 0.0)}, r"goal = \(0.5, nan, 0.0\): expected 3 finite numbers"),
    ({"duration_s": True}, r"duration_s = True: must be a positive number"),
    ({"duration_s": np.inf}, r"duration_s = inf: must be a positive number"),
])
def test_bad_options_are_refused_by_name(kwargs, match):
    args = {"start": DEMO_START, "goal": DEMO_GOAL, "duration_s": 0.05, **kwargs}
    with pytest.raises(rrr.ConfigError, match=match):
        point_to_point(**args)
