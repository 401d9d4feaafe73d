"""The report's section cache, its figure rendering (each figure laid out once, drawn once
per output, with and without the forked renderer) and the trajectory check it caches."""

import dataclasses
import hashlib
import json
import multiprocessing
import pickle
import struct

import numpy as np
import pytest
from matplotlib.layout_engine import ConstrainedLayoutEngine

import rrr_analysis as rrr
from rrr_analysis import _compile
from rrr_analysis.analysis.smc import full_analysis
from rrr_analysis.errors import UnreachablePoseError
from rrr_analysis.kinematics import singularity_measures
from rrr_analysis.report import _cache
from rrr_analysis.report import build as B
from rrr_analysis.report._figure import new_figure
from rrr_analysis.workspace import check_trajectory


@pytest.fixture
def cache(tmp_path, monkeypatch):
    """A cache folder of the test's own, on."""
    monkeypatch.setenv("RRR_ANALYSIS_CACHE", str(tmp_path / "cache"))
    monkeypatch.delenv(_cache.ENV_SWITCH, raising=False)
    return tmp_path / "cache"


def _counting(value):
    calls = []

    def compute():
        calls.append(1)
        return value

    return calls, compute


def test_an_entry_is_kept_under_the_compile_cache_and_read_back(cache):
    calls, compute = _counting({"a": np.arange(3.0)})
    first = _cache.cached("demo", {"x": 1}, compute)
    again = _cache.cached("demo", {"x": 1}, compute)
    assert len(calls) == 1
    np.testing.assert_equal(again, first)
    path = _cache.entry_path("demo", {"x": 1})
    assert path.parent == _compile.cache_folder() / _cache.CACHE_VERSION
    assert path.exists() and [p.name for p in path.parent.iterdir()] == [path.name]


def test_a_changed_input_misses_the_cache(cache, monkeypatch):
    calls, compute = _counting(1)
    _cache.cached("demo", {"x": 1}, compute)
    _cache.cached("demo", {"x": 2}, compute)  # another input
    _cache.cached("other", {"x": 1}, compute)  # another section
    assert len(calls) == 3
    monkeypatch.setattr(_cache, "_SOURCE_HASH", "an edited package")
    _cache.cached("demo", {"x": 1}, compute)  # another source
    assert len(calls) == 4
    monkeypatch.setattr(_cache, "package_versions", lambda names: {"numpy": "0.0"})
    _cache.cached("demo", {"x": 1}, compute)  # other numerical packages
    assert len(calls) == 5
    # the report's own inputs: the robot, the scenario and its settings
    p = rrr.RobotParams.paper()
    keys = {_cache.entry_path("bound", B._inputs(p, rrr.get_scenario(k), {"k": k}))
            for k in ("1", "2")}
    heavier = dataclasses.replace(p, motor=dataclasses.replace(p.motor, J=2 * p.motor.J))
    keys.add(_cache.entry_path("smc_analysis", B._inputs(heavier)))
    keys.add(_cache.entry_path("smc_analysis", B._inputs(p)))
    assert len(keys) == 4


@pytest.mark.parametrize("damage", ["truncate", "flip", "number", "garbage", "empty"])
def test_a_damaged_entry_is_computed_again_and_replaced(cache, damage):
    calls, compute = _counting([1.0, 2.0])
    _cache.cached("demo", {}, compute)
    path = _cache.entry_path("demo", {})
    data = path.read_bytes()
    k = data.index(struct.pack(">d", 2.0)) + 7  # a bit of a number: still a pickle
    path.write_bytes({"truncate": data[:-7], "flip": data[:5] + bytes([data[5] ^ 1]) + data[6:],
                      "number": data[:k] + bytes([data[k] ^ 1]) + data[k + 1:],
                      "garbage": b"not a pickle at all" * 10, "empty": b""}[damage])
    assert _cache.cached("demo", {}, compute) == [1.0, 2.0]
    assert len(calls) == 2
    assert path.read_bytes() == data  # rebuilt whole
    assert _cache.cached("demo", {}, compute) == [1.0, 2.0] and len(calls) == 2


def test_an_unusable_cache_computes_every_time(tmp_path, monkeypatch):
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    monkeypatch.setenv("RRR_ANALYSIS_CACHE", str(blocker / "cache"))
    calls, compute = _counting(3)
    assert _cache.cached("demo", {}, compute) == 3 == _cache.cached("demo", {}, compute)
    assert len(calls) == 2
    monkeypatch.setenv("RRR_ANALYSIS_CACHE", str(tmp_path / "cache"))
    monkeypatch.setenv(_cache.ENV_SWITCH, "0")  # switched off
    _cache.cached("demo", {}, compute)
    assert len(calls) == 3 and not (tmp_path / "cache").exists()


def test_a_cached_section_equals_the_freshly_computed_one(cache):
    p = rrr.RobotParams.paper()
    inputs = {**B._inputs(p), "dt_s": 0.01}
    first = _cache.cached("smc_analysis", inputs, lambda: full_analysis(p, dt=0.01))
    kept = _cache.cached("smc_analysis", inputs, lambda: pytest.fail("not from the cache"))
    np.testing.assert_equal(kept, full_analysis(p, dt=0.01))
    np.testing.assert_equal(kept, first)
    sc = rrr.get_scenario("3")
    fresh = sc.check_workspace(params=p)
    _cache.cached("workspace_check", B._inputs(p, sc, {}), lambda: fresh)
    assert _cache.cached("workspace_check", B._inputs(p, sc, {}), pytest.fail) == fresh


def test_a_second_report_takes_its_sections_from_the_cache_and_says_the_same(cache, tmp_path,
                                                                           monkeypatch):
    over = {"duration_s": 1.0}
    first = B.build_report(tmp_path / "a", ["2"], ["NONSYNC"], ("html",), progress=False,
                           overrides=over)
    entries = sorted(p.name.split("-")[0]
                     for p in (_compile.cache_folder() / _cache.CACHE_VERSION).iterdir())
    assert entries == ["bound", "smc_analysis", "workspace_check"]

    def computed(*args, **kwargs):
        raise AssertionError("computed again")

    monkeypatch.setattr(B, "full_analysis", computed)
    monkeypatch.setattr("rrr_analysis.optimal.best_tracking", computed)
    monkeypatch.setattr(rrr.Scenario, "check_workspace", computed)
    second = B.build_report(tmp_path / "b", ["2"], ["NONSYNC"], ("html",), progress=False,
                            overrides=over)
    for m in (first, second):
        m["meta"].pop("generated")
    assert json.dumps(second, sort_keys=True) == json.dumps(first, sort_keys=True)
    assert sorted(p.name for p in (tmp_path / "b" / "results").iterdir()) == \
        sorted(p.name for p in (tmp_path / "a" / "results").iterdir())
    # nothing of the cache in the reports
    for out in ("a", "b"):
        assert not list((tmp_path / out).rglob("*.pkl"))


# -- when things go wrong: an entry of another layout, a value that cannot be kept, a
# failed or interrupted write (no partial file is ever left), the switch that turns it off

def _entries(cache):
    folder = cache / f"compiled-v1/{_cache.CACHE_VERSION}"
    return sorted(p.name for p in folder.iterdir()) if folder.exists() else []


@pytest.mark.parametrize("body", [b"not a pickle at all",
                                  b"cno_such_module\nThing\n.",  # a class gone since
                                  pickle.dumps([1, 2])[:-1]])  # no STOP: truncated pickle
def test_a_whole_entry_that_does_not_unpickle_is_computed_again_and_replaced(cache, body):
    path = _cache.entry_path("demo", {"k": 1})
    path.parent.mkdir(parents=True)
    path.write_bytes(body + _cache.SEAL + hashlib.sha256(body).digest())  # a valid seal
    calls, compute = _counting({"v": 3.5})
    assert _cache.cached("demo", {"k": 1}, compute) == {"v": 3.5}
    assert len(calls) == 1
    good = pickle.dumps({"v": 3.5}, protocol=pickle.HIGHEST_PROTOCOL)
    assert path.read_bytes() == good + _cache.SEAL + hashlib.sha256(good).digest()
    assert _cache.cached("demo", {"k": 1}, compute) == {"v": 3.5} and len(calls) == 1


def test_a_value_that_cannot_be_pickled_is_returned_and_not_kept(cache):
    def value(x):  # a local function: no pickle
        return x

    calls, compute = _counting(value)
    assert _cache.cached("demo", {}, compute) is value
    assert _cache.cached("demo", {}, compute) is value
    assert len(calls) == 2
    assert _entries(cache) == []  # neither the entry nor a partial file


@pytest.mark.parametrize("error", [OSError(28, "No space left on device"), KeyboardInterrupt])
def test_a_failed_or_interrupted_write_leaves_no_partial_file(cache, monkeypatch, error):
    def failing_replace(src, dst):
        raise error

    monkeypatch.setattr(_cache.os, "replace", failing_replace)
    calls, compute = _counting([1.0])
    if isinstance(error, OSError):  # best effort: the value, not kept
        assert _cache.cached("demo", {}, compute) == [1.0]
    else:  # Ctrl-C goes on up
        with pytest.raises(KeyboardInterrupt):
            _cache.cached("demo", {}, compute)
    assert _entries(cache) == []


@pytest.mark.parametrize("error", [OSError(5, "I/O error"), KeyboardInterrupt])
def test_a_partial_file_that_cannot_be_removed_is_no_second_error(cache, monkeypatch, error):
    """The write's own failure is what counts: the value for an OSError, Ctrl-C for Ctrl-C
    (not turned into the unlink's OSError, which the write would swallow)."""
    def failing_replace(src, dst):
        raise error

    def failing_unlink(path):
        raise OSError(5, "I/O error")

    monkeypatch.setattr(_cache.os, "replace", failing_replace)
    monkeypatch.setattr(_cache.os, "unlink", failing_unlink)
    if isinstance(error, OSError):
        assert _cache.cached("demo", {}, _counting(7)[1]) == 7
    else:
        with pytest.raises(KeyboardInterrupt):
            _cache.cached("demo", {}, _counting(7)[1])


@pytest.mark.parametrize("setting, enabled", [
    ("0", False), ("no", False), ("false", False), (" OFF ", False), ("1", True),
    ("yes", True), ("", True), (None, True)])
def test_the_switch_turns_reading_and_writing_off(cache, monkeypatch, setting, enabled):
    if setting is not None:
        monkeypatch.setenv(_cache.ENV_SWITCH, setting)
    calls, compute = _counting(5)
    _cache.cached("demo", {}, compute)
    _cache.cached("demo", {}, compute)
    assert len(calls) == (1 if enabled else 2)
    assert len(_entries(cache)) == (1 if enabled else 0)


# -- figures: laid out once, drawn once per output ---------------------------------------

def _figures():
    out = {}
    for k in range(3):
        fig = new_figure((7.3 if k else 11.0, 3.0))
        ax1, ax2 = fig.subplots(1, 2)
        ax1.plot(np.arange(50.0), np.sin(np.arange(50.0) / (k + 2)), label="a")
        ax1.set_xlabel(r"$\theta_{k}$ (rad)")
        ax2.semilogy(np.arange(1.0, 50.0), label="b")
        ax2.set_title(f"figure {k}")
        fig.legend(loc="outside lower center")
        out[f"fig{k}"] = fig
    return out


def _render(tmp_path, name, monkeypatch, fork):
    if not fork:
        def no_fork(method=None):
            raise ValueError("no fork here")

        monkeypatch.setattr(multiprocessing, "get_context", no_fork)
    folder = tmp_path / name
    folder.mkdir()
    drawn = {}
    svgs = B._save_figures(folder, _figures(), True,
                           lambda pdfs: drawn.update({s: f.read() for s, f in pdfs.items()}))
    monkeypatch.undo()
    return folder, svgs, drawn


def test_each_figure_is_laid_out_once_and_drawn_once_per_output(tmp_path, monkeypatch):
    layouts, draws = [], []
    execute = ConstrainedLayoutEngine.execute
    from matplotlib.figure import Figure
    draw = Figure.draw
    monkeypatch.setattr(ConstrainedLayoutEngine, "execute",
                        lambda self, fig: layouts.append(fig.get_size_inches()[0])
                        or execute(self, fig))
    monkeypatch.setattr(Figure, "draw", lambda self, r: draws.append(type(r).__name__)
                        or draw(self, r))
    monkeypatch.setattr(multiprocessing, "get_context",
                        lambda method=None: (_ for _ in ()).throw(ValueError("no fork")))
    folder = tmp_path / "f"
    folder.mkdir()
    pdfs = {}
    B._save_figures(folder, _figures(), True,
                    lambda d: pdfs.update({s: f.read() for s, f in d.items()}))
    # three figures, three outputs each; one layout each, in the PNG's draw, and one more
    # for the wide one's PDF (laid out again at the text width, which savefig does in a
    # draw of its own); the 7.3 in ones are shrunk, not laid out again
    assert sorted(layouts) == pytest.approx([7.3, 7.3, 8.8, 11.0])
    assert len(draws) == 9 + 1
    assert sorted(p.name for p in folder.iterdir()) == sorted(
        f"fig{k}.{e}" for k in range(3) for e in ("png", "svg"))
    assert all(d.startswith(b"%PDF") for d in pdfs.values()) and len(pdfs) == 3


def test_a_png_in_one_draw_is_the_png_savefig_writes(tmp_path):
    for fig in _figures().values():
        twin = pickle.loads(pickle.dumps(fig))  # the same figure, not yet drawn
        B._png(fig, tmp_path / "one.png")
        twin.savefig(tmp_path / "savefig.png", dpi=B.PNG_DPI)
        assert (tmp_path / "one.png").read_bytes() == (tmp_path / "savefig.png").read_bytes()


def test_the_forked_renderer_and_the_fallback_write_the_same_files(tmp_path, monkeypatch):
    a, svg_a, pdf_a = _render(tmp_path, "fork", monkeypatch, fork=True)
    b, svg_b, pdf_b = _render(tmp_path, "nofork", monkeypatch, fork=False)
    assert svg_a == svg_b and set(svg_a) == {"fig0", "fig1", "fig2"}
    assert {p.name: p.read_bytes() for p in a.iterdir()} == \
        {p.name: p.read_bytes() for p in b.iterdir()}
    assert set(pdf_a) == set(pdf_b) == set(svg_a)


def test_a_figure_keeps_its_size_and_layout_after_rendering(tmp_path, monkeypatch):
    figs = _figures()
    folder = tmp_path / "f"
    folder.mkdir()
    monkeypatch.setattr(multiprocessing, "get_context",
                        lambda method=None: (_ for _ in ()).throw(ValueError("no fork")))
    B._save_figures(folder, figs, False, lambda d: [f.read() for f in d.values()])
    for fig in figs.values():
        assert isinstance(fig.get_layout_engine(), ConstrainedLayoutEngine)
    assert tuple(figs["fig0"].get_size_inches()) == (11.0, 3.0)
    assert tuple(figs["fig1"].get_size_inches()) == (7.3, 3.0)


# -- the trajectory check against an independent evaluation ------------------------------

def _independent(t, poses, tol):
    """The check's verdicts from singularity_measures, pose by pose."""
    inside, dA, dB, cond = [], [], [], []
    for pose in poses:
        try:
            m = singularity_measures(pose)
        except UnreachablePoseError:
            inside.append(False)
            dA.append(np.nan), dB.append(np.nan), cond.append(np.nan)
            continue
        inside.append(True)
        dA.append(float(m.det_A_normalized)), dB.append(float(m.det_B_normalized))
        cond.append(float(m.condition_number))
    inside, dA, dB, cond = map(np.array, (inside, dA, dB, cond))
    singular = inside & ((np.abs(dA) < tol) | (np.abs(dB) < tol))
    singular[1:] |= inside[1:] & inside[:-1] & (np.sign(dA[1:]) != np.sign(dA[:-1]))
    return inside, dA, dB, cond, singular


@pytest.mark.parametrize("path", ["circle", "through_type_II", "leaves_the_workspace"])
def test_the_trajectory_check_equals_singularity_measures_pose_by_pose(path):
    """Within 1e-12 (relative): the batched check's extremes, flags and first times."""
    if path == "circle":
        t, poses = rrr.get_scenario("1").reference()
        t, poses = t[::10], poses[::10]
    elif path == "through_type_II":  # phi = 0.6 rad: det A changes sign near x = 0.35 m
        x = np.linspace(0.25, 0.45, 81)
        poses = np.column_stack([x, np.full_like(x, -0.112), np.full_like(x, 0.6)])
        t = np.arange(len(x)) * 0.01
    else:  # from inside to beyond every chain's reach
        x = np.linspace(0.5, 1.6, 45)
        poses = np.column_stack([x, np.full_like(x, 0.3), np.zeros_like(x)])
        t = np.arange(len(x)) * 0.01
    tol = 1e-3
    c = check_trajectory(t, poses, tol=tol)
    inside, dA, dB, cond, singular = _independent(t, poses, tol)
    assert c.inside_workspace == bool(inside.all())
    assert c.crosses_singularity == bool(singular.any())

    def first(m):
        return float(t[np.argmax(m)]) if m.any() else None

    assert c.first_outside_time_s == first(~inside)
    assert c.first_singular_time_s == first(singular)
    assert c.min_abs_det_A_normalized == pytest.approx(np.min(np.abs(dA[inside])), rel=1e-12)
    assert c.min_abs_det_B_normalized == pytest.approx(np.min(np.abs(dB[inside])), rel=1e-12)
    assert c.max_condition_number == pytest.approx(np.max(cond[inside]), rel=1e-12)
    if path == "through_type_II":
        assert c.crosses_singularity and c.min_abs_det_A_normalized < 0.05
        assert np.any(np.diff(np.sign(dA)) != 0)
    if path == "leaves_the_workspace":
        assert not c.inside_workspace and inside[0] and not inside[-1]
