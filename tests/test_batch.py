"""simulate_batch: many runs in lockstep, each equal bitwise to simulate's run of it."""

import numpy as np
import pytest

import rrr_analysis as rrr
from rrr_analysis import batch
from rrr_analysis.errors import ConfigError, SimulationDivergedError
from rrr_analysis.scenarios import get_scenario

KEYS = ("J", "Kt", "Kb", "Ra", "b", "La")


def _draws(n, low, high, seed=0, **changes):
    rng = np.random.default_rng(seed)
    base = get_scenario("4").replace(**changes)
    return [base.replace(mismatch=dict(zip(KEYS, rng.uniform(low, high, 6).tolist(),
                                           strict=True))) for _ in range(n)]


def _one(scenario, law):
    try:
        return rrr.simulate(scenario, law)
    except SimulationDivergedError as exc:
        return exc


def assert_same(a, b):
    """Two outcomes of a run are the same: bitwise equal arrays, internals and metrics, or
    the same divergence (time, reason and the partial run)."""
    if isinstance(b, BaseException):
        assert type(a) is type(b) and str(a) == str(b)
        if getattr(b, "partial", None) is not None:
            assert_same(a.partial, b.partial)
        return
    assert not isinstance(a, BaseException), a
    for name in a._ARRAYS:
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert a.internals.keys() == b.internals.keys()
    for k in a.internals:
        assert np.array_equal(a.internals[k], b.internals[k]), k
    assert a.guard_hits == b.guard_hits and a.settings == b.settings
    assert a.metrics() == b.metrics()


@pytest.mark.parametrize("law", ["NONSYNC", "SYNC1", "SYNC2"])
def test_batch_equals_simulate_bitwise_on_the_decoupled_plant(law):
    # factors down to 0.96: some runs diverge (a true Kb 2 % low destabilizes the SMC)
    scenarios = _draws(24, 0.96, 1.05, duration_s=3.0)
    got = rrr.simulate_batch(scenarios, law, errors="return")
    want = [_one(s, law) for s in scenarios]
    # the SMC's laws lose some runs; SYNC1 does not cancel the measured speed's back-EMF
    assert any(isinstance(w, SimulationDivergedError) for w in want) == (law != "SYNC1")
    assert any(not isinstance(w, BaseException) for w in want)
    for a, b in zip(got, want, strict=True):
        assert_same(a, b)


def test_batch_equals_simulate_bitwise_on_the_multibody_plant():
    scenarios = _draws(4, 0.97, 1.03, seed=3, plant="multibody", duration_s=1.0)
    for law in ("NONSYNC", "SYNC2"):
        got = rrr.simulate_batch(scenarios, law, errors="return")
        for a, s in zip(got, scenarios, strict=True):
            assert_same(a, _one(s, law))


def test_runs_of_different_lengths_periods_and_laws_settings_in_one_batch():
    base = get_scenario("2")
    scenarios = [base.replace(duration_s=0.7), base.replace(duration_s=1.3),
                 base.replace(dt_s=0.005, duration_s=0.7),
                 base.replace(**{"control.smc.K": 12.0, "duration_s": 0.7}),
                 get_scenario("1").replace(duration_s=1.3)]
    got = rrr.simulate_batch(scenarios, "NONSYNC")
    for a, s in zip(got, scenarios, strict=True):
        assert_same(a, rrr.simulate(s, "NONSYNC"))


def test_runs_are_stepped_together(monkeypatch):
    calls = []
    real = batch._lockstep
    monkeypatch.setattr(batch, "_lockstep", lambda reqs: calls.append(len(reqs)) or real(reqs))
    scenarios = _draws(5, 0.99, 1.01, duration_s=0.5) + [get_scenario("4").replace(
        duration_s=0.8)]
    rrr.simulate_batch(scenarios, "NONSYNC")
    assert sorted(calls) == [1, 5]  # two run lengths: two groups


def test_laws_without_a_compiled_step_run_one_by_one_with_the_same_results():
    scenarios = _draws(3, 0.98, 1.02, duration_s=0.5)
    for law in ("LQR", "SYNC-LQR"):
        for a, s in zip(rrr.simulate_batch(scenarios, law), scenarios, strict=True):
            assert_same(a, rrr.simulate(s, law))


def test_one_law_object_serves_every_run():
    scenarios = _draws(3, 0.98, 1.02, duration_s=0.5)
    law = rrr.make_law("SYNC2", scenarios[0].control)
    got = rrr.simulate_batch(scenarios, law)
    for a, s in zip(got, scenarios, strict=True):
        assert_same(a, rrr.simulate(s, rrr.make_law("SYNC2", s.control)))


def test_errors_raise_the_first_failure_and_return_keeps_the_others():
    scenarios = _draws(1, 1.0, 1.0, duration_s=3.0) + [
        get_scenario("4").replace(duration_s=3.0, **{"mismatch.Kb": 0.95})]
    with pytest.raises(SimulationDivergedError) as info:
        rrr.simulate_batch(scenarios, "NONSYNC")
    assert str(info.value) == str(_one(scenarios[1], "NONSYNC"))
    ok, failed = rrr.simulate_batch(scenarios, "NONSYNC", errors="return")
    assert isinstance(failed, SimulationDivergedError) and failed.partial is not None
    assert_same(ok, rrr.simulate(scenarios[0], "NONSYNC"))


def test_bad_arguments_are_named():
    with pytest.raises(ConfigError, match="errors = 'ignore'"):
        rrr.simulate_batch([1], "NONSYNC", errors="ignore")
    with pytest.raises(ConfigError, match="engine"):
        rrr.simulate_batch([1], "NONSYNC", engine="fast")
    with pytest.raises(ConfigError, match="unknown"):
        rrr.simulate_batch([1], "NOSUCHLAW")
    assert isinstance(rrr.simulate_batch(["9"], "NONSYNC", errors="return")[0], ConfigError)


def test_a_run_cut_short_has_its_metrics():
    sc = get_scenario("4").replace(duration_s=3.0, **{"mismatch.Kb": 0.95})
    part = _one(sc, "NONSYNC").partial
    assert len(part.voltage) == len(part.t)  # the voltage after the last sample too
    n = len(part.t) - 1
    i_mean = 0.5 * (part.current[:-1] + part.current[1:])
    want = float(np.sum(part.voltage[:n] * i_mean * sc.dt_s))
    assert part.metrics()["energy_J"] == pytest.approx(want, rel=1e-12)
