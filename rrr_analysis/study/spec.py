"""The declaration of a study: a base scenario, the laws to run on it, and the settings that
vary over a design of draws.

A study is read from a TOML file::

    [study]
    case = "4"                       # the base scenario (rrr_analysis.scenarios)
    laws = ["NONSYNC", "SYNC2"]      # names in rrr_analysis.controllers.LAWS
    design = "lhs"                   # random | lhs | grid | saltelli
    n = 200
    seed = 0
    [study.overrides]                # fixed dotted overrides of the base scenario
    "control.smc.K" = 20.0
    [vary."mismatch.J"]              # one table per varied key, quoted when dotted
    distribution = "normal"          # uniform, normal, lognormal, truncnormal, integers
    mean = 1.0
    std = 0.1
    [vary."disturbance.amplitudes_Nm[1]"]   # one entry of a list setting
    distribution = "uniform"
    low = 0.0
    high = 2e-5

(a grid design gives each key an axis instead: ``grid = [start, stop, count]`` or
``values = [...]``), and used as::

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
from collections.abc import Mapping
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from ..controllers import LAWS
from ..errors import ConfigError
from ..scenarios import CASES, get_scenario
from ..settings import SETTINGS
from ..simulation import METRICS
from .design import (
    DESIGNS,
    DISTRIBUTIONS,
    Vary,
    _freeze,
    _number,
    _one_line,
    _target,
    _thaw,
    _vary_label,
    draws,
    n_rows,
)

__all__ = ["DISTRIBUTIONS", "DESIGNS", "Vary", "Study"]

#: the keys of a ``[study]`` table, and of the whole file
_STUDY_KEYS = ("name", "description", "case", "laws", "design", "n", "seed", "metrics",
               "chunk_size", "overrides")
_FILE_KEYS = ("study", "vary")


def _override_label(key) -> str:
    return f"study.overrides.{json.dumps(str(key))}"


@dataclass(frozen=True)
class Study:
    """A robustness study: a base scenario, the laws run on it and a design of draws.

    Each draw is one row of values of the varied settings (:attr:`vary`), applied to the
    base scenario; every draw runs with every law (:func:`~rrr_analysis.study.run_study`).
    Build one from a study file with :meth:`from_toml` (a path or the TOML text) or
    :meth:`from_dict`, or directly.  The study is frozen and checked whole when built,
    before any run: the case, the laws, the metrics, every varied key at its centre and
    every override.

    Parameters
    ----------
    case : str
        The base scenario: a case key of :func:`rrr_analysis.scenarios.get_scenario`
        (``"1"`` to ``"4"``; an int is taken too).
    laws : sequence of str
        Names in :data:`rrr_analysis.controllers.LAWS`; every draw runs with each.
    design : {"random", "lhs", "grid", "saltelli"}
        ``"random"`` (independent uniform samples), ``"lhs"`` (Latin hypercube),
        ``"grid"`` (the Cartesian product of the axes) or ``"saltelli"`` (Saltelli's
        extension of Sobol' sequences, for first-order and total Sobol' indices).
    n : int
        Draws (random, lhs), base samples (saltelli: n (d + 2) draws for d varied keys, n
        a power of 2), or the product of the axes' counts (grid).
    seed : int
        The study seed (>= 0): the draws are a function of (design, n, seed, vary) alone.
    overrides : mapping
        Fixed dotted overrides of the base scenario, in the settings' units
        (:meth:`Scenario.replace <rrr_analysis.scenarios.Scenario.replace>`:
        ``{"duration_s": 2.0, "plant": "multibody"}``); none of them may be varied too.
    vary : sequence of Vary
        The varied keys, in file order: the columns of :meth:`draws`.  Grid axes for a
        grid design, distributions otherwise.
    metrics : sequence of str or None, optional
        Metrics to keep in the runs table (names in
        :data:`rrr_analysis.simulation.METRICS`); None (default): all.
    chunk_size : int or None, optional
        Draws per task; None (default) lets the runner choose by plant (100 decoupled, 20
        multibody).
    name : str, optional
        A title, for the progress bar and the study's page.  Default empty.
    description : str, optional
        A description, for the study's page.  Default empty.

    Raises
    ------
    ConfigError
        At construction, naming the first bad field, key or value (one line).

    Examples
    --------
    >>> import numpy as np
    >>> import rrr_analysis as rrr
    >>> study = rrr.Study(
    ...     case="4", laws=["NONSYNC", "SYNC2"], design="lhs", n=4, seed=0,
    ...     overrides={"duration_s": 1.0},
    ...     vary=[rrr.Vary("mismatch.Kb", "uniform", {"low": 0.98, "high": 1.02})])
    >>> study.keys, study.n_draws
    (('mismatch.Kb',), 4)
    >>> np.round(study.draws()[:, 0], 4)
    array([0.9936, 1.0073, 0.9896, 1.0198])
    >>> sc = study.scenario(study.draws()[0])  # case 4's mismatch, with Kb drawn
    >>> print(f"Kb {sc.mismatch.Kb:.4f}, J {sc.mismatch.J}")
    Kb 0.9936, J 1.2

    The same study as a file's TOML text:

    >>> text = '''
    ... [study]
    ... case = "4"
    ... laws = ["NONSYNC", "SYNC2"]
    ... design = "lhs"
    ... n = 4
    ... [study.overrides]
    ... duration_s = 1.0
    ... [vary."mismatch.Kb"]
    ... distribution = "uniform"
    ... low = 0.98
    ... high = 1.02
    ... '''
    >>> rrr.Study.from_toml(text) == study
    True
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
            if v.key.startswith("mismatch.mass_") and base.plant != "multibody":
                # valid, but the decoupled plant has no links: every run would be the same
                raise ConfigError(f"{_vary_label(v.key)}: the {base.plant} plant has no links "
                                  "and ignores the masses; vary them with plant = "
                                  "\"multibody\" in [study.overrides]")
            try:
                base.replace(**self._changes(plan, {j: v.centre}))
            except ConfigError as exc:
                raise ConfigError(f"{_vary_label(v.key)}: at its centre {v.centre!r}: "
                                  f"{_one_line(exc)}") from None

    # -- the scenarios -----------------------------------------------------------------------

    def base_scenario(self):
        """Return the base scenario, before any draw is applied.

        Returns
        -------
        Scenario
            ``get_scenario(case).replace(**overrides)``, built once when the study is.
        """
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
            :meth:`draws`), or a mapping from each key to its value; each in its setting's
            own unit [unit of the setting] (a mismatch factor [-], ``dt_s`` [s], ...).

        Returns
        -------
        Scenario
            The base scenario with each varied key set to its value (a whole-number setting
            gets an int; an indexed key ``name[i]`` changes that entry of the list alone).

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
        x = draws(self.vary, self.design, self.n, self.seed)
        x.setflags(write=False)  # shared by every caller
        return x

    def draws(self) -> np.ndarray:
        """Return the design's draws, one row per draw and one column per varied key.

        Returns
        -------
        numpy.ndarray
            Shape (:attr:`n_draws`, ``len(vary)``), float64, read-only, each column in its
            setting's unit: a function of (design, n, seed, vary) alone, however the runs
            are chunked.
        """
        return self._draws

    # -- conversions -------------------------------------------------------------------------

    def to_dict(self) -> dict:
        """Return the study as plain data, the tables of its study file.

        Returns
        -------
        dict
            ``{"study": {...}, "vary": {key: table}}``, JSON- and TOML-ready, and exactly
            what :meth:`from_dict` takes back.  A grid axis is written as its ``values``;
            metrics and chunk_size are left out when None (TOML has no null).
        """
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
        """Return a hash of the study's declaration, the key a resumed study checks.

        Returns
        -------
        str
            SHA-256 (64 hex digits) of the canonical JSON of :meth:`to_dict`: equal for
            equal studies, different when any field differs (the order of the varied keys
            and of the overrides included).
        """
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
        """Build the study of a parsed study file.

        Parameters
        ----------
        data : mapping
            ``{"study": {...}, "vary": {key: {...}}}``: the ``[study]`` table (``case``,
            ``laws``, ``design`` and ``n`` required, but ``n`` for a grid, which defaults
            to the product of its axes; ``seed`` 0, ``overrides`` empty, ``metrics``,
            ``chunk_size``, ``name`` and ``description`` optional) and one
            :meth:`Vary.from_table <rrr_analysis.study.Vary.from_table>` table per varied
            key.

        Returns
        -------
        Study
            The study, checked.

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
        required = ["case", "laws", "design"]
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
                   seed=study.get("seed", 0), overrides=overrides, vary=vary,
                   metrics=study.get("metrics"), chunk_size=study.get("chunk_size"),
                   name=study.get("name", ""), description=study.get("description", ""))

    @classmethod
    def from_toml(cls, source) -> Study:
        """Read a study from a TOML file or text.

        Parameters
        ----------
        source : str or path-like
            A path to a ``.toml`` file (a ``Path``, or a string without a newline or an
            ``=``), or the TOML text itself (see :mod:`rrr_analysis.study.spec` for the tables).

        Returns
        -------
        Study
            The study, checked (:meth:`from_dict` of the parsed tables).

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
