"""The Lyapunov check of eq. (34): timing of eta against V2, baselines, guards, strict JSON."""

import dataclasses
import json

import numpy as np
import pytest
from numpy.testing import assert_allclose

from rrr_analysis.analysis.lyapunov import (
    aligned_dV2,
    lyapunov_check,
    lyapunov_report,
    realized_fractions,
    sync_lyapunov,
)
from rrr_analysis.cli import lyapunov_main
from rrr_analysis.controllers.pidnn import PIDNN
from rrr_analysis.simulation import SimulationResult, simulate


def _strict_json(text):
    def no_constant(name):
        raise AssertionError(f"non-standard JSON constant {name}")
    return json.loads(text, parse_constant=no_constant)


def _synthetic(e, dt=0.1, controller="SYNC2", internals=None):
    """A SimulationResult with joint tracking errors ``e`` (n + 1, 3) and nothing else."""
    e = np.asarray(e, dtype=float)
    n = len(e) - 1
    z3, zn = np.zeros((n + 1, 3)), np.zeros((n, 3))
    return SimulationResult(
        case="x", controller=controller, settings={"control": {"pidnn": {}}},
        t=np.arange(n + 1) * dt, pose_ref=z3, pose=z3, theta_ref=z3, theta=-e, omega_m=z3,
        current=z3, voltage=zn, voltage_track=zn, voltage_sync=zn, disturbance=zn,
        saturated=zn.astype(bool), internals=internals or {}, guard_hits={})


def _sync2_record(e):
    """PIDNNC-shaped internals for ``e``: eta = 0, nothing guarded."""
    n = len(e) - 1
    return {"eta": np.zeros((n, 3)), "q": np.ones((n, 3)), "S": np.ones((n, 3, 2)),
            "eps": np.zeros((n, 3, 2)), "pred_dV2": np.zeros((n, 3)),
            "V2": sync_lyapunov(e)[:-1], "w_pinned": np.zeros((n, 3, 2)),
            "eta_source": np.zeros((n, 3))}


def test_sync_lyapunov_is_the_pidnn_V2_and_applies_to_any_run():
    r = simulate(2, "SYNC2", duration_s=1.0)
    assert_allclose(sync_lyapunov(r.tracking_error)[:-1], r.internals["V2"], rtol=1e-12,
                    atol=1e-18)
    e = np.array([[0.02, -0.01, 0.03]])
    # actuator 1: eps = (e1 - e2, e1 - e3) = (0.03, -0.01)
    assert sync_lyapunov(e)[0, 0] == pytest.approx(0.5 * (0.03**2 + 0.01**2))
    assert sync_lyapunov(simulate(2, "NONSYNC", duration_s=0.2).tracking_error).shape == (21, 3)


def test_eta_of_step_k_first_moves_the_error_at_sample_k_plus_2(monkeypatch):
    """The engine's timing behind aligned_dV2: a different eta(k) (a different w(k+1))
    leaves theta(k+1) bit for bit and changes theta(k+2).  Step by step (the compiled loop
    does not call PIDNN.step; it gives the same results, tested in test_engine.py)."""
    k0 = 5
    base = simulate(1, "SYNC2", duration_s=0.2, engine="python")
    original = PIDNN.step

    def perturbed(self, e):
        out = original(self, e)
        self.calls = getattr(self, "calls", 0) + 1
        if self.calls == k0 + 1:  # just after step k0 wrote w(k0 + 1)
            self.W = [[[w + 0.05 for w in row] for row in Wk] for Wk in self.W]
        return out

    monkeypatch.setattr(PIDNN, "step", perturbed)
    moved = simulate(1, "SYNC2", duration_s=0.2, engine="python")
    assert np.array_equal(moved.theta[:k0 + 2], base.theta[:k0 + 2])
    assert np.any(moved.theta[k0 + 2] != base.theta[k0 + 2])
    V2a, V2b = sync_lyapunov(base.tracking_error), sync_lyapunov(moved.tracking_error)
    da, db = aligned_dV2(V2a), aligned_dV2(V2b)
    assert np.array_equal(da[:k0], db[:k0]) and np.any(da[k0] != db[k0])


def test_aligned_dV2_pairs_step_k_with_V2_k2_minus_V2_k1():
    V2 = np.zeros((11, 3))
    V2[5] = 1.0  # a rise into sample 5 belongs to eta(3)
    d = aligned_dV2(V2)
    assert d.shape == (9, 3)
    assert np.flatnonzero(d[:, 0] > 0).tolist() == [3]
    assert np.flatnonzero(d[:, 0] < 0).tolist() == [4]


def _rise_then_fall(n=30, peak=11):
    """|e| rises up to sample ``peak`` and falls after: dV2(k) > 0 exactly for k < peak - 1."""
    i = np.arange(n + 1)
    a = 1.0 + np.minimum(i, peak) - 0.5 * np.maximum(i - peak, 0)
    return np.stack([a, 0 * a, 0 * a], axis=1) * 1e-3


def test_after_transient_fraction_excludes_exactly_the_transient():
    """dV2 positive only on the steps before transient_s = 1 s (t_k = 0 ... 0.9 s): the
    after fraction is 1 and the all-steps fraction counts the 10 positive steps."""
    e = _rise_then_fall()
    r = _synthetic(e, internals=_sync2_record(e))
    d = aligned_dV2(sync_lyapunov(e))
    assert np.all(d[:10] > 0) and np.all(d[10:] <= 0)  # the record is what it claims
    rep = lyapunov_report(r, transient_s=1.0, baselines={"NONSYNC": _synthetic(e)})
    assert rep.realized_nonpositive_fraction_after_transient == 1.0
    assert rep.realized_nonpositive_fraction == pytest.approx(19 / 29)
    assert rep.realized_positive_steps == 10 * 3
    b = rep.baselines["NONSYNC"]
    assert b["realized_nonpositive_fraction_after_transient"] == 1.0
    assert b["realized_nonpositive_fraction"] == pytest.approx(19 / 29)
    # one step later the window still starts on a non-positive step; one step earlier it
    # takes in a positive one (t_k = 0.9 s)
    assert realized_fractions(sync_lyapunov(e), r.t, 1.1)[1] == 1.0
    assert realized_fractions(sync_lyapunov(e), r.t, 0.9)[1] == pytest.approx(19 / 20)


def test_guarded_fraction_counts_pinned_S_and_the_q_guard():
    e = _rise_then_fall()
    rec = _sync2_record(e)
    rec["w_pinned"][20:, :, 0] = 3  # every actuator's S_1 pinned from t = 2 s
    rec["eta_source"][5, 0] = 1  # one q guard at t = 0.5 s
    rep = lyapunov_report(_synthetic(e, internals=rec), transient_s=1.0)
    assert rep.guarded_fraction == pytest.approx(31 / 90)
    assert rep.guarded_fraction_after_transient == pytest.approx(0.5)
    assert rep.S_pinned_fraction == pytest.approx(30 / 180)
    assert rep.all_guarded_from_s == pytest.approx(2.0)
    rec["w_pinned"][-1, 1] = 0  # not guarded at the end: no "from"
    assert lyapunov_report(_synthetic(e, internals=rec)).all_guarded_from_s is None


def test_json_has_no_nan():
    e = _rise_then_fall()
    # eps = 0 gives no admissible interval (position NaN); a transient past the end no
    # after-transient steps (NaN)
    rep = lyapunov_report(_synthetic(e, internals=_sync2_record(e)), transient_s=100.0)
    d = rep.to_dict()
    assert d["realized_nonpositive_fraction_after_transient"] is None
    assert d["eta_interval_position_mean"] is None
    _strict_json(json.dumps(d, allow_nan=False))
    assert "n/a" in rep.verdict()


def test_learning_off_is_eta_zero_and_fixed_weights():
    r = simulate(2, "SYNC2", duration_s=0.5, **{"control.pidnn.learning": False})
    assert np.all(r.internals["eta"] == 0) and np.all(r.internals["eta_source"] == 3)
    assert np.all(r.internals["pred_dV2"] == 0)
    assert np.all(r.internals["S"] == 30.0)  # 3 x w_i / w_ij = 3 x 1 / 0.1, unchanged
    assert r.guard_hits["w_small"] == 0 and r.guard_hits["q_small"] == 0
    assert np.any(r.voltage_sync != 0)  # the fixed network still acts
    learning = simulate(2, "SYNC2", duration_s=0.5)
    assert not np.array_equal(learning.theta, r.theta)


def test_lyapunov_check_reports_the_identity_and_the_baselines():
    rep, r = lyapunov_check(2)
    d = rep.to_dict()
    assert d["predicted_is_identity"] is True and "identity" in d["predicted_check"]
    assert "identity of eq. (34)" in rep.verdict()
    assert set(d["baselines"]) == {"NONSYNC", "SYNC2_no_learning"}
    off = simulate(2, "SYNC2", **{"control.pidnn.learning": False})
    expected = realized_fractions(sync_lyapunov(off.tracking_error), off.t, 1.0)
    assert d["baselines"]["SYNC2_no_learning"][
        "realized_nonpositive_fraction_after_transient"] == pytest.approx(expected[1])
    assert rep.realized_nonpositive_fraction == pytest.approx(
        realized_fractions(sync_lyapunov(r.tracking_error), r.t, 1.0)[0])
    # from 0.33 s on every actuator has an S_j at the w_min guard (the default settings)
    assert rep.guarded_fraction_after_transient == 1.0
    assert rep.all_guarded_from_s == pytest.approx(0.33)
    _strict_json(json.dumps(d, allow_nan=False))
    no_base, _ = lyapunov_check(2, baselines=False, duration_s=1.0)
    assert no_base.baselines == {}


def test_cli_json_is_strict(tmp_path, capsys):
    rc = lyapunov_main(["--case", "1", "--json", "--no-baselines", "--transient-s", "100",
                        "--out", str(tmp_path / "l")])
    assert rc == 0
    data = _strict_json(capsys.readouterr().out)
    assert data["realized_nonpositive_fraction_after_transient"] is None
    assert data["baselines"] == {}
    _strict_json((tmp_path / "l" / "lyapunov_case1.json").read_text())


def _times(n, dt, how):
    """n + 1 sample times k dt: exact products, or accumulated (t_k a rounding below k dt
    at some k, e.g. t_10 = 0.9999999999999999 for dt = 0.1)."""
    return np.arange(n + 1) * dt if how == "product" else np.cumsum(np.full(n + 1, dt)) - dt


@pytest.mark.parametrize("how", ["product", "accumulated"])
@pytest.mark.parametrize("transient_s, first", [(0.0, 0), (0.3, 3), (1.0, 10), (1.05, 11),
                                                (2.0, 20)])
def test_after_transient_fraction_counts_the_steps_from_the_first_t_k_at_the_transient(
        how, transient_s, first):
    """On a series whose fraction differs inside, outside and one step either side of the
    window: the after fraction is over steps k >= first (t_k = k dt >= transient_s, counted
    in integers), whatever the rounding of t_k."""
    n, dt = 30, 0.1
    rng = np.random.default_rng(3)
    step = rng.choice([-1.0, 1.0], size=(n + 1, 3)) * rng.uniform(1, 2, (n + 1, 3))
    # and at a few steps dV2 = V2(k+2) - V2(k+1) is 0, a rounding (< 1e-10 V2(k+1), still
    # non-positive) or just above it (positive)
    step[[7, 16, 25]] = [0.0, 5e-11 * 100, 1e-9 * 100]
    V2 = 100.0 + np.cumsum(step, axis=0)
    nonpos = np.array([[V2[k + 2, j] - V2[k + 1, j] <= 1e-10 * V2[k + 1, j] for j in range(3)]
                       for k in range(n - 1)])
    windows = {s: nonpos[s:].mean() for s in (first - 1, first, first + 1) if 0 <= s < n - 1}
    assert len(set(windows.values())) == len(windows)  # an off-by-one changes the value
    if first:
        assert nonpos[:first].mean() != windows[first]  # so does inverting the window
    r_all, r_after, positive = realized_fractions(V2, _times(n, dt, how), transient_s)
    assert r_after == pytest.approx(windows[first], rel=1e-12)
    assert r_all == pytest.approx(nonpos.mean(), rel=1e-12)
    assert positive == np.count_nonzero(~nonpos)


@pytest.mark.parametrize("how", ["product", "accumulated"])
def test_guarded_fraction_after_transient_counts_the_steps_from_the_transient(how):
    e = _rise_then_fall()
    rec = _sync2_record(e)
    rec["eta_source"][:, 0] = np.arange(30) % 3 == 0  # actuator 1 guarded at k = 0, 3, ...
    rec["eta_source"][10, 1] = 2  # actuator 2 once, on the first step after 1 s
    r = dataclasses.replace(_synthetic(e, internals=rec), t=_times(30, 0.1, how))
    rep = lyapunov_report(r, transient_s=1.0)
    g = rec["eta_source"] != 0
    assert rep.guarded_fraction == pytest.approx(g.mean())
    # steps 10 ... 29: actuator 1 at 12, 15, ..., 27 (6), actuator 2 at 10 (1), of 60
    assert rep.guarded_fraction_after_transient == pytest.approx(7 / 60)
    assert g[10:].mean() != g[9:].mean() and g[10:].mean() != g[11:].mean()


def _report(**changes):
    from rrr_analysis.analysis.lyapunov import LyapunovReport

    base = dict(
        case="2", controller="SYNC2", steps=599, predicted_dV2_max=-1.25e-9,
        predicted_nonpositive_fraction=1.0,
        predicted_check="identity", realized_nonpositive_fraction=0.5431,
        realized_nonpositive_fraction_after_transient=0.4738, realized_alignment="k+2",
        baselines={"NONSYNC": {"realized_nonpositive_fraction": 0.25,
                               "realized_nonpositive_fraction_after_transient": 0.125},
                   "SYNC2_no_learning": {"realized_nonpositive_fraction": 0.6,
                                         "realized_nonpositive_fraction_after_transient": 0.5}},
        transient_s=1.5, eta_min=-2.0, eta_max=3.0, eta_in_interval_fraction=0.5,
        eta_interval_position_mean=0.25, guard_hits={}, guarded_fraction=0.963,
        guarded_fraction_after_transient=1.0, S_pinned_fraction=0.9, all_guarded_from_s=0.33,
        realized_positive_steps=10)
    base.update(changes)
    return LyapunovReport(**base)


def test_the_verdict_states_each_number_of_the_report_where_it_belongs():
    """One finding a line, each with the report's own numbers (percentages to 0.1 %), the
    baselines by name, learning's difference against eta = 0 in percentage points, the
    guards and the pinned time, and the closing sentence when dV2 > 0 at over 10 %."""
    lines = _report().verdict().splitlines()
    assert lines[0] == ("predicted dV2 (eq. 25 with eq. 34) <= 0 at 100.0% of steps "
                        "(max -1.25e-09): an identity of eq. (34) (its minimum is "
                        "-A^2/(2B)), so this checks the code only, not the closed loop")
    assert lines[1] == ("realized dV2 = V2(k+2) - V2(k+1) <= 0 at 54.3% of steps "
                        "(47.4% after the first 1.5 s)")
    assert lines[2] == "  baseline NONSYNC (no sync law): 25.0% (12.5% after)"
    assert lines[3] == "  baseline SYNC2 with eta = 0: 60.0% (50.0% after)"
    # 0.4738 - 0.5 = -2.62 percentage points
    assert lines[4] == ("learning changes the after-transient fraction by -2.6 percentage "
                        "points against eta = 0")
    assert lines[5] == ("eta from a guard, not eq. (34), at 96.3% of steps (100.0% after); "
                        "at every step from 0.33 s on")
    assert lines[6] == ("The realized dV2 is positive at 53% of the steps after the "
                        "transient: eq. (34) does not make V2 decrease in the closed loop.")
    assert len(lines) == 7


@pytest.mark.parametrize("after, closing", [(0.9, False), (0.8999, True), (float("nan"), False)])
def test_the_verdict_says_eq_34_fails_exactly_when_dV2_is_positive_at_over_10_percent(
        after, closing):
    text = _report(realized_nonpositive_fraction_after_transient=after).verdict()
    assert ("does not make V2 decrease" in text) == closing
    if after != after:  # NaN: no fraction to state, and no difference against eta = 0
        assert "(n/a after the first 1.5 s)" in text and "percentage points" not in text


def test_the_verdict_gives_learnings_difference_in_percentage_points():
    # 0.75 - 0.5: +25.0 points (a factor other than 100 shows: 101 would give +25.2)
    text = _report(realized_nonpositive_fraction_after_transient=0.75).verdict()
    assert ("learning changes the after-transient fraction by +25.0 percentage points "
            "against eta = 0") in text.splitlines()


def test_the_verdict_names_a_baseline_it_has_no_words_for_by_its_key():
    text = _report(baselines={"my-PD": {
        "realized_nonpositive_fraction": 0.5,
        "realized_nonpositive_fraction_after_transient": 0.25}}).verdict()
    assert text.splitlines()[2] == "  baseline my-PD: 50.0% (25.0% after)"


def test_the_verdict_without_baselines_guards_or_pinned_time():
    text = _report(baselines={}, guarded_fraction=None, all_guarded_from_s=None).verdict()
    assert "baseline" not in text and "guard" not in text and "percentage points" not in text
    pinned = _report(all_guarded_from_s=None).verdict()
    assert "eta from a guard, not eq. (34), at 96.3% of steps (100.0% after)" \
        in pinned.splitlines()
