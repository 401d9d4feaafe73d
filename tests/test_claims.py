"""The verdicts of report/claims.py: each claim holds and fails on some metrics, its
thresholds flip the verdict, and causal claims are judged against the case without the
cause."""

import copy

import pytest

from rrr_analysis.controllers import CONTROLLERS
from rrr_analysis.report.claims import CLAIMS, judge_claims

# metrics on which every claim holds
GOOD = {
    "1": {"NONSYNC": {"final_platform_error_mm": 0.5, "rms_platform_error_mm": 3.0,
                      "time_to_band_s": 1.0, "rms_sync_error_rad": 0.01},
          "SYNC1": {"final_platform_error_mm": 0.5, "rms_platform_error_mm": 3.5,
                    "time_to_band_s": 1.5, "rms_sync_error_rad": 0.01},
          "SYNC2": {"final_platform_error_mm": 0.5, "rms_platform_error_mm": 3.0,
                    "time_to_band_s": 0.8, "rms_sync_error_rad": 0.01,
                    "lyapunov": {"realized_nonpositive_fraction": 0.99,
                                 "baselines": {"SYNC2_no_learning": {
                                     "realized_nonpositive_fraction": 0.6}}}}},
    "2": {"NONSYNC": {"final_platform_error_mm": 5.0, "rms_platform_error_mm": 6.0,
                      "time_to_band_s": None, "rms_sync_error_rad": 0.02},
          "SYNC1": {"final_platform_error_mm": 2.0, "rms_platform_error_mm": 8.0,
                    "time_to_band_s": None, "rms_sync_error_rad": 0.02},
          "SYNC2": {"final_platform_error_mm": 0.4, "rms_platform_error_mm": 1.0,
                    "time_to_band_s": 1.0, "rms_sync_error_rad": 0.001,
                    "lyapunov": {"realized_nonpositive_fraction": 0.99,
                                 "baselines": {"SYNC2_no_learning": {
                                     "realized_nonpositive_fraction": 0.6}}}}},
}


def _metrics(changes=None):
    cases = copy.deepcopy(GOOD)
    for (case, ctrl, *path), value in (changes or {}).items():
        node = cases[case][ctrl]
        for key in path[:-1]:
            node = node[key]
        node[path[-1]] = value
    return {"cases": cases}


def _lyap(case, value=None, off=None):
    """Changes of the Lyapunov fractions of SYNC2 in ``case``."""
    out = {}
    if value is not None:
        out[(case, "SYNC2", "lyapunov", "realized_nonpositive_fraction")] = value
    if off is not None:
        out[(case, "SYNC2", "lyapunov", "baselines", "SYNC2_no_learning",
             "realized_nonpositive_fraction")] = off
    return out


def verdicts(m):
    return {c["key"]: c["verdict"] for c in judge_claims(m)}


def test_every_claim_holds_on_the_good_metrics():
    v = verdicts(_metrics())
    assert set(v) == {claim.key for claim, _ in CLAIMS}
    assert all(x is True for x in v.values()), v


# for every claim, metrics that make it (and only it, where possible) fail
FAILING = {
    "tracks_ideal": [{("1", "SYNC1", "final_platform_error_mm"): 4.0}],
    "sync1_slower": [{("1", "SYNC1", "time_to_band_s"): 0.9},  # before NONSYNC
                     {("1", "SYNC1", "time_to_band_s"): 0.5},
                     # after NONSYNC but before SYNC2, the later of the two
                     {("1", "SYNC2", "time_to_band_s"): 1.6}],
    "nonsync_sync2_similar": [{("1", "SYNC2", "rms_platform_error_mm"): 9.0},
                              {("1", "NONSYNC", "rms_platform_error_mm"): 9.0}],
    "sync2_fastest": [{("1", "NONSYNC", "time_to_band_s"): 0.5},
                      {("1", "SYNC2", "time_to_band_s"): None,
                       ("1", "NONSYNC", "time_to_band_s"): None,
                       ("1", "SYNC1", "time_to_band_s"): None}],
    "nonsync_fails_disturbed": [
        {("2", "NONSYNC", "final_platform_error_mm"): 0.5,
         ("2", "NONSYNC", "time_to_band_s"): 2.0},  # reaches the goal in case 2
        # misses it in case 1 too: the disturbance is not the cause
        {("1", "NONSYNC", "final_platform_error_mm"): 11.7,
         ("1", "NONSYNC", "time_to_band_s"): None},
        {("1", "NONSYNC", "time_to_band_s"): None}],  # small at the end, never settled
    "sync1_large_errors": [
        {("2", "SYNC1", "rms_platform_error_mm"): 1.5},
        # large in case 1 as well: not the disturbance
        {("1", "SYNC1", "rms_platform_error_mm"): 6.5}],
    "sync2_small_errors": [{("2", "SYNC2", "rms_platform_error_mm"): 7.0},
                           {("2", "SYNC2", "rms_sync_error_rad"): 0.05}],
    "lyapunov_stable": [_lyap("2", value=0.6), _lyap("1", value=0.6),
                        # eta = 0 makes V2 decrease as often: eq. (34) is not the cause
                        _lyap("2", off=0.97)],
}


@pytest.mark.parametrize("key,changes", [(k, c) for k, cs in FAILING.items() for c in cs])
def test_each_claim_fails_when_its_metrics_say_so(key, changes):
    v = verdicts(_metrics(changes))
    assert v[key] is False, (key, changes)


def test_every_claim_has_a_failing_case():
    assert set(FAILING) == {claim.key for claim, _ in CLAIMS}


# (claim, changes just on the holding side, changes just on the failing side)
THRESHOLDS = [
    # 1 mm: final error below the band in case 1
    ("tracks_ideal", {("1", "SYNC2", "final_platform_error_mm"): 0.999},
     {("1", "SYNC2", "final_platform_error_mm"): 1.0}),
    # 1 mm: NONSYNC's case-2 final error at least the band (in the band from 2 s otherwise)
    ("nonsync_fails_disturbed",
     {("2", "NONSYNC", "final_platform_error_mm"): 1.0, ("2", "NONSYNC", "time_to_band_s"): 2.0},
     {("2", "NONSYNC", "final_platform_error_mm"): 0.999,
      ("2", "NONSYNC", "time_to_band_s"): 2.0}),
    # ... and below it in case 1
    ("nonsync_fails_disturbed", {("1", "NONSYNC", "final_platform_error_mm"): 0.999},
     {("1", "NONSYNC", "final_platform_error_mm"): 1.0}),
    # 20 %: |a - b| <= 0.2 (a + b) / 2, i.e. a / b <= 1.1 / 0.9 = 1.2222, either way round
    ("nonsync_sync2_similar", {("1", "NONSYNC", "rms_platform_error_mm"): 3.0 * 1.222},
     {("1", "NONSYNC", "rms_platform_error_mm"): 3.0 * 1.223}),
    ("nonsync_sync2_similar", {("1", "SYNC2", "rms_platform_error_mm"): 3.0 * 1.222},
     {("1", "SYNC2", "rms_platform_error_mm"): 3.0 * 1.223}),
    ("nonsync_sync2_similar", {("1", "SYNC2", "rms_platform_error_mm"): 3.0 / 1.222},
     {("1", "SYNC2", "rms_platform_error_mm"): 3.0 / 1.223}),
    # exactly 20 % (11 against 9: |a - b| = 0.2 (a + b) / 2 in floating point too) holds
    ("nonsync_sync2_similar", {("1", "NONSYNC", "rms_platform_error_mm"): 11.0,
                               ("1", "SYNC2", "rms_platform_error_mm"): 9.0},
     {("1", "NONSYNC", "rms_platform_error_mm"): 11.001,
      ("1", "SYNC2", "rms_platform_error_mm"): 9.0}),
    # 2x in case 2: SYNC1 more than twice SYNC2
    ("sync1_large_errors", {("2", "SYNC1", "rms_platform_error_mm"): 2.001},
     {("2", "SYNC1", "rms_platform_error_mm"): 2.0}),
    # ... and not more than twice in case 1
    ("sync1_large_errors", {("1", "SYNC1", "rms_platform_error_mm"): 6.0},
     {("1", "SYNC1", "rms_platform_error_mm"): 6.001}),
    # 0.95 for SYNC2 (at least) ...
    ("lyapunov_stable", _lyap("2", value=0.95), _lyap("2", value=0.9499)),
    # ... and the eta = 0 baseline below it
    ("lyapunov_stable", _lyap("2", off=0.9499), _lyap("2", off=0.95)),
]


@pytest.mark.parametrize("key,holds,fails", THRESHOLDS)
def test_thresholds_flip_the_verdict(key, holds, fails):
    assert verdicts(_metrics(holds))[key] is True
    assert verdicts(_metrics(fails))[key] is False


@pytest.mark.parametrize("key,first,later", [
    ("sync1_slower", ("1", "SYNC1"), ("1", "SYNC2")),
    ("sync2_fastest", ("1", "SYNC2"), ("1", "SYNC1")),
])
def test_order_of_the_band_times(key, first, later):
    """SYNC1 last / SYNC2 first: a hair's difference decides, a tie counts for SYNC2."""
    base = {(*first, "time_to_band_s"): 1.0, (*later, "time_to_band_s"): 1.0001}
    v = verdicts(_metrics(base))[key]
    swapped = verdicts(_metrics({(*first, "time_to_band_s"): 1.0001,
                                 (*later, "time_to_band_s"): 1.0}))[key]
    assert (v, swapped) == ((False, True) if key == "sync1_slower" else (True, False))


def test_sync1_level_with_the_slower_of_the_others_is_not_slower():
    tie = {("1", "SYNC1", "time_to_band_s"): 1.0, ("1", "NONSYNC", "time_to_band_s"): 1.0}
    assert verdicts(_metrics(tie))["sync1_slower"] is False
    assert verdicts(_metrics({("1", "SYNC1", "time_to_band_s"): None}))["sync1_slower"] is True


def test_not_evaluated_without_the_runs_a_claim_needs():
    div = _metrics({("2", "NONSYNC", "diverged"): "diverged at t = 1 s"})
    assert verdicts(div)["nonsync_fails_disturbed"] is None
    only2 = {"cases": {"2": _metrics()["cases"]["2"]}}
    v = verdicts(only2)
    # the causal claims need case 1 as well
    assert v["nonsync_fails_disturbed"] is None and v["sync1_large_errors"] is None
    assert v["sync2_small_errors"] is True
    only1 = {"cases": {"1": _metrics()["cases"]["1"]}}
    assert verdicts(only1)["sync2_small_errors"] is None
    # the Lyapunov claim needs the eta = 0 baseline of every SYNC2 run
    m = _metrics()
    del m["cases"]["2"]["SYNC2"]["lyapunov"]["baselines"]
    assert verdicts(m)["lyapunov_stable"] is None
    m = _metrics()  # a fraction that could not be computed (NaN in metrics.json: None)
    m["cases"]["1"]["SYNC2"]["lyapunov"]["realized_nonpositive_fraction"] = None
    assert verdicts(m)["lyapunov_stable"] is None
    no_sync2 = _metrics()
    for case in no_sync2["cases"].values():
        del case["SYNC2"]
    assert verdicts(no_sync2)["lyapunov_stable"] is None
    # a case without SYNC2 does not stop the others from judging it
    m = _metrics()
    m["cases"]["3"] = {k: dict(GOOD["2"][k]) for k in CONTROLLERS if k != "SYNC2"}
    assert verdicts(m)["lyapunov_stable"] is True


def test_the_test_texts_name_the_baseline():
    tests = {claim.key: claim.test for claim, _ in CLAIMS}
    assert "case 1" in tests["nonsync_fails_disturbed"]
    assert "case 1" in tests["sync1_large_errors"]
    assert "eta = 0" in tests["lyapunov_stable"]
    needs = {claim.key: claim.needs for claim, _ in CLAIMS}
    assert ("1", "NONSYNC") in needs["nonsync_fails_disturbed"]
    assert {("1", "SYNC1"), ("1", "SYNC2")} <= set(needs["sync1_large_errors"])


@pytest.mark.parametrize("extra", [("OPTIMAL",), ("NONSYNC-TUNED", "LQR", "SYNC-MPC")])
def test_the_laws_beside_the_paper_controllers_change_no_verdict(extra):
    """The report puts each case's OPTIMAL bound (better than any controller by
    construction) and, with --controllers all, the tuned and optimal-feedback laws beside
    the paper's three: the claims are about those three and must not change."""
    m = _metrics()
    expected = judge_claims(m)
    for case in m["cases"].values():
        best = copy.deepcopy(next(iter(case.values())))
        for key in ("rms_platform_error_mm", "final_platform_error_mm", "rms_sync_error_rad",
                    "max_platform_error_after_transient_mm"):
            best[key] = 1e-6
        best["time_to_band_s"] = 0.01
        for name in extra:
            case[name] = best
    assert judge_claims(m) == expected
