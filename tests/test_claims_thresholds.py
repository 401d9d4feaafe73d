"""Every threshold of the paper's claims (report/claims.py), from both sides.

For each of the eight claims, hand-made metrics just on the holding side and just on the
failing side of each of its thresholds (the 1 mm band, the 20 % similarity, the 2x ratio,
the 0.95 fraction, the order of the band times), and the cause-versus-no-cause logic of the
claims that blame a cause (the disturbance: case 2 against case 1; eq. (34): SYNC2 against
its eta = 0 baseline).  The metrics are small dicts of the shape ``judge_claims`` reads
(``{"cases": {case: {controller: metrics}}}``), no simulation.

The definitions, from claims.py's ``test`` texts and the paper's section 4:

- tracks_ideal: every controller's case-1 final platform error < 1 mm.
- sync1_slower: case 1, SYNC1 enters the 1 mm band strictly later than NONSYNC and SYNC2
  (never = infinitely late).
- nonsync_sync2_similar: case 1, |a - b| <= 0.2 (a + b) / 2 for the RMS platform errors,
  i.e. the larger at most 11/9 of the smaller.
- sync2_fastest: case 1, SYNC2 enters the band no later than the others, and does enter.
- nonsync_fails_disturbed: NONSYNC misses the goal in case 2 (final error >= 1 mm, or
  never in the band) and reaches it in case 1.
- sync1_large_errors: SYNC1's RMS error > 2 x SYNC2's in case 2, and not in case 1.
- sync2_small_errors: case 2, SYNC2 has the smallest RMS platform error and the smallest
  RMS sync error (ties allowed).
- lyapunov_stable: in every case with SYNC2, realized dV2 <= 0 at a fraction >= 0.95 of
  the steps, and the eta = 0 baseline's fraction < 0.95.
"""

import copy

import numpy as np
import pytest

from rrr_analysis.report.claims import CLAIMS, judge_claims

NONE = "None"  # marks a metric to set to None (never in the band)


def _lyap(fraction, baseline):
    return {"realized_nonpositive_fraction": fraction,
            "baselines": {"SYNC2_no_learning": {"realized_nonpositive_fraction": baseline}}}


def _base():
    """Metrics on which every claim holds, each value well clear of every threshold."""
    return {"cases": {
        "1": {
            "NONSYNC": {"final_platform_error_mm": 0.5, "rms_platform_error_mm": 3.0,
                        "time_to_band_s": 1.0, "rms_sync_error_rad": 0.01},
            "SYNC1": {"final_platform_error_mm": 0.5, "rms_platform_error_mm": 3.5,
                      "time_to_band_s": 2.0, "rms_sync_error_rad": 0.01},
            "SYNC2": {"final_platform_error_mm": 0.5, "rms_platform_error_mm": 3.0,
                      "time_to_band_s": 0.5, "rms_sync_error_rad": 0.01,
                      "lyapunov": _lyap(0.99, 0.5)},
        },
        "2": {
            "NONSYNC": {"final_platform_error_mm": 5.0, "rms_platform_error_mm": 6.0,
                        "time_to_band_s": None, "rms_sync_error_rad": 0.02},
            "SYNC1": {"final_platform_error_mm": 2.0, "rms_platform_error_mm": 8.0,
                      "time_to_band_s": None, "rms_sync_error_rad": 0.03},
            "SYNC2": {"final_platform_error_mm": 0.4, "rms_platform_error_mm": 1.0,
                      "time_to_band_s": 1.0, "rms_sync_error_rad": 0.001,
                      "lyapunov": _lyap(0.99, 0.5)},
        },
    }}


def _with(changes):
    """The base metrics with ``changes``: {"case/controller/key[/key...]": value}."""
    m = _base()
    for path, value in changes.items():
        case, ctrl, *keys = path.split("/")
        node = m["cases"].setdefault(case, {}).setdefault(ctrl, {})
        for key in keys[:-1]:
            node = node[key]
        node[keys[-1]] = None if value == NONE else value
    return m


def _verdict(changes, key):
    return {c["key"]: c["verdict"] for c in judge_claims(_with(changes))}[key]


FRAC = "SYNC2/lyapunov/realized_nonpositive_fraction"
OFF = "SYNC2/lyapunov/baselines/SYNC2_no_learning/realized_nonpositive_fraction"

# (claim, what the row shows, changes of the base metrics, the expected verdict)
ROWS = [
    # -- tracks_ideal: < 1 mm for every controller of case 1 --------------------------------
    *[("tracks_ideal", f"{c} just inside the band", {f"1/{c}/final_platform_error_mm": 0.999},
       True) for c in ("NONSYNC", "SYNC1", "SYNC2")],
    *[("tracks_ideal", f"{c} on the band's edge", {f"1/{c}/final_platform_error_mm": 1.0},
       False) for c in ("NONSYNC", "SYNC1", "SYNC2")],
    ("tracks_ideal", "case 2's final errors do not count",
     {"2/SYNC2/final_platform_error_mm": 50.0}, True),

    # -- sync1_slower: SYNC1 strictly later than the later of NONSYNC and SYNC2 ---------------
    ("sync1_slower", "a hair after NONSYNC (the later other)", {"1/SYNC1/time_to_band_s": 1.001},
     True),
    ("sync1_slower", "level with NONSYNC", {"1/SYNC1/time_to_band_s": 1.0}, False),
    ("sync1_slower", "between SYNC2 and NONSYNC", {"1/SYNC1/time_to_band_s": 0.7}, False),
    ("sync1_slower", "a hair after SYNC2, the later other",
     {"1/SYNC2/time_to_band_s": 1.5, "1/SYNC1/time_to_band_s": 1.501}, True),
    ("sync1_slower", "level with SYNC2, the later other",
     {"1/SYNC2/time_to_band_s": 1.5, "1/SYNC1/time_to_band_s": 1.5}, False),
    ("sync1_slower", "SYNC1 never in the band, the others are",
     {"1/SYNC1/time_to_band_s": NONE}, True),
    ("sync1_slower", "nor is NONSYNC: not later than never",
     {"1/SYNC1/time_to_band_s": NONE, "1/NONSYNC/time_to_band_s": NONE}, False),

    # -- nonsync_sync2_similar: |a - b| <= 0.2 (a + b) / 2, either way round ------------------
    ("nonsync_sync2_similar", "NONSYNC 11 against SYNC2 9: exactly 20 %",
     {"1/NONSYNC/rms_platform_error_mm": 11.0, "1/SYNC2/rms_platform_error_mm": 9.0}, True),
    ("nonsync_sync2_similar", "NONSYNC 11.001 against 9",
     {"1/NONSYNC/rms_platform_error_mm": 11.001, "1/SYNC2/rms_platform_error_mm": 9.0}, False),
    ("nonsync_sync2_similar", "SYNC2 11 against NONSYNC 9: exactly 20 %",
     {"1/NONSYNC/rms_platform_error_mm": 9.0, "1/SYNC2/rms_platform_error_mm": 11.0}, True),
    ("nonsync_sync2_similar", "SYNC2 11.001 against 9",
     {"1/NONSYNC/rms_platform_error_mm": 9.0, "1/SYNC2/rms_platform_error_mm": 11.001}, False),
    ("nonsync_sync2_similar", "SYNC1 far off does not count",
     {"1/SYNC1/rms_platform_error_mm": 30.0}, True),

    # -- sync2_fastest: SYNC2 first (a tie is first), and in the band at all ------------------
    ("sync2_fastest", "level with NONSYNC", {"1/SYNC2/time_to_band_s": 1.0}, True),
    ("sync2_fastest", "a hair after NONSYNC", {"1/SYNC2/time_to_band_s": 1.001}, False),
    ("sync2_fastest", "a hair after SYNC1, NONSYNC later",
     {"1/NONSYNC/time_to_band_s": 3.0, "1/SYNC2/time_to_band_s": 2.001}, False),
    ("sync2_fastest", "level with SYNC1, NONSYNC later",
     {"1/NONSYNC/time_to_band_s": 3.0, "1/SYNC2/time_to_band_s": 2.0}, True),
    ("sync2_fastest", "only SYNC2 in the band",
     {"1/NONSYNC/time_to_band_s": NONE, "1/SYNC1/time_to_band_s": NONE}, True),
    ("sync2_fastest", "none in the band: no one is first",
     {f"1/{c}/time_to_band_s": NONE for c in ("NONSYNC", "SYNC1", "SYNC2")}, False),

    # -- nonsync_fails_disturbed: misses in case 2 (>= 1 mm or never), reaches in case 1 ------
    ("nonsync_fails_disturbed", "case 2 on the band's edge, in the band from 2 s",
     {"2/NONSYNC/final_platform_error_mm": 1.0, "2/NONSYNC/time_to_band_s": 2.0}, True),
    ("nonsync_fails_disturbed", "case 2 just inside, in the band from 2 s: reaches it",
     {"2/NONSYNC/final_platform_error_mm": 0.999, "2/NONSYNC/time_to_band_s": 2.0}, False),
    ("nonsync_fails_disturbed", "case 2 small at the end but never in the band to stay",
     {"2/NONSYNC/final_platform_error_mm": 0.5, "2/NONSYNC/time_to_band_s": NONE}, True),
    # the cause: without the disturbance (case 1) NONSYNC must reach the goal
    ("nonsync_fails_disturbed", "case 1 just inside the band",
     {"1/NONSYNC/final_platform_error_mm": 0.999}, True),
    ("nonsync_fails_disturbed", "case 1 on the band's edge: misses without the disturbance",
     {"1/NONSYNC/final_platform_error_mm": 1.0}, False),
    ("nonsync_fails_disturbed", "case 1 never in the band: misses without the disturbance",
     {"1/NONSYNC/time_to_band_s": NONE}, False),

    # -- sync1_large_errors: > 2x SYNC2 in case 2, not in case 1 ------------------------------
    ("sync1_large_errors", "case 2 a hair above twice",
     {"2/SYNC1/rms_platform_error_mm": 2.001}, True),
    ("sync1_large_errors", "case 2 exactly twice", {"2/SYNC1/rms_platform_error_mm": 2.0},
     False),
    ("sync1_large_errors", "case 2 below twice", {"2/SYNC1/rms_platform_error_mm": 1.5}, False),
    # the cause: without the disturbance (case 1) the ratio must not exceed 2
    ("sync1_large_errors", "case 1 exactly twice", {"1/SYNC1/rms_platform_error_mm": 6.0}, True),
    ("sync1_large_errors", "case 1 a hair above twice: large without the disturbance",
     {"1/SYNC1/rms_platform_error_mm": 6.001}, False),
    ("sync1_large_errors", "NONSYNC's errors do not count",
     {"2/NONSYNC/rms_platform_error_mm": 0.1, "1/NONSYNC/rms_platform_error_mm": 100.0},
     True),

    # -- sync2_small_errors: the smallest RMS platform and sync errors of case 2 --------------
    ("sync2_small_errors", "RMS error level with NONSYNC",
     {"2/SYNC2/rms_platform_error_mm": 6.0}, True),
    ("sync2_small_errors", "RMS error a hair above NONSYNC",
     {"2/SYNC2/rms_platform_error_mm": 6.001}, False),
    ("sync2_small_errors", "RMS error a hair above SYNC1, NONSYNC larger",
     {"2/NONSYNC/rms_platform_error_mm": 9.0, "2/SYNC2/rms_platform_error_mm": 8.001}, False),
    ("sync2_small_errors", "sync error level with NONSYNC",
     {"2/SYNC2/rms_sync_error_rad": 0.02}, True),
    ("sync2_small_errors", "sync error a hair above NONSYNC",
     {"2/SYNC2/rms_sync_error_rad": 0.02001}, False),
    ("sync2_small_errors", "sync error a hair above SYNC1, NONSYNC larger",
     {"2/NONSYNC/rms_sync_error_rad": 0.05, "2/SYNC2/rms_sync_error_rad": 0.03001}, False),
    ("sync2_small_errors", "case 1's errors do not count",
     {"1/SYNC2/rms_platform_error_mm": 3.4, "1/SYNC2/rms_sync_error_rad": 0.5}, True),

    # -- lyapunov_stable: >= 0.95 in every SYNC2 case, the eta = 0 baseline < 0.95 ------------
    *[row for case in ("1", "2") for row in [
        ("lyapunov_stable", f"case {case} exactly 0.95", {f"{case}/{FRAC}": 0.95}, True),
        ("lyapunov_stable", f"case {case} just below 0.95", {f"{case}/{FRAC}": 0.9499}, False),
        # the cause: with eta = 0 (no eq. (34)) V2 must not decrease as often
        ("lyapunov_stable", f"case {case} baseline just below 0.95", {f"{case}/{OFF}": 0.9499},
         True),
        ("lyapunov_stable", f"case {case} baseline at 0.95: eta = 0 does as well",
         {f"{case}/{OFF}": 0.95}, False),
    ]],
    # every case with a SYNC2 run counts, not only cases 1 and 2
    ("lyapunov_stable", "a third case's SYNC2 just below 0.95",
     {"3/SYNC2/lyapunov": _lyap(0.9499, 0.5)}, False),
    ("lyapunov_stable", "a third case's SYNC2 at 0.95", {"3/SYNC2/lyapunov": _lyap(0.95, 0.5)},
     True),
]


@pytest.mark.parametrize("key,what,changes,expected", ROWS,
                         ids=[f"{k}: {w}" for k, w, _, _ in ROWS])
def test_claim_verdict_on_either_side_of_its_threshold(key, what, changes, expected):
    assert _verdict(copy.deepcopy(changes), key) is expected, (key, what)


def test_every_claim_is_seen_holding_and_failing():
    keys = [claim.key for claim, _ in CLAIMS]
    assert len(keys) == 8
    seen = {(k, v) for k, _, _, v in ROWS}
    assert seen == {(k, v) for k in keys for v in (True, False)}


def test_every_claim_holds_on_the_base_metrics():
    verdicts = {c["key"]: c["verdict"] for c in judge_claims(_base())}
    assert verdicts == {claim.key: True for claim, _ in CLAIMS}


@pytest.mark.parametrize("key,effect_with_cause,effect_without_cause", [
    # NONSYNC missing the goal: case 2 (the disturbance) / case 1
    ("nonsync_fails_disturbed", {"2/NONSYNC/final_platform_error_mm": 3.0},
     {"1/NONSYNC/final_platform_error_mm": 3.0}),
    # SYNC1 more than twice SYNC2: case 2 / case 1
    ("sync1_large_errors", {"2/SYNC1/rms_platform_error_mm": 3.0},
     {"1/SYNC1/rms_platform_error_mm": 7.0}),
    # dV2 <= 0 at >= 95 % of steps: SYNC2 (eq. (34)) / its eta = 0 baseline
    ("lyapunov_stable", {"2/" + FRAC: 0.97}, {"2/" + OFF: 0.97}),
])
def test_a_causal_claim_holds_only_when_the_effect_is_absent_without_its_cause(
        key, effect_with_cause, effect_without_cause):
    """Effect with the cause only: holds.  Effect with and without: the cause is not shown,
    fails.  Effect without the cause only, or nowhere: fails."""
    no_effect_with_cause = {
        "nonsync_fails_disturbed": {"2/NONSYNC/final_platform_error_mm": 0.5,
                                    "2/NONSYNC/time_to_band_s": 1.0},
        "sync1_large_errors": {"2/SYNC1/rms_platform_error_mm": 1.5},
        "lyapunov_stable": {"2/" + FRAC: 0.9},
    }[key]
    assert _verdict(effect_with_cause, key) is True
    assert _verdict({**effect_with_cause, **effect_without_cause}, key) is False
    assert _verdict({**no_effect_with_cause, **effect_without_cause}, key) is False
    assert _verdict(no_effect_with_cause, key) is False


def test_verdicts_are_plain_booleans_with_the_claims_texts():
    """The report prints True/False/None as HOLDS/FAILS/not evaluated: a verdict must be
    exactly a bool, not a numpy bool or a truthy number, even from metrics that are numpy
    floats (as a run's are before they go to JSON)."""
    def as_numpy(node):
        if isinstance(node, dict):
            return {k: as_numpy(v) for k, v in node.items()}
        return np.float64(node) if isinstance(node, float) else node

    out = judge_claims(as_numpy(_with({"1/SYNC1/final_platform_error_mm": 4.0})))
    assert [c["key"] for c in out] == [claim.key for claim, _ in CLAIMS]
    for c, (claim, _) in zip(out, CLAIMS, strict=True):
        assert type(c["verdict"]) is bool
        assert (c["claim"], c["test"]) == (claim.text, claim.test)
    assert [c["verdict"] for c in out] == [False] + [True] * 7
