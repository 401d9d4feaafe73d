"""The report's section cache when things go wrong: an entry of another layout, a value that
cannot be kept, a failed or interrupted write (no partial file is ever left), and the
switch that turns the cache off."""

import hashlib
import pickle

import pytest

from rrr_analysis.report import _cache


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("RRR_ANALYSIS_CACHE", str(tmp_path / "cache"))
    monkeypatch.delenv(_cache.ENV_SWITCH, raising=False)
    return tmp_path / "cache"


def counting(value):
    calls = []

    def compute():
        calls.append(1)
        return value

    return calls, compute


def entries(cache):
    folder = cache / f"compiled-v1/{_cache.CACHE_VERSION}"
    return sorted(p.name for p in folder.iterdir()) if folder.exists() else []


@pytest.mark.parametrize("body", [b"not a pickle at all",
                                  b"cno_such_module\nThing\n.",  # a class gone since
                                  pickle.dumps([1, 2])[:-1]])  # no STOP: truncated pickle
def test_a_whole_entry_that_does_not_unpickle_is_computed_again_and_replaced(cache, body):
    path = _cache.entry_path("demo", {"k": 1})
    path.parent.mkdir(parents=True)
    path.write_bytes(body + _cache.SEAL + hashlib.sha256(body).digest())  # a valid seal
    calls, compute = counting({"v": 3.5})
    assert _cache.cached("demo", {"k": 1}, compute) == {"v": 3.5}
    assert len(calls) == 1
    good = pickle.dumps({"v": 3.5}, protocol=pickle.HIGHEST_PROTOCOL)
    assert path.read_bytes() == good + _cache.SEAL + hashlib.sha256(good).digest()
    assert _cache.cached("demo", {"k": 1}, compute) == {"v": 3.5} and len(calls) == 1


def test_a_value_that_cannot_be_pickled_is_returned_and_not_kept(cache):
    def value(x):  # a local function: no pickle
        return x

    calls, compute = counting(value)
    assert _cache.cached("demo", {}, compute) is value
    assert _cache.cached("demo", {}, compute) is value
    assert len(calls) == 2
    assert entries(cache) == []  # neither the entry nor a partial file


@pytest.mark.parametrize("error", [OSError(28, "No space left on device"), KeyboardInterrupt])
def test_a_failed_or_interrupted_write_leaves_no_partial_file(cache, monkeypatch, error):
    def failing_replace(src, dst):
        raise error

    monkeypatch.setattr(_cache.os, "replace", failing_replace)
    calls, compute = counting([1.0])
    if isinstance(error, OSError):  # best effort: the value, not kept
        assert _cache.cached("demo", {}, compute) == [1.0]
    else:  # Ctrl-C goes on up
        with pytest.raises(KeyboardInterrupt):
            _cache.cached("demo", {}, compute)
    assert entries(cache) == []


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
        assert _cache.cached("demo", {}, counting(7)[1]) == 7
    else:
        with pytest.raises(KeyboardInterrupt):
            _cache.cached("demo", {}, counting(7)[1])


@pytest.mark.parametrize("setting, enabled", [
    ("0", False), ("no", False), ("false", False), (" OFF ", False), ("1", True),
    ("yes", True), ("", True), (None, True)])
def test_the_switch_turns_reading_and_writing_off(cache, monkeypatch, setting, enabled):
    if setting is not None:
        monkeypatch.setenv(_cache.ENV_SWITCH, setting)
    calls, compute = counting(5)
    _cache.cached("demo", {}, compute)
    _cache.cached("demo", {}, compute)
    assert len(calls) == (1 if enabled else 2)
    assert len(entries(cache)) == (1 if enabled else 0)
