"""Running a study: chunks of runs through :func:`~rrr_analysis.batch.simulate_batch`, in
this process or on Dask workers, each finished chunk saved at once (Parquet), the whole
assembled into the study's tables, summary, figures and page.

A chunk is the draws ``[start, stop)`` of one law: its rows are a function of the study
alone (the draws come from the study seed, and every run is computed exactly as
:func:`~rrr_analysis.simulation.simulate` computes it), so serial and Dask runs, on any
number of workers, give bitwise the same tables, and a chunk computed twice (a worker lost
and its task retried) is the same file.

The output folder::

    runs.parquet, runs.csv   one row per (draw, law)
    summary.json             per law: success rate, metric quantiles, boundaries, indices
    figures/                 PNG and SVG
    study.html               one self-contained page
    study.toml               the study as it ran
    chunks/                  one Parquet file per finished chunk, and study.json (the
                             study's fingerprint): what ``resume`` reuses

The tables, summary, figures and page replace the previous ones only when the study has
finished (:func:`~rrr_analysis.report.output.atomic_output`); ``chunks/`` fills as the
chunks finish, so that a study interrupted (Ctrl-C, SIGTERM, a lost machine) resumes with
``resume=True`` and computes only the chunks that are missing.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import _interrupt
from ..errors import ConfigError, OutputError, SimulationDivergedError
from ..results import check_plot_kind
from ..simulation import LIST_METRICS, METRICS

__all__ = ["run_study", "run_chunk", "StudyResult", "Chunk", "chunks", "metric_columns",
           "default_chunk_size", "check_study_size", "SWEEP_OUTPUTS", "CHUNKS_FOLDER"]

#: what a study writes in its output folder (besides ``chunks/``)
SWEEP_OUTPUTS = ("runs.parquet", "runs.csv", "summary.json", "figures", "study.html",
                 "study.toml")
#: the folder of the finished chunks, inside the output folder
CHUNKS_FOLDER = "chunks"
_MARKER = "study.json"
#: runs per chunk unless the study says: each chunk a few hundred milliseconds of work
#: (measured: a decoupled run about 6 ms in a batch, a multibody run about 40 ms)
_CHUNK_RUNS = {"decoupled": 100, "multibody": 20}


@dataclass(frozen=True)
class Chunk:
    """The draws ``[start, stop)`` of the law ``law`` (its index in the study's laws)."""

    law_index: int
    law: str
    start: int
    stop: int

    @property
    def name(self) -> str:
        """The chunk's file name (without ``.parquet``), unique within a study."""
        return f"chunk-{self.law_index:02d}-{self.start:08d}"


def default_chunk_size(study) -> int:
    """Draws per chunk: the study's ``chunk_size``, else by the base scenario's plant."""
    if study.chunk_size is not None:
        return int(study.chunk_size)
    return _CHUNK_RUNS.get(study.base_scenario().plant, 50)


def chunks(study) -> list[Chunk]:
    """Every chunk of the study, law by law, in draw order."""
    size, n = default_chunk_size(study), study.n_draws
    return [Chunk(i, law, a, min(a + size, n)) for i, law in enumerate(study.laws)
            for a in range(0, n, size)]


def metric_columns(study) -> list[str]:
    """The metric columns of the runs table: the study's metrics (default all of
    :data:`~rrr_analysis.simulation.METRICS`), the per-actuator ones as ``name_1..3``."""
    names = study.metrics if study.metrics is not None else METRICS
    return [c for m in names for c in ([f"{m}_{k}" for k in (1, 2, 3)]
                                       if m in LIST_METRICS else [m])]


def _metric_row(metrics: dict, columns) -> dict:
    flat = {}
    for name, value in metrics.items():
        if name in LIST_METRICS:
            flat.update({f"{name}_{k + 1}": float(v) for k, v in enumerate(value)})
        else:
            flat[name] = float("nan") if value is None else float(value)
    return {c: flat.get(c, float("nan")) for c in columns}


def _status(outcome) -> tuple[str, str]:
    if not isinstance(outcome, BaseException):
        return "ok", ""
    kind = "diverged" if isinstance(outcome, SimulationDivergedError) else "error"
    return kind, f"{type(outcome).__name__}: {outcome}"


def run_chunk(study, chunk: Chunk, rows: np.ndarray | None = None):
    """The rows of the runs table for one chunk, as a ``pyarrow.Table``.

    Every run of the chunk goes through :func:`~rrr_analysis.batch.simulate_batch` (in
    lockstep where the law has a compiled step).  A run whose draw is not a valid setting,
    that diverges or that raises is a row with its status and error; it never stops the
    chunk.

    Parameters
    ----------
    study : Study
    chunk : Chunk
    rows : ndarray, optional
        The chunk's draws (``study.draws()[chunk.start:chunk.stop]``; computed if left out).
    """
    import pyarrow as pa

    from ..batch import simulate_batch
    from ..simulation import simulate

    if rows is None:
        rows = study.draws()[chunk.start:chunk.stop]
    outcomes: list = [None] * len(rows)
    scenarios, where = [], []
    for j, row in enumerate(rows):
        try:
            scenarios.append(study.scenario(row))
            where.append(j)
        except (ConfigError, ValueError, TypeError) as exc:
            outcomes[j] = exc
    try:
        done = simulate_batch(scenarios, chunk.law, errors="return")
    except Exception:  # noqa: BLE001 - a failure outside any one run: find whose, run by run
        done = []
        for sc in scenarios:
            try:
                done.append(simulate(sc, chunk.law))
            except Exception as exc:  # noqa: BLE001 - recorded in the run's row
                done.append(exc)
    for j, outcome in zip(where, done, strict=True):
        outcomes[j] = outcome
    columns = metric_columns(study)
    table: dict = {"run_id": [], "law": []}
    table.update({k: [] for k in study.keys})
    table.update({"status": [], "error": []})
    table.update({c: [] for c in columns})
    nan = dict.fromkeys(columns, float("nan"))
    for j, (row, outcome) in enumerate(zip(rows, outcomes, strict=True)):
        table["run_id"].append(chunk.start + j)
        table["law"].append(chunk.law)
        for vary, value in zip(study.vary, row, strict=True):
            table[vary.key].append(int(value) if vary.integer else float(value))
        status, error = _status(outcome)
        table["status"].append(status)
        table["error"].append(error)
        values = _metric_row(outcome.metrics(), columns) if status == "ok" else nan
        for c in columns:
            table[c].append(values[c])
    return pa.table(table)


@dataclass
class StudyResult:
    """A finished study, as :func:`run_study` returns it: its runs table and summary.

    Parameters
    ----------
    study : Study
        The study that ran.
    runs : pandas.DataFrame
        The runs table, one row per (draw, law), law by law and draw by draw: ``run_id``
        (the draw's row in :meth:`Study.draws <rrr_analysis.Study.draws>`), ``law``, one
        column per varied key (its drawn value, in the setting's unit), ``status``
        (``"ok"``, ``"diverged"`` or ``"error"``), ``error`` (the exception's type and
        message, empty when ok) and one column per metric, units in the names
        (``rms_platform_error_mm``, ...; the per-actuator ones as ``name_1`` ..
        ``name_3``; NaN for a failed run or a metric that was None).
    summary : dict
        JSON-ready: ``study`` (:meth:`Study.to_dict <rrr_analysis.Study.to_dict>`),
        ``n_draws``, ``n_runs``, ``metric_columns`` and ``laws``: per law ``runs``,
        ``ok``, ``diverged``, ``error``, ``success_rate`` (ok / runs) and ``metrics``, per
        metric column the mean, std, min, quantiles ``q05`` .. ``q95``, max and count of
        its ok runs.  A grid study adds ``stability`` (the boundary between ok and failed
        runs along the last axis) and, with NONSYNC on motor-factor axes,
        ``analytic_boundary``; a Saltelli study adds ``sobol``, the first-order and total
        Sobol' indices of every metric.
    out : pathlib.Path or None
        The output folder the study was written to, None when kept in memory.
    chunks_run : int, optional
        Chunks this call computed.  Default 0.
    chunks_reused : int, optional
        Chunks found done in ``out/chunks`` and reused (``resume=True``).  Default 0.
    elapsed_s : float, optional
        Wall-clock time of the call [s].  Default 0.
    files : list of str, optional
        Names of the outputs written in ``out`` (``runs.parquet``, ``summary.json``,
        ``figures``, ...); empty when kept in memory (default).

    Examples
    --------
    >>> import rrr_analysis as rrr
    >>> study = rrr.Study.from_dict({
    ...     "study": {"case": "4", "laws": ["SYNC2"], "design": "grid",
    ...               "overrides": {"duration_s": 1.0}},
    ...     "vary": {"mismatch.Kb": {"values": [0.98, 1.0, 1.02]}}})
    >>> res = rrr.run_study(study, workers=0, progress=False)
    >>> res.chunks_run, res.chunks_reused, res.out
    (1, 0, None)
    >>> law = res.summary["laws"]["SYNC2"]
    >>> law["runs"], law["success_rate"]
    (3, 1.0)
    >>> df = res.to_pandas()
    >>> df[["mismatch.Kb", "status", "rms_platform_error_mm"]].round(3).values.tolist()
    [[0.98, 'ok', 19.995], [1.0, 'ok', 21.037], [1.02, 'ok', 22.792]]
    """

    study: object
    runs: object  # pandas.DataFrame
    summary: dict
    out: Path | None
    chunks_run: int = 0
    chunks_reused: int = 0
    elapsed_s: float = 0.0
    files: list = field(default_factory=list)

    def to_pandas(self):
        """Return the runs table, one row per (draw, law) run, as a pandas DataFrame.

        A copy: changing it leaves this result alone.

        Returns
        -------
        pandas.DataFrame
            The table of :attr:`runs`, as written to ``runs.parquet``/``runs.csv``.
        """
        return self.runs.copy()

    #: what :meth:`plot` draws (the study's own figures, as ``rrr-sweep`` writes them)
    PLOT_KINDS = ("distributions", "stability", "sobol")

    def plot(self, kind="distributions", law=None):
        """Draw one of the study's figures.

        Parameters
        ----------
        kind : {"distributions", "stability", "sobol"}, optional
            ``"distributions"`` (default): the distributions of the key metrics per law;
            ``"stability"``: a grid study's status map and boundary of ``law``;
            ``"sobol"``: a Saltelli study's first-order and total Sobol indices of ``law``.
        law : str, optional
            The law of ``"stability"`` and ``"sobol"`` (default: the study's first).

        Returns
        -------
        matplotlib.figure.Figure
            A figure outside pyplot (save it with ``fig.savefig``).

        Raises
        ------
        ValueError
            For an unknown kind or law, or a kind the study has nothing to draw for (a
            stability map of a study that is not a grid, Sobol indices of one that is not
            a Saltelli design).
        """
        from .figures import fig_distributions, fig_sobol, fig_stability

        check_plot_kind(kind, self.PLOT_KINDS)
        law = self.study.laws[0] if law is None else law
        if law not in self.study.laws:
            raise ValueError(f"law {law!r}: not a law of this study "
                             f"({', '.join(self.study.laws)})")
        if kind == "distributions":
            fig = fig_distributions(self.study, self.runs, self.summary)
        elif kind == "stability":
            fig = fig_stability(self.study, self.runs, self.summary, law)
        else:
            fig = fig_sobol(self.study, self.summary, law)
        if fig is None:
            need = {"stability": "a grid design", "sobol": "a saltelli design"}.get(kind, "runs")
            raise ValueError(f"plot kind {kind!r}: this study ({self.study.design} design) "
                             f"has nothing to draw; it needs {need}")
        return fig


def run_study(study, client=None, out=None, *, workers=None, scheduler=None, resume=False,
              progress=True) -> StudyResult:
    """Run a study: every (draw, law), in chunks, on Dask or in this process.

    Each chunk of draws of one law goes through :func:`rrr_analysis.simulate_batch`; a run
    that diverges or fails is a row with its status, never an error of the study.  The
    draws come from the study seed and every run is computed as
    :func:`rrr_analysis.simulate` computes it, so serial and Dask runs, on any number of
    workers, give bitwise the same table.  With ``out``, every finished chunk is saved at
    once (Parquet, in ``out/chunks``), and the tables, summary, figures and page are
    written when the study has finished.

    Parameters
    ----------
    study : Study, str or Path
        The study, or its TOML file (:meth:`Study.from_toml <rrr_analysis.Study.from_toml>`).
    client : dask.distributed.Client, optional
        Run on this client's cluster.  At most one of ``client``, ``workers`` and
        ``scheduler``; with none of them, a ``LocalCluster`` with one worker per core.
    out : str or Path, optional
        The output folder (``runs.parquet``, ``runs.csv``, ``summary.json``,
        ``figures/``, ``study.html``, ``study.toml``, ``chunks/``); None (default) keeps
        everything in memory.
    workers : int, optional
        Without a client or scheduler: 0 runs every chunk here, one after the other; N
        starts a ``LocalCluster`` of N single-threaded worker processes (default: one per
        core this process may use; at most 4 per core).  CasADi's solvers are not
        thread-safe, hence processes.
    scheduler : str, optional
        The address of a running Dask scheduler (``tcp://host:8786``).
    resume : bool, optional
        Reuse the chunks already in ``out/chunks`` (of this very study: its fingerprint
        is checked) and compute only the missing ones.  Default False.
    progress : bool, optional
        Show a progress bar over the runs (tqdm, on standard error).  Default True.

    Returns
    -------
    StudyResult
        The runs table, the summary, and what was computed, reused and written.

    Raises
    ------
    ConfigError
        For a bad study, or options that contradict each other.
    OutputError
        When ``out`` cannot be written, holds the chunks of another study (or of this one
        without ``resume``), or holds a file of the user's where an output goes.
    RunTooLargeError
        When the study's draws and runs table would not fit in memory (checked before any
        run).

    Examples
    --------
    A tiny Latin-hypercube study of case 4 over the true back-EMF constant, run serially
    in this process (``workers=0``, no cluster):

    >>> import rrr_analysis as rrr
    >>> study = rrr.Study.from_toml('''
    ... [study]
    ... case = "4"
    ... laws = ["NONSYNC", "SYNC2"]
    ... design = "lhs"
    ... n = 4
    ... metrics = ["rms_platform_error_mm", "max_voltage_V"]
    ... [study.overrides]
    ... duration_s = 1.0
    ... [vary."mismatch.Kb"]
    ... distribution = "uniform"
    ... low = 0.98
    ... high = 1.02
    ... ''')
    >>> res = rrr.run_study(study, workers=0, progress=False)
    >>> list(res.runs.columns)
    ['run_id', 'law', 'mismatch.Kb', 'status', 'error', 'rms_platform_error_mm', 'max_voltage_V']
    >>> res.runs.groupby("law")["rms_platform_error_mm"].median().round(3).to_dict()
    {'NONSYNC': 21.262, 'SYNC2': 21.093}

    On a cluster, and saved as it goes (resumable after an interruption):

    >>> res = rrr.run_study(study, out="reports/mc")  # doctest: +SKIP
    >>> res = rrr.run_study(study, out="reports/mc", resume=True)  # doctest: +SKIP
    """

    from .spec import Study

    t0 = time.perf_counter()
    if not isinstance(study, Study):
        study = Study.from_toml(study)
    chosen = [name for name, v in (("client", client), ("workers", workers),
                                   ("scheduler", scheduler)) if v is not None]
    if len(chosen) > 1:
        raise ConfigError(f"{' and '.join(chosen)}: give at most one of client, workers and "
                          "scheduler")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)
                                or workers < 0):
        raise ConfigError(f"workers = {workers!r}: expected a whole number >= 0 (0: run here)")
    if workers is not None and workers > MAX_WORKERS_PER_CORE * _cores():
        raise ConfigError(f"workers = {workers}: more than {MAX_WORKERS_PER_CORE} worker "
                          f"processes per core of this machine ({_cores()} cores); for more, "
                          "start a cluster and give its scheduler")
    if resume and out is None:
        raise ConfigError("resume: needs the output folder (out) that holds the chunks")
    check_study_size(study)
    if out is not None:  # a file of the user's under an output's name: refused now
        from ..report.output import check_entries

        check_entries(out, "rrr-sweep", SWEEP_OUTPUTS)
    every = chunks(study)
    store = _ChunkStore(out, study, resume) if out is not None else None
    done = store.done() if store is not None else {}
    todo = [c for c in every if c.name not in done]
    tables = dict(done)
    bar = _progress(progress, study, every, done)
    try:
        for chunk, table in _execute(study, todo, client, workers, scheduler):
            if store is not None:
                store.save(chunk, table)
            tables[chunk.name] = table
            bar.update(table.num_rows)
    except BaseException as exc:
        if store is not None:
            store.stopped(exc)  # says what is kept; removes what this call made and holds nothing
        raise
    finally:
        bar.close()
    runs = _assemble(every, tables)
    from .summary import summarize

    summary = summarize(study, runs)
    result = StudyResult(study, runs, summary, None if out is None else Path(out),
                         chunks_run=len(todo), chunks_reused=len(every) - len(todo))
    if out is not None:
        result.files = _write_outputs(study, runs, summary, Path(out))
    result.elapsed_s = time.perf_counter() - t0
    return result


#: a local cluster of more worker processes per core than this is refused (a typo, such as
#: --workers 1000, would start a thousand processes)
MAX_WORKERS_PER_CORE = 4
#: memory per row of the runs table beside its metric and varied columns (law, status,
#: error, index), bytes: a generous bound, with Arrow's and pandas's copies
_ROW_BYTES = 400


def _cores() -> int:
    return len(os.sched_getaffinity(0))


def check_study_size(study) -> None:
    """Refuse, before any work, a study whose draws and runs table would not fit in memory.

    Raises
    ------
    RunTooLargeError
        Naming the study's size and the memory it would need.
    """
    from .._memory import check_memory

    n_runs = study.n_draws * len(study.laws)
    columns = len(study.keys) + len(metric_columns(study))
    need = study.n_draws * len(study.keys) * 8 * 3 + n_runs * (columns * 8 * 3 + _ROW_BYTES)
    check_memory(need, f"the study: {study.n_draws:,} draws x {len(study.laws)} laws = "
                       f"{n_runs:,} runs, its draws and its table of {columns} columns")


def _progress(enabled, study, every, done):
    from tqdm import tqdm

    total = sum(c.stop - c.start for c in every)
    bar = tqdm(total=total, unit="run", disable=not enabled, desc=study.name or "study",
               leave=False)
    bar.update(sum(t.num_rows for t in done.values()))
    return bar


def _execute(study, todo, client, workers, scheduler):
    """Yield (chunk, table) as the chunks finish: here, or on a Dask cluster."""
    if not todo:
        return
    draws = study.draws()
    if client is None and scheduler is None and workers == 0:
        for chunk in todo:
            _interrupt.check()
            yield chunk, run_chunk(study, chunk, draws[chunk.start:chunk.stop])
        return
    with _client(client, workers, scheduler) as c:
        from distributed import as_completed

        with _interrupt.held():  # cut, a broadcast leaves the scheduler's tasks failing
            remote = c.scatter(study, broadcast=True)  # sent once to every worker
        futures = {c.submit(run_chunk, remote, chunk, draws[chunk.start:chunk.stop],
                            key=f"rrr-{study.fingerprint()[:12]}-{chunk.name}",
                            pure=False): chunk for chunk in todo}
        try:
            for future in as_completed(futures):
                _interrupt.check()
                yield futures[future], future.result()
                future.release()
        finally:
            for future in futures:
                future.cancel()


@contextlib.contextmanager
def _client(client, workers, scheduler):
    """The client to run on: the given one, one of a running scheduler, or one of a new
    ``LocalCluster`` (closed afterwards)."""
    if client is not None:
        yield client
        return
    from distributed import Client, LocalCluster

    if scheduler is not None:
        with _connect(scheduler) as c:
            yield c
        return
    n = workers if workers is not None else _cores()
    stack = contextlib.ExitStack()
    try:
        with _interrupt.held():  # a Ctrl-C while the processes start comes once they have
            # no dashboard port to collide with another cluster's; Dask's own log lines (a
            # worker lost at Ctrl-C, a heartbeat missed) are not the study's: what fails
            # reaches us as the task's exception
            cluster = stack.enter_context(LocalCluster(
                n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0",
                silence_logs=logging.CRITICAL))
            client = stack.enter_context(Client(cluster))
        yield client
    finally:
        with _interrupt.held():  # closed whole, even on a second Ctrl-C
            stack.close()


#: how long a scheduler has to answer, s (Dask's own timeout), and the margin after it
#: before the connection is given up (a server that answers nothing), s
CONNECT_TIMEOUT_S, CONNECT_MARGIN_S = 15, 5


def _connect(address):
    """A client of the scheduler at ``address``, or a ConfigError saying why not: the
    connection is made in a thread with a deadline, since a server that is not a Dask
    scheduler may accept the connection and never answer (or answer garbage)."""
    import threading

    from distributed import Client

    box: dict = {}

    def connect():
        try:
            box["client"] = Client(address, timeout=f"{CONNECT_TIMEOUT_S}s")
        except Exception as exc:  # noqa: BLE001 - any failure: reported as the reason
            box["error"] = exc

    thread = threading.Thread(target=connect, name="rrr-sweep-connect", daemon=True)
    thread.start()
    thread.join(CONNECT_TIMEOUT_S + CONNECT_MARGIN_S)
    if thread.is_alive():
        raise ConfigError(f"scheduler = {address!r}: no Dask scheduler answered within "
                          f"{CONNECT_TIMEOUT_S + CONNECT_MARGIN_S:g} s (is it the address of "
                          "one?)")
    if "error" in box:
        exc = box["error"]
        reason = str(exc).splitlines()[0][:160] if str(exc) else type(exc).__name__
        raise ConfigError(f"scheduler = {address!r}: cannot connect to a Dask scheduler "
                          f"there ({type(exc).__name__}: {reason})")
    return box["client"]


def _assemble(every, tables):
    """The runs table: every chunk in order (law by law, draw by draw)."""
    import pyarrow as pa

    table = pa.concat_tables([tables[c.name] for c in every])
    return table.to_pandas()


def _write_outputs(study, runs, summary, out: Path) -> list[str]:
    """Write the tables, summary, figures, page and declaration, replacing the previous
    ones of this command only (never a user's file)."""
    import tomli_w

    from ..jsonio import jsonable
    from ..report.output import atomic_output
    from .figures import write_figures
    from .html import write_html

    with atomic_output(out, "rrr-sweep", names=SWEEP_OUTPUTS) as tmp:
        runs.to_parquet(tmp / "runs.parquet", index=False)
        runs.to_csv(tmp / "runs.csv", index=False)
        (tmp / "summary.json").write_text(
            json.dumps(jsonable(summary), indent=1, allow_nan=False) + "\n", encoding="utf-8")
        (tmp / "study.toml").write_text(tomli_w.dumps(study.to_dict()), encoding="utf-8")
        (tmp / "figures").mkdir()
        figures = write_figures(study, runs, summary, tmp / "figures")
        write_html(study, runs, summary, [tmp / "figures" / f for f in figures],
                   tmp / "study.html")
        written = sorted(p.name for p in tmp.iterdir())
    return written


class _ChunkStore:
    """``out/chunks``: one Parquet file per finished chunk, and the study's fingerprint.

    A chunk is written to a hidden part file and renamed into place, so a file there is
    always whole; an interrupted write leaves no part file behind."""

    def __init__(self, out, study, resume):
        from ..report.output import check_output_folder

        self.out = check_output_folder(out)
        self.folder = self.out / CHUNKS_FOLDER
        self.study = study
        self.created: list[Path] = []  # the folders this run made (out, chunks)
        marker = self.folder / _MARKER
        fingerprint = study.fingerprint()
        if self.folder.exists():
            if not marker.is_file():
                raise OutputError(f"--out {str(out)!r}: {str(self.folder)!r} exists and is not "
                                  "a study's chunk folder (it was left untouched); choose "
                                  "another --out")
            try:
                saved = json.loads(marker.read_text(encoding="utf-8"))["fingerprint"]
            except (OSError, ValueError, KeyError, TypeError):
                raise OutputError(f"{str(marker)!r}: unreadable; remove {str(self.folder)!r} "
                                  "to start the study over") from None
            if saved != fingerprint:
                raise OutputError(f"--out {str(out)!r}: its chunks are of another study (or of "
                                  "this one before an edit); choose another --out, or remove "
                                  f"{str(self.folder)!r} to start over")
            if not resume:
                n = len(self._files())
                raise OutputError(f"--out {str(out)!r}: holds this study's chunks ({n} of "
                                  f"{len(chunks(study))} done); pass --resume to reuse them and "
                                  "compute only the missing ones, or choose another --out")
        elif resume:
            raise OutputError(f"--resume: {str(self.folder)!r} does not exist: nothing to "
                              "resume (run without --resume to start)")
        else:
            self.created = _missing_folders(self.folder)
            self.folder.mkdir(parents=True, exist_ok=False)
            mask = os.umask(0)
            os.umask(mask)
            for folder in self.created:  # mkdir's mode is the umask's already; said here
                os.chmod(folder, 0o777 & ~mask)
            text = json.dumps({"fingerprint": fingerprint, "study": study.to_dict()},
                              indent=1, default=str) + "\n"
            part = self.folder / f".part-{_MARKER}"
            part.write_text(text, encoding="utf-8")
            part.replace(marker)

    def _files(self):
        return sorted(self.folder.glob("chunk-*.parquet"))

    def stopped(self, exc):
        """A run of the study stopped by ``exc``: the folders this call made are removed if
        no chunk was saved in them; otherwise they stay, for ``resume``, and ``exc`` says
        so (``output_note``, the line the command prints)."""
        n = len(self._files())
        if n == 0 and self.created:
            for folder in reversed(self.created):
                shutil.rmtree(folder, ignore_errors=True)
            return
        with contextlib.suppress(AttributeError, TypeError):
            exc.output_note = (f"{n} finished chunks of {len(chunks(self.study))} are kept in "
                               f"{str(self.folder)!r}: rerun with --resume to finish the "
                               "study; its earlier outputs are as they were")

    def done(self) -> dict:
        """The chunks already saved that belong to the study's chunking, by name."""
        import pyarrow.parquet as pq

        names = {c.name: c for c in chunks(self.study)}
        out = {}
        for path in self._files():
            name = path.name[:-len(".parquet")]
            chunk = names.get(name)
            if chunk is None:
                continue
            try:
                table = pq.read_table(path)
            except (OSError, ValueError):  # damaged: computed again
                continue
            if table.num_rows == chunk.stop - chunk.start:
                out[name] = table
        return out

    def save(self, chunk, table):
        import pyarrow.parquet as pq

        part = self.folder / f".part-{chunk.name}.parquet"
        try:
            pq.write_table(table, part)
            part.replace(self.folder / f"{chunk.name}.parquet")
        finally:
            with contextlib.suppress(FileNotFoundError):
                part.unlink()


def _missing_folders(folder: Path) -> list[Path]:
    """``folder`` and those of its parents that do not exist yet, outermost first."""
    missing = []
    while not folder.exists():
        missing.append(folder)
        if folder.parent == folder:
            break
        folder = folder.parent
    return missing[::-1]
