"""Tuning a control law's settings for a cost of its closed-loop metrics.

:func:`tune` searches a registered law's settings (``control.smc.K``, the PIDNNC's gains,
the LQR/MPC weights, ...) within bounds for the lowest mean cost over a list of scenarios
(the nominal case and mismatch draws: a robust design)::

    res = rrr.optimal.tune("NONSYNC", ["2"], {"control.smc.K": (0.1, 100.0),
                                              "control.smc.C": (0.1, 50.0)})
    res.cost_initial, res.cost_best, res.best_settings
    rrr.simulate("2", "NONSYNC", **res.best_settings)   # what cost_best was measured on

Two searches:

- ``gradient``: where the closed loop is smooth in the tuned settings (NONSYNC's K and C on
  the decoupled plant: ``GRADIENT_PARAMETERS``), the whole sampled rollout (the law's
  CasADi step of :mod:`rrr_analysis.controllers.symbolic`, the plant's own ZOH step with its
  constants, the scenario's load torques sampled as :func:`~rrr_analysis.simulate` samples
  them, the platform pose by the same unrolled Newton forward kinematics the simulator
  uses, ``mapaccum`` over time) is one CasADi function of the settings
  (:func:`rollout_function`), and IPOPT minimizes it within the bounds, with exact
  derivatives.
- derivative-free (scipy's ``Powell`` or ``Nelder-Mead``, with bounds): every other law, a
  user's cost function, the multibody plant; each evaluation is a :func:`simulate` run per
  scenario.

Settings are searched on a unit scale: logarithmic between the bounds when the lower
bound is positive, linear otherwise.  Whatever the search, the result's costs and metrics
are those of :func:`simulate` runs at the settings found (the gradient search's rollout
cost equals the simulated one to rounding, tested).
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import signal
import threading
import time
from dataclasses import dataclass, field

import numpy as np

from .. import _interrupt
from ..errors import ConfigError, SimulationDivergedError
from .rollout import GRADIENT_PARAMETERS, _gradient_unavailable, _rollout_terms

__all__ = ["tune", "TuningResult", "default_cost", "rollout_function", "METHODS",
           "SYNC_WEIGHT_MM_PER_MRAD", "VOLTAGE_WEIGHT_MM_PER_V", "DIVERGED_COST",
           "GRADIENT_PARAMETERS"]

#: default weight of the RMS synchronization error in the cost, mm of RMS platform error
#: per mrad of RMS sync error (the paper's NONSYNC on case 2: 13.2 mm and 70 mrad, so the
#: two terms weigh about 2 : 1)
SYNC_WEIGHT_MM_PER_MRAD = 0.1
#: default weight of the RMS voltage, mm per V: a small penalty (the paper's motors track
#: the circle with about 0.01 V RMS, so it adds about 0.01 mm; it breaks ties between
#: settings of the same tracking in favour of the gentler one)
VOLTAGE_WEIGHT_MM_PER_V = 1.0
#: cost of a run that diverges during a derivative-free search: DIVERGED_COST times
#: (2 - t_diverged / duration), so that a later divergence costs less (the search still
#: sees which way is better), and every divergence costs more than any run that finishes
#: with the default cost (a run refused by the settings' cross rules costs 2 DIVERGED_COST).
#: A user's cost may exceed it; :func:`tune` still never returns settings whose runs
#: simulate refuses or that diverge when the start's runs finish
DIVERGED_COST = 1.0e4
#: the searches :func:`tune` offers
METHODS = ("auto", "gradient", "Powell", "Nelder-Mead")


def default_cost(metrics: dict, sync_weight: float = SYNC_WEIGHT_MM_PER_MRAD,
                 voltage_weight: float = VOLTAGE_WEIGHT_MM_PER_V) -> float:
    """The default cost of one run, in mm: RMS platform error (mm) + ``sync_weight``
    (mm/mrad) x RMS synchronization error (mrad) + ``voltage_weight`` (mm/V) x RMS
    voltage (V), from :meth:`SimulationResult.metrics`."""
    return (metrics["rms_platform_error_mm"]
            + sync_weight * 1e3 * metrics["rms_sync_error_rad"]
            + voltage_weight * metrics["rms_voltage_V"])


@dataclass
class TuningResult:
    """The outcome of :func:`tune`: the best settings found, their costs and metrics.

    Costs are in the cost function's unit: with the default cost (``default_cost``),
    mm (RMS platform error plus the weighted sync error and voltage); metrics are those
    of :func:`rrr_analysis.simulate` runs whatever the search.

    Parameters
    ----------
    law : str
        The registered law tuned.
    parameters : dict
        Dotted setting key -> (low, high), the bounds searched.
    best_settings : dict
        Dotted key -> value: the best settings found, ready for
        ``simulate(case, law, **best_settings)``.
    cost_initial : float
        Mean cost over the scenarios at their own settings (the paper's, for its cases)
        [mm with the default cost].
    cost_best : float
        Mean cost at ``best_settings``, from :func:`rrr_analysis.simulate` runs [mm with
        the default cost].
    history : list of dict
        One entry per cost evaluation (derivative-free) or solver iteration (gradient):
        ``{"cost": ..., "settings": {...}}``; the gradient search's costs are the rollout's.
    metrics : list of dict
        Per scenario, :meth:`rrr_analysis.SimulationResult.metrics` at ``best_settings``,
        with its ``"scenario"`` key and ``"cost"``.
    metrics_initial : list of dict
        The same at the scenarios' own settings.
    method : str
        The search run: ``'gradient'``, ``'Powell'`` or ``'Nelder-Mead'``.
    status : str
        The solver's word (IPOPT's return status, scipy's message).
    success : bool
        Whether the solver reports convergence (the result is usable either way: the best
        settings found are never worse than the start).
    wall_time_s : float
        Time of the whole call [s].
    iterations, evaluations : int
        Solver iterations, and cost evaluations (rollouts or simulate rounds).
    start_settings : dict
        Where the search started: the first scenario's values, clipped into the bounds.
    at_bound : list of str
        The keys whose best value is at one of its bounds (a value within 1e-7 of a bound
        on the unit scale is set to the bound exactly).
    scenarios : list of str
        The scenarios' keys.
    cost_weights : dict or None, optional
        The default cost's weights, ``sync_weight`` [mm/mrad] and ``voltage_weight``
        [mm/V] (default None: a user's cost).
    notes : list of str, optional
        Anything the caller should know (a start clipped into the bounds, an optimum
        whose runs simulate refuses or that diverge, so the start is kept, ...); default
        empty.

    Examples
    --------
    Tune NONSYNC's sliding-mode gains on the first half second of case 2 (the gradient
    search, a few IPOPT iterations):

    >>> import rrr_analysis as rrr
    >>> sc = rrr.get_scenario("2").replace(duration_s=0.5)
    >>> res = rrr.optimal.tune("NONSYNC", sc, {"control.smc.K": (1.0, 100.0),
    ...                                         "control.smc.C": (0.1, 50.0)})
    >>> res.method, res.success, res.scenarios
    ('gradient', True, ['2'])
    >>> round(res.cost_initial, 3), round(res.cost_best, 3)  # mm
    (40.635, 12.041)
    >>> res.best_settings, res.at_bound
    ({'control.smc.K': 100.0, 'control.smc.C': 50.0}, ['control.smc.K', 'control.smc.C'])
    >>> res.overrides()
    ['control.smc.K=100.0', 'control.smc.C=50.0']
    >>> print(res.to_toml())
    [control.smc]
    K = 100.0
    C = 50.0
    <BLANKLINE>
    """

    law: str
    parameters: dict
    best_settings: dict
    cost_initial: float
    cost_best: float
    history: list
    metrics: list
    metrics_initial: list
    method: str
    status: str
    success: bool
    wall_time_s: float
    iterations: int
    evaluations: int
    start_settings: dict
    at_bound: list
    scenarios: list
    cost_weights: dict | None = None
    notes: list = field(default_factory=list)

    def to_dict(self) -> dict:
        """Convert every field to plain JSON types (bounds as lists).

        Returns
        -------
        dict
            The fields by name, ready for ``json.dump``.
        """
        from ..jsonio import jsonable

        return jsonable(dataclasses.asdict(self))

    def overrides(self) -> list:
        """Write the best settings as command-line overrides.

        Returns
        -------
        list of str
            One ``KEY=VALUE`` string per tuned setting, for the command-line tools'
            ``--set`` (values exact: ``repr`` of the float).
        """
        return [f"{k}={float(v)!r}" for k, v in self.best_settings.items()]

    def to_toml(self, path=None) -> str:
        """Write the best settings as nested TOML tables, a scenario's settings schema.

        The tables of :meth:`rrr_analysis.Scenario.to_toml` (``[control.smc]``
        ``K = ...``): what ``Scenario.from_toml`` and ``Scenario.from_dict`` read, merged
        over the defaults.

        Parameters
        ----------
        path : str or pathlib.Path, optional
            A file to write the text to (UTF-8, overwritten); default None writes nothing.

        Returns
        -------
        str
            The TOML text.
        """
        import tomli_w

        table: dict = {}
        for key, value in self.best_settings.items():
            node = table
            *groups, leaf = key.split(".")
            for g in groups:
                node = node.setdefault(g, {})
            node[leaf] = float(value)
        text = tomli_w.dumps(table)
        if path is not None:
            from pathlib import Path

            Path(path).write_text(text, encoding="utf-8")
        return text


# -- input checks -----------------------------------------------------------------------------

def _check_law(law):
    from ..controllers import LAWS

    if not isinstance(law, str) or law not in LAWS:
        raise ConfigError(f"law {law!r}: unknown (choose from {', '.join(LAWS)})")
    return law


def _check_scenarios(scenarios):
    from ..scenarios import Scenario, get_scenario

    if isinstance(scenarios, (Scenario, str, int)):
        scenarios = [scenarios]
    try:
        items = list(scenarios)
    except TypeError:
        raise ConfigError(f"scenarios = {scenarios!r}: expected a Scenario, a case key or a "
                          "list of them") from None
    if not items:
        raise ConfigError("scenarios = []: no scenario given (a Scenario or a case key such "
                          "as '2')")
    out = []
    for s in items:
        if isinstance(s, Scenario):
            out.append(s)
        elif isinstance(s, (str, int)) and not isinstance(s, bool):
            out.append(get_scenario(s))
        else:
            raise ConfigError(f"scenarios: {s!r} is neither a Scenario nor a case key")
    return out


def _check_not_tuned(law, keys):
    """A ``-TUNED`` law's tuned settings are fixed: tuning them is tuning its base law."""
    from ..controllers.tuned import TUNED, TUNED_SUFFIX

    base = law.removesuffix(TUNED_SUFFIX)
    if law.endswith(TUNED_SUFFIX) and base in TUNED:
        fixed = [k for k in keys if k in TUNED[base]["best_settings"]]
        if fixed:
            raise ConfigError(f"law {law!r}: {', '.join(fixed)} is one of its tuned "
                              f"settings; tune {base!r} instead")


def _check_parameters(parameters):
    """``[(key, low, high)]`` after checking every key, bound and range."""
    from ..settings import SETTINGS

    if not isinstance(parameters, dict) or not parameters:
        raise ConfigError(f"parameters = {parameters!r}: expected a dict of setting keys to "
                          "(low, high), e.g. {'control.smc.K': (0.1, 100.0)}")
    out = []
    for key, bounds in parameters.items():
        s = SETTINGS.get(key)
        if s is None:
            raise ConfigError(f"parameter {key!r}: unknown setting (see rrr-report "
                              "--list-settings)")
        if s.kind != "float":
            article = "an" if s.kind[0] in "aeiou" else "a"
            raise ConfigError(f"parameter {key!r}: {article} {s.kind} setting, not a real number: "
                              "only float settings can be tuned")
        try:
            low, high = (float(b) for b in bounds)
        except (TypeError, ValueError):
            raise ConfigError(f"parameter {key!r}: bounds {bounds!r}: expected (low, high), "
                              "two numbers") from None
        if not (math.isfinite(low) and math.isfinite(high)):
            raise ConfigError(f"parameter {key!r}: bounds ({low!r}, {high!r}) must be finite")
        if not low < high:
            raise ConfigError(f"parameter {key!r}: low = {low!r} must be below high = "
                              f"{high!r}")
        if s.low is not None and (low < s.low or (s.low_open and low == s.low)):
            raise ConfigError(f"parameter {key!r}: low = {low!r} is outside the setting's "
                              f"allowed range {s.allowed()}")
        if s.high is not None and high > s.high:
            raise ConfigError(f"parameter {key!r}: high = {high!r} is outside the setting's "
                              f"allowed range {s.allowed()}")
        out.append((key, low, high))
    return out


def _setting_value(scenario, key):
    """The scenario's value of the dotted setting ``key``."""
    node = scenario.settings()
    for part in key.split("."):
        node = node.get(part) if isinstance(node, dict) else None
    if node is None:
        raise ConfigError(f"parameter {key!r}: scenario {scenario.key!r} has no value for it "
                          "(an optional setting left out: set it first, e.g. --set "
                          f"{key}=...)")
    return float(node)


#: distance on the unit scale within which a value is at its bound
_AT_BOUND = 1e-7


class _Scale:
    """Each setting's unit scale: log between the bounds for a positive low, else linear."""

    def __init__(self, specs):
        self.keys = [k for k, _, _ in specs]
        self.low = np.array([lo for _, lo, _ in specs])
        self.high = np.array([hi for _, _, hi in specs])
        self.log = self.low > 0
        self.a = np.where(self.log, np.log(np.where(self.log, self.low, 1.0)), self.low)
        self.b = np.where(self.log, np.log(np.where(self.log, self.high, 1.0)), self.high)

    def values(self, u):
        u = np.clip(np.asarray(u, dtype=float), 0.0, 1.0)
        v = self.a + u * (self.b - self.a)
        v = np.where(self.log, np.exp(v), v)
        # a bound exactly (exp(log(high)) rounds off it), and IPOPT's interior point stops
        # within about 1e-8 of an active bound: that is the bound
        v = np.where(u < _AT_BOUND, self.low, np.where(u > 1 - _AT_BOUND, self.high, v))
        return np.clip(v, self.low, self.high)

    def unit(self, values):
        v = np.asarray(values, dtype=float)
        w = np.where(self.log, np.log(np.where(self.log, v, 1.0)), v)
        return np.clip((w - self.a) / (self.b - self.a), 0.0, 1.0)

    def symbolic(self, u):
        import casadi as ca

        out = []
        for i in range(len(self.keys)):
            w = self.a[i] + u[i] * (self.b[i] - self.a[i])
            out.append(ca.exp(w) if self.log[i] else w)
        return out

    def settings(self, values):
        return {k: float(v) for k, v in zip(self.keys, values, strict=True)}


# -- the cost of settings, by simulate ---------------------------------------------------------

class _Evaluator:
    """The mean cost over the scenarios at given settings, by :func:`simulate`."""

    def __init__(self, law, scenarios, cost, params):
        self.law, self.scenarios, self.cost, self.params = law, scenarios, cost, params

    def run(self, settings, strict=True):
        """``(mean cost, per-scenario metrics)``; a divergence is a high cost, and so is
        a combination of settings that the settings' cross rules refuse (eps_min >=
        eps_max, ...) unless ``strict``."""
        from ..simulation import simulate

        costs, metrics = [], []
        for sc in self.scenarios:
            _interrupt.check()
            try:
                r = simulate(sc, self.law, params=self.params, **settings)
            except ConfigError as exc:
                if strict:
                    raise
                c = 2 * DIVERGED_COST
                metrics.append({"scenario": sc.key, "cost": c, "refused": str(exc)})
                costs.append(c)
                continue
            except SimulationDivergedError as exc:
                c = DIVERGED_COST * (2.0 - min(exc.time_s / sc.duration_s, 1.0))
                metrics.append({"scenario": sc.key, "cost": c, "diverged_at_s": exc.time_s,
                                "diverged": exc.where})
                costs.append(c)
                continue
            m = r.metrics()
            c = float(self.cost(m))
            if not math.isfinite(c):
                raise ConfigError(f"cost: the cost function returned {c!r} for scenario "
                                  f"{sc.key!r} at {settings}: expected a finite number")
            metrics.append({"scenario": sc.key, "cost": c, **m})
            costs.append(c)
        return float(np.mean(costs)), metrics


# -- the symbolic rollout (the builders are in .rollout) -------------------------------------

def rollout_function(law, scenario, keys, *, sync_weight=SYNC_WEIGHT_MM_PER_MRAD,
                     voltage_weight=VOLTAGE_WEIGHT_MM_PER_V, params=None):
    """The closed loop of ``law`` on ``scenario`` as one CasADi function of the settings
    ``keys``: ``tuning_rollout(settings) -> (cost, rms_platform_error_mm,
    rms_sync_error_rad, rms_voltage_V)``, the default cost (``default_cost``) and the
    metrics of the same names of :meth:`SimulationResult.metrics`.

    The law's own CasADi step, the plant's own step and constants, the load torques as
    :func:`simulate` samples them, the platform pose by the simulator's unrolled Newton
    forward kinematics from the reference: the same arithmetic as the engine's compiled
    loop, so the values equal simulate's to rounding.  Differentiable in the settings
    (exact derivatives by CasADi), where the law is (``GRADIENT_PARAMETERS``).

    Raises
    ------
    ConfigError
        When the law, a key or the scenario has no symbolic rollout (naming it).
    """
    import casadi as ca

    law = _check_law(law)
    (sc,) = _check_scenarios(scenario)
    keys = list(keys)
    why = _gradient_unavailable(law, [sc], keys, False)
    if why is not None:
        raise ConfigError(f"no symbolic rollout: {why}")
    p = ca.MX.sym("settings", len(keys))
    values = {k: p[i] for i, k in enumerate(keys)}
    e2, s2, v2, m = _rollout_terms(law, sc, values, params)
    rms_pe, rms_sync = ca.sqrt(e2 / m), ca.sqrt(s2 / (3 * m))
    rms_v = ca.sqrt(v2 / (3 * (m - 1)))
    cost = rms_pe + sync_weight * 1e3 * rms_sync + voltage_weight * rms_v
    return ca.Function("tuning_rollout", [p], [cost, rms_pe, rms_sync, rms_v], ["settings"],
                       ["cost", "rms_platform_error_mm", "rms_sync_error_rad",
                        "rms_voltage_V"])


def _iteration_callback(nx, record):
    """An IPOPT iteration callback recording (x, f) and stopping on Ctrl-C/SIGTERM."""
    import casadi as ca

    class Iterations(ca.Callback):
        def __init__(self):
            ca.Callback.__init__(self)
            self.interrupt = None
            self.construct("tuning_iterations", {})

        def get_n_in(self):
            return ca.nlpsol_n_out()

        def get_n_out(self):
            return 1

        def get_name_in(self, i):
            return ca.nlpsol_out(i)

        def get_name_out(self, i):
            return "ret"

        def get_sparsity_in(self, i):
            name = ca.nlpsol_out(i)
            if name == "f":
                return ca.Sparsity.scalar()
            if name in ("x", "lam_x"):
                return ca.Sparsity.dense(nx)
            return ca.Sparsity(0, 0) if name == "lam_p" else ca.Sparsity.dense(0, 1)

        def eval(self, arg):
            try:
                record(np.asarray(arg[0]).ravel(), float(arg[1]))
                _interrupt.check()
            except KeyboardInterrupt as exc:  # Ctrl-C in Python code: stop the solver
                self.interrupt = exc
                return [1]
            return [0]

    return Iterations()


@contextlib.contextmanager
def _noting_ctrl_c():
    """Note a Ctrl-C that IPOPT's C++ code swallows (CasADi turns it into a failed solve):
    under Python's own SIGINT handler, wrap it to record the signal while the block runs.
    (The command-line tools record signals themselves, :mod:`rrr_analysis._interrupt`.)"""
    seen = []
    try:
        is_default = signal.getsignal(signal.SIGINT) is signal.default_int_handler
    except ValueError:
        is_default = False
    if not is_default or threading.current_thread() is not threading.main_thread():
        yield seen
        return

    def handler(signum, frame):
        seen.append(signum)
        signal.default_int_handler(signum, frame)

    signal.signal(signal.SIGINT, handler)
    try:
        yield seen
    finally:
        signal.signal(signal.SIGINT, signal.default_int_handler)


def _gradient_search(law, scenarios, scale, u0, weights, params, max_iter, tol, history):
    import casadi as ca

    u = ca.MX.sym("u", len(scale.keys))
    values = dict(zip(scale.keys, scale.symbolic(u), strict=True))
    total = 0
    for sc in scenarios:
        e2, s2, v2, m = _rollout_terms(law, sc, values, params)
        total = total + (ca.sqrt(e2 / m) + weights["sync_weight"] * 1e3 * ca.sqrt(s2 / (3 * m))
                         + weights["voltage_weight"] * ca.sqrt(v2 / (3 * (m - 1))))
    f = total / len(scenarios)

    def record(x, cost):
        history.append({"cost": cost, "settings": scale.settings(scale.values(x))})

    cb = _iteration_callback(len(scale.keys), record)
    opts = {"print_time": False, "iteration_callback": cb,
            "ipopt": {"print_level": 0, "sb": "yes", "max_iter": int(max_iter), "tol": tol,
                      "hessian_approximation": "limited-memory"}}
    solver = ca.nlpsol("tuning", "ipopt", {"x": u, "f": f}, opts)
    with _noting_ctrl_c() as seen:
        sol = solver(x0=u0, lbx=0.0, ubx=1.0)
    if cb.interrupt is not None:
        raise cb.interrupt
    _interrupt.check()  # a signal the solver's C++ code swallowed (the command line's)
    if seen:  # Ctrl-C in a Python session, swallowed by the solver's C++ code
        raise KeyboardInterrupt()
    stats = solver.stats()
    return (np.asarray(sol["x"]).ravel(), str(stats["return_status"]),
            bool(stats["success"]), int(stats.get("iter_count", len(history))),
            int(stats.get("n_call_nlp_f", len(history))))


def _failed_runs(metrics) -> list[str]:
    """The runs of ``_Evaluator.run``'s ``metrics`` that simulate refused or that diverged,
    each as "scenario KEY: refused: ..." or "scenario KEY: diverged at T s: WHERE"."""
    out = []
    for m in metrics:
        if "refused" in m:
            out.append(f"scenario {m['scenario']!r}: refused: {m['refused']}")
        elif "diverged" in m:
            out.append(f"scenario {m['scenario']!r}: diverged at {m['diverged_at_s']:.6g} s: "
                       f"{m['diverged']}")
    return out


def _scipy_search(method, evaluator, scale, u0, cost0, max_evaluations, tol, history):
    from scipy.optimize import minimize

    cache = {tuple(np.round(u0, 15)): cost0}  # the start, simulated already
    history.append({"cost": cost0, "settings": scale.settings(scale.values(u0))})

    def f(u):
        u = np.clip(u, 0.0, 1.0)
        key = tuple(np.round(u, 15))
        if key not in cache:
            settings = scale.settings(scale.values(u))
            cost, _ = evaluator.run(settings, strict=False)
            cache[key] = cost
            history.append({"cost": cost, "settings": settings})
        return cache[key]

    options = {"maxfev": int(max_evaluations), "xtol": tol, "ftol": tol}
    if method == "Nelder-Mead":
        options = {"maxfev": int(max_evaluations), "xatol": tol, "fatol": tol}
    res = minimize(f, u0, method=method, bounds=[(0.0, 1.0)] * len(u0), options=options)
    best = min(history, key=lambda h: h["cost"])  # scipy's x is the best, or as good
    return (scale.unit([best["settings"][k] for k in scale.keys]), str(res.message),
            bool(res.success), int(getattr(res, "nit", 0) or 0), len(history))


def tune(law, scenarios, parameters, cost=None, method="auto", *,
         sync_weight=SYNC_WEIGHT_MM_PER_MRAD, voltage_weight=VOLTAGE_WEIGHT_MM_PER_V,
         max_iter=100, max_evaluations=200, tol=1e-6, params=None) -> TuningResult:
    """Tune a registered law's settings for the lowest mean cost over scenarios.

    Parameters
    ----------
    law : str
        A registered law (``'NONSYNC'``, ``'SYNC1'``, ``'SYNC2'``, and any
        :func:`~rrr_analysis.controllers.register_law` name), run through
        ``simulate(scenario, law, **settings)``.
    scenarios : Scenario, case key, or list of them
        The cost is the mean over them (several: a robust design, e.g. the nominal case
        and mismatch draws).
    parameters : dict
        Dotted float setting -> (low, high), e.g. ``{"control.smc.K": (0.1, 100.0)}``;
        within the setting's allowed range (``rrr-report --list-settings``).  The search
        starts from the first scenario's value; one outside the bounds is clipped into
        them (and ``notes`` says so), while ``cost_initial`` stays the
        cost at the scenarios' own values.
    cost : callable, optional
        ``cost(metrics) -> float`` of one run's :meth:`SimulationResult.metrics` (lower
        is better).  Default: ``default_cost`` with ``sync_weight`` (mm/mrad) and
        ``voltage_weight`` (mm/V): RMS platform error in mm + 0.1 x RMS sync error in mrad
        + 1.0 x RMS voltage in V by default.
    method : {'auto', 'gradient', 'Powell', 'Nelder-Mead'}
        ``auto``: the gradient search where it is available (see ``METHODS``,
        ``GRADIENT_PARAMETERS``; the decoupled plant, the default cost), else Powell.
    sync_weight : float, optional
        Weight of the RMS synchronization error in the default cost [mm/mrad] (default
        ``SYNC_WEIGHT_MM_PER_MRAD`` = 0.1); ignored with a ``cost`` of one's own.
    voltage_weight : float, optional
        Weight of the RMS voltage in the default cost [mm/V] (default
        ``VOLTAGE_WEIGHT_MM_PER_V`` = 1.0); ignored with a ``cost`` of one's own.
    max_iter : int, optional
        IPOPT's iteration limit (gradient search; default 100).
    max_evaluations : int, optional
        Cost evaluations of a derivative-free search (each one simulate run per scenario;
        default 200).
    tol : float, optional
        Convergence tolerance [-] (IPOPT's ``tol``; scipy's ``xtol``/``ftol`` on the unit
        scale; default 1e-6).
    params : RobotParams, optional
        The nominal robot (default None: the paper's).

    Returns
    -------
    TuningResult
        Costs and metrics from :func:`simulate` runs; ``best_settings`` is the better
        of the search's optimum and its start.

    Raises
    ------
    ConfigError
        Naming the input: an unknown law, an unknown or non-float setting, low >= high,
        bounds outside a setting's range, no scenario, an unknown method, ``gradient``
        where no gradient is available (naming the law and why).
    KeyboardInterrupt
        On Ctrl-C (and SIGTERM under the command-line tools), promptly.

    Examples
    --------
    NONSYNC's K on the first half second of case 2 (the whole 6 s case takes about a
    second), then the tuned law simulated:

    >>> import rrr_analysis as rrr
    >>> sc = rrr.get_scenario("2").replace(duration_s=0.5)
    >>> res = rrr.tune("NONSYNC", sc, {"control.smc.K": (1.0, 100.0)})
    >>> res.method, res.best_settings
    ('gradient', {'control.smc.K': 100.0})
    >>> round(res.cost_initial, 3), round(res.cost_best, 3)  # mm
    (40.635, 31.323)
    >>> run = rrr.simulate(sc, "NONSYNC", **res.best_settings)
    >>> round(run.metrics()["rms_platform_error_mm"], 3)
    21.278
    """
    start = time.perf_counter()
    law = _check_law(law)
    scs = _check_scenarios(scenarios)
    specs = _check_parameters(parameters)
    _check_not_tuned(law, [key for key, _, _ in specs])
    if method not in METHODS:
        raise ConfigError(f"method = {method!r}: choose from {', '.join(METHODS)}")
    if cost is not None and not callable(cost):
        raise ConfigError(f"cost = {cost!r}: expected a function of a run's metrics (or None "
                          "for the default)")
    for name, value in (("sync_weight", sync_weight), ("voltage_weight", voltage_weight)):
        if isinstance(value, bool) or not (isinstance(value, (int, float)) and value >= 0
                                           and math.isfinite(value)):
            raise ConfigError(f"{name} = {value!r}: must be a finite number >= 0")
    for name, value in (("max_iter", max_iter), ("max_evaluations", max_evaluations)):
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise ConfigError(f"{name} = {value!r}: must be a whole number >= 1")
    if not (isinstance(tol, (int, float)) and tol > 0):
        raise ConfigError(f"tol = {tol!r}: must be positive")
    scale = _Scale(specs)
    keys = scale.keys
    weights = None if cost is not None else {"sync_weight": float(sync_weight),
                                             "voltage_weight": float(voltage_weight)}
    cost_fn = cost if cost is not None else (
        lambda m: default_cost(m, sync_weight, voltage_weight))
    why = _gradient_unavailable(law, scs, keys, cost is not None)
    if method == "gradient" and why is not None:
        raise ConfigError(f"method = 'gradient': not available for law {law!r}: {why}")
    chosen = ("gradient" if why is None else "Powell") if method == "auto" else method

    notes = []
    own = [_setting_value(scs[0], k) for k in keys]
    v0 = np.clip(own, scale.low, scale.high)
    for k, a, b in zip(keys, own, v0, strict=True):
        if a != b:
            notes.append(f"{k} = {a!r} (the scenario's) is outside the bounds: the search "
                         f"started from {float(b)!r}")
    u0 = scale.unit(v0)

    evaluator = _Evaluator(law, scs, cost_fn, params)
    # the cost at the scenarios' own settings, and there a bad setting is bad input
    initial_costs, metrics_initial = [], []
    for sc in scs:
        c, m = _Evaluator(law, [sc], cost_fn, params).run({})
        initial_costs.append(c)
        metrics_initial += m
    cost_initial = float(np.mean(initial_costs))
    start_settings = scale.settings(v0)
    cost_start, metrics_start = evaluator.run(start_settings)  # a refused start: bad input

    history: list = []
    if chosen == "gradient":
        u_best, status, success, iterations, evaluations = _gradient_search(
            law, scs, scale, u0, weights, params, max_iter, tol, history)
    else:
        u_best, status, success, iterations, evaluations = _scipy_search(
            chosen, evaluator, scale, u0, cost_start, max_evaluations, tol, history)

    best = scale.settings(scale.values(u_best))
    cost_best, metrics = evaluator.run(best, strict=False)
    failed = _failed_runs(metrics)
    if failed and not _failed_runs(metrics_start):
        # a refused or diverged run's cost (2 DIVERGED_COST at most) can be below a user's
        # cost of a run that finishes: the search may end there; never return it
        notes.append(f"the search's optimum {best} does not run in simulate ({failed[0]}): "
                     "the start is kept")
        best, cost_best, metrics = start_settings, cost_start, metrics_start
    elif cost_start < cost_best:
        # the optimum simulated worse than the start (a rollout that simulate finds
        # divergent, a search cut short): keep the start
        notes.append(f"the search's optimum {best} costs {cost_best:.6g} in simulate, more "
                     f"than its start ({cost_start:.6g}): the start is kept")
        best, cost_best, metrics = start_settings, cost_start, metrics_start
    u_final = scale.unit([best[k] for k in keys])
    at_bound = [k for k, u in zip(keys, u_final, strict=True)
                if u < _AT_BOUND or u > 1 - _AT_BOUND]
    return TuningResult(
        law=law, parameters={k: (lo, hi) for k, lo, hi in specs}, best_settings=best,
        cost_initial=cost_initial, cost_best=float(cost_best), history=history,
        metrics=metrics, metrics_initial=metrics_initial, method=chosen, status=status,
        success=success, wall_time_s=time.perf_counter() - start, iterations=iterations,
        evaluations=evaluations, start_settings=start_settings, at_bound=at_bound,
        scenarios=[sc.key for sc in scs], cost_weights=weights, notes=notes)
