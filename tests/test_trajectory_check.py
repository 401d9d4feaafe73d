"""check_trajectory's decisions on given singularity measures.

The measures of every sample (reach margin, normalized det A and det B) and the type II
distances are set by the test (the package's evaluators monkeypatched), so each case sits
exactly where it should: near only a type I singularity (det B), only a type II (det A),
both, neither, on either side of the tolerance, across a sign change of det A, outside
the workspace.  The real kinematics are exercised in test_workspace.py.
"""

import numpy as np
import pytest

from rrr_analysis import workspace as ws

TOL = 1e-3
FAR = 0.5  # a normalized determinant well clear of any tolerance used here


@pytest.fixture
def measures(monkeypatch):
    """Run check_trajectory on given measures: ``run(det_A, det_B, margin=..., d2=...,
    phi=..., **kwargs)``.  Sample k is the pose (k, 0, phi_k), at t = 0.5 k s; ``margin``
    (default 1 m: inside, far from type I) is the reach margin of each chain, ``d2`` the
    type II distance (default 1 m)."""
    def run(det_A, det_B, margin=None, d2=None, phi=None, **kwargs):
        dA, dB = np.asarray(det_A, float), np.asarray(det_B, float)
        n = len(dA)
        margin = np.ones(n) if margin is None else np.asarray(margin, float)
        d2 = np.ones(n) if d2 is None else np.asarray(d2, float)
        asked = []

        def evaluate(params, poses, mode, progress, desc):
            assert len(poses) == n
            return {"margin": np.tile(margin[:, None], (1, 3)), "det_A_n": dA,
                    "det_B_n": dB, "cond": 1.0 / np.maximum(np.abs(dA), 1e-12)}

        def distance(poses, params=None, mode=None, **_):
            k = np.asarray(poses)[:, 0].astype(int)
            asked.extend(k.tolist())
            return margin[k], d2[k]

        monkeypatch.setattr(ws, "_evaluate", evaluate)
        monkeypatch.setattr(ws, "distance_to_singularity", distance)
        poses = np.column_stack([np.arange(n), np.zeros(n),
                                 np.zeros(n) if phi is None else phi])
        check = ws.check_trajectory(0.5 * np.arange(n), poses, tol=kwargs.pop("tol", TOL),
                                    **kwargs)
        run.asked = asked  # which samples the type II distance was computed at
        return check
    return run


def _series(n=6, **near):
    """det A and det B FAR everywhere, except ``A={k: value}`` / ``B={k: value}``."""
    dA, dB = np.full(n, FAR), np.full(n, FAR)
    for k, v in near.get("A", {}).items():
        dA[k] = v
    for k, v in near.get("B", {}).items():
        dB[k] = v
    return dA, dB


@pytest.mark.parametrize("near, first", [
    pytest.param({}, None, id="neither"),
    pytest.param({"B": {3: 0.5 * TOL}}, 3, id="type-I-only"),
    pytest.param({"A": {2: 0.5 * TOL}}, 2, id="type-II-only"),
    pytest.param({"B": {4: -0.5 * TOL}}, 4, id="type-I-only-negative-det-B"),
    pytest.param({"A": {1: 0.2 * TOL}, "B": {4: 0.2 * TOL}}, 1, id="type-II-then-type-I"),
    pytest.param({"B": {1: 0.2 * TOL}, "A": {4: 0.2 * TOL}}, 1, id="type-I-then-type-II"),
    pytest.param({"A": {3: 0.2 * TOL}, "B": {3: 0.2 * TOL}}, 3, id="both-at-one-sample"),
])
def test_a_sample_near_either_singularity_is_singular(measures, near, first):
    c = measures(*_series(**near))
    assert c.inside_workspace
    assert c.crosses_singularity == (first is not None)
    assert c.ok == (first is None)
    assert c.first_singular_time_s == (None if first is None else 0.5 * first)


def test_a_negative_det_A_near_zero_is_singular_without_a_sign_change(measures):
    dA = np.array([-FAR, -0.3, -0.5 * TOL, -0.3, -FAR])
    c = measures(dA, np.full(5, FAR))
    assert c.crosses_singularity and c.first_singular_time_s == 1.0
    assert c.min_abs_det_A_normalized == pytest.approx(0.5 * TOL, rel=1e-12)


@pytest.mark.parametrize("tol", [TOL, 0.05])
@pytest.mark.parametrize("which", ["A", "B"])
@pytest.mark.parametrize("factor, singular", [(1 - 1e-9, True), (1.0, False), (1 + 1e-9, False)])
def test_the_tolerance_is_a_strict_bound_on_either_determinant(measures, tol, which, factor,
                                                              singular):
    # singular when |det| is below tol: just below flags, at and just above it does not
    c = measures(*_series(**{which: {2: factor * tol}}), tol=tol)
    assert c.crosses_singularity == singular
    assert c.first_singular_time_s == (1.0 if singular else None)
    assert c.tolerance == tol


def test_a_sign_change_of_det_A_is_a_crossing_whatever_its_size(measures):
    # |det A| never below tol, but it goes through zero between samples 2 and 3
    c = measures([FAR, 0.3, 0.1, -0.1, -0.3], np.full(5, FAR))
    assert c.crosses_singularity and not c.ok
    assert c.first_singular_time_s == 1.5  # the sample after the sign change
    assert c.min_abs_det_A_normalized == pytest.approx(0.1)


def test_a_sign_change_of_det_B_alone_is_no_crossing(measures):
    # the type I test is on |det B| only (its sign follows the working mode's branches)
    c = measures(np.full(5, FAR), [FAR, 0.3, 0.1, -0.1, -0.3])
    assert not c.crosses_singularity and c.ok


def test_samples_outside_the_workspace_are_not_judged_singular(measures):
    # sample 2 is outside: its tiny determinants and the sign change of det A across it
    # are not singularities (the measures are undefined there), but the check fails
    margin = np.array([0.1, 0.1, -0.01, 0.1, 0.1])
    c = measures([0.3, 0.2, 0.5 * TOL, -0.2, -0.3], [FAR, FAR, 0.5 * TOL, FAR, FAR],
                 margin=margin)
    assert not c.crosses_singularity and not c.inside_workspace and not c.ok
    assert c.first_outside_time_s == 1.0 and c.first_singular_time_s is None
    # the extremes are taken over the samples inside only
    assert c.min_abs_det_A_normalized == pytest.approx(0.2)
    assert c.min_abs_det_B_normalized == pytest.approx(FAR)
    assert c.min_distance_type_I_m == pytest.approx(0.1)


def test_distances_are_the_type_I_margin_and_the_type_II_distance(measures):
    margin = np.array([0.08, 0.05, 0.06, 0.09, 0.1])
    d2 = np.array([0.2, 0.1, 0.03, 0.07, 0.2])
    c = measures(np.full(5, FAR), np.full(5, FAR), margin=margin, d2=d2)
    assert c.min_distance_type_I_m == pytest.approx(0.05)
    assert c.min_distance_type_II_m == pytest.approx(0.03)
    assert c.min_distance_m == pytest.approx(0.03) and c.min_distance_time_s == 1.0
    assert c.max_condition_number == pytest.approx(1 / FAR)


@pytest.mark.parametrize("k_min", [4, 7, 16])
def test_type_II_distance_minimum_between_subsamples_is_found(measures, k_min):
    # 21 samples, each its own orientation, 5 of them subsampled (0, 5, 10, 15, 20): the
    # type II distance is 1-Lipschitz in the sample index with its minimum at k_min, and
    # it must be found at every sample between the subsamples next to the closest one
    n = 21
    d2 = 0.001 + 0.01 * np.abs(np.arange(n) - k_min)
    c = measures(np.full(n, FAR), np.full(n, FAR), d2=d2, phi=0.01 * np.arange(n),
                 distance_samples=5)
    assert c.min_distance_type_II_m == pytest.approx(0.001)
    assert c.min_distance_time_s == 0.5 * k_min
    assert len(measures.asked) < n and len(set(measures.asked)) == len(measures.asked)
