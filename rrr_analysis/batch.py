"""Many runs in lockstep: :func:`simulate_batch`.

Each scenario goes through the engine's own steps (:func:`rrr_analysis.simulation.simulate`:
the same setup, checks and result); where the law and the plant run as one compiled loop
(NONSYNC, SYNC1 and SYNC2 on either plant), the runs that share the compiled chunk and the
run length are stepped together: one call of that chunk mapped over the runs
(``casadi.Function.map``) per 64 periods, with each run's plant parameters (the motor, a
mismatch) and law constants (gains) as its inputs, so that a new draw builds and compiles
nothing.  Every run computes with the very same compiled function as alone, so each result
equals bitwise what ``simulate`` gives (tested).  Laws without a compiled step (LQR, MPC,
...) run one after the other.
"""

from __future__ import annotations

import numpy as np

from . import _interrupt
from .errors import ConfigError, SimulationDivergedError
from .simulation import CHUNK, _FusedRaw, _FusedRequest, _PoseRequest, _prepare, _run_steps

__all__ = ["simulate_batch", "BATCH_RUNS"]

#: runs stepped together in one mapped call at most: beyond a few hundred runs the gain is
#: nil and the buffers grow (9 + 3 + ... values per run and period of a chunk)
BATCH_RUNS = 256


def simulate_batch(scenarios, law, plant=None, *, params=None, engine="auto",
                   errors="raise") -> list:
    """Run one control law through many scenarios, in lockstep where it can.

    Parameters
    ----------
    scenarios : sequence of Scenario, str or int
        The runs (scenarios or keys of the paper's cases, as for
        :func:`~rrr_analysis.simulation.simulate`).  They may differ in anything; those
        that share the law's structure, the plant model, the period and the length are
        stepped together.
    law : str or ControlLaw
        A registered name (built for each scenario from its own controller settings) or
        one law object (reset for each run; runs then go one after the other unless it
        has a compiled step).
    plant : Plant, RobotParams or str, optional
        The nominal plant of every run, as for :func:`~rrr_analysis.simulation.simulate`.
        Default: each scenario's plant model on the paper's robot.
    params : RobotParams, optional
        The nominal robot when ``plant`` is None or a name, as for
        :func:`~rrr_analysis.simulation.simulate` (default the paper's).
    engine : {'auto', 'python'}, optional
        ``'auto'`` (default) steps the runs with a compiled loop together; ``'python'``
        runs every scenario step by step, one after the other (for checking).
    errors : {'raise', 'return'}, optional
        ``'raise'`` (default): the first run that fails raises its exception, as
        ``simulate`` would.  ``'return'``: a failed run's place in the list holds its
        exception instead (a :class:`~rrr_analysis.errors.SimulationDivergedError`, with
        the run up to the divergence as ``.partial``, or the
        :class:`~rrr_analysis.errors.ConfigError` or ``ValueError`` that stopped it); the
        other runs go on.

    Returns
    -------
    list of SimulationResult or Exception
        One per scenario, in order; each equal bitwise to ``simulate(scenario, law,
        plant)``; with ``errors='return'``, a failed run's exception in its place.

    Raises
    ------
    ConfigError
        For a bad ``errors`` or ``engine``, or (with ``errors='raise'``) a run's bad
        setting.
    SimulationDivergedError
        With ``errors='raise'``, the first run that diverges.

    Examples
    --------
    Case 4 (disturbance and motor mismatch) with three values of the true back-EMF
    constant, a factor of the nominal Kb:

    >>> import numpy as np
    >>> import rrr_analysis as rrr
    >>> base = rrr.get_scenario("4").replace(duration_s=1.0)
    >>> runs = [base.replace(**{"mismatch.Kb": f}) for f in (0.99, 1.0, 1.01)]
    >>> results = rrr.simulate_batch(runs, "NONSYNC")
    >>> [round(r.metrics()["rms_platform_error_mm"], 2) for r in results]
    [20.31, 21.21, 22.16]
    >>> np.array_equal(results[2].theta, rrr.simulate(runs[2], "NONSYNC").theta)
    True
    """
    if errors not in ("raise", "return"):
        raise ConfigError(f"errors = {errors!r}: choose 'raise' or 'return'")
    if engine not in ("auto", "python"):
        raise ConfigError(f"engine = {engine!r}: choose 'auto' or 'python'")
    out: list = [None] * len(scenarios)
    active: dict = {}  # index -> (its steps, what it asks for)

    def advance(i, steps, answer=None, first=False):
        """Run ``steps`` to its next request (kept in ``active``) or its end."""
        try:
            request = next(steps) if first else steps.send(answer)
        except StopIteration as done:
            out[i] = done.value
        except (SimulationDivergedError, ConfigError, ValueError, ArithmeticError) as exc:
            if errors == "raise":
                raise
            out[i] = exc
        else:
            active[i] = (steps, request)

    for i, scenario in enumerate(scenarios):
        try:
            steps = _steps(scenario, law, plant, params, engine)
        except (ConfigError, ValueError) as exc:
            if errors == "raise":
                raise
            out[i] = exc
            continue
        advance(i, steps, first=True)
        if i in active and not isinstance(law, str):
            # one law object serves every run: its state belongs to this run until it ends
            while i in active:
                advance(i, active.pop(i)[0])
    while active:  # answer the requests of a kind together, then again, until all end
        items = sorted(active.items())
        active.clear()
        fused = [(i, st, r) for i, (st, r) in items if isinstance(r, _FusedRequest)]
        poses = [(i, st, r) for i, (st, r) in items if isinstance(r, _PoseRequest)]
        for i, st, raw in _answer_fused(fused) + _answer_poses(poses):
            advance(i, st, raw)
    return out


def _steps(scenario, law, plant, params, engine):
    """The engine's steps of one run (:func:`rrr_analysis.simulation._run_steps`), set up
    as :func:`~rrr_analysis.simulation.simulate` sets them up."""
    return _run_steps(*_prepare(scenario, law, plant, params), engine)


def _answer_fused(items):
    """The raw outputs of the compiled loops asked for: the runs that share the compiled
    chunk and the number of periods stepped together."""
    groups: dict = {}
    for item in items:
        req = item[2]
        groups.setdefault((id(req.loop.chunk), len(req.references)), []).append(item)
    answers = []
    for group in groups.values():
        for start in range(0, len(group), BATCH_RUNS):
            part = group[start:start + BATCH_RUNS]
            raws = _lockstep([req for _, _, req in part])
            answers += [(i, st, raw) for (i, st, _), raw in zip(part, raws, strict=True)]
    return answers


def _answer_poses(items):
    """The forward kinematics asked for, solved in one call per robot geometry."""
    from .kinematics import forward_kinematics_rows

    groups: dict = {}
    for item in items:
        groups.setdefault(item[2].plant.params.geometry, []).append(item)
    answers = []
    for group in groups.values():
        theta = np.concatenate([req.theta for _, _, req in group])
        guess = np.concatenate([req.guess for _, _, req in group])
        if not (np.all(np.isfinite(theta)) and np.all(np.isfinite(guess))):
            answers += [(i, st, None) for i, st, _ in group]  # each run says why itself
            continue
        pose, ok = forward_kinematics_rows(theta, guess, group[0][2].plant.params)
        bounds = np.cumsum([0] + [len(req.theta) for _, _, req in group])
        answers += [(i, st, (pose[a:b], ok[a:b]))
                    for (i, st, _), a, b in zip(group, bounds[:-1], bounds[1:], strict=True)]
    return answers


_MAPS: dict = {}


def _mapped(chunk, runs):
    """The compiled chunk mapped over ``runs`` runs (built once per chunk and count; the
    map calls the compiled code run by run, so nothing is compiled)."""
    key = (id(chunk), runs)
    if key not in _MAPS:
        _MAPS[key] = (chunk.map(runs, "serial"), chunk)  # keeps the id valid
    return _MAPS[key][0]


def _lockstep(requests) -> list[_FusedRaw]:
    """The raw outputs of every request's compiled loop, stepped together (the requests
    share the chunk and the number of periods)."""
    loop = requests[0].loop
    chunk, B = loop.chunk, len(requests)
    n = len(requests[0].references)
    nx, n_s, n_r = (chunk.size1_out(k) for k in (0, 1, 4))
    # CasADi matrices are column-major: a (rows, B * CHUNK) input is the C-ordered numpy
    # array (B, CHUNK, rows), run b's periods in block b; the call goes through a buffer
    # of raw pointers to these arrays (no copies), which must outlive it
    ins = (np.array([r.x0 for r in requests], dtype=float),
           np.tile(np.asarray(loop.law.state0, dtype=float), (B, 1)),
           np.array([r.last0 for r in requests], dtype=float),
           np.zeros((B, CHUNK, 9)), np.zeros((B, CHUNK, 3)),
           np.array([r.loop.plant.constants for r in requests], dtype=float),
           np.array([r.loop.law.constants for r in requests], dtype=float))
    outs = tuple(np.zeros((B, CHUNK, w)) for w in (nx, n_s, 3, 3, n_r, 9, 3, 3))
    buf, trigger = _mapped(chunk, B).buffer()
    for k, arr in enumerate(ins):
        buf.set_arg(k, memoryview(arr))
    for k, arr in enumerate(outs):
        buf.set_res(k, memoryview(arr))
    x, s, last, refs, taus = ins[:5]
    X, S, L, V, R, M, P, G = outs
    raws = [_FusedRaw.empty(n, nx, n_r, r.x0) for r in requests]
    for c0 in range(0, n, CHUNK):
        _interrupt.check()
        r = min(CHUNK, n - c0)
        for b, req in enumerate(requests):
            refs[b, :r], taus[b, :r] = req.references[c0:c0 + r], req.torques[c0:c0 + r]
        if r < CHUNK:
            refs[:, r:], taus[:, r:] = 0.0, 0.0
        trigger()
        for b, raw in enumerate(raws):
            raw.store(c0, r, X[b], V[b], R[b], M[b], P[b], G[b])
            raw.last[:] = L[b, r - 1]
        x[:], s[:], last[:] = X[:, r - 1], S[:, r - 1], L[:, r - 1]
    return raws
