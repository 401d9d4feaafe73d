"""The declaration of a study: a base scenario, the laws to run on it, and the settings that
vary over a design of draws.

A study is read from a TOML file (the format is in ``docs``, and in
:meth:`Study.from_toml`)::

    study = Study.from_toml("studies/mismatch.toml")
    x = study.draws()                   # (n_draws, len(study.vary)), one column per key
    sc = study.scenario(x[17])          # the base scenario with draw 17 applied

Everything is checked when the study is built, before any run: one bad setting is a
:class:`~rrr_analysis.errors.ConfigError` naming the key, the value and the reason.  A draw
that falls outside a setting's allowed range (a normal mismatch factor <= 0) is not an
error of the study: :meth:`Study.scenario` raises for that draw alone, and that run fails.
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
import os
import re
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

from ..controllers import LAWS
from ..errors import ConfigError
from ..scenarios import CASES, get_scenario
from ..settings import SETTINGS, TRAJECTORY_SETTINGS
from ..simulation import METRICS
from .design import DESIGNS, n_rows

__all__ = ["DISTRIBUTIONS", "DESIGNS", "Vary", "Study"]

#: the distributions of a varied key and their parameters, in the order a file gives them
DISTRIBUTIONS = {
    "uniform": ("low", "high"),
    "normal": ("mean", "std"),
    "lognormal": ("median", "sigma"),
    "truncnormal": ("mean", "std", "low", "high"),
    "integers": ("low", "high"),
}

#: the keys of a ``[study]`` table, and of the whole file
_STUDY_KEYS = ("name", "description", "case", "laws", "design", "n", "seed", "metrics",
               "chunk_size", "overrides")
_FILE_KEYS = ("study", "vary")
#: kinds of setting that can take a drawn number (see rrr_analysis.settings.Setting.kind)
_LIST_LENGTH = {"vector2": 2, "vector3": 3}
_NUMERIC_KINDS = ("float", "int", *_LIST_LENGTH)
_INDEXED = re.compile(r"^(?P<base>[^\[\]]+)\[(?P<index>[0-9]+)\]$")
#: the unbounded inverse CDFs are infinite at 0 and 1; a unit sample there (probability
#: 2^-53 a draw) is moved to the nearest interior double instead of becoming an infinite draw
_U_LOW, _U_HIGH = float(np.nextafter(0.0, 1.0)), float(np.nextafter(1.0, 0.0))


def _vary_label(key) -> str:
    """How a message names a varied key: as the file writes it, ``vary."mismatch.Kb"``."""
    return f"vary.{json.dumps(str(key))}"


def _override_label(key) -> str:
    return f"study.overrides.{json.dumps(str(key))}"


def _one_line(text) -> str:
    # the CLI prints the message as one line and exits; a multi-line cause would break it up
    return " ".join(str(text).split())


class _Frozen(Mapping):
    """A read-only mapping that pickles (a ``MappingProxyType`` does not, and a study is
    sent to workers) and hashes by its content, so a frozen study is hashable."""

    __slots__ = ("_data",)

    def __init__(self, data=()):
        self._data = dict(data)

    def __getitem__(self, key):
        return self._data[key]

    def __iter__(self):
        return iter(self._data)

    def __len__(self):
        return len(self._data)

    def __eq__(self, other):
        return isinstance(other, Mapping) and self._data == dict(other.items())

    def __hash__(self):
        return hash(json.dumps(_thaw(self), sort_keys=True, default=repr))

    def __repr__(self):
        return repr(self._data)

    def __reduce__(self):
        return (_Frozen, (self._data,))


def _freeze(value):
    """``value`` with its tables as :class:`_Frozen` and its lists as tuples."""
    if isinstance(value, Mapping):
        return _Frozen({k: _freeze(v) for k, v in value.items()})
    if isinstance(value, (list, tuple)):
        return tuple(_freeze(v) for v in value)
    if isinstance(value, np.generic):
        return value.item()
    return value


def _thaw(value):
    """Plain data again (dicts and lists): what JSON, TOML and ``Scenario.replace`` take."""
    if isinstance(value, Mapping):
        return {k: _thaw(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_thaw(v) for v in value]
    return value


def _number(value, label, *, whole=False) -> float | int:
    """A finite number (an int when ``whole``); ConfigError naming ``label`` otherwise."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ConfigError(f"{label} = {value!r}: expected a {'whole ' if whole else ''}number")
    value = value.item() if isinstance(value, np.generic) else value
    if not math.isfinite(value):
        raise ConfigError(f"{label} = {value!r}: must be finite")
    if whole:
        if isinstance(value, float) and not value.is_integer():
            raise ConfigError(f"{label} = {value!r}: expected a whole number")
        return int(value)
    return float(value)


@dataclass(frozen=True)
class _Target:
    """Where a varied key lands in a scenario: the setting, and the entry of a list one."""

    setting: str        # the setting's dotted key, without an index
    index: int | None   # the entry of a list setting, or None for the whole setting
    kind: str           # the setting's kind: float, int, vector2 or vector3
    length: int         # entries of a list setting, 0 for a number


def _target(key) -> _Target:
    """The setting a varied key names.

    Raises
    ------
    ConfigError
        For a key that names no setting, a setting that is not a number (text, a switch, a
        table), or an index on a number or past the end of a list.
    """
    label = _vary_label(key)
    if not isinstance(key, str) or not key:
        raise ConfigError(f"{label}: a varied key is a non-empty dotted setting name")
    match = _INDEXED.match(key)
    name, index = (match["base"], int(match["index"])) if match else (key, None)
    setting = SETTINGS.get(name) or next(
        (s for s in TRAJECTORY_SETTINGS if s.key == name), None)
    if setting is None:
        raise ConfigError(f"{label}: unknown setting {name!r} (rrr-report --list-settings "
                          "prints them)")
    if setting.kind not in _NUMERIC_KINDS:
        what = "a table of settings" if setting.kind == "group" else f"a {setting.kind}"
        raise ConfigError(f"{label}: {name} is {what}; only numbers and lists of numbers "
                          "can be varied")
    length = _LIST_LENGTH.get(setting.kind, 0)
    if index is not None:
        if not length:
            raise ConfigError(f"{label}: {name} is a number, not a list: it takes no index")
        if index >= length:
            raise ConfigError(f"{label}: index {index} is past the end of {name} (a list of "
                              f"{length}: indices 0 to {length - 1})")
    return _Target(name, index, setting.kind, length)


@dataclass(frozen=True)
class Vary:
    """One varied key: a distribution of its values, or a grid axis.

    Parameters
    ----------
    key : str
        The setting as written in the file: a dotted key of ``Scenario.replace``
        (``"mismatch.Kb"``, ``"control.smc.K"``, ``"seed"``), or one entry of a list setting
        (``"disturbance.amplitudes_Nm[1]"``).  A list setting without an index takes the
        drawn value in every entry.
    distribution : str or None
        One of :data:`DISTRIBUTIONS`; None on a grid axis.
    params : mapping of str to float
        The distribution's parameters by name, in the setting's own unit: ``uniform``
        (low, high), ``normal`` (mean, std), ``lognormal`` (median, sigma: the standard
        deviation of the log), ``truncnormal`` (mean, std, low, high: the normal cut to
        [low, high]), ``integers`` (low, high, both inclusive).  Empty on a grid axis.
    grid : tuple of float or None
        A grid axis: its values (a linspace already expanded).

    Raises
    ------
    ConfigError
        For an unknown key, distribution or parameter, a missing parameter, or parameters
        that define no distribution (low >= high, std <= 0, ...); a whole-number setting
        (``seed``, ``smc_substeps``) takes ``integers`` or a grid of whole numbers.
    """

    key: str
    distribution: str | None
    params: Mapping[str, float] = field(default_factory=dict)
    grid: tuple[float, ...] | None = None

    def __post_init__(self):
        label = _vary_label(self.key)
        target = _target(self.key)
        if (self.distribution is None) == (self.grid is None):
            raise ConfigError(f"{label}: give either a distribution or a grid axis, not "
                              f"{'both' if self.grid is not None else 'neither'}")
        if self.grid is not None:
            self._check_grid(label, target)
        else:
            self._check_distribution(label, target)

    def _check_grid(self, label, target):
        if self.params:
            raise ConfigError(f"{label}: a grid axis takes no distribution parameters "
                              f"(got {', '.join(self.params)})")
        object.__setattr__(self, "params", _Frozen())
        if isinstance(self.grid, (str, bytes, Mapping)) or not hasattr(self.grid, "__len__"):
            raise ConfigError(f"{label}.values = {self.grid!r}: expected a list of numbers")
        if len(self.grid) < 1:
            raise ConfigError(f"{label}.values = []: a grid axis needs at least one value")
        whole = target.kind == "int"
        values = tuple(float(_number(v, f"{label}.values[{i}]", whole=whole))
                       for i, v in enumerate(self.grid))
        object.__setattr__(self, "grid", values)

    def _check_distribution(self, label, target):
        if not isinstance(self.distribution, str) or self.distribution not in DISTRIBUTIONS:
            raise ConfigError(f"{label}.distribution = {self.distribution!r}: unknown (choose "
                              f"from {', '.join(DISTRIBUTIONS)})")
        if target.kind == "int" and self.distribution != "integers":
            # a continuous draw would be refused by every run of a whole-number setting
            raise ConfigError(f"{label}.distribution = {self.distribution!r}: "
                              f"{target.setting} is a whole-number setting; use "
                              "distribution = \"integers\" (or a grid of whole numbers)")
        names = DISTRIBUTIONS[self.distribution]
        if not isinstance(self.params, Mapping):
            raise ConfigError(f"{label}: parameters {self.params!r}: expected a table")
        unknown = [k for k in self.params if k not in names]
        if unknown:
            raise ConfigError(f"{label}.{unknown[0]} = {self.params[unknown[0]]!r}: not a "
                              f"parameter of {self.distribution} (it takes "
                              f"{', '.join(names)})")
        missing = [k for k in names if k not in self.params]
        if missing:
            raise ConfigError(f"{label}: distribution {self.distribution!r} needs "
                              f"{', '.join(missing)}")
        whole = self.distribution == "integers"
        p = {k: _number(self.params[k], f"{label}.{k}", whole=whole) for k in names}
        for name in ("std", "sigma"):
            if name in p and not p[name] > 0:
                raise ConfigError(f"{label}.{name} = {p[name]!r}: must be > 0")
        if "low" in p:
            if whole and not p["low"] <= p["high"]:
                raise ConfigError(f"{label}.low = {p['low']!r}: must be <= high = "
                                  f"{p['high']!r}")
            if not whole and not p["low"] < p["high"]:
                raise ConfigError(f"{label}.low = {p['low']!r}: must be < high = "
                                  f"{p['high']!r}")
        object.__setattr__(self, "params", _Frozen(p))

    @property
    def integer(self) -> bool:
        """The values are whole numbers: an ``integers`` distribution, or any axis of a
        whole-number setting (which takes nothing else)."""
        return self.distribution == "integers" or _target(self.key).kind == "int"

    @property
    def centre(self) -> float:
        """A typical value: the median of the distribution, or the middle of the grid axis
        (the value the study's check applies to the base scenario)."""
        if self.grid is not None:
            return self.grid[len(self.grid) // 2]
        return float(self.ppf(np.array([0.5]))[0])

    def ppf(self, u: np.ndarray) -> np.ndarray:
        """The inverse CDF: unit-interval samples to values of the distribution.

        Parameters
        ----------
        u : array_like
            Samples in [0, 1].

        Returns
        -------
        ndarray of float64, the shape of ``u``
            Values in the setting's unit (whole numbers for ``integers``).

        Raises
        ------
        ValueError
            On a grid axis, or for samples outside [0, 1].
        """
        if self.distribution is None:
            raise ValueError(f"{_vary_label(self.key)}: a grid axis has no distribution")
        u = np.asarray(u, dtype=np.float64)
        if not np.all((u >= 0.0) & (u <= 1.0)):  # NaN fails too
            bad = u[~((u >= 0.0) & (u <= 1.0))]
            raise ValueError(f"{_vary_label(self.key)}: unit samples must be in [0, 1] "
                             f"({bad.size} are not, e.g. {bad.flat[0]!r})")
        p, dist = self.params, self.distribution
        if dist == "uniform":
            return p["low"] + u * (p["high"] - p["low"])
        if dist == "integers":
            # equal strata of the unit interval, one per integer; u = 1 joins the top one
            count = p["high"] - p["low"] + 1
            return np.minimum(p["low"] + np.floor(u * count), float(p["high"]))
        from scipy.special import ndtri

        if dist == "normal":
            return p["mean"] + p["std"] * ndtri(np.clip(u, _U_LOW, _U_HIGH))
        if dist == "lognormal":
            return p["median"] * np.exp(p["sigma"] * ndtri(np.clip(u, _U_LOW, _U_HIGH)))
        from scipy.stats import truncnorm

        a, b = (p["low"] - p["mean"]) / p["std"], (p["high"] - p["mean"]) / p["std"]
        x = truncnorm.ppf(u, a, b, loc=p["mean"], scale=p["std"])
        return np.clip(x, p["low"], p["high"])  # rounding in the far tails

    def to_table(self) -> dict:
        """The ``[vary."key"]`` table of a study file (a grid axis as its ``values``)."""
        if self.grid is not None:
            return {"values": list(self.grid)}
        return {"distribution": self.distribution, **self.params}

    @classmethod
    def from_table(cls, key, table) -> Vary:
        """The varied key of a ``[vary."key"]`` table: ``distribution`` and its parameters,
        or a grid axis, ``grid = [start, stop, count]`` (numpy.linspace) or ``values``.

        Raises
        ------
        ConfigError
            Naming the key and what is wrong with its table.
        """
        label = _vary_label(key)
        if not isinstance(table, Mapping):
            raise ConfigError(f"{label} = {table!r}: expected a table (distribution and its "
                              "parameters, or grid/values)")
        table = dict(table)
        if not ({"distribution", "grid", "values"} & set(table)):
            nested = [k for k, v in table.items() if isinstance(v, Mapping)]
            hint = (f" (a dotted key is quoted: [vary.\"{key}.{nested[0]}\"], not "
                    f"[vary.{key}.{nested[0]}])" if nested else "")
            raise ConfigError(f"{label}: no distribution, grid or values{hint}")
        if "grid" in table or "values" in table:
            if "grid" in table and "values" in table:
                raise ConfigError(f"{label}: give grid = [start, stop, count] or values, "
                                  "not both")
            if "distribution" in table:
                raise ConfigError(f"{label}: give a distribution or a grid axis, not both")
            extra = [k for k in table if k not in ("grid", "values")]
            if extra:
                raise ConfigError(f"{label}.{extra[0]} = {table[extra[0]]!r}: a grid axis "
                                  "takes only grid or values")
            if "values" in table:
                values = table["values"]
                if isinstance(values, (str, bytes, Mapping)) or not isinstance(
                        values, (list, tuple)):
                    raise ConfigError(f"{label}.values = {values!r}: expected a list of "
                                      "numbers")
                return cls(key, None, {}, tuple(values))
            spec = table["grid"]
            if not isinstance(spec, (list, tuple)) or len(spec) != 3:
                raise ConfigError(f"{label}.grid = {spec!r}: expected [start, stop, count]")
            start = _number(spec[0], f"{label}.grid[0] (start)")
            stop = _number(spec[1], f"{label}.grid[1] (stop)")
            count = _number(spec[2], f"{label}.grid[2] (count)", whole=True)
            if count < 1:
                raise ConfigError(f"{label}.grid[2] (count) = {count!r}: must be >= 1")
            return cls(key, None, {}, tuple(np.linspace(start, stop, count).tolist()))
        params = {k: v for k, v in table.items() if k != "distribution"}
        return cls(key, table["distribution"], params, None)


@dataclass(frozen=True)
class Study:
    """A study: a base scenario, the laws run on it, and a design of draws of the varied
    settings.  Build one with :meth:`from_toml` or :meth:`from_dict`.

    Attributes
    ----------
    case : str
        The base scenario: a case key of :func:`rrr_analysis.scenarios.get_scenario`.
    laws : tuple of str
        Names in :data:`rrr_analysis.controllers.LAWS`; every draw runs with each.
    design : str
        ``"random"`` (independent uniform samples), ``"lhs"`` (Latin hypercube),
        ``"grid"`` (the Cartesian product of the axes) or ``"saltelli"`` (Saltelli's
        extension of Sobol' sequences, for first-order and total Sobol' indices).
    n : int
        Draws (random, lhs), base samples (saltelli: n (d + 2) draws, a power of 2), or the
        product of the axes' counts (grid).
    seed : int
        The study seed: the draws are a function of (design, n, seed, vary) alone.
    overrides : mapping
        Fixed dotted overrides of the base scenario (``Scenario.replace``).
    vary : tuple of Vary
        The varied keys, in file order: the columns of :meth:`draws`.
    metrics : tuple of str or None
        Metrics to keep (names in :data:`rrr_analysis.simulation.METRICS`); None: all.
    chunk_size : int or None
        Draws per task; None lets the runner choose.
    name, description : str
        A title and a description.

    Raises
    ------
    ConfigError
        At construction, naming the first bad field, key or value (one line).
    """

    case: str
    laws: tuple[str, ...]
    design: str
    n: int
    seed: int
    overrides: Mapping[str, object]
    vary: tuple[Vary, ...]
    metrics: tuple[str, ...] | None = None
    chunk_size: int | None = None
    name: str = ""
    description: str = ""

    def __post_init__(self):
        self._check_scalars()
        self._check_vary()
        # the base scenario and the plan of the varied keys are built once, here (checking
        # the overrides and the keys), for scenario(), which a study calls thousands of times
        base = self._build_base()
        plan = self._make_plan(base)
        self._check_keys_on(base, plan)
        self.__dict__.update(_base=base, _plan=plan)

    # -- validation --------------------------------------------------------------------------

    def _set(self, name, value):
        object.__setattr__(self, name, value)

    def _check_scalars(self):
        for name in ("name", "description"):
            if not isinstance(getattr(self, name), str):
                raise ConfigError(f"study.{name} = {getattr(self, name)!r}: expected text")
        if self.design not in DESIGNS:
            raise ConfigError(f"study.design = {self.design!r}: unknown (choose from "
                              f"{', '.join(DESIGNS)})")
        n = _number(self.n, "study.n", whole=True)
        if n < 1:
            raise ConfigError(f"study.n = {n!r}: must be >= 1")
        if self.design == "saltelli" and n & (n - 1):
            raise ConfigError(f"study.n = {n!r}: a saltelli design needs a power of 2 "
                              f"(SALib's Sobol' sequence), e.g. {1 << n.bit_length()}")
        self._set("n", n)
        seed = _number(self.seed, "study.seed", whole=True)
        if seed < 0:
            raise ConfigError(f"study.seed = {seed!r}: must be >= 0")
        self._set("seed", seed)
        case = self.case
        if isinstance(case, bool) or not isinstance(case, (str, int)) or str(case) not in CASES:
            raise ConfigError(f"study.case = {case!r}: unknown (choose from "
                              f"{', '.join(CASES)})")
        self._set("case", str(case))
        self._set("laws", self._names(self.laws, "study.laws", LAWS, "law"))
        if not self.laws:
            raise ConfigError("study.laws = []: name at least one law")
        if self.metrics is not None:
            self._set("metrics", self._names(self.metrics, "study.metrics", METRICS,
                                             "metric"))
            if not self.metrics:
                raise ConfigError("study.metrics = []: name at least one metric (or leave "
                                  "it out for all)")
        if self.chunk_size is not None:
            chunk = _number(self.chunk_size, "study.chunk_size", whole=True)
            if chunk < 1:
                raise ConfigError(f"study.chunk_size = {chunk!r}: must be >= 1")
            self._set("chunk_size", chunk)

    @staticmethod
    def _names(values, label, known, what) -> tuple[str, ...]:
        if isinstance(values, (str, bytes, Mapping)) or not isinstance(values, (list, tuple)):
            raise ConfigError(f"{label} = {values!r}: expected a list of {what} names")
        for v in values:
            if not isinstance(v, str) or v not in known:
                raise ConfigError(f"{label}: {what} {v!r} is unknown (choose from "
                                  f"{', '.join(known)})")
        dup = next((v for i, v in enumerate(values) if v in values[:i]), None)
        if dup is not None:
            raise ConfigError(f"{label}: {what} {dup!r} is named twice")
        return tuple(values)

    def _check_vary(self):
        vary = self.vary
        if not isinstance(vary, (list, tuple)) or not all(isinstance(v, Vary) for v in vary):
            raise ConfigError(f"vary = {vary!r}: expected a list of Vary")
        if not vary:
            raise ConfigError("vary: a study varies at least one setting (add a "
                              "[vary.\"key\"] table)")
        self._set("vary", tuple(vary))
        grid = self.design == "grid"
        for v in vary:
            if grid and v.grid is None:
                raise ConfigError(f"{_vary_label(v.key)}.distribution = {v.distribution!r}: "
                                  "a grid design takes grid axes (grid = [start, stop, count] "
                                  "or values = [...]), not distributions")
            if not grid and v.grid is not None:
                raise ConfigError(f"{_vary_label(v.key)}: a grid axis needs design = "
                                  f"\"grid\" (the design is {self.design!r})")
        if grid:
            product = math.prod(len(v.grid) for v in vary)
            if self.n != product:
                raise ConfigError(f"study.n = {self.n!r}: a grid design has n = the product "
                                  f"of its axes' counts, {product} (or leave n out)")
        seen = {}  # varied key -> (setting, index)
        for v in vary:
            t = _target(v.key)
            # a whole list and one of its entries, or one entry twice, would race
            clash = next((k for k, (s, i) in seen.items() if s == t.setting and (
                i is None or t.index is None or i == t.index)), None)
            if clash is not None:
                raise ConfigError(f"{_vary_label(v.key)}: {t.setting} is varied by "
                                  f"{_vary_label(clash)} already")
            seen[v.key] = (t.setting, t.index)
        # a varied key also fixed in the overrides would silently lose its fixed value
        if not isinstance(self.overrides, Mapping):
            raise ConfigError(f"study.overrides = {self.overrides!r}: expected a table of "
                              "dotted settings")
        for v in vary:
            if v.key in self.overrides:
                raise ConfigError(f"{_vary_label(v.key)}: also fixed in [study.overrides] "
                                  f"({_override_label(v.key)} = {self.overrides[v.key]!r}); "
                                  "remove one")

    def _build_base(self):
        overrides = _freeze(self.overrides)
        for key, value in overrides.items():
            if not isinstance(key, str):
                raise ConfigError(f"study.overrides: key {key!r} = {value!r}: expected a "
                                  "dotted setting name")
            try:
                json.dumps(_thaw(value), allow_nan=False)
            except (TypeError, ValueError):
                raise ConfigError(f"{_override_label(key)} = {value!r}: not plain data "
                                  "(numbers, text, true/false, lists and tables)") from None
        self._set("overrides", overrides)
        try:
            return get_scenario(self.case).replace(**_thaw(overrides))
        except ConfigError as exc:
            raise ConfigError(f"study.overrides: {_one_line(exc)}") from None

    def _make_plan(self, base) -> tuple:
        """Per varied key: its target, and the base scenario's list for an indexed key."""
        plan = []
        for v in self.vary:
            t = _target(v.key)
            try:
                base_list = None if t.index is None else tuple(_base_list(base, t))
            except ConfigError as exc:
                raise ConfigError(f"{_vary_label(v.key)}: {_one_line(exc)}") from None
            plan.append((t, base_list))
        return tuple(plan)

    def _check_keys_on(self, base, plan):
        # each key at its centre, alone: a key that names nothing in this scenario, or a
        # distribution centred where the setting cannot be, fails here and not in every run
        for j, v in enumerate(self.vary):
            try:
                base.replace(**self._changes(plan, {j: v.centre}))
            except ConfigError as exc:
                raise ConfigError(f"{_vary_label(v.key)}: at its centre {v.centre!r}: "
                                  f"{_one_line(exc)}") from None

    # -- the scenarios -----------------------------------------------------------------------

    def base_scenario(self):
        """The base scenario: ``get_scenario(case).replace(**overrides)`` (built once)."""
        return self._base

    @staticmethod
    def _changes(plan, values) -> dict:
        """The ``Scenario.replace`` overrides of {column: value}."""
        changes, lists = {}, {}
        for j, value in values.items():
            t, base_list = plan[j]
            value = float(value)
            if t.kind == "int" and value.is_integer():
                value = int(value)  # a whole-number setting gets a Python int
            if t.index is None:
                changes[t.setting] = [value] * t.length if t.length else value
            else:
                entries = lists.setdefault(t.setting, list(base_list))
                entries[t.index] = value
        changes.update(lists)
        return changes

    def scenario(self, row):
        """The base scenario with one row of :meth:`draws` applied.

        Parameters
        ----------
        row : sequence of float or mapping
            One value per varied key, in the order of :attr:`keys` (a row of
            :meth:`draws`), or a mapping from each key to its value.

        Returns
        -------
        Scenario

        Raises
        ------
        ConfigError
            For a value the setting does not allow (the run of this draw fails with the
            message), or a row of the wrong length or keys.
        """
        keys = self.keys
        if isinstance(row, Mapping):
            if set(row) != set(keys):
                missing = [k for k in keys if k not in row]
                extra = [k for k in row if k not in keys]
                raise ConfigError(f"draw {dict(row)!r}: "
                                  + (f"missing {', '.join(missing)}" if missing else
                                     f"{', '.join(map(str, extra))} not varied"))
            values = {j: row[k] for j, k in enumerate(keys)}
        else:
            row = np.asarray(row, dtype=np.float64).ravel()
            if row.size != len(keys):
                raise ConfigError(f"draw of {row.size} values: the study varies "
                                  f"{len(keys)} keys ({', '.join(keys)})")
            values = dict(enumerate(row.tolist()))
        return self._base.replace(**self._changes(self._plan, values))

    # -- the draws ---------------------------------------------------------------------------

    @property
    def keys(self) -> tuple[str, ...]:
        """The varied keys as written: the columns of :meth:`draws`."""
        return tuple(v.key for v in self.vary)

    @property
    def n_draws(self) -> int:
        """Rows of :meth:`draws`: n, the grid's product, or n (d + 2) for saltelli."""
        return n_rows(self.design, len(self.vary), self.n)

    @functools.cached_property
    def _draws(self):
        from .design import draws

        x = draws(self.vary, self.design, self.n, self.seed)
        x.setflags(write=False)  # shared by every caller
        return x

    def draws(self) -> np.ndarray:
        """The draws, ``(n_draws, len(vary))`` float64 (read-only), one column per varied
        key: a function of (design, n, seed, vary) alone, however the runs are chunked."""
        return self._draws

    # -- conversions -------------------------------------------------------------------------

    def to_dict(self) -> dict:
        """The study as plain data (the ``[study]`` and ``[vary]`` tables), JSON- and
        TOML-ready, and exactly what :meth:`from_dict` takes back.  A grid axis is written
        as its ``values``; metrics and chunk_size are left out when None (TOML has no
        null)."""
        study = {"name": self.name, "description": self.description, "case": self.case,
                 "laws": list(self.laws), "design": self.design, "n": self.n,
                 "seed": self.seed}
        if self.metrics is not None:
            study["metrics"] = list(self.metrics)
        if self.chunk_size is not None:
            study["chunk_size"] = self.chunk_size
        study["overrides"] = _thaw(self.overrides)
        return {"study": study, "vary": {v.key: v.to_table() for v in self.vary}}

    def fingerprint(self) -> str:
        """SHA-256 (hex) of the canonical JSON of :meth:`to_dict`: equal for equal studies,
        different when any field differs (a resumed study checks it)."""
        data = self.to_dict()
        # the order of the varied keys is the order of the draws' columns, and the order of
        # the overrides is the order Scenario.replace applies them in: both are kept as
        # lists of pairs, every other table is sorted
        data["vary"] = [[k, table] for k, table in data["vary"].items()]
        data["study"]["overrides"] = [[k, v] for k, v in data["study"]["overrides"].items()]
        text = json.dumps(data, sort_keys=True, separators=(",", ":"), allow_nan=False)
        return hashlib.sha256(text.encode("utf-8")).hexdigest()

    @classmethod
    def from_dict(cls, data) -> Study:
        """The study of a parsed study file: ``{"study": {...}, "vary": {key: {...}}}``.

        Raises
        ------
        ConfigError
            Naming the first unknown or bad key and its value.
        """
        if not isinstance(data, Mapping):
            raise ConfigError(f"study file = {data!r}: expected a table")
        unknown = [k for k in data if k not in _FILE_KEYS]
        if unknown:
            raise ConfigError(f"{unknown[0]} = {data[unknown[0]]!r}: unknown table (a study "
                              "file has [study] and [vary.\"key\"] tables)")
        study = data.get("study")
        if not isinstance(study, Mapping):
            raise ConfigError(f"study = {study!r}: a study file needs a [study] table")
        unknown = [k for k in study if k not in _STUDY_KEYS]
        if unknown:
            raise ConfigError(f"study.{unknown[0]} = {study[unknown[0]]!r}: unknown (known: "
                              f"{', '.join(_STUDY_KEYS)})")
        required = ["case", "laws", "design", "seed"]
        if study.get("design") != "grid":
            required.append("n")
        missing = [k for k in required if k not in study]
        if missing:
            raise ConfigError(f"study: missing {', '.join('study.' + k for k in missing)}")
        vary = data.get("vary", {})
        if not isinstance(vary, Mapping):
            raise ConfigError(f"vary = {vary!r}: expected [vary.\"key\"] tables")
        vary = tuple(Vary.from_table(k, t) for k, t in vary.items())
        n = study.get("n")
        if n is None:  # a grid: the product of its axes
            n = math.prod(len(v.grid) if v.grid is not None else 1 for v in vary)
        overrides = study.get("overrides", {})
        return cls(case=study["case"], laws=study["laws"], design=study["design"], n=n,
                   seed=study["seed"], overrides=overrides, vary=vary,
                   metrics=study.get("metrics"), chunk_size=study.get("chunk_size"),
                   name=study.get("name", ""), description=study.get("description", ""))

    @classmethod
    def from_toml(cls, source) -> Study:
        """The study of a TOML file or text.

        Parameters
        ----------
        source : str or path-like
            A path to a ``.toml`` file (a ``Path``, or a string without a newline or an
            ``=``), or the TOML text itself.

        Raises
        ------
        ConfigError
            For a file that is missing, unreadable or not UTF-8 text, TOML that does not
            parse, or a bad study (naming the file, and the key and value).
        """
        try:
            import tomllib
        except ModuleNotFoundError:  # Python 3.10
            import tomli as tomllib

        path = None
        if isinstance(source, os.PathLike) or (
                isinstance(source, str) and "\n" not in source and "=" not in source):
            path = Path(source)
            try:
                raw = path.read_bytes()
            except FileNotFoundError:
                raise ConfigError(f"study file {str(path)!r}: no such file") from None
            except OSError as exc:
                raise ConfigError(f"study file {str(path)!r}: cannot be read "
                                  f"({exc.strerror or exc})") from None
            try:
                text = raw.decode("utf-8-sig")  # a byte-order mark is harmless
            except UnicodeDecodeError as exc:
                raise ConfigError(f"study file {str(path)!r}: not UTF-8 text (byte "
                                  f"{exc.start}: {raw[exc.start:exc.start + 1]!r})") from None
            where = f"study file {str(path)!r}"
        elif isinstance(source, str):
            text, where = source, "study TOML"
        else:
            raise ConfigError(f"study source {source!r}: expected a path or TOML text")
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise ConfigError(f"{where}: invalid TOML: {_one_line(exc)}") from None
        try:
            return cls.from_dict(data)
        except ConfigError as exc:
            if path is None:
                raise
            raise ConfigError(f"{where}: {_one_line(exc)}") from None

    def __getstate__(self):
        # the caches (the base scenario, the plan, the draws) rebuild on the other side:
        # a study sent to a worker carries only its declaration
        return {f.name: getattr(self, f.name) for f in fields(self)}

    def __setstate__(self, state):
        self.__dict__.update(state)
        base = self._build_base()
        self.__dict__.update(_base=base, _plan=self._make_plan(base))


def _base_list(base, target) -> list:
    """The base scenario's value of the list setting an indexed key changes one entry of."""
    name = target.setting
    if name.startswith("trajectory."):
        field_name = name.split(".", 1)[1]
        if not hasattr(base.trajectory, field_name):
            raise ConfigError(f"the base scenario's trajectory "
                              f"({type(base.trajectory).__name__}) has no {field_name}")
        return list(getattr(base.trajectory, field_name))
    node = base.settings()
    for part in name.split("."):
        node = node.get(part) if isinstance(node, dict) else None
        if node is None:  # an unset group (no disturbance) starts from its defaults
            return list(SETTINGS[name].default)
    return list(node)
