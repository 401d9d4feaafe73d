"""The targets of the optimal-feedback laws against the tracking bound (slow: the bounds)."""

import pytest

import rrr_analysis as rrr


@pytest.mark.slow
@pytest.mark.parametrize("case", ["1", "2", "3", "4"])
def test_sync_mpc_is_within_twice_the_bound_and_syncs_better_than_nonsync(case):
    """SYNC-MPC: RMS platform error at most 2x the OPTIMAL bound's, RMS synchronization
    error below NONSYNC's, no failed solve."""
    bound = rrr.optimal.best_tracking(case).playback().metrics()
    r = rrr.simulate(case, "SYNC-MPC")
    m, base = r.metrics(), rrr.simulate(case, "NONSYNC").metrics()
    assert m["rms_platform_error_mm"] <= 2.0 * bound["rms_platform_error_mm"]
    assert m["rms_platform_error_mm"] >= bound["rms_platform_error_mm"] * (1 - 1e-6)
    assert m["rms_sync_error_rad"] < base["rms_sync_error_rad"]
    assert r.internals["fallback"].sum() == 0
