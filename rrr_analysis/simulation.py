"""The closed-loop engine: a control law (:class:`~rrr_analysis.controllers.ControlLaw`)
driving a plant through a :class:`~rrr_analysis.scenarios.Scenario`.

Per sample k (t_k = k dt): measure the motor angles, speeds and currents; ask the law for
the voltages; limit them to the amplifier's +/- v_max; hold them and the load torques over
the sample; propagate the plant exactly (the decoupled motors' ZOH discretization) or with
a compiled fixed-step RK4 integrator (the multibody plant, ``substeps`` per sample).  Laws
work at the motor shaft (theta_m = N theta); errors are reported at the joints.

When the law and the plant both give their step as a CasADi function (the paper's NONSYNC,
SYNC1 and SYNC2; both plants), the whole loop runs as one compiled ``mapaccum`` of
:data:`CHUNK` periods, with bitwise the results of the step-by-step loop
(``engine='python'``).

Multirate (setting ``smc_substeps`` = m > 1): the tracking law runs every dt / m with the
synchronization law's voltage held over dt, as in a continuous-time SMC under a sampled
supervisor; results are still recorded every dt.

The decoupled plant's platform pose is the forward kinematics of the measured joint
angles, in the working mode of the reference; the multibody plant's pose is its state.
"""

from __future__ import annotations

import contextlib
import functools
from dataclasses import dataclass

import numpy as np

from . import _interrupt
from . import kinematics as kin
from ._memory import check_memory
from .controllers import LawContext, Measurement, Reference, make_law
from .dynamics import RK4_SUBSTEP_S, Plant, make_plant, workspace_divergence
from .dynamics import SymbolicPlant as SymbolicPlantLike
from .errors import ConfigError, SimulationDivergedError
from .params import RobotParams
from .results import BAND_MM, LIST_METRICS, METRICS, TRANSIENT_S, SimulationResult
from .scenarios import Scenario, get_scenario

# SimulationResult and its metrics' names live in .results; re-exported, as before
__all__ = ["SimulationResult", "SimulationDivergedError", "simulate", "check_run_size",
           "BAND_MM", "RK4_SUBSTEP_S", "METRICS", "LIST_METRICS", "TRANSIENT_S"]


@functools.lru_cache(maxsize=16)
def _cached_plant(name, params, gear_ratio, mode):
    return make_plant(name, params, gear_ratio=gear_ratio, mode=mode)


@functools.lru_cache(maxsize=32)
def _true_plant(nominal, mismatch):
    """The plant with the mismatch applied to its motor (cached: built once per draw)."""
    return nominal.with_params(mismatch.apply(nominal.params))


#: memory a run holds per control period (records of every law included) and per
#: tracking-law period, bytes: measured peaks (tracemalloc) of 2.1 kB and 0.3 kB, with margin
_BYTES_PER_SAMPLE, _BYTES_PER_FINE_SAMPLE = 2500, 400


def check_run_size(dt_s, duration_s, smc_substeps=1, available_bytes=None) -> int:
    """Return the number of control periods of a run, after checking its arrays fit in memory.

    Parameters
    ----------
    dt_s : float
        Control period [s].
    duration_s : float
        Length of the run [s].
    smc_substeps : int, optional
        Tracking-law updates per control period (setting ``smc_substeps``).  Default 1.
    available_bytes : int or None, optional
        The memory to check against [bytes]; None (default): what is available now.

    Returns
    -------
    int
        The periods n = round(duration_s / dt_s), at least 1.

    Raises
    ------
    ConfigError
        When the run is shorter than one control period.
    RunTooLargeError
        When the run would need more than 80 % of the memory available now, naming
        ``duration_s``, ``dt_s`` and the memory.

    Examples
    --------
    >>> from rrr_analysis.simulation import check_run_size
    >>> check_run_size(0.01, 6.0)
    600
    """
    n = int(round(duration_s / dt_s))
    if n < 1:
        raise ConfigError(f"duration_s = {duration_s!r} is shorter than one control period "
                          f"(dt_s = {dt_s!r})")
    need = n * _BYTES_PER_SAMPLE + n * smc_substeps * _BYTES_PER_FINE_SAMPLE
    check_memory(need, f"duration_s = {duration_s!r} with dt_s = {dt_s!r} (smc_substeps = "
                       f"{smc_substeps}) is {n:.3g} control periods: the run",
                 available=available_bytes)
    return n


def simulate(scenario, law, plant=None, *, params=None, engine="auto",
             **overrides) -> SimulationResult:
    """Run a control law through a scenario on a plant: one closed-loop simulation.

    Every control period dt (setting ``dt_s``), the law reads the measured motor angles,
    speeds and currents and returns the three armature voltages; they are limited to the
    amplifier's +/- ``control.v_max_V``, held over the period together with the load
    torques of the scenario's disturbance, and the plant is propagated (the decoupled
    motors of eqs. (5)-(6) exactly, by their ZOH discretization; the multibody plant by
    compiled fixed-step RK4, setting ``integrator``).  The run starts at rest (zero speeds
    and currents) at the scenario's initial pose and lasts ``duration_s``.

    Parameters
    ----------
    scenario : Scenario, str or int
        A :class:`~rrr_analysis.scenarios.Scenario`, or the key of one of the paper's cases
        (:func:`~rrr_analysis.scenarios.get_scenario`: 1 to 4, as ``2`` or ``"2"``).
    law : ControlLaw or str
        Any object of the :class:`~rrr_analysis.controllers.ControlLaw` protocol (an
        instance, not a class), or a registered name (``"NONSYNC"``, ``"SYNC1"``,
        ``"SYNC2"``, ... : :func:`~rrr_analysis.controllers.make_law`, built with the
        scenario's controller settings after the overrides).
    plant : Plant, RobotParams or str, optional
        The nominal plant (the law's model; the truth too, unless the scenario has a
        mismatch, which scales its motor).  Default: the scenario's plant model on the
        paper's robot.  A :class:`~rrr_analysis.params.RobotParams` here (or as
        ``params``) is the nominal robot, with the scenario's plant model; a string is the
        scenario's setting ``plant`` (the model's name, ``"decoupled"`` or
        ``"multibody"``).
    params : RobotParams, optional
        The nominal robot when ``plant`` is None or a name (default
        :meth:`RobotParams.paper() <rrr_analysis.params.RobotParams.paper>`); not used with
        a :class:`~rrr_analysis.dynamics.Plant` object, which has its own.
    engine : {'auto', 'python'}, optional
        ``'auto'`` (default): a law with a symbolic step
        (:meth:`~rrr_analysis.controllers.PaperLaw.symbolic`: NONSYNC, SYNC1 and SYNC2,
        not a subclass with a step of its own) on a plant with one (both plants) runs as
        one compiled loop; everything else step by step in Python.  ``'python'``: always
        step by step.  The two give bitwise the same results (tested).
    **overrides
        Settings of the scenario (:meth:`Scenario.replace
        <rrr_analysis.scenarios.Scenario.replace>`), in their units: ``dt_s=1e-3``,
        ``duration_s=2.0``, or dotted paths passed as a dict,
        ``simulate(2, "SYNC2", **{"control.smc.K": 20.0})``.

    Returns
    -------
    SimulationResult
        The run's arrays over its n + 1 samples (n = ``duration_s / dt_s``), with
        :meth:`~SimulationResult.metrics` for its figures of merit.

    Raises
    ------
    SimulationDivergedError
        When a state becomes non-finite, the law returns a non-finite voltage or the
        platform leaves the workspace; its ``partial`` holds the run up to the last
        sample before (None when it diverged at the first sample).
    ConfigError
        For an unknown case, law, plant or setting, a run shorter than one control period,
        or a law that breaks the protocol (a class instead of an instance, a step that does
        not return ``(voltage (3,), record dict)``, records that change keys).
    RunTooLargeError
        When the run's arrays would not fit in the memory available.

    Examples
    --------
    >>> import numpy as np
    >>> import rrr_analysis as rrr
    >>> r = rrr.simulate("1", "SYNC2", duration_s=1.0)  # case 1, the first second
    >>> float(r.t[-1]), r.theta.shape
    (1.0, (101, 3))
    >>> print(f"{r.metrics()['final_platform_error_mm']:.3f} mm")
    4.588 mm

    Settings by dotted path, and the step-by-step loop gives bitwise the compiled one's
    result:

    >>> fast = rrr.simulate(2, "NONSYNC", duration_s=0.5, **{"control.smc.K": 20.0})
    >>> slow = rrr.simulate(2, "NONSYNC", duration_s=0.5, engine="python",
    ...                     **{"control.smc.K": 20.0})
    >>> np.array_equal(fast.voltage, slow.voltage)
    True
    """
    if engine not in ("auto", "python"):
        raise ConfigError(f"engine = {engine!r}: choose 'auto' or 'python'")
    return _run(*_prepare(scenario, law, plant, params, overrides), engine)


def _prepare(scenario, law, plant=None, params=None, overrides=None):
    """What a run needs, resolved and checked as :func:`simulate` documents: ``(scenario,
    law, its name, the nominal plant, the true plant)`` (a batch of runs sets each up so
    too)."""
    overrides = dict(overrides or {})
    if isinstance(plant, RobotParams):
        params, plant = plant, None
    elif isinstance(plant, str):  # the setting of the same name: the scenario's plant model
        overrides["plant"], plant = plant, None
    sc = scenario if isinstance(scenario, Scenario) else get_scenario(scenario)
    if overrides:
        sc = sc.replace(**overrides)
    if isinstance(law, str):
        name, law = law, make_law(law, sc.control)
    else:
        name = getattr(law, "name", type(law).__name__)
    if isinstance(law, type):
        raise ConfigError(f"law {law.__name__!r} is a class: pass an instance, "
                          f"{law.__name__}()")
    if not (callable(getattr(law, "step", None)) and callable(getattr(law, "reset", None))):
        raise ConfigError(f"law {name!r} ({type(law).__name__}): not a ControlLaw (needs "
                          "reset(context) and step(k, t, reference, measurement))")
    if plant is not None and not isinstance(plant, Plant):
        raise ConfigError(f"plant = {plant!r}: expected a Plant (make_plant), a RobotParams "
                          "or a plant name")
    if plant is None:
        params = params if params is not None else RobotParams.paper()
        nominal = _cached_plant(sc.plant, params, sc.gear_ratio, tuple(params.geometry.mode))
    else:
        nominal = plant
    true = nominal if sc.mismatch is None else _true_plant(nominal, sc.mismatch)
    return sc, law, name, nominal, true


#: periods per call of the compiled loop (and between checks for a swallowed Ctrl-C)
CHUNK = 64

_FUSED: dict = {}


def _fused_chunk(law_key, law_build, plant: SymbolicPlantLike, chunk):
    """The compiled loop of :func:`_build_fused_chunk`, built once per law structure
    (``law_key``), plant step and chunk."""
    key = (law_key, id(plant.step), id(plant.measure), chunk)
    if key not in _FUSED:
        _FUSED[key] = (_build_fused_chunk(law_build, plant, chunk), plant)  # keeps ids valid
    return _FUSED[key][0]


def _build_fused_chunk(law_build, plant, chunk):
    """One compiled function for ``chunk`` periods of plant and law: ``(x0, law state0,
    last joint angles0, references (9, chunk), torques (3, chunk), plant constants, law
    constants) -> (x after each period, law state after each, last angles after each,
    voltages, records, and the measurement, pose and workspace margin at the start of each
    period)``."""
    import casadi as ca

    from ._compile import compiled

    law_step, step, measure = law_build(), plant.step, plant.measure
    x = ca.MX.sym("x", step.size1_in("x"))
    s = ca.MX.sym("state", law_step.size1_in("state"))
    last = ca.MX.sym("last", 3)
    ref, tau = ca.MX.sym("reference", 9), ca.MX.sym("torque", 3)
    p = ca.MX.sym("p", step.size1_in("constants"))
    q = ca.MX.sym("q", law_step.size1_in("constants"))
    m = measure(x=x, last=last)
    out = law_step(state=s, reference=ref, measurement=m["measurement"], constants=q)
    x_next = step(x=x, u=ca.vertcat(out["voltage"], tau), constants=p)["x_next"]
    period = ca.Function("period", [x, s, last, ref, tau, p, q],
                         [x_next, out["state_next"], m["last_next"], out["voltage"],
                          out["record"], m["measurement"], m["pose"], m["margin"]])
    loop = period.mapaccum("periods", chunk, 3)  # x, the law state and the angles carry over
    refs, taus = ca.MX.sym("references", 9, chunk), ca.MX.sym("torques", 3, chunk)
    outs = loop(x, s, last, refs, taus, ca.repmat(p, 1, chunk), ca.repmat(q, 1, chunk))
    return compiled(ca.Function("loop", [x, s, last, refs, taus, p, q], outs,
                                ["x0", "state0", "last0", "references", "torques", "p", "q"],
                                ["x", "state", "last", "voltage", "record", "measurement",
                                 "pose", "margin"]))


def _fused_loop(law, context, plant, sc, engine):
    """The compiled loop of a law that has a symbolic step on a plant that has one, as a
    function filling the run's arrays; None for the step-by-step Python loop."""
    if engine == "python" or context.substeps != 1 or sc.integrator != "rk4":
        return None
    make_law_step = getattr(law, "symbolic", None)
    make_plant_step = getattr(plant, "symbolic_step", None)
    if not (callable(make_law_step) and callable(make_plant_step)):
        return None
    sym = make_law_step(context)
    if sym is None:
        return None
    symp = make_plant_step(context.dt_s, sc.substeps)
    chunk = _fused_chunk(sym.key, sym.build, symp, CHUNK)
    measure = _compiled_measure(symp)

    # one call per chunk through a buffer: a (rows, cols) matrix of CasADi is column-major,
    # the memory of a C-ordered numpy array (cols, rows)
    nx, n_s, n_r = chunk.size1_in("x0"), len(sym.state0), sum(w for _, w in sym.records)
    ins = (np.zeros(nx), np.zeros(n_s), np.zeros(3), np.zeros((CHUNK, 9)),
           np.zeros((CHUNK, 3)), np.array(symp.constants, dtype=float),
           np.array(sym.constants, dtype=float))
    outs = tuple(np.zeros((CHUNK, w)) for w in (nx, n_s, 3, 3, n_r, 9, 3, 3))
    buf, trigger = chunk.buffer()
    for i, arr in enumerate(ins):  # the buffer holds raw pointers: ``run`` keeps the arrays
        buf.set_arg(i, memoryview(arr))
    for i, arr in enumerate(outs):
        buf.set_res(i, memoryview(arr))

    def iterate(x, last, ref, tau):
        """The compiled loop over the run's periods, stopping after the chunk in which it
        diverged: the raw outputs of :func:`post`."""
        assert buf is not None
        x0, s0, l0, refs, taus, _, _ = ins
        X, S, L, V, R, M, P, G = outs
        n = len(ref)
        x0[:], s0[:], l0[:] = x, sym.state0, last
        raw = _FusedRaw.empty(n, nx, n_r, x)
        for c0 in range(0, n, CHUNK):
            _interrupt.check()  # a signal swallowed by CasADi's C++ code stops the run here
            r = min(CHUNK, n - c0)
            refs[:r], taus[:r] = ref[c0:c0 + r], tau[c0:c0 + r]
            if r < CHUNK:
                refs[r:], taus[r:] = 0.0, 0.0
            trigger()
            raw.store(c0, r, X, V, R, M, P, G)
            x0[:], s0[:], l0[:] = X[r - 1], S[r - 1], L[r - 1]
            raw.last[:] = l0
            if not (np.all(np.isfinite(X[:r])) and np.all(G[:r] >= 0)
                    and np.all(np.isfinite(V[:r]))):
                break  # diverged in this chunk: the checks of post() find where
        return raw

    def post(raw, rec, volt, v_track, v_sync, sat, state_names, law_name):
        """Fills the run's arrays from the loop's raw outputs; returns (the sample and the
        reason of a divergence, or None; the other records of the periods run, stacked by
        name).  A loop that went on past a divergence gives the same: the checks find the
        first failing sample."""
        xs, meas, pose, margin, rows, done = (raw.xs, raw.meas, raw.pose, raw.margin,
                                              raw.rows, raw.done)
        n = len(rows)
        volt[:done] = raw.volt[:done]
        if done == n:  # the last sample, after the last period
            mn = measure(x=xs[n], last=raw.last)
            meas[n], pose[n], margin[n] = (np.asarray(mn[k]).ravel()
                                           for k in ("measurement", "pose", "margin"))
        bad = None
        # the Python loop's checks, in its order: the first sample whose state is not
        # finite, or whose pose is outside the workspace
        finite = np.isfinite(xs[:done + 1].sum(axis=1) + meas[:done + 1, :3].sum(axis=1))
        outside = np.any(margin[:done + 1] < 0, axis=1)
        failed = np.flatnonzero(~finite | outside)
        # a non-finite voltage at period k, found after sample k's checks passed
        volt_bad = np.flatnonzero(~np.isfinite(volt[:done].sum(axis=1)))
        if volt_bad.size and (not failed.size or volt_bad[0] < failed[0]):
            k = int(volt_bad[0])
            bad = (k, f"the law {law_name!r} returned the voltage {volt[k].tolist()} V")
        elif failed.size:
            k = int(failed[0])
            bad = (k, _state_divergence(state_names, xs[k]) if not finite[k] else
                   workspace_divergence(pose[k], margin[k]))
        keep = done + 1 if bad is None else bad[0] + 1
        rec["theta_m"][:keep], rec["omega_m"][:keep], rec["current"][:keep] = \
            meas[:keep, 0:3], meas[:keep, 3:6], meas[:keep, 6:9]
        rec["pose"][:keep] = pose[:keep]
        periods = keep - 1 if bad is not None else n
        others, col = {}, 0
        for name, width in sym.records:
            block = rows[:periods, col:col + width]
            col += width
            if name == "v_track_V":
                v_track[:periods] = block
            elif name == "v_sync_V":
                v_sync[:periods] = block
            elif name == "saturated":
                sat[:periods] = block > 0.5
            else:
                others[name] = block[:, 0] if width == 1 else block
        return bad, others

    def initial(x):
        """The first sample's motor shaft angles and the joint angles to unwrap from (the
        folded angles the plant gives, as the Python loop's first measurement)."""
        raw = np.asarray(measure(x=x, last=np.zeros(3))["theta_raw"]).ravel()
        m0 = np.asarray(measure(x=x, last=raw)["measurement"]).ravel()
        return m0[:3], raw

    return _FusedLoop(iterate, post, initial, chunk, sym, symp)


@dataclass
class _FusedLoop:
    """A run's compiled loop: ``iterate(x0, last0, references, torques) -> raw``, ``post(raw,
    ...)`` filling the run's arrays, ``initial(x0)``; and what a batch of runs needs to map
    the same compiled chunk over many runs (:mod:`rrr_analysis.batch`)."""

    iterate: object
    post: object
    initial: object
    chunk: object
    law: object
    plant: object


@dataclass
class _FusedRaw:
    """The raw outputs of a compiled loop over n periods: states and measurements at the
    n + 1 samples, voltages and records of the n periods, the periods run (``done``) and
    the joint angles to unwrap from after the last of them."""

    xs: np.ndarray
    meas: np.ndarray
    pose: np.ndarray
    margin: np.ndarray
    volt: np.ndarray
    rows: np.ndarray
    last: np.ndarray
    done: int = 0

    @classmethod
    def empty(cls, n, nx, n_r, x0):
        raw = cls(np.empty((n + 1, nx)), np.empty((n + 1, 9)), np.empty((n + 1, 3)),
                  np.empty((n + 1, 3)), np.empty((n, 3)), np.empty((n, n_r)), np.empty(3))
        raw.xs[0] = x0
        return raw

    def store(self, c0, r, X, V, R, M, P, G):
        """Periods c0 .. c0 + r - 1 from a chunk's outputs (rows in time order)."""
        self.xs[c0 + 1:c0 + r + 1], self.meas[c0:c0 + r] = X[:r], M[:r]
        self.pose[c0:c0 + r], self.margin[c0:c0 + r] = P[:r], G[:r]
        self.volt[c0:c0 + r], self.rows[c0:c0 + r] = V[:r], R[:r]
        self.done = c0 + r


_MEASURES: dict = {}


def _compiled_measure(symp):
    key = id(symp.measure)
    if key not in _MEASURES:
        from ._compile import compiled

        _MEASURES[key] = (compiled(symp.measure), symp.measure)
    return _MEASURES[key][0]


def _run(sc, law, name, nominal, plant, engine="auto") -> SimulationResult:
    """One run: the steps of :func:`_run_steps`, with the compiled loop run here."""
    steps = _run_steps(sc, law, name, nominal, plant, engine)
    try:
        next(steps)
        while True:  # every request (a compiled loop, a pose) answered: compute it yourself
            steps.send(None)
    except StopIteration as done:
        return done.value


@dataclass
class _FusedRequest:
    """What a run of the compiled loop needs computed: its :class:`_FusedLoop` and inputs
    (initial state and joint angles, references (n, 9) and load torques (n, 3))."""

    loop: _FusedLoop
    x0: np.ndarray
    last0: np.ndarray
    references: np.ndarray
    torques: np.ndarray


@dataclass
class _PoseRequest:
    """The forward kinematics a run of a pose-less plant needs: its joint angles (n + 1, 3)
    from the reference poses (n + 1, 3) (:func:`kin.forward_kinematics_rows`)."""

    plant: Plant
    theta: np.ndarray
    guess: np.ndarray


def _run_steps(sc, law, name, nominal, plant, engine="auto"):
    """A run as a generator: set up, and where the law and the plant run as one compiled
    loop, yield a :class:`_FusedRequest` and take the loop's raw outputs (or None: compute
    them here); where the plant's pose is the forward kinematics of the measured angles,
    yield a :class:`_PoseRequest` and take the solved rows (or None); return the
    :class:`SimulationResult` (``StopIteration.value``) or raise its divergence.  One code
    path for a run alone and in a batch, so that the two agree bitwise."""
    dt, T = sc.dt_s, sc.duration_s
    m_in = sc.smc_substeps
    n = check_run_size(dt, T, m_in)
    t = np.arange(n + 1) * dt
    h = dt / m_in  # period of the law; results are recorded every dt
    preview = getattr(law, "preview", 0)
    if isinstance(preview, bool) or not isinstance(preview, (int, np.integer)) or preview < 0:
        raise ConfigError(f"law {name!r}: preview = {preview!r}: expected a whole number of "
                          "samples >= 0")
    preview = int(preview)
    if preview:  # the preview samples past the end too: six (n, 3) float arrays
        check_memory((n * m_in + preview) * 6 * 3 * 8,
                     f"law {name!r}: preview = {preview} samples (its horizon) past the end "
                     "of the run: the reference")
    # the trajectory past the end of the run too, so that every preview is full
    t_fine = np.arange(n * m_in + 1 + preview) * h
    params, N = nominal.params, plant.gear_ratio
    mode = tuple(plant.settings["mode"])
    v_max = sc.control.v_max_V
    rng = np.random.default_rng(sc.seed)
    tau = sc.disturbance.torques(t[:-1], rng)

    pose_f, vel, acc, th_r, dth_r, ddth_r = _reference(sc.trajectory, len(t_fine), h,
                                                       params, mode)
    pose_ref = pose_f[:n * m_in + 1:m_in]
    x = plant.rest_state(sc.initial_pose)
    context = LawContext(params=params, plant_name=nominal.name, gear_ratio=N, dt_s=h,
                         control_period_s=dt, substeps=m_in, v_max_V=v_max,
                         trajectory=sc.trajectory, settings=sc.control,
                         plant_factory=lambda: nominal, n_steps=n * m_in)
    law.reset(context)
    fused = _fused_loop(law, context, plant, sc, engine) if not preview else None
    if fused is None:
        stepper = plant.stepper(h, sc.substeps, sc.integrator)
        th_m0, _, _, _, last = stepper.measure(x, None)
    else:
        th_m0, last = fused.initial(x)
    # put the reference on the measured angles' branch (the same turn)
    th_r = th_r + 2 * np.pi * np.round((th_m0 / N - th_r[0]) / (2 * np.pi))
    th_r_out = th_r[:n * m_in + 1:m_in]
    arrays = {"theta_m": N * th_r, "dtheta_m": N * dth_r, "ddtheta_m": N * ddth_r,
              "pose": pose_f, "pose_dot": vel, "pose_ddot": acc}

    rec = {k: np.empty((n + 1, 3)) for k in ("theta_m", "omega_m", "current", "pose")}
    volt, v_track, v_sync = (np.zeros((n, 3)) for _ in range(3))
    sat = np.zeros((n, 3), dtype=bool)
    records = []
    u = np.zeros(6)  # (voltages, load torques) held over each step

    def result(keep, pose):
        """The run's first ``keep`` samples (all of them: n + 1) as a SimulationResult."""
        periods = min(keep, n)
        internals = _collect(records[:periods]) if fused is None else \
            {k: v[:periods] for k, v in fused_records.items() if len(v[:periods])}
        finish = getattr(law, "finish", None)
        if internals and callable(finish):
            internals = finish(internals)
        settings = sc.settings()
        settings["gear_ratio"] = N
        return SimulationResult(
            case=sc.key, controller=name, settings=settings,
            t=t[:keep], pose_ref=pose_ref[:keep], pose=pose[:keep],
            theta_ref=th_r_out[:keep], theta=rec["theta_m"][:keep] / N,
            omega_m=rec["omega_m"][:keep], current=rec["current"][:keep],
            voltage=volt[:periods], voltage_track=v_track[:periods],
            voltage_sync=v_sync[:periods], disturbance=tau[:periods], saturated=sat[:periods],
            internals=internals, guard_hits=dict(getattr(law, "guard_hits", None) or {}))

    def diverged(k, where, solved=None):
        """The error for a divergence found at sample k, carrying the run up to k - 1
        (its poses from the rows of ``solved``, where they were solved already)."""
        exc = SimulationDivergedError(t[k], where)
        if k > 0:
            args = (t[:k], rec["theta_m"][:k] / N, pose_ref[:k], rec["pose"][:k])
            with contextlib.suppress(SimulationDivergedError):
                exc.partial = result(k, plant.platform_pose(*args) if solved is None else
                                     plant.platform_pose(*args, solved=(solved[0][:k],
                                                                        solved[1][:k])))
        return exc

    if fused is not None:  # the whole loop in compiled code, 64 periods per call
        ref = np.hstack([arrays["theta_m"], arrays["dtheta_m"], arrays["ddtheta_m"]])[:n]
        # a batch of runs (rrr_analysis.batch) answers with the raw outputs of its own call
        # of the same compiled chunk, mapped over runs; alone, the run loops itself
        raw = yield _FusedRequest(fused, x, last, ref, tau)
        if raw is None:
            raw = fused.iterate(x, last, ref, tau)
        bad, fused_records = fused.post(raw, rec, volt, v_track, v_sync, sat,
                                        plant.state_names, name)
        if bad is not None:
            raise diverged(*bad)
    for k in range(n + 1 if fused is None else 0):
        th_m, w_m, cur, pose, last = stepper.measure(x, last)
        if not np.isfinite(x.sum() + th_m.sum()):  # one reduction: NaN/inf anywhere
            raise diverged(k, _state_divergence(plant.state_names, x))
        rec["theta_m"][k], rec["omega_m"][k], rec["current"][k] = th_m, w_m, cur
        if pose is not None:
            rec["pose"][k] = pose
            where = stepper.check(pose)
            if where is not None:
                raise diverged(k, where)
        if k == n:
            break
        if not k % 64:
            _interrupt.check()  # a signal swallowed by CasADi's C++ code stops the run here
        u[3:] = tau[k]
        for j in range(m_in):
            if j:
                th_m, w_m, cur, pose, last = stepper.measure(x, last)
            f = k * m_in + j  # index on the law's grid
            try:
                out = law.step(f, t_fine[f], Reference(arrays, f, preview),
                               Measurement(th_m, w_m, cur, pose))
            except Exception as exc:
                exc.add_note(f"in the law {name!r} at step k = {f}, t = {t_fine[f]:.6g} s")
                raise
            vj, rj = _checked_step(name, out)
            if not np.isfinite(vj.sum()):
                raise diverged(k, f"the law {name!r} returned the voltage {vj.tolist()} V")
            if j == 0:
                v_raw, record = vj, rj
            vj = np.minimum(np.maximum(vj, -v_max), v_max)  # the amplifier's limit
            if j == 0:
                v = vj
            u[:3] = vj
            x = stepper.step(x, u)
        volt[k] = v
        try:
            v_track[k] = record.pop("v_track_V", v)
            if "v_sync_V" in record:
                v_sync[k] = record.pop("v_sync_V")
            sat[k] = record.pop("saturated", np.abs(v_raw) > v_max)
        except (ValueError, TypeError) as exc:
            raise ConfigError(f"law {name!r}: a record of v_track_V, v_sync_V or saturated "
                              f"at step k = {k} is not 3 numbers ({exc})") from None
        records.append(record)

    if fused is None:
        _check_records(name, records)
    theta = rec["theta_m"] / N
    solved = (yield _PoseRequest(plant, theta, pose_ref)) \
        if getattr(plant, "solves_poses_in_batches", False) else None
    try:
        if solved is None:
            pose = plant.platform_pose(t, theta, pose_ref, rec["pose"])
        else:
            pose = plant.platform_pose(t, theta, pose_ref, rec["pose"], solved=solved)
    except SimulationDivergedError as exc:
        raise diverged(int(round(exc.time_s / dt)), exc.where, solved) from exc
    return result(n + 1, pose)


def _reference(trajectory, n, h, params, mode):
    """The reference at t = k h, k < n, in task space and at the joints (read-only arrays,
    kept for the last few trajectories: a study runs the same reference many times)."""
    try:
        return _cached_reference(trajectory, n, h, params, mode)
    except TypeError:  # a user's trajectory that cannot be hashed
        return _reference_arrays(trajectory, n, h, params, mode)


def _reference_arrays(trajectory, n, h, params, mode):
    t = np.arange(n) * h
    pose, vel, acc = trajectory.sample(t)
    out = (pose, vel, acc, *kin.actuator_trajectory(pose, vel, acc, params, mode,
                                                    compiled=True))
    for a in out:
        a.setflags(write=False)  # shared by every run (and every law) that reads it
    return out


_cached_reference = functools.lru_cache(maxsize=8)(_reference_arrays)


def _state_divergence(names, x) -> str:
    """Why a state with a non-finite entry diverged: the first such entry, named."""
    i = int(np.argmax(~np.isfinite(x)))
    return f"state {names[i]} = {float(x[i])!r}"


def _checked_step(name, out):
    """``(voltage (3,) float array, record dict)`` from what a law's step returned."""
    try:
        v, record = out
    except (TypeError, ValueError):
        raise ConfigError(f"law {name!r}: step must return (voltage, record), got "
                          f"{type(out).__name__} {str(out)[:60]}") from None
    if np.iscomplexobj(v):
        raise ConfigError(f"law {name!r}: step returned a complex voltage {v!r}")
    try:
        v = np.asarray(v, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f"law {name!r}: step returned the voltage {v!r}: expected 3 "
                          "numbers, V") from None
    if v.shape != (3,):
        raise ConfigError(f"law {name!r}: step returned a voltage of shape {v.shape}, "
                          "expected (3,)")
    if record is None:
        return v, {}
    if not isinstance(record, dict):
        raise ConfigError(f"law {name!r}: step returned the record {str(record)[:60]}: "
                          "expected a dict (or None)")
    return v, dict(record)


def _check_records(name, records):
    """Every step records the same keys with the same shapes (else the stacked internals
    would not line up with the control periods)."""
    if not records:
        return
    first = {k: np.shape(v) for k, v in records[0].items()}
    for k, r in enumerate(records):
        if r.keys() != first.keys():
            diff = sorted(set(r) ^ set(first))
            raise ConfigError(f"law {name!r}: the record at step k = {k} has the keys "
                              f"{sorted(r)}, step 0 {sorted(first)} (differ: {diff}); every "
                              "step must record the same keys")
        for key, v in r.items():
            if np.shape(v) != first[key]:
                raise ConfigError(f"law {name!r}: record {key!r} has shape {np.shape(v)} at "
                                  f"step k = {k} and {first[key]} at step 0")


def _collect(records) -> dict:
    """The records of the steps, stacked per key (keys missing in a step are skipped)."""
    if not records or not any(records):
        return {}
    keys = dict.fromkeys(k for r in records for k in r)
    return {k: np.asarray([r[k] for r in records if k in r]) for k in keys}
