"""The paper's qualitative claims of section 4, judged from the metrics of this run.

Every verdict is computed from ``metrics.json``-shaped data, never written by hand: a claim
is ``True`` (holds), ``False`` (fails) or ``None`` (not evaluated: a case or controller it
needs was not run, or a run diverged).

A claim that attributes an effect to a cause is also judged without the cause: the case-2
claims that blame the disturbance hold only if the effect is absent in case 1 (same
controllers, no disturbance), and the claim that credits eq. (34) with dV2 <= 0 holds only
if SYNC2 with eta = 0 (the Lyapunov report's ``SYNC2_no_learning`` baseline) does not show
it too.  The other claims compare controllers within one case, which is already their
baseline.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..controllers import CONTROLLERS

__all__ = ["Claim", "CLAIMS", "judge_claims", "BAND_MM", "NO_LEARNING"]

BAND_MM = 1.0


@dataclass(frozen=True)
class Claim:
    key: str
    text: str  # the paper's words, section 4
    test: str  # how this toolkit decides
    needs: tuple  # (case, controller) pairs


def _t(m):
    """Time to enter the band, inf when never."""
    v = m.get("time_to_band_s")
    return float("inf") if v is None else v


def _s(t):
    return "never" if t == float("inf") else f"{t:g} s"


def _c1(M):
    ok = all(M["1"][c]["final_platform_error_mm"] < BAND_MM for c in M["1"])
    ev = ", ".join(f"{c} {M['1'][c]['final_platform_error_mm']:.3g} mm" for c in M["1"])
    return ok, f"final platform error: {ev}"


def _c2(M):
    s1, others = _t(M["1"]["SYNC1"]), max(_t(M["1"]["NONSYNC"]), _t(M["1"]["SYNC2"]))
    return s1 > others, (f"time to the {BAND_MM:g} mm band: SYNC1 {_s(s1)}, NONSYNC "
                         f"{_s(_t(M['1']['NONSYNC']))}, SYNC2 {_s(_t(M['1']['SYNC2']))}")


def _c3(M):
    a, b = M["1"]["NONSYNC"]["rms_platform_error_mm"], M["1"]["SYNC2"]["rms_platform_error_mm"]
    return abs(a - b) <= 0.2 * (a + b) / 2, f"RMS error NONSYNC {a:.3g} mm, SYNC2 {b:.3g} mm"


def _c4(M):
    times = {c: _t(M["1"][c]) for c in M["1"]}
    best = min(times.values())
    return (times["SYNC2"] == best and best < float("inf")), \
        "time to the band: " + ", ".join(f"{c} {_s(v)}" for c, v in times.items())


def _misses(m):
    """The goal is missed: the final error is outside the band, or it never stays inside."""
    return m["final_platform_error_mm"] >= BAND_MM or m.get("time_to_band_s") is None


def _c5(M):
    def ev(case):
        m = M[case]["NONSYNC"]
        return (f"case {case} final error {m['final_platform_error_mm']:.3g} mm, in the band "
                f"{'from ' + _s(_t(m)) if _t(m) < float('inf') else 'never'}")

    ok = _misses(M["2"]["NONSYNC"]) and not _misses(M["1"]["NONSYNC"])
    return ok, f"NONSYNC {ev('2')}; without the disturbance, {ev('1')}"


def _c6(M):
    def ratio(case):
        return (M[case]["SYNC1"]["rms_platform_error_mm"],
                M[case]["SYNC2"]["rms_platform_error_mm"])

    (a2, b2), (a1, b1) = ratio("2"), ratio("1")
    return a2 > 2 * b2 and not a1 > 2 * b1, (
        f"RMS error SYNC1 {a2:.3g} mm against SYNC2 {b2:.3g} mm in case 2; without the "
        f"disturbance (case 1) {a1:.3g} mm against {b1:.3g} mm")


def _c7(M):
    rms = {c: M["2"][c]["rms_platform_error_mm"] for c in M["2"]}
    sync = {c: M["2"][c]["rms_sync_error_rad"] for c in M["2"]}
    ok = rms["SYNC2"] == min(rms.values()) and sync["SYNC2"] == min(sync.values())
    return ok, "RMS error " + ", ".join(f"{c} {v:.3g} mm" for c, v in rms.items()) + \
        "; RMS sync error " + ", ".join(f"{c} {v * 1e3:.3g} mrad" for c, v in sync.items())


#: the baseline of the Lyapunov claim: SYNC2 with learning switched off (eta = 0)
NO_LEARNING = "SYNC2_no_learning"


def _c8(M):
    fr = {}
    for case in (c for c in M if "SYNC2" in M[c]):
        ly = M[case]["SYNC2"]["lyapunov"]
        fr[case] = (ly["realized_nonpositive_fraction"],
                    ly["baselines"][NO_LEARNING]["realized_nonpositive_fraction"])
    ok = all(v >= 0.95 and not off >= 0.95 for v, off in fr.values())
    return ok, "realized dV2 <= 0 at " + ", ".join(
        f"{v:.0%} of steps in case {c} ({off:.0%} with eta = 0)" for c, (v, off) in fr.items())


def _has_lyapunov_baseline(m):
    ly = m.get("lyapunov")
    return (ly is not None and ly.get("realized_nonpositive_fraction") is not None
            and (ly.get("baselines") or {}).get(NO_LEARNING, {}).get(
                "realized_nonpositive_fraction") is not None)


CLAIMS = (
    (Claim("tracks_ideal", "Case 1: the moving platform tracks the desired trajectory "
           "accurately with any of the compared controllers.",
           f"every controller's final platform error below {BAND_MM:g} mm",
           (("1", "NONSYNC"), ("1", "SYNC1"), ("1", "SYNC2"))), _c1),
    (Claim("sync1_slower", "Case 1: SYNC1 reaches stable performance slightly slower than "
           "NONSYNC and SYNC2.", "SYNC1 enters the 1 mm band later than both",
           (("1", "NONSYNC"), ("1", "SYNC1"), ("1", "SYNC2"))), _c2),
    (Claim("nonsync_sync2_similar", "Case 1: NONSYNC and SYNC2 perform quite similarly (the "
           "same SMC).", "RMS platform errors within 20 % of each other",
           (("1", "NONSYNC"), ("1", "SYNC2"))), _c3),
    (Claim("sync2_fastest", "Case 1: with SYNC2 the errors converge to zero in the shortest "
           "time.", "SYNC2 enters the 1 mm band first",
           (("1", "NONSYNC"), ("1", "SYNC1"), ("1", "SYNC2"))), _c4),
    (Claim("nonsync_fails_disturbed", "Case 2: the platform cannot reach the desired goal "
           "with NONSYNC.",
           f"NONSYNC misses the goal in case 2 (final error at least {BAND_MM:g} mm or never "
           "in the band to stay) and reaches it in case 1: the disturbance is the cause",
           (("1", "NONSYNC"), ("2", "NONSYNC"))), _c5),
    (Claim("sync1_large_errors", "Case 2: SYNC1 cannot guarantee the tracking performance; "
           "large errors remain along the trajectory.",
           "SYNC1's RMS error more than twice SYNC2's in case 2, and not in case 1: the "
           "disturbance is the cause",
           (("1", "SYNC1"), ("1", "SYNC2"), ("2", "SYNC1"), ("2", "SYNC2"))), _c6),
    (Claim("sync2_small_errors", "Case 2: SYNC2 ensures good tracking with remarkably small "
           "errors.", "SYNC2 has the smallest RMS platform and sync errors",
           (("2", "NONSYNC"), ("2", "SYNC1"), ("2", "SYNC2"))), _c7),
    (Claim("lyapunov_stable", "The Lyapunov learning rate of eq. (34) guarantees dV2 <= 0 "
           "(stability of the synchronization).",
           "realized dV2 <= 0 at 95 % of steps or more in every SYNC2 run, and below 95 % "
           "in the same case with eta = 0: eq. (34) is the cause", ()), _c8),
)


def judge_claims(metrics: dict) -> list[dict]:
    """Verdicts for every claim from ``metrics['cases']`` (see module docstring); the
    claims are about the paper's three controllers: the tracking bound and any other law
    beside them (the tuned and optimal-feedback laws of ``--controllers all``) are left
    out, so a claim means the same whatever else the report compares."""
    M = {case: {c: m for c, m in ctrls.items() if c in CONTROLLERS}
         for case, ctrls in metrics["cases"].items()}
    out = []
    for claim, fn in CLAIMS:
        needed = claim.needs or tuple((c, "SYNC2") for c in M if "SYNC2" in M[c])
        have = all(case in M and ctrl in M[case] and "diverged" not in M[case][ctrl]
                   for case, ctrl in needed) and bool(needed)
        if claim.key == "lyapunov_stable" and have and not all(
                _has_lyapunov_baseline(M[c]["SYNC2"]) for c, _ in needed):
            out.append({"key": claim.key, "claim": claim.text, "test": claim.test,
                        "verdict": None, "evidence": "not evaluated: a SYNC2 run without "
                        "its Lyapunov report or the eta = 0 baseline"})
            continue
        if not have:
            verdict, evidence = None, "not evaluated: " + ", ".join(
                f"case {c} {k}" for c, k in needed if c not in M or k not in M.get(c, {})
                or "diverged" in M[c][k]) if needed else "not evaluated: no SYNC2 run"
        else:
            verdict, evidence = fn(M)
            verdict = bool(verdict)
        out.append({"key": claim.key, "claim": claim.text, "test": claim.test,
                    "verdict": verdict, "evidence": evidence})
    return out
