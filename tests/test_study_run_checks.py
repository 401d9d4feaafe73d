"""Running a study, piece by piece: the rows of a chunk against the runs computed here, the
chunks folder as files read back with pyarrow and json, the outputs as written, the
figures as drawn, and the connection to a scheduler against real servers started here (a
Dask scheduler in this process, a socket that never answers, a port nobody listens on)."""

from __future__ import annotations

import contextlib
import json
import locale
import logging
import math
import os
import socket
import sys
import threading
import time

import numpy as np
import pytest

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

pytest.importorskip("distributed")
pd = pytest.importorskip("pandas")
pa = pytest.importorskip("pyarrow")
pq = pytest.importorskip("pyarrow.parquet")

import rrr_analysis as rrr  # noqa: E402
from rrr_analysis.errors import (  # noqa: E402
    ConfigError,
    OutputError,
    RunTooLargeError,
    SimulationDivergedError,
)
from rrr_analysis.simulation import LIST_METRICS, METRICS  # noqa: E402
from rrr_analysis.study import Study, run_study  # noqa: E402
from rrr_analysis.study import run as run_module  # noqa: E402
from rrr_analysis.study.run import (  # noqa: E402
    CHUNKS_FOLDER,
    SWEEP_OUTPUTS,
    Chunk,
    StudyResult,
    _ChunkStore,
    _connect,
    _missing_folders,
    _progress,
    chunks,
    default_chunk_size,
    metric_columns,
    run_chunk,
)

#: six draws of the true back-EMF constant, three per chunk: the first chunk of each law
#: holds two runs that stay and one that diverges (Kb down to 0.8 diverges within 1 s)
TINY = """
[study]
name = "tiny"
case = "4"
laws = ["NONSYNC", "SYNC2"]
design = "random"
n = 6
seed = 5
chunk_size = 3
metrics = ["rms_platform_error_mm", "rms_tracking_error_rad", "time_to_band_s"]
[study.overrides]
duration_s = 1.0
[vary."mismatch.Kb"]
distribution = "uniform"
low = 0.80
high = 1.03
"""

GRID = """
[study]
case = "4"
laws = ["NONSYNC", "SYNC2"]
design = "grid"
metrics = ["rms_platform_error_mm"]
[study.overrides]
duration_s = 1.0
[vary."mismatch.Kb"]
values = [0.8, 0.9, 0.95, 1.0]
"""

SALTELLI = """
[study]
case = "4"
laws = ["NONSYNC", "SYNC2"]
design = "saltelli"
n = 8
metrics = ["rms_platform_error_mm"]
[study.overrides]
duration_s = 0.5
[vary."mismatch.Kb"]
distribution = "uniform"
low = 0.99
high = 1.03
[vary."mismatch.J"]
distribution = "uniform"
low = 0.9
high = 1.1
"""

COLUMNS = ["rms_platform_error_mm", "rms_tracking_error_rad_1", "rms_tracking_error_rad_2",
           "rms_tracking_error_rad_3", "time_to_band_s"]


@pytest.fixture
def tiny():
    return Study.from_toml(TINY)


def _by_hand(study, row, law):
    """The row of the runs table for one draw, from ``simulate`` and the metrics here."""
    try:
        sc = study.scenario(row)
    except ConfigError as exc:
        return "error", f"ConfigError: {exc}", dict.fromkeys(COLUMNS, math.nan)
    try:
        m = rrr.simulate(sc, law).metrics()
    except SimulationDivergedError as exc:
        return "diverged", f"SimulationDivergedError: {exc}", dict.fromkeys(COLUMNS, math.nan)
    values = {"rms_platform_error_mm": m["rms_platform_error_mm"],
              "time_to_band_s": math.nan if m["time_to_band_s"] is None
              else m["time_to_band_s"]}
    values.update({f"rms_tracking_error_rad_{k + 1}": v
                   for k, v in enumerate(m["rms_tracking_error_rad"])})
    return "ok", "", values


def _same(a, b):
    return (math.isnan(a) and math.isnan(b)) if (math.isnan(a) or math.isnan(b)) else a == b


def _check_rows(study, table, chunk, rows):
    assert table.column_names == ["run_id", "law", "mismatch.Kb", "status", "error", *COLUMNS]
    for c in COLUMNS:  # a failed run's metrics are NaN, never nulls
        assert table.column(c).type == pa.float64() and table.column(c).null_count == 0
    got = table.to_pylist()
    assert len(got) == len(rows)
    for j, (row, rec) in enumerate(zip(rows, got, strict=True)):
        assert rec["run_id"] == chunk.start + j and rec["law"] == chunk.law
        assert rec["mismatch.Kb"] == float(row[0])
        status, error, values = _by_hand(study, row, chunk.law)
        assert (rec["status"], rec["error"]) == (status, error)
        assert all(_same(rec[c], values[c]) for c in COLUMNS), (rec, values)
    return [r["status"] for r in got]


# ---------------------------------------------------------------- chunks and their rows

def test_chunks_cover_every_draw_of_every_law_in_order(tiny):
    assert chunks(tiny) == [Chunk(0, "NONSYNC", 0, 3), Chunk(0, "NONSYNC", 3, 6),
                            Chunk(1, "SYNC2", 0, 3), Chunk(1, "SYNC2", 3, 6)]
    odd = Study.from_toml(TINY.replace("n = 6", "n = 7"))
    assert [(c.start, c.stop) for c in chunks(odd)] == [(0, 3), (3, 6), (6, 7)] * 2
    assert Chunk(1, "SYNC2", 3, 6).name == "chunk-01-00000003"
    assert Chunk(12, "SYNC2", 123456789, 123456790).name == "chunk-12-123456789"


def test_the_default_chunk_size_follows_the_plant():
    base = TINY.replace("chunk_size = 3\n", "")
    decoupled = Study.from_toml(base)
    assert decoupled.base_scenario().plant == "decoupled"
    assert default_chunk_size(decoupled) == 100
    assert default_chunk_size(Study.from_toml(TINY)) == 3
    multibody = Study.from_toml(base.replace("duration_s = 1.0", 'duration_s = 1.0\nplant = '
                                             '"multibody"'))
    assert multibody.base_scenario().plant == "multibody"
    assert default_chunk_size(multibody) == 20


def test_metric_columns_spell_out_the_per_actuator_metrics(tiny):
    assert metric_columns(tiny) == COLUMNS
    every = Study.from_toml(TINY.replace(
        'metrics = ["rms_platform_error_mm", "rms_tracking_error_rad", "time_to_band_s"]\n',
        ""))
    want = []
    for m in METRICS:
        want += [f"{m}_{k}" for k in (1, 2, 3)] if m in LIST_METRICS else [m]
    assert metric_columns(every) == want


def test_a_chunk_s_rows_are_the_runs_simulate_gives(tiny):
    draws = tiny.draws()
    first, second = chunks(tiny)[2], chunks(tiny)[1]  # SYNC2 0..3, NONSYNC 3..6
    statuses = _check_rows(tiny, run_chunk(tiny, first), first, draws[0:3])
    assert statuses == ["ok", "ok", "diverged"]
    statuses = _check_rows(tiny, run_chunk(tiny, second), second, draws[3:6])
    assert statuses == ["diverged"] * 3
    given = draws[[1, 0, 2]]  # the rows given are the ones run
    _check_rows(tiny, run_chunk(tiny, first, given), first, given)


def test_a_draw_that_is_no_valid_setting_is_its_own_row_among_the_runs():
    study = Study.from_toml(TINY.replace("low = 0.80", "low = 0.97") + (
        '[vary."mismatch.J"]\ndistribution = "uniform"\nlow = -1.0\nhigh = 1.2\n'))
    draws = study.draws()[0:3]
    bad = [j for j, row in enumerate(draws) if row[1] <= 0]
    assert 0 < len(bad) < 3 and bad != [2], draws  # a valid draw after an invalid one
    chunk = chunks(study)[0]
    table = run_chunk(study, chunk)
    assert table.column_names[:4] == ["run_id", "law", "mismatch.Kb", "mismatch.J"]
    got = table.to_pylist()
    for j, row in enumerate(draws):
        status, error, values = _by_hand_j(study, row, chunk.law)
        assert (got[j]["status"], got[j]["error"]) == (status, error)
        assert got[j]["mismatch.J"] == float(row[1])
        assert _same(got[j]["rms_platform_error_mm"], values)
    assert [got[j]["status"] for j in bad] == ["error"] * len(bad)
    assert all("mismatch.J" in got[j]["error"] for j in bad)


def _by_hand_j(study, row, law):
    try:
        sc = study.scenario(row)
    except ConfigError as exc:
        return "error", f"ConfigError: {exc}", math.nan
    try:
        return "ok", "", rrr.simulate(sc, law).metrics()["rms_platform_error_mm"]
    except SimulationDivergedError as exc:
        return "diverged", f"SimulationDivergedError: {exc}", math.nan


def test_a_whole_number_setting_is_an_integer_column():
    study = Study.from_toml(TINY.replace("duration_s = 1.0", "duration_s = 0.2").replace(
        '[vary."mismatch.Kb"]\ndistribution = "uniform"\nlow = 0.80\nhigh = 1.03\n',
        '[vary.seed]\ndistribution = "integers"\nlow = 0\nhigh = 1000\n'))
    chunk = chunks(study)[0]
    table = run_chunk(study, chunk)
    assert table.column("seed").type == pa.int64()
    assert table.column("seed").to_pylist() == [int(v) for v in study.draws()[0:3, 0]]


def test_a_chunk_runs_as_one_batch_and_not_again_one_by_one(tiny, monkeypatch):
    from rrr_analysis import batch, simulation

    real, calls, single = batch.simulate_batch, [], []

    def spy(*args, **kwargs):
        calls.append((args, kwargs))
        return real(*args, **kwargs)

    monkeypatch.setattr(batch, "simulate_batch", spy)
    monkeypatch.setattr(simulation, "simulate", lambda *a, **k: single.append(a))
    chunk = chunks(tiny)[0]  # ok, ok, diverged: the batch returns the divergence
    table = run_chunk(tiny, chunk)
    assert single == [] and len(calls) == 1
    (scenarios, law), kwargs = calls[0]
    assert law == "NONSYNC" and kwargs == {"errors": "return"}
    assert scenarios == [tiny.scenario(row) for row in tiny.draws()[0:3]]
    assert table.column("status").to_pylist() == ["ok", "ok", "diverged"]


def test_a_batch_that_fails_as_a_whole_is_run_again_run_by_run(tiny, monkeypatch):
    from rrr_analysis import batch

    def broken(*args, **kwargs):
        raise RuntimeError("a failure of the batch itself")

    monkeypatch.setattr(batch, "simulate_batch", broken)
    chunk = chunks(tiny)[0]
    _check_rows(tiny, run_chunk(tiny, chunk), chunk, tiny.draws()[0:3])


# ---------------------------------------------------------------- the progress bar

def test_the_progress_bar_counts_runs_and_starts_at_those_reused(tiny):
    every = chunks(tiny)
    done = {every[1].name: pa.table({"run_id": [3, 4, 5]})}
    bar = _progress(True, tiny, every, done)
    try:
        assert (bar.total, bar.n, bar.unit, bar.desc) == (12, 3, "run", "tiny")
        assert not bar.disable and bar.leave is False
    finally:
        bar.close()
    nameless = Study.from_toml(TINY.replace('name = "tiny"\n', ""))
    bar = _progress(True, nameless, chunks(nameless), {})
    try:
        assert (bar.total, bar.n, bar.desc) == (12, 0, "study")
    finally:
        bar.close()
    bar = _progress(False, tiny, every, done)
    try:
        assert bar.disable
    finally:
        bar.close()


# ---------------------------------------------------------------- the chunks folder

def _rows(n):
    return pa.table({"run_id": list(range(n)), "x": [0.5] * n})


def test_a_new_chunks_folder_holds_the_study_s_fingerprint(tiny, tmp_path):
    out = tmp_path / "a" / "out"
    old = os.umask(0o027)
    try:
        store = _ChunkStore(out, tiny, resume=False)
    finally:
        os.umask(old)
    folder = out / CHUNKS_FOLDER
    assert store.folder == folder and store.created == [tmp_path / "a", out, folder]
    assert sorted(p.name for p in folder.iterdir()) == ["study.json"]
    text = (folder / "study.json").read_text(encoding="utf-8")
    data = json.loads(text)
    assert data == {"fingerprint": tiny.fingerprint(),
                    "study": json.loads(json.dumps(tiny.to_dict()))}
    assert text == json.dumps(data, indent=1) + "\n"  # one key a line, as the outputs
    for f in store.created:  # the folders it made: the mode of the umask
        assert os.stat(f).st_mode & 0o7777 == 0o750


def test_missing_folders_are_listed_outermost_first(tmp_path):
    deep = tmp_path / "a" / "b" / "c"
    assert _missing_folders(deep) == [tmp_path / "a", tmp_path / "a" / "b", deep]
    assert _missing_folders(tmp_path) == []


def test_a_saved_chunk_is_the_table_and_leaves_no_part_file(tiny, tmp_path):
    store = _ChunkStore(tmp_path / "out", tiny, resume=False)
    chunk = chunks(tiny)[3]
    store.save(chunk, _rows(3))
    path = store.folder / "chunk-01-00000003.parquet"
    assert pq.read_table(path).equals(_rows(3))
    assert sorted(p.name for p in store.folder.iterdir()) == [path.name, "study.json"]
    (store.folder / "chunk-01-00000000.parquet").mkdir()  # no file can go there
    with pytest.raises(OSError):
        store.save(chunks(tiny)[2], _rows(3))
    assert not list(store.folder.glob(".part-*"))


def test_done_reuses_the_whole_chunks_of_this_chunking_only(tiny, tmp_path):
    out = tmp_path / "out"
    _ChunkStore(out, tiny, resume=False)
    folder = out / CHUNKS_FOLDER
    pq.write_table(_rows(3), folder / "chunk-00-00000000.parquet")  # whole
    pq.write_table(_rows(3), folder / "chunk-00-00000001.parquet")  # not of this chunking
    (folder / "chunk-00-00000003.parquet").write_bytes(b"PAR1 damaged")  # cut short
    pq.write_table(_rows(2), folder / "chunk-01-00000000.parquet")  # a row short
    pq.write_table(_rows(3), folder / "chunk-01-00000003.parquet")  # whole
    done = _ChunkStore(out, tiny, resume=True).done()
    assert sorted(done) == ["chunk-00-00000000", "chunk-01-00000003"]
    assert all(t.equals(_rows(3)) for t in done.values())


def test_a_chunks_folder_that_is_not_a_study_s_is_refused_and_untouched(tiny, tmp_path):
    out = tmp_path / "out"
    (out / "chunks").mkdir(parents=True)
    (out / "chunks" / "notes.txt").write_text("mine")
    with pytest.raises(OutputError) as info:
        _ChunkStore(out, tiny, resume=False)
    assert str(info.value) == (f"--out {str(out)!r}: {str(out / 'chunks')!r} exists and is "
                               "not a study's chunk folder (it was left untouched); choose "
                               "another --out")
    assert sorted(p.name for p in (out / "chunks").iterdir()) == ["notes.txt"]


@pytest.mark.parametrize("text", ["{not json", '{"study": {}}', "[1, 2]", "\xff\xfe"])
def test_an_unreadable_fingerprint_is_refused(tiny, tmp_path, text):
    out = tmp_path / "out"
    _ChunkStore(out, tiny, resume=False)
    marker = out / CHUNKS_FOLDER / "study.json"
    marker.write_bytes(text.encode("latin-1"))
    with pytest.raises(OutputError) as info:
        _ChunkStore(out, tiny, resume=True)
    assert str(info.value) == (f"{str(marker)!r}: unreadable; remove "
                               f"{str(out / CHUNKS_FOLDER)!r} to start the study over")
    assert info.value.__cause__ is None and info.value.__suppress_context__


def test_the_chunks_of_another_study_are_refused(tiny, tmp_path):
    out = tmp_path / "out"
    _ChunkStore(out, Study.from_toml(TINY.replace("seed = 5", "seed = 6")), resume=False)
    for resume in (True, False):
        with pytest.raises(OutputError) as info:
            _ChunkStore(out, tiny, resume=resume)
        assert str(info.value) == (
            f"--out {str(out)!r}: its chunks are of another study (or of this one before an "
            f"edit); choose another --out, or remove {str(out / CHUNKS_FOLDER)!r} to start "
            "over")


def test_this_study_s_chunks_are_reused_only_on_resume(tiny, tmp_path):
    out = tmp_path / "out"
    store = _ChunkStore(out, tiny, resume=False)
    store.save(chunks(tiny)[0], _rows(3))
    store.save(chunks(tiny)[3], _rows(3))
    with pytest.raises(OutputError) as info:
        _ChunkStore(out, tiny, resume=False)
    assert str(info.value) == (f"--out {str(out)!r}: holds this study's chunks (2 of 4 done); "
                               "pass --resume to reuse them and compute only the missing "
                               "ones, or choose another --out")
    again = _ChunkStore(out, tiny, resume=True)
    assert again.created == [] and sorted(again.done()) == ["chunk-00-00000000",
                                                            "chunk-01-00000003"]


def test_resume_without_a_chunks_folder_is_refused(tiny, tmp_path):
    with pytest.raises(OutputError) as info:
        _ChunkStore(tmp_path / "out", tiny, resume=True)
    assert str(info.value) == (f"--resume: {str(tmp_path / 'out' / CHUNKS_FOLDER)!r} does not "
                               "exist: nothing to resume (run without --resume to start)")
    assert not (tmp_path / "out").exists()


def _note(n, folder):
    return (f"{n} finished chunks of 4 are kept in {str(folder)!r}: rerun with --resume to "
            "finish the study; its earlier outputs are as they were")


def test_a_stopped_store_removes_the_folders_it_made_when_nothing_was_saved(tiny, tmp_path):
    out = tmp_path / "new" / "out"
    store = _ChunkStore(out, tiny, resume=False)
    exc = RuntimeError("stop")
    store.stopped(exc)
    assert not (tmp_path / "new").exists() and not hasattr(exc, "output_note")
    mine = tmp_path / "mine"  # an existing folder of the user's stays, with its files
    mine.mkdir()
    (mine / "notes.txt").write_text("mine")
    _ChunkStore(mine, tiny, resume=False).stopped(RuntimeError("stop"))
    assert sorted(p.name for p in mine.iterdir()) == ["notes.txt"]


def test_a_stopped_store_keeps_its_saved_chunks_and_says_so(tiny, tmp_path):
    out = tmp_path / "out"
    store = _ChunkStore(out, tiny, resume=False)
    store.save(chunks(tiny)[1], _rows(3))
    exc = RuntimeError("stop")
    store.stopped(exc)
    assert exc.output_note == _note(1, out / CHUNKS_FOLDER)
    assert (out / CHUNKS_FOLDER / "chunk-00-00000003.parquet").is_file()
    resumed = _ChunkStore(out, tiny, resume=True)  # made nothing: removes nothing
    exc = KeyError("stop")
    resumed.stopped(exc)
    assert exc.output_note == _note(1, out / CHUNKS_FOLDER)
    (out / CHUNKS_FOLDER / "chunk-00-00000003.parquet").unlink()
    exc = ValueError("stop")
    _ChunkStore(out, tiny, resume=True).stopped(exc)
    assert exc.output_note == _note(0, out / CHUNKS_FOLDER)
    assert (out / CHUNKS_FOLDER / "study.json").is_file()


def test_a_stopped_store_whose_folder_is_gone_raises_nothing_more(tiny, tmp_path):
    import shutil

    out = tmp_path / "out"
    store = _ChunkStore(out, tiny, resume=False)
    shutil.rmtree(out)  # removed while the study ran
    store.stopped(RuntimeError("stop"))
    assert not out.exists()


class _ReadOnlyNote(Exception):
    @property
    def output_note(self):
        return None


class _NoAttributes(Exception):
    def __setattr__(self, name, value):
        raise TypeError(f"{name}: read-only")


@pytest.mark.parametrize("cls", [_ReadOnlyNote, _NoAttributes])
def test_a_stop_that_takes_no_note_is_left_as_it_is(tiny, tmp_path, cls):
    out = tmp_path / "out"
    store = _ChunkStore(out, tiny, resume=False)
    store.save(chunks(tiny)[0], _rows(3))
    exc = cls("stop")
    store.stopped(exc)
    assert exc.output_note is None if cls is _ReadOnlyNote else "output_note" not in vars(exc)
    assert (out / CHUNKS_FOLDER / "chunk-00-00000000.parquet").is_file()


def test_a_study_stopped_by_an_error_keeps_its_finished_chunks(tiny, tmp_path, monkeypatch):
    real, calls = run_module.run_chunk, []

    def fail_at_the_third(*args):
        calls.append(1)
        if len(calls) == 3:
            raise RuntimeError("the machine went away")
        return real(*args)

    monkeypatch.setattr(run_module, "run_chunk", fail_at_the_third)
    out = tmp_path / "out"
    with pytest.raises(RuntimeError, match="the machine went away") as info:
        run_study(tiny, out=out, workers=0, progress=False)
    assert info.value.output_note == _note(2, out / CHUNKS_FOLDER)
    assert sorted(p.name for p in (out / CHUNKS_FOLDER).iterdir()) == [
        "chunk-00-00000000.parquet", "chunk-00-00000003.parquet", "study.json"]
    assert sorted(p.name for p in out.iterdir()) == [CHUNKS_FOLDER]
    monkeypatch.setattr(run_module, "run_chunk", real)
    res = run_study(tiny, out=out, workers=0, resume=True, progress=False)
    assert (res.chunks_run, res.chunks_reused) == (2, 2)
    pd.testing.assert_frame_equal(res.runs, run_study(tiny, workers=0, progress=False).runs,
                                  check_exact=True)
    first = tmp_path / "first"
    calls[:] = [1, 1]
    monkeypatch.setattr(run_module, "run_chunk", fail_at_the_third)
    with pytest.raises(RuntimeError):
        run_study(tiny, out=first, workers=0, progress=False)
    assert not first.exists()  # nothing finished: the folders it made are gone


# ---------------------------------------------------------------- the study's outputs

def test_the_outputs_are_the_tables_summary_figures_page_and_declaration(tmp_path):
    from rrr_analysis.jsonio import jsonable
    from rrr_analysis.study.figures import study_figures

    study = Study.from_toml(GRID.replace("[study]\n", '[study]\nname = "étude de Kb"\n'))
    out = tmp_path / "out"
    res = run_study(study, out=out, workers=0, progress=False)
    assert res.out == out and res.files == sorted(SWEEP_OUTPUTS)
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) == sorted(
        [*SWEEP_OUTPUTS, CHUNKS_FOLDER])
    table = pq.read_table(out / "runs.parquet")
    assert table.column_names == list(res.runs.columns) == [
        "run_id", "law", "mismatch.Kb", "status", "error", "rms_platform_error_mm"]
    pd.testing.assert_frame_equal(table.to_pandas(), res.runs, check_exact=True)
    csv = pd.read_csv(out / "runs.csv", keep_default_na=False, na_values=[""])
    assert list(csv.columns) == list(res.runs.columns)
    assert csv["status"].tolist() == res.runs["status"].tolist() == ["diverged", "diverged",
                                                                     "ok", "ok"] * 2
    np.testing.assert_allclose(csv["rms_platform_error_mm"], res.runs["rms_platform_error_mm"],
                               rtol=1e-15)
    text = (out / "summary.json").read_text(encoding="utf-8")
    summary = json.loads(text, parse_constant=lambda c: pytest.fail(f"{c} in summary.json"))
    assert summary == json.loads(json.dumps(jsonable(res.summary)))
    assert text == json.dumps(summary, indent=1) + "\n"
    declared = tomllib.loads((out / "study.toml").read_text(encoding="utf-8"))
    assert declared == study.to_dict() and declared["study"]["name"] == "étude de Kb"
    assert Study.from_dict(declared).fingerprint() == study.fingerprint()
    stems = list(study_figures(study, res.runs, res.summary))
    assert stems == ["distributions", "stability_NONSYNC", "stability_SYNC2"]
    assert sorted(p.name for p in (out / "figures").iterdir()) == sorted(
        f"{s}.{e}" for s in stems for e in ("png", "svg"))
    page = (out / "study.html").read_text(encoding="utf-8")
    assert "étude de Kb" in page


def test_the_outputs_are_utf_8_in_any_locale(tmp_path):
    study = Study.from_toml(TINY.replace('name = "tiny"', 'name = "étude"').replace(
        "n = 6", "n = 2").replace("duration_s = 1.0", "duration_s = 0.2"))
    res = run_study(study, workers=0, progress=False)
    before = locale.setlocale(locale.LC_CTYPE)
    locale.setlocale(locale.LC_CTYPE, "C")  # ASCII
    try:
        assert locale.getpreferredencoding(False).lower() not in ("utf-8", "utf8")
        files = run_module._write_outputs(study, res.runs, res.summary, tmp_path / "out")
    finally:
        locale.setlocale(locale.LC_CTYPE, before)
    assert files == sorted(SWEEP_OUTPUTS)
    declared = tomllib.loads((tmp_path / "out" / "study.toml").read_bytes().decode("utf-8"))
    assert declared["study"]["name"] == "étude"


# ---------------------------------------------------------------- StudyResult.plot

@pytest.fixture
def grid_result():
    return run_study(Study.from_toml(GRID), workers=0, progress=False)


def test_plot_refuses_an_unknown_kind_or_law(grid_result):
    with pytest.raises(ValueError) as info:
        grid_result.plot("map")
    assert str(info.value) == ("plot kind 'map': must be one of 'distributions', 'stability', "
                               "'sobol'")
    with pytest.raises(ValueError) as info:
        grid_result.plot("stability", law="PID")
    assert str(info.value) == "law 'PID': not a law of this study (NONSYNC, SYNC2)"


def test_plot_says_which_design_a_figure_needs(tiny, grid_result):
    res = run_study(Study.from_toml(TINY.replace("n = 6", "n = 1")), workers=0, progress=False)
    with pytest.raises(ValueError) as info:
        res.plot("stability")
    assert str(info.value) == ("plot kind 'stability': this study (random design) has nothing "
                               "to draw; it needs a grid design")
    with pytest.raises(ValueError) as info:
        grid_result.plot("sobol", law="SYNC2")
    assert str(info.value) == ("plot kind 'sobol': this study (grid design) has nothing to "
                               "draw; it needs a saltelli design")


def _mesh(fig):
    from matplotlib.collections import QuadMesh

    (mesh,) = [c for ax in fig.axes for c in ax.collections if isinstance(c, QuadMesh)]
    return np.asarray(mesh.get_array()).ravel()


def test_plot_stability_maps_the_status_of_each_grid_point_of_the_law(grid_result):
    from rrr_analysis.study.summary import STATUSES

    runs = grid_result.runs
    for law in ("SYNC2", "NONSYNC"):
        fig = grid_result.plot("stability", law=law)
        mine = runs[runs.law == law].sort_values("mismatch.Kb")
        assert _mesh(fig).tolist() == [STATUSES.index(s) for s in mine.status]
        (ax,) = fig.axes
        dashed = [ln.get_xdata()[0] for ln in ax.lines if ln.get_linestyle() == "--"]
        assert dashed == [b["value"] for b in grid_result.summary["stability"][law]["boundary"]]
        assert dashed == [pytest.approx(0.925)]  # between the last diverged and first ok Kb
    assert _mesh(grid_result.plot("stability")).tolist() == _mesh(
        grid_result.plot("stability", law="NONSYNC")).tolist()


def test_plot_stability_draws_the_law_s_own_boundary(grid_result):
    summary = json.loads(json.dumps(grid_result.summary))
    summary["stability"]["SYNC2"]["boundary"][0]["value"] = 0.93
    res = StudyResult(grid_result.study, grid_result.runs, summary, None)
    lines = {law: [ln.get_xdata()[0] for ln in res.plot("stability", law=law).axes[0].lines
                   if ln.get_linestyle() == "--"] for law in ("NONSYNC", "SYNC2")}
    assert lines == {"NONSYNC": [0.925], "SYNC2": [0.93]}


def test_plot_sobol_draws_the_law_s_indices():
    res = run_study(Study.from_toml(SALTELLI), workers=0, progress=False)
    keys = ["mismatch.Kb", "mismatch.J"]
    heights = {}
    for law in ("SYNC2", "NONSYNC", None):
        fig = res.plot("sobol", law=law)
        bars = [p.get_height() for p in fig.axes[0].patches]
        heights[law] = bars
        entry = res.summary["sobol"][law or "NONSYNC"]["rms_platform_error_mm"]
        assert bars == [entry[k]["S1"] for k in keys] + [entry[k]["ST"] for k in keys]
    assert heights["SYNC2"] != heights["NONSYNC"] == heights[None]


def test_plot_distributions_shows_each_law_s_success_rate(tiny):
    res = run_study(tiny, workers=0, progress=False)
    fig = res.plot()
    rates = [100 * (res.runs[res.runs.law == law].status == "ok").mean()
             for law in ("NONSYNC", "SYNC2")]
    assert [p.get_height() for p in fig.axes[1].patches] == pytest.approx(rates)
    assert rates == pytest.approx([100 * 2 / 6] * 2)


# ---------------------------------------------------------------- run_study's checks

def test_run_study_refuses_contradicting_options_with_the_whole_reason(tiny):
    with pytest.raises(ConfigError) as info:
        run_study(tiny, client=object(), workers=2, scheduler="tcp://127.0.0.1:1",
                  progress=False)
    assert str(info.value) == ("client and workers and scheduler: give at most one of client, "
                               "workers and scheduler")
    with pytest.raises(ConfigError) as info:
        run_study(tiny, workers=0, scheduler="tcp://127.0.0.1:1", progress=False)
    assert str(info.value) == ("workers and scheduler: give at most one of client, workers "
                               "and scheduler")
    for bad in (-1, True, 1.0, "2"):
        with pytest.raises(ConfigError) as info:
            run_study(tiny, workers=bad, progress=False)
        assert str(info.value) == (f"workers = {bad!r}: expected a whole number >= 0 (0: run "
                                   "here)")
    cores = len(os.sched_getaffinity(0))
    with pytest.raises(ConfigError) as info:
        run_study(tiny, workers=4 * cores + 1, progress=False)
    assert str(info.value) == (f"workers = {4 * cores + 1}: more than 4 worker processes per "
                               f"core of this machine ({cores} cores); for more, start a "
                               "cluster and give its scheduler")
    with pytest.raises(ConfigError) as info:
        run_study(tiny, workers=0, resume=True, progress=False)
    assert str(info.value) == "resume: needs the output folder (out) that holds the chunks"


def test_a_study_is_refused_when_its_table_would_not_fit(tiny, monkeypatch):
    from rrr_analysis import _memory

    # 6 draws of 1 key (3 copies of 8 bytes) and 12 rows of 6 columns (3 copies) + 400 bytes
    need = 6 * 1 * 24 + 12 * (6 * 24 + 400)
    monkeypatch.setattr(_memory, "available_bytes", lambda: need / 0.8)
    run_module.check_study_size(tiny)
    monkeypatch.setattr(_memory, "available_bytes", lambda: need / 0.8 - 1)
    with pytest.raises(RunTooLargeError) as info:
        run_module.check_study_size(tiny)
    assert str(info.value) == ("the study: 6 draws x 2 laws = 12 runs, its draws and its table "
                               "of 6 columns: would need about 6.67 kB of memory, and 8.34 kB "
                               "is available")


def test_a_study_given_as_its_toml_file_runs(tiny, tmp_path):
    path = tmp_path / "tiny.toml"
    path.write_text(TINY.replace("n = 6", "n = 2"), encoding="utf-8")
    res = run_study(path, workers=0, progress=False)
    assert res.study.fingerprint() == Study.from_toml(TINY.replace("n = 6", "n = 2")
                                                      ).fingerprint()
    assert (res.chunks_run, res.chunks_reused, res.out, res.files) == (2, 0, None, [])
    assert res.elapsed_s > 0 and len(res.runs) == 4


# ---------------------------------------------------------------- a scheduler by its address

@pytest.fixture
def scheduler():
    """A Dask scheduler in this process on 127.0.0.1 (one worker thread)."""
    from distributed import LocalCluster

    cluster = LocalCluster(n_workers=1, threads_per_worker=1, processes=False, protocol="tcp",
                           host="127.0.0.1", dashboard_address=":0",
                           silence_logs=logging.CRITICAL)
    try:
        yield cluster
    finally:
        cluster.close()


def test_a_scheduler_s_address_gives_a_client_of_it(scheduler, monkeypatch):
    monkeypatch.setattr(run_module, "CONNECT_TIMEOUT_S", 5)
    address = scheduler.scheduler_address
    assert address.startswith("tcp://127.0.0.1:")
    client = _connect(address)
    try:
        assert client.scheduler.address == address and client.status == "running"
        assert len(client.scheduler_info()["workers"]) == 1
    finally:
        client.close()


def test_a_study_on_a_scheduler_by_its_address_is_the_serial_table(tiny, scheduler):
    res = run_study(tiny, scheduler=scheduler.scheduler_address, progress=False)
    want = run_study(tiny, workers=0, progress=False)
    pd.testing.assert_frame_equal(res.runs, want.runs, check_exact=True)
    assert (res.chunks_run, res.chunks_reused) == (4, 0)


def _closed_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_an_address_nobody_listens_on_is_named_with_dask_s_reason(monkeypatch):
    monkeypatch.setattr(run_module, "CONNECT_TIMEOUT_S", 0.2)
    monkeypatch.setattr(run_module, "CONNECT_MARGIN_S", 1)  # Dask's own timeout comes first
    address = f"tcp://127.0.0.1:{_closed_port()}"
    with pytest.raises(ConfigError) as info:
        _connect(address)
    assert str(info.value) == (f"scheduler = {address!r}: cannot connect to a Dask scheduler "
                               f"there (OSError: Timed out trying to connect to {address} "
                               "after 0.2 s)")


@pytest.fixture
def silent_server():
    """A TCP server on 127.0.0.1 that accepts connections and never answers."""
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen()
    accepted = []

    def accept():
        try:
            while True:
                accepted.append(server.accept()[0])
        except OSError:
            pass

    threading.Thread(target=accept, daemon=True).start()
    try:
        yield f"tcp://127.0.0.1:{server.getsockname()[1]}"
    finally:
        server.close()
        for conn in accepted:
            conn.close()


def test_a_server_that_never_answers_is_given_up_after_the_deadline(silent_server, monkeypatch):
    monkeypatch.setattr(run_module, "CONNECT_TIMEOUT_S", 0.2)
    monkeypatch.setattr(run_module, "CONNECT_MARGIN_S", 0.3)
    before = set(threading.enumerate())
    with pytest.raises(ConfigError) as info:
        _connect(silent_server)
    assert str(info.value) == (f"scheduler = {silent_server!r}: no Dask scheduler answered "
                               "within 0.5 s (is it the address of one?)")
    left = [t for t in set(threading.enumerate()) - before if t.is_alive()]
    assert left and all(t.daemon for t in left)  # the attempt left behind never holds an exit


def _answering(scheduler, reply):
    """Make ``scheduler`` answer a client's registration with ``reply``."""
    async def register(comm, **msg):
        await comm.write(reply)

    scheduler.scheduler.handlers["register-client"] = register
    return scheduler.scheduler_address


def test_a_scheduler_s_refusal_is_the_first_line_of_its_reason(scheduler, monkeypatch):
    monkeypatch.setattr(run_module, "CONNECT_TIMEOUT_S", 5)
    reason = "Mismatched versions found " + "x" * 200 + "\n\n+---------+\n| dask |\n"
    address = _answering(scheduler, [{"op": "stream-start", "error": reason}])
    with pytest.raises(ConfigError) as info:
        _connect(address)
    assert str(info.value) == (f"scheduler = {address!r}: cannot connect to a Dask scheduler "
                               f"there (ImportError: {reason.splitlines()[0][:160]})")
    assert len(reason.splitlines()[0]) > 160


def test_a_reason_without_words_is_its_type(scheduler, monkeypatch):
    monkeypatch.setattr(run_module, "CONNECT_TIMEOUT_S", 5)
    address = _answering(scheduler, [{"op": "stream-start"}, {"op": "stream-start"}])
    with pytest.raises(ConfigError) as info:
        _connect(address)
    assert str(info.value) == (f"scheduler = {address!r}: cannot connect to a Dask scheduler "
                               "there (AssertionError: AssertionError)")


# ---------------------------------------------------------------- run_study's own steps

def test_to_pandas_is_a_copy(tiny):
    res = run_study(Study.from_toml(TINY.replace("n = 6", "n = 1")), workers=0, progress=False)
    df = res.to_pandas()
    pd.testing.assert_frame_equal(df, res.runs, check_exact=True)
    df.loc[0, "status"] = "changed"
    assert res.runs.loc[0, "status"] == "ok"


def test_the_progress_bar_ends_at_every_run_and_is_closed(tiny, monkeypatch):
    real, bars = run_module._progress, []

    def keep(*args):
        bars.append(real(*args))
        return bars[-1]

    monkeypatch.setattr(run_module, "_progress", keep)
    run_study(tiny, workers=0, progress=True)
    (bar,) = bars
    assert (bar.n, bar.total) == (12, 12) and bar.disable  # closed


def test_a_stop_request_recorded_in_a_chunk_ends_the_run_before_the_next(tiny, tmp_path,
                                                                          monkeypatch):
    import signal as posix

    from rrr_analysis import _interrupt

    real, calls = run_module.run_chunk, []

    def swallowed_at_the_second(*args):
        calls.append(1)
        table = real(*args)
        if len(calls) == 2:  # as when CasADi's C++ code swallows Ctrl-C at its end: recorded
            with pytest.raises(KeyboardInterrupt), _interrupt.held():
                _interrupt.request(posix.SIGINT)
        return table

    monkeypatch.setattr(run_module, "run_chunk", swallowed_at_the_second)
    out = tmp_path / "out"
    try:
        with pytest.raises(KeyboardInterrupt) as info:
            run_study(tiny, out=out, workers=0, progress=False)
    finally:
        _interrupt.reset()
    assert len(calls) == 2 and info.value.output_note == _note(2, out / CHUNKS_FOLDER)


def test_a_file_of_the_user_s_under_an_output_s_name_is_refused_before_any_run(tiny, tmp_path,
                                                                             monkeypatch):
    out = tmp_path / "out"
    out.mkdir()
    (out / "runs.csv").write_text("mine")
    monkeypatch.setattr(run_module, "run_chunk", lambda *a: pytest.fail("a chunk ran"))
    with pytest.raises(OutputError) as info:
        run_study(tiny, out=out, workers=0, progress=False)
    assert str(info.value) == (f"--out {str(out)!r}: runs.csv exists and is not the one "
                               "rrr-sweep wrote there last (a file of yours, or changed since); "
                               "move it away or choose another --out: nothing was written")
    assert sorted(p.name for p in out.iterdir()) == ["runs.csv"]


def test_workers_n_start_n_single_threaded_worker_processes(tiny, monkeypatch):
    import distributed

    real, asked, made = distributed.LocalCluster, [], []

    def in_this_process(**kwargs):  # the cluster asked for, run here on one worker thread
        asked.append(kwargs)
        made.append(real(**{**kwargs, "n_workers": 1, "processes": False}))
        return made[-1]

    monkeypatch.setattr(distributed, "LocalCluster", in_this_process)
    monkeypatch.setattr(run_module, "_cores", lambda: 3)
    res = run_study(tiny, workers=2, progress=False)
    run_study(Study.from_toml(TINY.replace("n = 6", "n = 1")), progress=False)
    assert asked == [{"n_workers": n, "threads_per_worker": 1, "processes": True,
                      "dashboard_address": ":0", "silence_logs": logging.CRITICAL}
                     for n in (2, 3)]
    assert [c.status.name for c in made] == ["closed", "closed"]
    pd.testing.assert_frame_equal(res.runs, run_study(tiny, workers=0, progress=False).runs,
                                  check_exact=True)


def test_each_chunk_is_one_task_named_after_the_study_and_the_chunk(tiny, scheduler):
    from distributed import Client, get_task_stream

    with Client(scheduler) as client:
        with get_task_stream(client) as stream:
            res = run_study(tiny, client=client, progress=False)
        assert client.status == "running"  # the client given stays open
        keys = sorted(t["key"] for t in stream.data)
    assert keys == sorted(f"rrr-{tiny.fingerprint()[:12]}-{c.name}" for c in chunks(tiny))
    pd.testing.assert_frame_equal(res.runs, run_study(tiny, workers=0, progress=False).runs,
                                  check_exact=True)


def test_the_memory_a_study_needs_counts_every_varied_setting_of_every_draw(monkeypatch):
    from rrr_analysis import _memory

    study = Study.from_toml(SALTELLI)  # 32 draws of 2 keys, 64 runs, 3 columns
    assert (study.n_draws, len(study.keys), len(study.laws)) == (32, 2, 2)
    need = 32 * 2 * 24 + 64 * (3 * 24 + 400)
    monkeypatch.setattr(_memory, "available_bytes", lambda: need / 0.8)
    run_module.check_study_size(study)
    monkeypatch.setattr(_memory, "available_bytes", lambda: need / 0.8 - 1)
    with pytest.raises(RunTooLargeError, match="would need about 31.7 kB of memory"):
        run_module.check_study_size(study)


def test_a_study_s_elapsed_time_is_the_wall_time_of_its_run(tiny):
    t0 = time.perf_counter()
    res = run_study(tiny, workers=0, progress=False)
    took = time.perf_counter() - t0
    assert 0 < res.elapsed_s <= took


def test_the_progress_bar_is_shown_unless_asked_not_to(tiny, monkeypatch):
    shown = []

    def progress(enabled, study, every, done):
        shown.append(enabled)
        return _progress(False, study, every, done)

    monkeypatch.setattr(run_module, "_progress", progress)
    run_study(tiny, workers=0)
    run_study(tiny, workers=0, progress=False)
    assert shown == [True, False]


def test_as_many_workers_as_four_per_core_are_started_and_one_more_is_refused(tiny, monkeypatch):
    class Started(Exception):
        pass

    asked = []

    @contextlib.contextmanager
    def client(client, workers, scheduler):
        asked.append(workers)
        raise Started
        yield

    monkeypatch.setattr(run_module, "_cores", lambda: 2)
    monkeypatch.setattr(run_module, "_client", client)
    with pytest.raises(Started):
        run_study(tiny, workers=8, progress=False)
    assert asked == [8]
    with pytest.raises(ConfigError, match=r"workers = 9: more than 4 worker processes per core "
                                          r"of this machine \(2 cores\)"):
        run_study(tiny, workers=9, progress=False)
    assert asked == [8]
