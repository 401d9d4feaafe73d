"""The compiled-code cache as processes meet it: a second process that finds the library,
two that build it at once, a corrupt file, no compiler, a read-only cache, Ctrl-C."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from rrr_analysis import _compile

ROOT = Path(__file__).resolve().parents[1]

#: a process that compiles the Functions named in argv[1] and prints what it got
CHILD = r"""
import json, sys, warnings
import casadi as ca
import numpy as np
from rrr_analysis import _compile

def make(name):
    if name == "rhs":
        from rrr_analysis.dynamics import make_plant
        return make_plant("multibody").rhs, ([0.5, 0.35, 0.0, 0.01, -0.02, 0.03, 0.1, 0.2, 0.3],
                                             [1.0, 2.0, 3.0, 0.0, 0.0, 0.0])
    k = float(name[3:])
    x = ca.SX.sym("x", 3)
    return ca.Function(name, [x], [ca.sin(x) * ca.sumsqr(x) + k], ["x"], ["y"]), ([1, 2, 3],)

if "--quiet" in sys.argv:
    _compile.quiet(True)
out = {}
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    for name in sys.argv[1].split(","):
        f, args = make(name)
        g = _compile.compiled(f)
        out[name] = {"native": g.class_name() == "External",
                     "value": np.asarray(g(*args)).ravel().tolist(),
                     "vm": np.asarray(f(*args)).ravel().tolist()}
out["warnings"] = [str(w.message) for w in caught if issubclass(w.category, RuntimeWarning)]
print(json.dumps(out))
"""


@pytest.fixture
def env(tmp_path):
    """A private cache and TMPDIR, and a compiler that counts its runs."""
    tmpdir = tmp_path / "tmp"
    tmpdir.mkdir()
    e = {**os.environ, "RRR_ANALYSIS_CACHE": str(tmp_path / "cache"), "TMPDIR": str(tmpdir),
         "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]),
         "CC": str(wrapper(tmp_path))}
    e.pop("RRR_ANALYSIS_QUIET", None)
    return e


def wrapper(tmp_path, before="", name="cc"):
    """A compiler that appends a line to ``runs`` each time it starts, runs ``before``, then
    gcc."""
    script = tmp_path / name
    runs = tmp_path / "runs"
    script.write_text(f'#!/bin/sh\necho "$$" >> "{runs}"\n{before}\nexec gcc "$@"\n')
    script.chmod(0o755)
    return script


def runs(tmp_path):
    p = tmp_path / "runs"
    return len(p.read_text().splitlines()) if p.exists() else 0


def start(env, names, *extra):
    return subprocess.Popen([sys.executable, "-c", CHILD, names, *extra], cwd=ROOT, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def result(p):
    out, err = p.communicate(timeout=120)
    assert p.returncode == 0, err
    return json.loads(out)


def child(env, names, *extra):
    return result(start(env, names, *extra))


def libraries(env):
    return sorted((Path(env["RRR_ANALYSIS_CACHE"]) / f"compiled-{_compile.CACHE_VERSION}")
                  .iterdir())


def assert_correct(out, names, native=True):
    for name in names.split(","):
        assert out[name]["native"] is native, name
        assert_allclose(out[name]["value"], out[name]["vm"], rtol=1e-12, atol=1e-12)


def test_a_second_process_loads_the_library_without_compiling(tmp_path, env):
    first = child(env, "rhs,toy1")
    assert runs(tmp_path) == 2
    assert_correct(first, "rhs,toy1")
    libs = libraries(env)
    assert [p.name.split("-")[0] for p in libs] == ["multibody_rhs", "toy1"]
    inodes = [p.stat().st_ino for p in libs]
    second = child(env, "rhs,toy1")
    assert runs(tmp_path) == 2  # no compiler run
    assert [p.stat().st_ino for p in libraries(env)] == inodes
    for name in ("rhs", "toy1"):
        assert second[name] == first[name]
    assert first["warnings"] == second["warnings"] == []
    assert list(Path(env["TMPDIR"]).iterdir()) == []


def test_a_different_compiler_is_a_different_library(tmp_path, env):
    child(env, "toy1")
    other = {**env, "CC": str(wrapper(tmp_path, name="cc2"))}
    assert_correct(child(other, "toy1"), "toy1")
    assert runs(tmp_path) == 2 and len(libraries(env)) == 2


def test_two_processes_building_the_same_library_at_once_both_get_it(tmp_path, env):
    # each compiler waits until both have started: the two builds overlap
    log = tmp_path / "runs"
    env["CC"] = str(wrapper(tmp_path, before=(
        f'i=0; while [ "$(wc -l < "{log}")" -lt 2 ] && [ $i -lt 400 ]; '
        'do sleep 0.05; i=$((i+1)); done')))
    a, b = start(env, "rhs,toy1"), start(env, "rhs,toy1")
    ra, rb = result(a), result(b)
    assert runs(tmp_path) >= 2  # both compiled the first Function
    assert_correct(ra, "rhs,toy1")
    assert_correct(rb, "rhs,toy1")
    assert ra["rhs"] == rb["rhs"] and ra["toy1"] == rb["toy1"]
    # one library each, nothing half-built left beside them, and a third process uses them
    assert [p.name.split("-")[0] for p in libraries(env)] == ["multibody_rhs", "toy1"]
    n = runs(tmp_path)
    assert_correct(child(env, "rhs,toy1"), "rhs,toy1")
    assert runs(tmp_path) == n


@pytest.mark.parametrize("damage", ["garbage", "truncated", "empty", "a byte changed"])
def test_a_corrupt_library_is_built_again(tmp_path, env, damage):
    first = child(env, "toy1")
    (lib,) = libraries(env)
    data = lib.read_bytes()
    changed = bytearray(data)
    changed[len(data) // 2] ^= 0xFF
    lib.write_bytes({"garbage": b"\x7fELF not really" * 100, "truncated": data[:len(data) // 2],
                     "empty": b"", "a byte changed": bytes(changed)}[damage])
    again = child(env, "toy1")
    assert runs(tmp_path) == 2
    assert again["toy1"] == first["toy1"] and again["warnings"] == []
    assert lib.read_bytes() == data  # repaired: the next process loads it
    child(env, "toy1")
    assert runs(tmp_path) == 2


@pytest.mark.parametrize("cc", ["no-such-compiler", "false"])
def test_without_a_working_compiler_one_warning_for_all_functions(tmp_path, env, cc):
    env["CC"] = str(tmp_path / cc) if cc == "no-such-compiler" else cc
    out = child(env, "toy1,toy2")
    assert_correct(out, "toy1,toy2", native=False)
    assert len(out["warnings"]) == 1, out["warnings"]
    assert "virtual machine" in out["warnings"][0]
    cache = Path(env["RRR_ANALYSIS_CACHE"])
    assert not cache.exists() or [p for p in cache.rglob("*") if p.is_file()] == []
    assert list(Path(env["TMPDIR"]).iterdir()) == []


@pytest.mark.parametrize("how", ["quiet()", "RRR_ANALYSIS_QUIET=1"])
def test_quiet_gives_no_warning(tmp_path, env, how):
    env["CC"] = str(tmp_path / "no-such-compiler")
    if how == "quiet()":
        out = child(env, "toy1,toy2", "--quiet")
    else:
        out = child({**env, "RRR_ANALYSIS_QUIET": "1"}, "toy1,toy2")
    assert_correct(out, "toy1,toy2", native=False)
    assert out["warnings"] == []


def test_an_unusable_cache_folder_compiles_into_tmpdir_silently(tmp_path, env):
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    env["RRR_ANALYSIS_CACHE"] = str(blocker / "cache")  # not creatable, even by root
    out = child(env, "toy1,toy2")
    assert_correct(out, "toy1,toy2")
    assert out["warnings"] == []
    assert runs(tmp_path) == 2
    assert list(Path(env["TMPDIR"]).iterdir()) == []  # the process's folder went at exit


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes to a read-only folder")
def test_a_read_only_cache_is_still_read(tmp_path, env):
    child(env, "toy1")
    folder = libraries(env)[0].parent
    folder.chmod(0o555)
    try:
        out = child(env, "toy1,toy2")
    finally:
        folder.chmod(0o755)
    assert_correct(out, "toy1,toy2")
    assert out["warnings"] == []
    assert runs(tmp_path) == 2  # toy1 from the cache, toy2 compiled into TMPDIR
    assert len(libraries(env)) == 1
    assert list(Path(env["TMPDIR"]).iterdir()) == []


def _gone(pid, timeout_s=10.0):
    deadline = time.time() + timeout_s
    while time.time() < deadline:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return True
        time.sleep(0.02)
    return False


def test_ctrl_c_while_compiling_leaves_nothing_and_stops_the_compiler(tmp_path, env):
    # a compiler that never ends, with a child of its own (as gcc has cc1)
    pids = tmp_path / "pids"
    env["CC"] = str(wrapper(tmp_path, before=f'sleep 60 & echo "$$ $!" > "{pids}"; wait'))
    p = subprocess.Popen([sys.executable, "-c", CHILD, "toy1"], cwd=ROOT, env=env,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.time() + 60
    while time.time() < deadline and not (pids.exists() and pids.read_text().endswith("\n")):
        time.sleep(0.02)
    assert p.poll() is None, p.communicate()
    os.kill(p.pid, signal.SIGINT)  # the process only: it must stop the compiler itself
    _, err = p.communicate(timeout=60)
    assert p.returncode != 0 and "KeyboardInterrupt" in err
    assert all(_gone(int(pid)) for pid in pids.read_text().split())
    cache = Path(env["RRR_ANALYSIS_CACHE"])
    assert [p for p in cache.rglob("*") if p.is_file() or p.name.startswith(".build")] == []
    assert list(Path(env["TMPDIR"]).iterdir()) == []


def test_the_cache_folder_follows_the_environment(tmp_path, monkeypatch):
    v = f"compiled-{_compile.CACHE_VERSION}"
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    monkeypatch.delenv("RRR_ANALYSIS_CACHE")
    monkeypatch.delenv("XDG_CACHE_HOME", raising=False)
    assert _compile.cache_folder() == tmp_path / "home" / ".cache" / "rrr_analysis" / v
    monkeypatch.setenv("XDG_CACHE_HOME", "relative/is/ignored")
    assert _compile.cache_folder() == tmp_path / "home" / ".cache" / "rrr_analysis" / v
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert _compile.cache_folder() == tmp_path / "xdg" / "rrr_analysis" / v
    monkeypatch.setenv("RRR_ANALYSIS_CACHE", str(tmp_path / "mine"))
    assert _compile.cache_folder() == tmp_path / "mine" / v


def test_the_session_uses_a_cache_of_its_own(compile_cache):
    assert _compile.cache_folder().parent == compile_cache
    assert not str(compile_cache).startswith(str(Path.home() / ".cache"))


def test_a_full_cache_loses_its_least_recently_used_libraries(tmp_path, monkeypatch):
    monkeypatch.setattr(_compile, "MAX_CACHE_BYTES", 2500)
    now = time.time()
    for k in range(5):
        p = tmp_path / f"f{k}-x.so"
        p.write_bytes(b"x" * 1000)
        os.utime(p, (now - 100 + k, now - 100 + k))
    stale = tmp_path / ".build-old"
    stale.mkdir()
    os.utime(stale, (now - 2 * _compile.STALE_BUILD_S,) * 2)
    fresh = tmp_path / ".build-now"  # another process's build in progress
    fresh.mkdir()
    _compile._prune(tmp_path, keep=tmp_path / "f0-x.so")  # the one just built
    assert sorted(p.name for p in tmp_path.iterdir()) == [".build-now", "f0-x.so", "f4-x.so"]


def test_compiled_matches_the_virtual_machine_in_process():
    import casadi as ca

    x = ca.SX.sym("x", 2)
    f = ca.Function("inproc", [x], [ca.exp(x[0]) * x[1]], ["x"], ["y"])
    g = _compile.compiled(f)
    assert _compile.compiled(f) is g
    assert g.name_in() == ["x"] and g.name_out() == ["y"]
    assert_allclose(np.asarray(g([0.3, -2.0])), np.asarray(f([0.3, -2.0])), rtol=1e-14)


def test_the_optimization_level_is_the_compilers_and_part_of_the_key(tmp_path, monkeypatch):
    """``compiled(f, opt_level=0)`` builds with -O0, a library of its own beside the -O1 one
    (neither is loaded for the other), both computing f."""
    import casadi as ca

    log = tmp_path / "args"
    cc = tmp_path / "cc_args"
    cc.write_text(f'#!/bin/sh\necho "$@" >> "{log}"\nexec gcc "$@"\n')
    cc.chmod(0o755)
    monkeypatch.setenv("RRR_ANALYSIS_CACHE", str(tmp_path / "cache"))
    monkeypatch.setenv("CC", str(cc))
    x = ca.SX.sym("x", 2)
    f = ca.Function("opt_level_toy", [x], [ca.cos(x) * x[0]], ["x"], ["y"])
    outs = [_compile.compiled(f, opt_level=level) for level in (0, 1)]
    lines = log.read_text().splitlines()
    assert len(lines) == 2 and "-O0" in lines[0].split() and "-O1" in lines[1].split()
    assert len(list(_compile.cache_folder().glob("opt_level_toy-*.so"))) == 2
    for g in outs:
        assert g.class_name() == "External"
        assert_allclose(np.asarray(g([0.3, -1.2])).ravel(),
                        np.asarray(f([0.3, -1.2])).ravel(), rtol=1e-15)
