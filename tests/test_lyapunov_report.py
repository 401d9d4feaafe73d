"""lyapunov_report's arithmetic and lyapunov_check's plumbing, against hand-made records.

The expected values are formed here from the definitions of the module docstring and the
paper's eqs. (24), (25) and (34): 2 eta* = -2 A / (B q) with A = sum_j eps_j K_j S_j,
B = sum_j (K_j S_j)^2 and K_j = (eps_max - eps_min) / 2; the predicted dV2 counts as
non-positive up to 1e-10 V2; a step is after the transient when t_k >= transient_s - 1 ns.
The records use dyadic numbers, so that every bound of the eta interval is exact and an eta
can sit exactly on either end.  tests/test_lyapunov.py covers the timing of the realized
dV2, the verdict and the baselines of the paper's case 2.
"""

import dataclasses
import math
import re

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

import rrr_analysis as rrr
import rrr_analysis.analysis.lyapunov as lyapunov_module
from rrr_analysis.analysis.lyapunov import (
    PREDICTED_IS_IDENTITY,
    ROUNDING,
    LyapunovReport,
    lyapunov_check,
    lyapunov_report,
    realized_fractions,
)
from rrr_analysis.simulation import SimulationResult, simulate

TINY = np.finfo(float).tiny


def _run(internals, *, e=None, dt=0.1, settings=None, controller="SYNC2", t=None,
         guard_hits=None):
    """A SimulationResult holding ``internals`` (n steps) and joint tracking errors ``e``
    (n + 1, 3; zeros by default), sampled every ``dt`` (or at ``t``)."""
    n = len(next(iter(internals.values()))) if e is None else len(e) - 1
    e = np.zeros((n + 1, 3)) if e is None else np.asarray(e, dtype=float)
    z3, zn = np.zeros((n + 1, 3)), np.zeros((n, 3))
    return SimulationResult(
        case="x", controller=controller,
        settings=settings if settings is not None else {"control": {"pidnn": {}}},
        t=np.arange(n + 1) * dt if t is None else np.asarray(t, dtype=float),
        pose_ref=z3, pose=z3, theta_ref=z3, theta=-e, omega_m=z3, current=z3,
        voltage=zn, voltage_track=zn, voltage_sync=zn, disturbance=zn,
        saturated=zn.astype(bool), internals=internals,
        guard_hits=guard_hits if guard_hits is not None else {})


def _plain_record(n):
    """PIDNNC-shaped internals for n steps: eta = 0, nothing guarded."""
    return {"eta": np.zeros((n, 3)), "q": np.ones((n, 3)), "S": np.ones((n, 3, 2)),
            "eps": np.zeros((n, 3, 2)), "pred_dV2": np.zeros((n, 3)), "V2": np.zeros((n, 3)),
            "w_pinned": np.zeros((n, 3, 2)), "eta_source": np.zeros((n, 3))}


def _two_eta_star(eps, S, q, Kj):
    """2 eta* = -2 A / (B q) of eq. (34), 0 when q = 0 or B = 0 (no interval)."""
    A = sum(e_j * Kj * s_j for e_j, s_j in zip(eps, S, strict=True))
    B = sum((Kj * s_j) ** 2 for s_j in S)
    return 0.0 if q == 0 or B == 0 else -2 * A / (B * q)


# --- the eta interval --------------------------------------------------------------------

#: eps_min = -0.25, eps_max = 0.75: K_j = 0.5 (their sum over 2 would give 0.25)
KJ_SETTINGS = {"control": {"pidnn": {"eps_min": -0.25, "eps_max": 0.75}}}
KJ = 0.5

#: name -> (eps_1, eps_2), (S_1, S_2), q, 2 eta* with K_j = 0.5 (worked by hand)
INTERVALS = {
    "positive": ((0.25, 0.7), (4.0, 0.0), -0.5, 0.5),       # A = 0.5, B = 4
    "positive_wide": ((0.5, 0.25), (4.0, 4.0), -0.125, 3.0),  # A = 1.5, B = 8
    "negative": ((0.25, 0.7), (4.0, 0.0), 0.5, -0.5),
    "negative_wide": ((0.5, 0.25), (4.0, 4.0), 0.125, -3.0),
    "small_S": ((0.5, 0.0), (1.0, 0.0), -1.0, 2.0),          # K S = 0.5: B = 0.25
    "q_zero": ((0.25, 0.0), (4.0, 0.0), 0.0, 0.0),           # -2A/(Bq) would be -inf
    "S_zero": ((0.25, 0.5), (0.0, 0.0), 0.5, 0.0),           # B = A = 0: 0/0
}

#: (step, actuator) -> (interval, eta): on either end, inside, outside on either side
ETAS = [
    [("positive", 0.0), ("positive", 0.5), ("positive", -0.1)],
    [("positive", 0.6), ("positive_wide", 1.0), ("positive_wide", 3.0)],
    [("negative", -0.5), ("negative", 0.0), ("negative", 0.1)],
    [("negative_wide", -1.0), ("negative_wide", -3.5), ("small_S", 0.5)],
    [("small_S", 2.0), ("q_zero", 0.0), ("q_zero", 0.2)],
    [("S_zero", 0.0), ("S_zero", -0.3), ("small_S", 2.5)],
]

#: the predicted dV2 against its tolerance 1e-10 max(V2, tiny): V2 = 4 (tol = 4e-10) on
#: the first five steps, V2 = 0 (tol = 1e-10 tiny, about 2.2e-318) on the last
TOL4 = 1e-10 * 4.0
PRED = [[-1.0, -0.25, 0.0],
        [TOL4, 0.5 * TOL4, 2 * TOL4],      # at and below the tolerance; above it
        [-1e-3, -2e-3, 0.3],               # 0.3 is the largest
        [-1.0, -1.0, -1.0],
        [-1.0, -1.0, -1.0],
        [0.0, 1e-320, 1e-316]]             # V2 = 0: below and above 1e-10 tiny
V2 = [[4.0] * 3] * 5 + [[0.0] * 3]


def _interval_record():
    n = len(ETAS)
    rec = _plain_record(n)
    for k, row in enumerate(ETAS):
        for j, (name, eta) in enumerate(row):
            eps, S, q, _ = INTERVALS[name]
            rec["eps"][k, j], rec["S"][k, j], rec["q"][k, j] = eps, S, q
            rec["eta"][k, j] = eta
    rec["pred_dV2"] = np.array(PRED)
    rec["V2"] = np.array(V2)
    return rec


def test_hand_worked_intervals_are_eq_34():
    for name, (eps, S, q, edge) in INTERVALS.items():
        assert _two_eta_star(eps, S, q, KJ) == edge, name


@pytest.fixture(scope="module")
def interval_report():
    r = _run(_interval_record(), settings=KJ_SETTINGS, guard_hits={"w_small": 7})
    return lyapunov_report(r, transient_s=0.0), r


def test_eta_interval_is_zero_to_twice_eta_star_either_way_round_and_empty_when_guarded(
        interval_report):
    """[lo, hi] = [min(0, 2 eta*), max(0, 2 eta*)], [0, 0] when q = 0 or B = 0."""
    _, r = interval_report
    expected = np.array([[[min(0.0, INTERVALS[name][3]), max(0.0, INTERVALS[name][3])]
                          for name, _ in row] for row in ETAS])
    assert r.internals["eta_interval"].shape == (6, 3, 2)
    assert_array_equal(r.internals["eta_interval"], expected)  # dyadic: exact


def test_eta_in_interval_fraction_includes_both_ends(interval_report):
    rep, _ = interval_report
    inside = [min(0.0, INTERVALS[name][3]) <= eta <= max(0.0, INTERVALS[name][3])
              for row in ETAS for name, eta in row]
    # on an end at 8 entries (lo = 0, hi > 0, lo < 0, hi = 0 and 2 on an empty [0, 0]),
    # strictly inside at 3, outside at 7
    assert sum(inside) == 11
    assert rep.eta_in_interval_fraction == pytest.approx(11 / 18, rel=1e-15)


def test_eta_interval_position_is_the_mean_over_the_non_empty_intervals(interval_report):
    """(eta - lo) / (hi - lo): 0 on the lower end, 1 on the upper, beyond [0, 1] outside;
    an empty interval (q = 0 or B = 0) has no position and is left out of the mean."""
    rep, _ = interval_report
    positions = []
    for row in ETAS:
        for name, eta in row:
            edge = INTERVALS[name][3]
            lo, hi = min(0.0, edge), max(0.0, edge)
            if hi > lo:
                positions.append((eta - lo) / (hi - lo))
    assert len(positions) == 14
    assert rep.eta_interval_position_mean == pytest.approx(np.mean(positions), rel=1e-12)


def test_predicted_fraction_counts_dV2_up_to_1e_10_V2_and_the_tiny_floor(interval_report):
    rep, _ = interval_report
    nonpos = [p <= 1e-10 * max(v, TINY) for prow, vrow in zip(PRED, V2, strict=True)
              for p, v in zip(prow, vrow, strict=True)]
    assert sum(nonpos) == 15  # above the tolerance: 2 tol, 0.3 and 1e-316 (V2 = 0)
    assert rep.predicted_nonpositive_fraction == pytest.approx(15 / 18, rel=1e-15)
    assert rep.predicted_dV2_max == 0.3
    assert not rep.ok


def test_report_reads_eta_extremes_steps_and_guard_hits_of_the_run(interval_report):
    rep, _ = interval_report
    assert (rep.eta_min, rep.eta_max) == (-3.5, 3.0)
    assert rep.steps == 6
    assert rep.guard_hits == {"w_small": 7}
    assert (rep.case, rep.controller) == ("x", "SYNC2")
    assert rep.predicted_check == PREDICTED_IS_IDENTITY
    assert rep.realized_alignment == ("dV2(k) = V2(k+2) - V2(k+1): eta(k) sets w(k+1), first "
                                      "used for the output at sample k+1, which moves e(k+2)")


@pytest.mark.parametrize("settings, Kj", [
    ({"control": {"pidnn": {}}}, 0.05),                    # (0.05 - -0.05) / 2
    ({"control": {}}, 0.05),                               # no pidnn section at all
    ({"control": {"pidnn": {"eps_max": 0.75}}}, 0.4),      # (0.75 + 0.05) / 2
    ({"control": {"pidnn": {"eps_min": -0.25}}}, 0.15),    # (0.05 + 0.25) / 2
])
def test_K_j_is_half_the_eps_range_with_defaults_of_plus_minus_0_05(settings, Kj):
    r = _run(_interval_record(), settings=settings)
    lyapunov_report(r, transient_s=0.0)
    edge = np.array([[_two_eta_star(*INTERVALS[name][:3], Kj) for name, _ in row]
                     for row in ETAS])
    assert_allclose(r.internals["eta_interval"][..., 0], np.minimum(0, edge), rtol=1e-12)
    assert_allclose(r.internals["eta_interval"][..., 1], np.maximum(0, edge), rtol=1e-12)
    assert np.any(edge != 0)


# --- the guard records -------------------------------------------------------------------

def _guard_record():
    """6 steps: guarded per actuator as GUARDED, by every mechanism alone and together."""
    rec = _plain_record(6)
    w, src = rec["w_pinned"], rec["eta_source"]
    w[0, 0, 0] = 1                      # one S_j pinned, nothing else
    w[1, 1, 1] = 2
    w[3, 0] = (1, 2)                    # both S_j pinned and the q guard
    w[3, 2, 0] = 1
    w[4, 1, 1] = 1
    src[0, 1] = 3                       # learning off: eta = 0 is no guard
    src[1, 0] = 1                       # the q guard
    src[2, 1], src[2, 2] = 2, 3         # the eta_max clip
    src[3, 0], src[3, 1] = 1, 2
    src[4, 0] = 2
    src[5, 0], src[5, 1] = 3, 1
    return rec


GUARDED = np.array([[1, 0, 0],
                    [1, 1, 0],
                    [0, 1, 0],
                    [1, 1, 1],
                    [1, 1, 0],
                    [0, 1, 0]], dtype=bool)
T_QUARTER = np.arange(7) * 0.25  # exact sample times 0, 0.25, ..., 1.5 s


def test_guarded_fraction_counts_a_pinned_S_or_eta_source_1_or_2_once():
    rep = lyapunov_report(_run(_guard_record(), t=T_QUARTER), transient_s=0.0)
    assert rep.guarded_fraction == pytest.approx(GUARDED.mean(), rel=1e-15)
    assert rep.guarded_fraction_after_transient == pytest.approx(GUARDED.mean(), rel=1e-15)
    # S_j with a pinned weight: 6 of the 36
    assert rep.S_pinned_fraction == pytest.approx(6 / 36, rel=1e-15)
    assert rep.all_guarded_from_s is None  # the last step is not all guarded


@pytest.mark.parametrize("transient_s, first", [
    (0.0, 0),
    (0.5, 2),
    (0.75, 3),             # t_3 = 0.75 exactly: after
    (0.75 + 1e-9, 3),      # t_3 = transient_s - 1 ns exactly: still after
    (0.75 + 2e-9, 4),      # t_3 2 ns before it: not
])
def test_guarded_fraction_after_transient_starts_at_the_first_t_k_at_the_transient(
        transient_s, first):
    if first == 3 and transient_s != 0.75:
        assert transient_s - 1e-9 == 0.75  # on the tolerance itself
    windows = {s: GUARDED[s:].mean() for s in (first - 1, first, first + 1) if s >= 0}
    assert len(set(windows.values())) == len(windows)  # an off-by-one changes the value
    if first:
        assert GUARDED[:first].mean() != windows[first]  # so does inverting the window
    rep = lyapunov_report(_run(_guard_record(), t=T_QUARTER), transient_s=transient_s)
    assert rep.guarded_fraction_after_transient == pytest.approx(windows[first], rel=1e-15)
    assert rep.guarded_fraction == pytest.approx(GUARDED.mean(), rel=1e-15)


def test_guarded_fraction_after_a_transient_past_the_last_step_is_nan():
    rep = lyapunov_report(_run(_guard_record(), t=T_QUARTER), transient_s=1.3)
    assert math.isnan(rep.guarded_fraction_after_transient)
    assert rep.to_dict()["guarded_fraction_after_transient"] is None


@pytest.mark.parametrize("rows, expected", [
    (["ggg"] * 6, 0.0),                                          # from the first sample
    (["ggg"] * 5 + ["gg."], None),                               # not at the end
    (["gg.", "ggg", ".gg", "g.g", "ggg", "ggg"], 1.0),            # after step 3: t_4
    (["ggg", "g.g", "ggg", "ggg", "ggg", "ggg"], 0.5),            # after step 1: t_2
])
def test_all_guarded_from_s_is_the_start_of_the_final_run_of_all_guarded_steps(rows,
                                                                                expected):
    rec = _plain_record(len(rows))
    rec["eta_source"] = np.array([[1.0 if c == "g" else 0.0 for c in row] for row in rows])
    rep = lyapunov_report(_run(rec, t=T_QUARTER), transient_s=0.0)
    assert rep.all_guarded_from_s == expected


@pytest.mark.parametrize("absent", [("w_pinned",), ("eta_source",),
                                    ("w_pinned", "eta_source")])
def test_a_run_without_the_guard_records_has_no_guard_fields(absent):
    rec = _guard_record()
    for key in absent:
        del rec[key]
    rep = lyapunov_report(_run(rec, t=T_QUARTER), transient_s=0.0)
    assert (rep.guarded_fraction, rep.guarded_fraction_after_transient,
            rep.S_pinned_fraction, rep.all_guarded_from_s) == (None, None, None, None)
    assert rep.steps == 6


# --- the realized fractions of the run and its baselines -----------------------------------

def _rise_then_fall(n, peak):
    """|e_1| rises up to sample ``peak`` and falls after: dV2(k) > 0 for k < peak - 1."""
    i = np.arange(n + 1)
    a = 1.0 + np.minimum(i, peak) - 0.5 * np.maximum(i - peak, 0)
    return np.stack([a, 0 * a, 0 * a], axis=1) * 1e-3


def _fractions_by_hand(e, t, transient_s):
    """Eq. (24) per actuator, dV2(k) = V2(k+2) - V2(k+1) <= 1e-10 V2(k+1), over all steps and
    over t_k >= transient_s."""
    V2 = np.array([[0.5 * ((row[k] - row[m]) ** 2 + (row[k] - row[n]) ** 2)
                    for k, m, n in ((0, 1, 2), (1, 2, 0), (2, 0, 1))] for row in e])
    d = V2[2:] - V2[1:-1]
    nonpos = d <= 1e-10 * np.maximum(V2[1:-1], TINY)
    after = np.asarray(t)[:len(d)] >= transient_s - 1e-9
    return nonpos.mean(), (nonpos[after].mean() if after.any() else float("nan"))


def test_each_baseline_is_judged_on_its_own_errors_times_and_the_same_transient():
    e = _rise_then_fall(20, 8)
    run = _run(_plain_record(20), e=e, dt=0.1)
    bases = {"NONSYNC": _run({}, e=_rise_then_fall(40, 20), dt=0.05, controller="NONSYNC"),
             "SYNC2_no_learning": _run({}, e=_rise_then_fall(10, 5), dt=0.2)}
    rep = lyapunov_report(run, transient_s=0.5, baselines=bases)
    # run: 12 of 19 steps non-positive, 12 of the 14 from t = 0.5 s
    assert (rep.realized_nonpositive_fraction,
            rep.realized_nonpositive_fraction_after_transient) == pytest.approx((12 / 19,
                                                                                 12 / 14))
    assert rep.realized_positive_steps == 7 * 3
    expected = {name: _fractions_by_hand(b.tracking_error, b.t, 0.5)
                for name, b in bases.items()}
    # NONSYNC 20 of 39 (20 of 29 after), SYNC2 with eta = 0: 5 of 9 (5 of 6 after); each
    # differs from the run's and from the fractions with the default transient of 1 s
    assert expected["NONSYNC"] == pytest.approx((20 / 39, 20 / 29), rel=1e-15)
    assert expected["SYNC2_no_learning"] == pytest.approx((5 / 9, 5 / 6), rel=1e-15)
    for name, b in bases.items():
        assert _fractions_by_hand(b.tracking_error, b.t, 1.0)[1] != expected[name][1]
    assert set(rep.baselines) == set(bases)
    for name, (all_steps, after) in expected.items():
        assert rep.baselines[name] == {
            "controller": bases[name].controller,
            "realized_nonpositive_fraction": pytest.approx(all_steps, rel=1e-12),
            "realized_nonpositive_fraction_after_transient": pytest.approx(after, rel=1e-12)}
    assert rep.baselines["NONSYNC"]["controller"] == "NONSYNC"


def test_report_without_baselines_has_none():
    e = _rise_then_fall(20, 8)
    assert lyapunov_report(_run(_plain_record(20), e=e), transient_s=0.5).baselines == {}


def test_report_transient_defaults_to_1_s_and_is_a_float():
    e = _rise_then_fall(20, 3)  # dV2 > 0 for k < 2: the fraction after 1 s is 1
    run = _run(_plain_record(20), e=e, dt=0.1)
    rep = lyapunov_report(run)
    assert rep.transient_s == 1.0
    assert rep.realized_nonpositive_fraction_after_transient == pytest.approx(
        _fractions_by_hand(e, run.t, 1.0)[1], rel=1e-12)
    assert _fractions_by_hand(e, run.t, 0.0)[1] != 1.0
    assert type(lyapunov_report(run, transient_s=1).transient_s) is float


# --- refused input -----------------------------------------------------------------------

def test_report_refuses_a_run_that_is_not_sync2_or_lacks_the_pidnnc_records():
    rec = _plain_record(4)
    with pytest.raises(ValueError, match=r"^run of 'NONSYNC': the Lyapunov check needs a "
                                         r"SYNC2 run$"):
        lyapunov_report(_run(rec, controller="NONSYNC"))  # even with the records
    del rec["pred_dV2"]
    with pytest.raises(ValueError, match=r"^run of 'SYNC2': the Lyapunov check needs a "
                                         r"SYNC2 run$"):
        lyapunov_report(_run(rec))


@pytest.fixture
def no_runs(monkeypatch):
    """lyapunov_check may not simulate anything (bad input is refused before any run)."""
    def refuse(*args, **kwargs):
        raise AssertionError("simulated before refusing the input")
    monkeypatch.setattr(lyapunov_module, "simulate", refuse)


@pytest.mark.parametrize("bad, shown", [(-0.5, "-0.5"), (float("nan"), "nan")])
def test_a_negative_or_nan_transient_is_refused_before_any_run(bad, shown, no_runs):
    message = f"^{re.escape(f'transient_s = {shown}: must be >= 0')}$"
    with pytest.raises(ValueError, match=message):
        lyapunov_report(_run(_plain_record(4)), transient_s=bad)
    with pytest.raises(ValueError, match=message):
        lyapunov_check(1, transient_s=bad, baselines=False, duration_s=0.1, engine="python")


def test_lyapunov_check_refuses_a_controller_without_a_pidnnc_before_any_run(no_runs):
    with pytest.raises(ValueError, match=r"^controller 'SYNC1': the Lyapunov learning rate "
                                         r"belongs to the PIDNNC of SYNC2$"):
        lyapunov_check(1, "SYNC1", duration_s=0.1, engine="python")


def test_a_zero_transient_is_accepted_and_takes_every_step():
    rep, r = lyapunov_check(1, transient_s=0.0, baselines=False, duration_s=0.3,
                            engine="python")
    assert rep.transient_s == 0.0
    assert rep.realized_nonpositive_fraction_after_transient == \
        rep.realized_nonpositive_fraction
    e = _rise_then_fall(20, 8)
    rep = lyapunov_report(_run(_plain_record(20), e=e), transient_s=0)
    assert rep.realized_nonpositive_fraction_after_transient == pytest.approx(12 / 19)


# --- lyapunov_check passes its arguments on ------------------------------------------------

#: a robot unlike the paper's, and settings every run must see
STRONGER = dataclasses.replace(rrr.RobotParams.paper(), motor=rrr.Motor(Kt=0.035))
RUN = {"duration_s": 0.5, "engine": "python", "control.smc.K": 20.0}
#: the baselines as the docstring of lyapunov_check documents them
DOCUMENTED_BASELINES = {"NONSYNC": ("NONSYNC", {}),
                        "SYNC2_no_learning": ("SYNC2", {"control.pidnn.learning": False})}


def _direct(params, run, extra=None):
    return {name: simulate(1, ctrl, params, **{**run, **c, **(extra or {})})
            for name, (ctrl, c) in {"SYNC2": ("SYNC2", {}), **DOCUMENTED_BASELINES}.items()}


@pytest.fixture(scope="module")
def checked():
    """case 1 checked with STRONGER and RUN, and the same three runs made directly."""
    rep, result = lyapunov_check(1, params=STRONGER, transient_s=0.2, **RUN)
    return rep, result, _direct(STRONGER, RUN)


def test_lyapunov_check_runs_sync2_with_its_params_and_overrides(checked):
    rep, result, direct = checked
    assert result.controller == "SYNC2" and len(result.t) == 51
    assert_array_equal(result.theta, direct["SYNC2"].theta)
    paper = simulate(1, "SYNC2", **RUN)
    assert not np.array_equal(paper.theta, direct["SYNC2"].theta)
    assert result.internals["eta_interval"].shape == (50, 3, 2)
    assert rep.transient_s == 0.2
    assert (rep.realized_nonpositive_fraction,
            rep.realized_nonpositive_fraction_after_transient) == pytest.approx(
        _fractions_by_hand(result.tracking_error, result.t, 0.2), rel=1e-12)


def test_lyapunov_check_runs_each_baseline_with_the_same_params_and_overrides(checked):
    rep, _, direct = checked
    assert set(rep.baselines) == set(DOCUMENTED_BASELINES)
    paper = _direct(None, RUN)
    without_K = _direct(STRONGER, {k: v for k, v in RUN.items() if k != "control.smc.K"})
    for name, (ctrl, _) in DOCUMENTED_BASELINES.items():
        expected = _fractions_by_hand(direct[name].tracking_error, direct[name].t, 0.2)
        assert rep.baselines[name] == {
            "controller": ctrl,
            "realized_nonpositive_fraction": pytest.approx(expected[0], rel=1e-12),
            "realized_nonpositive_fraction_after_transient": pytest.approx(expected[1],
                                                                           rel=1e-12)}
        # the paper's robot, or the runs without the override, would show in the fraction
        for other in (paper, without_K):
            assert _fractions_by_hand(other[name].tracking_error, other[name].t,
                                      0.2)[0] != expected[0]


def test_learning_stays_off_in_its_baseline_whatever_the_overrides():
    on = {**RUN, "control.pidnn.learning": True}
    rep, _ = lyapunov_check(1, params=STRONGER, transient_s=0.2, **on)
    off = _direct(STRONGER, RUN)["SYNC2_no_learning"]
    learning = _direct(STRONGER, RUN)["SYNC2"]
    expected = _fractions_by_hand(off.tracking_error, off.t, 0.2)[0]
    assert _fractions_by_hand(learning.tracking_error, learning.t, 0.2)[0] != expected
    assert rep.baselines["SYNC2_no_learning"]["realized_nonpositive_fraction"] == \
        pytest.approx(expected, rel=1e-12)


def test_lyapunov_check_defaults_to_the_paper_robot_a_1_s_transient_and_the_baselines():
    rep, result = lyapunov_check(1, duration_s=1.5, engine="python")
    assert_array_equal(result.theta, simulate(1, "SYNC2", duration_s=1.5,
                                              engine="python").theta)
    assert rep.transient_s == 1.0
    assert rep.realized_nonpositive_fraction_after_transient == pytest.approx(
        _fractions_by_hand(result.tracking_error, result.t, 1.0)[1], rel=1e-12)
    assert set(rep.baselines) == set(DOCUMENTED_BASELINES)
    rep, _ = lyapunov_check(1, baselines=False, duration_s=0.2, engine="python")
    assert rep.baselines == {}


# --- LyapunovReport ------------------------------------------------------------------------

def _fields(**changes):
    nan, inf = float("nan"), float("inf")
    base = dict(
        case="2", controller="SYNC2", steps=599, predicted_dV2_max=-1.25e-9,
        predicted_nonpositive_fraction=1.0, predicted_check="identity",
        realized_nonpositive_fraction=0.5, realized_nonpositive_fraction_after_transient=nan,
        realized_alignment="k+2",
        baselines={"NONSYNC": {"controller": "NONSYNC", "realized_nonpositive_fraction": 0.25,
                               "realized_nonpositive_fraction_after_transient": nan}},
        transient_s=1.5, eta_min=-inf, eta_max=3.0, eta_in_interval_fraction=0.75,
        eta_interval_position_mean=inf, guard_hits={"w_small": 3, "trace": (1.0, nan)},
        guarded_fraction=None, guarded_fraction_after_transient=0.125,
        S_pinned_fraction=0.0625, all_guarded_from_s=None, realized_positive_steps=10)
    base.update(changes)
    return base


def test_to_dict_is_every_field_with_nan_and_infinity_as_none():
    d = LyapunovReport(**_fields()).to_dict()
    assert d == {
        "case": "2", "controller": "SYNC2", "steps": 599, "predicted_dV2_max": -1.25e-9,
        "predicted_nonpositive_fraction": 1.0, "predicted_check": "identity",
        "realized_nonpositive_fraction": 0.5,
        "realized_nonpositive_fraction_after_transient": None, "realized_alignment": "k+2",
        "baselines": {"NONSYNC": {"controller": "NONSYNC",
                                  "realized_nonpositive_fraction": 0.25,
                                  "realized_nonpositive_fraction_after_transient": None}},
        "transient_s": 1.5, "eta_min": None, "eta_max": 3.0, "eta_in_interval_fraction": 0.75,
        "eta_interval_position_mean": None,
        "guard_hits": {"w_small": 3, "trace": [1.0, None]},  # a tuple as JSON has it
        "guarded_fraction": None, "guarded_fraction_after_transient": 0.125,
        "S_pinned_fraction": 0.0625, "all_guarded_from_s": None,
        "realized_positive_steps": 10, "ok": True, "predicted_is_identity": True}


@pytest.mark.parametrize("fraction, ok", [(1.0, True), (1.0 - 1e-12, False), (0.0, False),
                                          (float("nan"), False)])
def test_ok_only_when_the_predicted_dV2_is_non_positive_at_every_step(fraction, ok):
    rep = LyapunovReport(**_fields(predicted_nonpositive_fraction=fraction))
    assert rep.ok is ok
    assert rep.to_dict()["ok"] is ok


# -- realized_fractions on its own ----------------------------------------------------------

def test_realized_fractions_default_to_a_1_s_transient():
    """dV2 > 0 at the steps of t = 1.0 to 2.0 s (V2 rises over them), sampled every 0.1 s
    to 3 s: 11 of the 19 steps from 1 s are positive, 1 of the 9 steps from 2 s."""
    t = np.arange(31) * 0.1
    V2 = np.zeros((31, 3))
    V2[12:23] = np.arange(1.0, 12.0)[:, None]
    explicit = realized_fractions(V2, t, 1.0)
    assert explicit[1] == pytest.approx(8 / 19) and explicit[2] == 33
    assert realized_fractions(V2, t) == explicit
    assert realized_fractions(V2, t, 2.0)[1] == pytest.approx(8 / 9)


def test_a_realized_dV2_of_exactly_the_rounding_tolerance_counts_as_non_positive():
    """At V2(k+1) = 0 the tolerance is ROUNDING * tiny, a subnormal that V2(k+2) holds
    exactly: dV2 equal to it is non-positive, the next float above is not."""
    tol = ROUNDING * TINY
    V2 = np.array([[0.0] * 3, [0.0] * 3, [tol] * 3])
    t = np.array([0.0, 0.1, 0.2])
    assert V2[2, 0] - V2[1, 0] == tol > 0
    assert realized_fractions(V2, t, 0.0) == (1.0, 1.0, 0)
    V2[2] = np.nextafter(tol, np.inf)
    assert realized_fractions(V2, t, 0.0) == (0.0, 0.0, 3)


def test_a_step_exactly_at_the_transient_less_the_time_tolerance_counts_as_after():
    ts = 1.0
    edge = ts - lyapunov_module._TIME_TOL_S
    t = np.array([0.5, edge, 1.5, 2.0])
    V2 = np.array([[0.0] * 3, [0.0] * 3, [1.0] * 3, [1.0] * 3])  # dV2 > 0 at step 0 only
    # steps 0 and 1; step 1 (at the edge) is after the transient
    assert realized_fractions(V2, t, ts) == (0.5, 1.0, 3)
    t[1] = np.nextafter(edge, -np.inf)
    assert math.isnan(realized_fractions(V2, t, ts)[1])


def test_fewer_than_three_samples_have_no_realized_steps():
    out = realized_fractions(np.zeros((2, 3)), np.array([0.0, 0.1]), 0.0)
    assert math.isnan(out[0]) and math.isnan(out[1]) and out[2] == 0


def test_empty_eta_intervals_give_no_warning_and_a_nan_position_mean():
    """Every interval empty (q = 0): the position is NaN everywhere, without the warnings
    of a division by zero or of the mean of nothing."""
    import warnings

    rec = _plain_record(4)
    rec["q"] = np.zeros((4, 3))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        report = lyapunov_report(_run(rec), transient_s=0.0)
    assert math.isnan(report.eta_interval_position_mean)
    assert report.eta_in_interval_fraction == 1.0  # eta = 0 lies in [0, 0]
