"""Running studies: serial and on Dask (a real LocalCluster, a real scheduler started here),
chunks saved and resumed, failures recorded as rows."""

import os
import signal
import socket
import subprocess
import sys
import time

import numpy as np
import pytest

pytest.importorskip("distributed")
pd = pytest.importorskip("pandas")

import rrr_analysis as rrr  # noqa: E402
from rrr_analysis.errors import ConfigError, OutputError, SimulationDivergedError  # noqa: E402
from rrr_analysis.study import Study, run_study  # noqa: E402
from rrr_analysis.study.run import CHUNKS_FOLDER, chunks, run_chunk  # noqa: E402

SMALL = """
[study]
name = "small"
case = "4"
laws = ["NONSYNC", "SYNC2"]
design = "random"
n = 12
seed = 5
chunk_size = 4
metrics = ["rms_platform_error_mm", "rms_tracking_error_rad", "time_to_band_s"]
[study.overrides]
duration_s = 2.0
[vary."mismatch.Kb"]
distribution = "uniform"
low = 0.95
high = 1.03
[vary."mismatch.J"]
distribution = "normal"
mean = 1.0
std = 0.05
"""


@pytest.fixture(scope="module")
def small():
    return Study.from_toml(SMALL)


@pytest.fixture(scope="module")
def serial(small):
    return run_study(small, workers=0, progress=False)


def test_every_row_is_the_run_simulate_gives(small, serial):
    runs = serial.runs
    assert len(runs) == small.n_draws * len(small.laws) == 24
    assert list(runs.columns[:6]) == ["run_id", "law", "mismatch.Kb", "mismatch.J", "status",
                                      "error"]
    assert [c for c in runs.columns[6:]] == [
        "rms_platform_error_mm", "rms_tracking_error_rad_1", "rms_tracking_error_rad_2",
        "rms_tracking_error_rad_3", "time_to_band_s"]
    draws = small.draws()
    for _, row in runs.iterrows():
        sc = small.scenario(draws[row.run_id])
        assert sc.mismatch.Kb == row["mismatch.Kb"] and sc.mismatch.J == row["mismatch.J"]
        try:
            m = rrr.simulate(sc, row.law).metrics()
        except SimulationDivergedError as exc:
            assert row.status == "diverged" and str(exc) in row.error
            assert np.isnan(row.rms_platform_error_mm)
            continue
        assert row.status == "ok" and row.error == ""
        assert row.rms_platform_error_mm == m["rms_platform_error_mm"]
        assert row.rms_tracking_error_rad_2 == m["rms_tracking_error_rad"][1]
        want = m["time_to_band_s"]
        assert (np.isnan(row.time_to_band_s) if want is None else row.time_to_band_s == want)
    assert set(runs.status) == {"ok", "diverged"}  # Kb down to 0.95 diverges


def test_a_draw_that_is_no_valid_setting_is_a_row_with_its_error():
    study = Study.from_toml(SMALL.replace('std = 0.05', 'std = 2.0'))  # factors <= 0 too
    res = run_study(study, workers=0, progress=False)
    bad = res.runs[res.runs["mismatch.J"] <= 0]
    assert len(bad) > 0 and set(bad.status) == {"error"}
    assert all("mismatch.J" in e for e in bad.error)
    assert res.summary["laws"]["NONSYNC"]["error"] == len(bad) // 2


def test_local_cluster_gives_bitwise_the_serial_table(small, serial):
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        res = run_study(small, client=client, progress=False)
    pd.testing.assert_frame_equal(res.runs, serial.runs, check_exact=True)


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow  # 15 s: the scheduler and worker processes start from the dask command
def test_a_running_scheduler_by_its_address(small, serial, tmp_path):
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    bin_dir = os.path.dirname(sys.executable)
    env = {**os.environ, "DASK_DISTRIBUTED__WORKER__DAEMON": "False"}
    procs = [subprocess.Popen([os.path.join(bin_dir, "dask"), "scheduler", "--host",
                               "127.0.0.1", "--port", str(port), "--no-dashboard"], env=env,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        procs += [subprocess.Popen([os.path.join(bin_dir, "dask"), "worker", address,
                                    "--nthreads", "1", "--nworkers", "2", "--no-dashboard",
                                    "--local-directory", str(tmp_path)], env=env,
                                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
        from distributed import Client

        deadline = time.monotonic() + 60
        while True:  # until both workers have joined
            try:
                with Client(address, timeout="5s") as c:
                    if len(c.scheduler_info()["workers"]) >= 2:
                        break
            except OSError:
                pass
            assert time.monotonic() < deadline, "the scheduler and workers did not start"
            time.sleep(0.5)
        res = run_study(small, scheduler=address, progress=False)
        pd.testing.assert_frame_equal(res.runs, serial.runs, check_exact=True)
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in procs:
            p.wait(timeout=30)


def test_chunks_are_saved_and_resume_computes_only_the_missing(small, serial, tmp_path):
    out = tmp_path / "out"
    first = run_study(small, out=out, workers=0, progress=False)
    pd.testing.assert_frame_equal(first.runs, serial.runs, check_exact=True)
    folder = out / CHUNKS_FOLDER
    names = sorted(p.name for p in folder.glob("chunk-*.parquet"))
    assert len(names) == len(chunks(small)) == 6
    for name in names[1::2]:  # as if the study had stopped before these
        (folder / name).unlink()
    again = run_study(small, out=out, workers=0, resume=True, progress=False)
    assert (again.chunks_run, again.chunks_reused) == (3, 3)
    pd.testing.assert_frame_equal(again.runs, serial.runs, check_exact=True)
    on_disk = pd.read_parquet(out / "runs.parquet")
    pd.testing.assert_frame_equal(on_disk, serial.runs, check_exact=True)
    assert not list(folder.glob(".part-*"))


def test_an_output_folder_is_never_taken_over(small, tmp_path):
    out = tmp_path / "out"
    run_study(small, out=out, workers=0, progress=False)
    with pytest.raises(OutputError, match="--resume"):  # its chunks: resume, or elsewhere
        run_study(small, out=out, workers=0, progress=False)
    other = Study.from_toml(SMALL.replace("seed = 5", "seed = 6"))
    with pytest.raises(OutputError, match="another study"):
        run_study(other, out=out, workers=0, resume=True, progress=False)
    with pytest.raises(OutputError, match="nothing to resume"):
        run_study(small, out=tmp_path / "new", workers=0, resume=True, progress=False)
    mine = tmp_path / "mine"
    (mine / "chunks").mkdir(parents=True)
    (mine / "chunks" / "notes.txt").write_text("mine")
    with pytest.raises(OutputError, match="not a study's chunk folder"):
        run_study(small, out=mine, workers=0, progress=False)
    assert (mine / "chunks" / "notes.txt").read_text() == "mine"


def test_options_that_contradict_each_other_are_refused(small):
    with pytest.raises(ConfigError, match="workers = -1"):
        run_study(small, workers=-1, progress=False)
    with pytest.raises(ConfigError, match="at most one"):
        run_study(small, workers=2, scheduler="tcp://127.0.0.1:1", progress=False)
    with pytest.raises(ConfigError, match="resume"):
        run_study(small, workers=0, resume=True, progress=False)


def test_a_chunk_that_raises_outside_the_runs_records_each_run(small, monkeypatch):
    from rrr_analysis import batch

    def broken(*args, **kwargs):
        raise RuntimeError("a failure of the batch itself")

    monkeypatch.setattr(batch, "simulate_batch", broken)
    table = run_chunk(small, chunks(small)[0]).to_pandas()
    assert len(table) == 4 and set(table.status) <= {"ok", "diverged"}


def test_sweep_killed_half_way_resumes_to_the_same_table(small, serial, tmp_path):
    out = tmp_path / "out"
    path = tmp_path / "small.toml"
    path.write_text(SMALL)
    cmd = [sys.executable, "-m", "rrr_analysis.cli_sweep", str(path), "--out", str(out),
           "--workers", "0", "--quiet"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    folder = out / CHUNKS_FOLDER
    deadline = time.monotonic() + 120
    while len(list(folder.glob("chunk-*.parquet"))) < 2:
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline
        time.sleep(0.05)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143, err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    saved = len(list(folder.glob("chunk-*.parquet")))
    assert 2 <= saved < 6 and not (out / "runs.parquet").exists()
    assert not list(folder.glob(".part-*")) and not list(out.glob(".rrr_analysis-partial-*"))
    done = subprocess.run(cmd + ["--resume"], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    table = pd.read_parquet(out / "runs.parquet")
    pd.testing.assert_frame_equal(table, serial.runs, check_exact=True)
    assert table.groupby(["law", "run_id"]).size().eq(1).all()


@pytest.mark.slow  # 12 s
def test_a_killed_worker_s_chunk_is_retried_and_counted_once(tmp_path):
    import threading

    from distributed import Client, LocalCluster

    study = Study.from_toml(SMALL.replace("n = 12", "n = 60").replace(
        "chunk_size = 4", "chunk_size = 3").replace("duration_s = 2.0", "duration_s = 3.0"))
    want = run_study(study, workers=0, progress=False).runs
    out = tmp_path / "out"
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        pids = client.run(os.getpid)
        victim = sorted(pids.values())[0]

        def kill_when_started():
            deadline = time.monotonic() + 120
            while not list((out / CHUNKS_FOLDER).glob("chunk-*.parquet")):
                if time.monotonic() > deadline:
                    return
                time.sleep(0.01)
            os.kill(victim, signal.SIGKILL)  # a lost machine, in the middle of its chunk

        killer = threading.Thread(target=kill_when_started)
        killer.start()
        res = run_study(study, client=client, out=out, progress=False)
        killer.join()
        assert victim not in client.run(os.getpid).values()  # it was killed, and replaced
    pd.testing.assert_frame_equal(res.runs, want, check_exact=True)
    assert res.runs.groupby(["law", "run_id"]).size().eq(1).all()


GRID = """
[study]
case = "1"
laws = ["NONSYNC"]
design = "grid"
seed = 0
metrics = ["rms_platform_error_mm"]
[vary."mismatch.J"]
values = [1.0, 2.0]
[vary."mismatch.Kb"]
grid = [0.97, 0.995, 11]
"""


def test_a_grid_s_stability_boundary_is_the_smc_analysis_s_limit():
    """The simulated boundary in the true Kb (6 s runs: a run is unstable when it leaves
    the workspace) lies within one grid step of the sampled SMC loop's bisected limit,
    computed here from the loop analysis itself, for each true J."""
    from rrr_analysis.analysis.smc import mismatch_stability_limits
    from rrr_analysis.params import RobotParams

    study = Study.from_toml(GRID)
    res = run_study(study, workers=0, progress=False)
    step = 0.0025
    found = res.summary["stability"]["NONSYNC"]["boundary"]
    assert [b["fixed"]["mismatch.J"] for b in found] == [1.0, 2.0]
    for b in found:
        limit = mismatch_stability_limits(
            RobotParams.paper(), "Kb", others={"J": b["fixed"]["mismatch.J"]},
            lo=0.9, hi=1.1, rtol=1e-9)["stable_limits"][0]
        assert limit == pytest.approx(0.98226, abs=5e-5)
        assert b["bracket"][1] - b["bracket"][0] == pytest.approx(step)
        assert b["bracket"][0] <= limit <= b["bracket"][1]
        assert abs(b["value"] - limit) <= step
        assert b["stable_side"] == "high"
    analytic = {g["fixed"]["mismatch.J"]: g["boundaries"]
                for g in res.summary["analytic_boundary"]["at_grid"]}
    assert analytic[1.0][0] == pytest.approx(0.98226, abs=5e-5)


def test_a_study_too_large_for_memory_is_refused_before_any_work(tmp_path):
    from rrr_analysis.errors import RunTooLargeError

    huge = Study.from_toml(SMALL.replace("n = 12", "n = 100000000000"))
    with pytest.raises(RunTooLargeError, match="100,000,000,000 draws x 2 laws"):
        run_study(huge, out=tmp_path / "out", workers=0, progress=False)
    assert not (tmp_path / "out").exists()


def test_a_local_cluster_of_many_processes_per_core_is_refused(small):
    with pytest.raises(ConfigError, match="workers = 1000: more than 4 worker processes"):
        run_study(small, workers=1000, progress=False)


def test_a_server_that_is_no_scheduler_is_a_named_error(small, tmp_path, monkeypatch):
    import threading

    from rrr_analysis.study import run as run_module

    monkeypatch.setattr(run_module, "CONNECT_TIMEOUT_S", 1)
    monkeypatch.setattr(run_module, "CONNECT_MARGIN_S", 0.5)
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen()
    accepted = []
    threading.Thread(target=lambda: accepted.append(server.accept()), daemon=True).start()
    address = f"tcp://127.0.0.1:{server.getsockname()[1]}"  # accepts, and never answers
    try:
        with pytest.raises(ConfigError, match=f"scheduler = '{address}'"):
            run_study(small, scheduler=address, out=tmp_path / "out", progress=False)
    finally:
        server.close()
    assert not (tmp_path / "out").exists()  # the folder it made for the chunks is gone


def test_an_interrupt_says_what_is_kept(small, tmp_path, monkeypatch):
    from rrr_analysis.study import run as run_module

    real, calls = run_module.run_chunk, []

    def stop_at_the_third(*args):
        calls.append(1)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real(*args)

    monkeypatch.setattr(run_module, "run_chunk", stop_at_the_third)
    out = tmp_path / "out"
    with pytest.raises(KeyboardInterrupt) as info:
        run_study(small, out=out, workers=0, progress=False)
    assert "2 finished chunks of 6 are kept" in info.value.output_note
    assert "--resume" in info.value.output_note
    calls.clear()
    calls.extend([1] * 5)  # no more interrupts
    first = tmp_path / "first"
    monkeypatch.setattr(run_module, "run_chunk", lambda *a: (_ for _ in ()).throw(
        KeyboardInterrupt()))
    with pytest.raises(KeyboardInterrupt):
        run_study(small, out=first, workers=0, progress=False)
    assert not first.exists()  # nothing finished: the folders it made are removed


def test_ctrl_c_while_the_local_cluster_starts_is_one_line(small, tmp_path):
    path = tmp_path / "small.toml"
    path.write_text(SMALL)
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "rrr_analysis.cli_sweep", str(path),
                             "--out", str(out), "--quiet"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while not (out / CHUNKS_FOLDER / "study.json").exists():  # the cluster starts now
        assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
        time.sleep(0.02)
    time.sleep(0.5)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
