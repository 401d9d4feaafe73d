"""The compiled-code cache in this process: where no compiler works the Function itself is
used (the same numbers, one warning, nothing left behind), where the cache cannot be used
the library goes to a folder of the process's own, and damaged or foreign files are never
loaded.  (tests/test_compile.py checks the same across processes.)"""

import os
import shutil
import signal
import tempfile
import threading
import time
import warnings
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from numpy.testing import assert_allclose

from rrr_analysis import _compile

X0 = [0.3, -1.2, 2.0]


def toy(name="fallback_toy", k=1.0):
    """y = sin(x) |x|^2 + k, three inputs."""
    x = ca.SX.sym("x", 3)
    return ca.Function(name, [x], [ca.sin(x) * ca.sumsqr(x) + k], ["x"], ["y"])


def by_hand(x, k=1.0):
    x = np.asarray(x, float)
    return np.sin(x) * np.sum(x**2) + k


@pytest.fixture
def fresh(tmp_path, monkeypatch):
    """This process as if it had compiled nothing: no loaded library, no warning given,
    no folder of its own; a private cache and a private temporary folder."""
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(tmp))
    monkeypatch.setenv("RRR_ANALYSIS_CACHE", str(tmp_path / "cache"))
    monkeypatch.delenv("RRR_ANALYSIS_QUIET", raising=False)
    monkeypatch.delenv("CC", raising=False)
    monkeypatch.setattr(_compile, "_LOADED", {})
    monkeypatch.setattr(_compile, "_WARNED", False)
    monkeypatch.setattr(_compile, "_QUIET", False)
    monkeypatch.setattr(_compile, "_DIR", None)
    yield tmp_path
    if _compile._DIR is not None:  # the process's folder, otherwise removed at exit
        shutil.rmtree(_compile._DIR, ignore_errors=True)


def counting_cc(tmp_path, body='exec gcc "$@"', name="cc"):
    """A compiler that appends a line to ``runs`` each time it starts, then runs ``body``."""
    script = tmp_path / name
    script.write_text(f'#!/bin/sh\necho "$$" >> "{tmp_path / "runs"}"\n{body}\n')
    script.chmod(0o755)
    return str(script)


def n_runs(tmp_path):
    p = tmp_path / "runs"
    return len(p.read_text().splitlines()) if p.exists() else 0


def files_under(folder):
    return sorted(str(p.relative_to(folder)) for p in Path(folder).rglob("*")) \
        if Path(folder).exists() else []


def gone(pid):
    """Whether process ``pid`` has ended (a zombie that no one reaps has)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return True
    return stat[stat.rindex(")") + 2] in "ZX"


def compile_quietly_counted(f):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        g = _compile.compiled(f)
    return g, [str(w.message) for w in caught if issubclass(w.category, RuntimeWarning)]


@pytest.mark.parametrize("cc, says", [
    ("missing", "no C compiler"),
    ("false", "false exited with status 1"),
    ("'unbalanced quote", "no C compiler"),
    ("loud", "exited with status 3: cc1: error: unknown flag"),
    ("garbage", "does not load"),
])
def test_without_a_working_compiler_the_function_itself_runs_with_one_warning(
        fresh, monkeypatch, cc, says):
    """The Function computes the same numbers, a single warning names the cause for all
    the Functions that fell back, and no file is left in the cache or the temporary
    folder."""
    monkeypatch.setenv("CC", {
        "missing": lambda: str(fresh / "no-such-cc"), "false": lambda: "false",
        "'unbalanced quote": lambda: "'unbalanced quote",
        "loud": lambda: counting_cc(fresh, 'echo "cc1: error: unknown flag" >&2\n'
                                           'echo more >&2\nexit 3'),
        # exits 0 and writes something that is not a library where the library goes
        "garbage": lambda: counting_cc(fresh, 'for a; do last="$a"; done\n'
                                              'echo junk > "$last"'),
    }[cc]())
    f1, f2 = toy("fallback_a", 1.0), toy("fallback_b", 2.0)
    g1, w1 = compile_quietly_counted(f1)
    g2, w2 = compile_quietly_counted(f2)
    assert g1 is f1 and g2 is f2  # CasADi's own Functions, unchanged
    assert_allclose(np.asarray(g1(X0)).ravel(), by_hand(X0, 1.0), rtol=1e-14)
    assert_allclose(np.asarray(g2(X0)).ravel(), by_hand(X0, 2.0), rtol=1e-14)
    assert len(w1) == 1 and says in w1[0], w1
    assert w2 == []  # one warning per process
    assert [p for p in files_under(fresh / "cache") if not (fresh / "cache" / p).is_dir()] \
        == []
    assert files_under(fresh / "tmp") == []


def test_the_compiled_function_and_its_fallback_compute_the_same(fresh, monkeypatch):
    native = _compile.compiled(toy("same_numbers"))
    assert native.class_name() == "External"
    monkeypatch.setattr(_compile, "_LOADED", {})
    monkeypatch.setenv("CC", "false")
    vm, _ = compile_quietly_counted(toy("same_numbers"))
    assert vm.class_name() != "External"
    for x in (X0, [0.0, 0.0, 0.0], [-3.0, 1e-8, 40.0]):
        assert_allclose(np.asarray(native(x)).ravel(), np.asarray(vm(x)).ravel(),
                        rtol=1e-13, atol=1e-13)
        assert_allclose(np.asarray(native(x)).ravel(), by_hand(x), rtol=1e-13, atol=1e-13)


@pytest.mark.parametrize("how", ["quiet()", "RRR_ANALYSIS_QUIET=1"])
def test_quiet_gives_no_warning_and_quiet_0_does(fresh, monkeypatch, how):
    monkeypatch.setenv("CC", "false")
    if how == "quiet()":
        _compile.quiet()
    else:
        monkeypatch.setenv("RRR_ANALYSIS_QUIET", "1")
    assert compile_quietly_counted(toy("quiet_a"))[1] == []
    _compile.quiet(False)
    monkeypatch.setenv("RRR_ANALYSIS_QUIET", "0")
    assert len(compile_quietly_counted(toy("quiet_b"))[1]) == 1


def test_an_unusable_cache_builds_into_the_processs_own_folder_once(fresh, monkeypatch):
    blocker = fresh / "a_file"
    blocker.write_text("")
    monkeypatch.setenv("RRR_ANALYSIS_CACHE", str(blocker / "cache"))
    monkeypatch.setenv("CC", counting_cc(fresh))
    g, warned = compile_quietly_counted(toy("own_folder"))
    assert warned == [] and g.class_name() == "External"
    assert_allclose(np.asarray(g(X0)).ravel(), by_hand(X0), rtol=1e-13)
    own = Path(_compile._DIR)
    assert own.parent == fresh / "tmp" and own.name.startswith("rrr_analysis_cc_")
    (lib,) = own.iterdir()
    assert lib.name.startswith("own_folder-") and lib.suffix == ".so"
    # this process finds it there again without compiling (its in-memory table forgotten)
    monkeypatch.setattr(_compile, "_LOADED", {})
    again = _compile.compiled(toy("own_folder"))
    assert n_runs(fresh) == 1
    assert_allclose(np.asarray(again(X0)).ravel(), by_hand(X0), rtol=1e-13)


def test_without_a_home_folder_the_library_goes_to_the_processs_folder(fresh, monkeypatch):
    monkeypatch.delenv("RRR_ANALYSIS_CACHE")
    monkeypatch.delenv("XDG_CACHE_HOME", raising=False)

    def no_home():
        raise RuntimeError("Could not determine home directory.")

    monkeypatch.setattr(Path, "home", staticmethod(no_home))
    with pytest.raises(RuntimeError, match="home"):
        _compile.cache_folder()
    g, warned = compile_quietly_counted(toy("no_home"))
    assert warned == [] and g.class_name() == "External"
    assert [p.name.split("-")[0] for p in Path(_compile._DIR).iterdir()] == ["no_home"]
    # the report's section cache then keeps nothing, and computes
    from rrr_analysis.report import _cache

    assert _cache.entry_path("demo", {}) is None
    calls = []
    assert _cache.cached("demo", {}, lambda: calls.append(1) or 7) == 7
    assert _cache.cached("demo", {}, lambda: calls.append(1) or 7) == 7
    assert len(calls) == 2


@pytest.mark.parametrize("cache, xdg, expected", [
    ("rel/cache", None, "CWD/rel/cache"),  # made absolute against the working folder
    ("", "/x/xdg", "/x/xdg/rrr_analysis"),  # empty: not set
    (None, "", "HOME/.cache/rrr_analysis"),
    (None, "rel/xdg", "HOME/.cache/rrr_analysis"),  # the XDG spec: a relative one is invalid
    (None, "/x/xdg", "/x/xdg/rrr_analysis"),
])
def test_the_cache_folder_resolution(tmp_path, monkeypatch, cache, xdg, expected):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    for name, value in (("RRR_ANALYSIS_CACHE", cache), ("XDG_CACHE_HOME", xdg)):
        if value is None:
            monkeypatch.delenv(name, raising=False)
        else:
            monkeypatch.setenv(name, value)
    want = expected.replace("CWD", str(tmp_path)).replace("HOME", str(tmp_path / "home"))
    assert _compile.cache_folder() == Path(want) / f"compiled-{_compile.CACHE_VERSION}"


def test_a_sealed_file_that_is_not_a_library_is_not_loaded(tmp_path):
    lib = tmp_path / "x.so"
    lib.write_bytes(b"not an ELF file" * 10)
    _compile._seal(lib)
    assert _compile._intact(lib)  # whole, as written
    assert _compile._load("x", lib) is None  # but not a library
    assert not _compile._intact(tmp_path)  # a folder cannot be read
    assert not _compile._intact(tmp_path / "missing.so")


def test_the_seal_is_the_sha256_of_the_bytes_before_it(tmp_path):
    import hashlib

    lib = tmp_path / "x.so"
    body = os.urandom(300)
    lib.write_bytes(body)
    _compile._seal(lib)
    assert lib.read_bytes() == body + _compile.SEAL + hashlib.sha256(body).digest()
    data = lib.read_bytes()
    lib.write_bytes(data[:-1] + bytes([data[-1] ^ 1]))
    assert not _compile._intact(lib)


def test_ctrl_c_while_compiling_kills_the_compiler_and_leaves_no_build_folder(
        fresh, monkeypatch):
    pids = fresh / "pids"
    monkeypatch.setenv("CC", counting_cc(
        fresh, f'sleep 30 & echo "$$ $!" > "{pids}.part"; mv "{pids}.part" "{pids}"; wait'))

    def interrupt_when_started():
        deadline = time.time() + 30
        while time.time() < deadline and not pids.exists():
            time.sleep(0.01)
        os.kill(os.getpid(), signal.SIGINT)

    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    threading.Thread(target=interrupt_when_started, daemon=True).start()
    try:
        with pytest.raises(KeyboardInterrupt):
            _compile.compiled(toy("interrupted"))
        stopped = time.time()
    finally:
        signal.signal(signal.SIGINT, old)
    # at once: not after the compiler's 30 s (its whole process group was killed)
    assert stopped - pids.stat().st_mtime < 10
    for pid in map(int, pids.read_text().split()):
        deadline = time.time() + 5
        while time.time() < deadline and not gone(pid):
            time.sleep(0.01)
        assert gone(pid), f"compiler process {pid} still runs"
    assert [p for p in files_under(fresh / "cache") if ".build-" in p or p.endswith(".so")] \
        == []
    assert files_under(fresh / "tmp") == []


def test_pruning_survives_files_that_vanish_or_cannot_be_removed(tmp_path, monkeypatch):
    monkeypatch.setattr(_compile, "MAX_CACHE_BYTES", 1500)
    now = time.time()
    for k in range(3):
        p = tmp_path / f"f{k}-x.so"
        p.write_bytes(b"x" * 1000)
        os.utime(p, (now - 100 + k,) * 2)
    # the library just built is gone already (another process pruned it): nothing happens
    _compile._prune(tmp_path, keep=tmp_path / "gone.so")
    assert len(list(tmp_path.iterdir())) == 3
    # the oldest cannot be removed: the next oldest goes instead, until the cache fits
    unlink = os.unlink

    def refuse_f0(path):
        if Path(path).name == "f0-x.so":
            raise PermissionError(path)
        unlink(path)

    monkeypatch.setattr(_compile.os, "unlink", refuse_f0)
    _compile._prune(tmp_path, keep=tmp_path / "f2-x.so")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f0-x.so", "f2-x.so"]


def test_pruning_skips_an_entry_whose_stat_fails(tmp_path, monkeypatch):
    monkeypatch.setattr(_compile, "MAX_CACHE_BYTES", 0)
    (tmp_path / "keep.so").write_bytes(b"k")
    (tmp_path / "old.so").write_bytes(b"o")
    real = os.scandir

    class Vanished:
        name, path = "vanished.so", str(tmp_path / "vanished.so")

        def stat(self, follow_symlinks=True):
            raise FileNotFoundError(self.path)

    monkeypatch.setattr(_compile.os, "scandir", lambda folder: [Vanished(), *real(folder)])
    _compile._prune(tmp_path, keep=tmp_path / "keep.so")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keep.so"]


def test_a_derivative_compiled_beside_the_function_is_the_jacobian(fresh):
    """``compiled(f, f.jacobian())``: the loaded Function's Jacobian is the library's
    jac_<name>, equal to d/dx_j (sin(x_i) |x|^2 + 1) = cos(x_i) |x|^2 d_ij + 2 sin(x_i) x_j."""
    f = toy("with_jacobian")
    g = _compile.compiled(f, f.jacobian())
    assert g.class_name() == "External"
    jac = g.jacobian()
    assert jac.class_name() == "External"  # from the library, not built by CasADi
    x = np.asarray(X0)
    by_hand_jac = np.diag(np.cos(x) * np.sum(x**2)) + 2 * np.outer(np.sin(x), x)
    assert_allclose(np.asarray(jac(x, g(x))), by_hand_jac, rtol=1e-13)


def test_a_library_whose_time_cannot_be_set_still_loads(fresh, monkeypatch):
    """The access time is bookkeeping for the pruning: a failure there is not a failure."""
    _compile.compiled(toy("no_utime"))
    monkeypatch.setattr(_compile, "_LOADED", {})

    def refuse(*args, **kwargs):
        raise PermissionError("read-only file system")

    monkeypatch.setattr(_compile.os, "utime", refuse)
    g = _compile.compiled(toy("no_utime"))
    assert g.class_name() == "External"
    assert_allclose(np.asarray(g(X0)).ravel(), by_hand(X0), rtol=1e-13)
