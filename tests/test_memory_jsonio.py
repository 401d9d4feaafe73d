"""The memory check before a run allocates (the bytes it would need, recomputed here, against
80 % of what is available) and strict JSON output (no NaN or Infinity ever written: null
instead; everything else round-trips)."""

import io
import json
import math
import os
from pathlib import Path

import numpy as np
import pytest

from rrr_analysis import _memory
from rrr_analysis._memory import available_bytes, check_memory, human_bytes
from rrr_analysis.errors import RunTooLargeError
from rrr_analysis.jsonio import dumps, jsonable, write_json
from rrr_analysis.simulation import check_run_size

# -- memory -------------------------------------------------------------------------------


@pytest.mark.parametrize("n, text", [
    (0, "0 B"), (999, "999 B"), (999.6, "1 kB"), (1000, "1 kB"), (1234, "1.23 kB"),
    (999_600, "1 MB"), (13.5e6, "13.5 MB"), (2.9e12, "2.9 TB"), (5e15, "5000 TB")])
def test_human_bytes_three_significant_digits_in_decimal_units(n, text):
    assert human_bytes(n) == text


def test_memory_within_the_fraction_is_accepted_and_beyond_it_refused():
    check_memory(800, "x", available=1000)  # exactly 80 %: accepted
    with pytest.raises(RunTooLargeError,
                       match=r"^the map: would need about 801 B of memory, and 1 kB is "
                             r"available$"):
        check_memory(801, "the map", available=1000)
    check_memory(900, "x", available=1000, fraction=0.9)
    with pytest.raises(RunTooLargeError):
        check_memory(900, "x", available=1000, fraction=0.89)


def test_without_a_known_memory_nothing_is_refused(monkeypatch):
    monkeypatch.setattr(_memory, "available_bytes", lambda: None)
    check_memory(10**30, "x")


@pytest.mark.parametrize("dt_s, duration_s, substeps", [(0.01, 6.0, 1), (0.01, 6.0, 50),
                                                         (0.001, 2.5, 7)])
def test_a_run_is_refused_with_the_memory_it_would_need(dt_s, duration_s, substeps):
    """The run holds 2500 B per control period and 400 B per tracking-law update (the
    measured 2.1 kB and 0.3 kB, with margin): refused beyond 80 % of the memory."""
    n = round(duration_s / dt_s)
    need = n * 2500 + n * substeps * 400
    assert check_run_size(dt_s, duration_s, substeps, available_bytes=need / 0.8) == n
    short = need / 0.8 - 10
    with pytest.raises(RunTooLargeError) as info:
        check_run_size(dt_s, duration_s, substeps, available_bytes=short)
    msg = str(info.value)
    assert f"would need about {human_bytes(need)} of memory" in msg
    assert f"and {human_bytes(short)} is available" in msg
    assert f"duration_s = {duration_s!r} with dt_s = {dt_s!r} (smc_substeps = {substeps})" \
        in msg


def _fake_open(text=None, error=None):
    def fake(path, *args, **kwargs):
        assert path == "/proc/meminfo"
        if error is not None:
            raise error
        return io.StringIO(text)
    return fake


def test_available_memory_is_memavailable_of_proc_meminfo(monkeypatch):
    monkeypatch.setattr(_memory, "open", _fake_open(
        "MemTotal:       16000000 kB\nMemFree:   100 kB\nMemAvailable:    123456 kB\n"),
        raising=False)
    assert available_bytes() == 123456 * 1024


@pytest.mark.parametrize("meminfo", [
    "MemTotal: 16000000 kB\n",  # an old kernel: no MemAvailable
    "MemAvailable: lots kB\n", "MemAvailable:\n", OSError("no /proc")])
def test_without_memavailable_the_physical_memory_counts(monkeypatch, meminfo):
    fake = _fake_open(error=meminfo) if isinstance(meminfo, OSError) else _fake_open(meminfo)
    monkeypatch.setattr(_memory, "open", fake, raising=False)
    assert available_bytes() == os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")

    def no_sysconf(name):
        raise ValueError(name)

    monkeypatch.setattr(_memory.os, "sysconf", no_sysconf)
    assert available_bytes() is None


def test_the_real_meminfo_is_read():
    """Against this machine's /proc/meminfo, read here (within 20 %: it changes)."""
    try:
        line = next(ln for ln in Path("/proc/meminfo").read_text().splitlines()
                    if ln.startswith("MemAvailable:"))
    except (OSError, StopIteration):
        pytest.skip("no MemAvailable on this system")
    assert available_bytes() == pytest.approx(int(line.split()[1]) * 1024, rel=0.2)


# -- JSON ---------------------------------------------------------------------------------


def _strict_load(text):
    def refuse(const):
        raise AssertionError(f"non-strict JSON constant {const}")

    return json.loads(text, parse_constant=refuse)


def test_non_finite_numbers_become_null_everywhere():
    obj = {"nan": float("nan"), "inf": math.inf, "-inf": -math.inf,
           "np": np.float64("nan"), "f32": np.float32("inf"),
           "nested": [{"a": (1.0, np.nan)}, np.array([[1.5, np.inf], [-np.inf, 2.0]])]}
    text = dumps(obj)
    for bad in ("NaN", "Infinity"):
        assert bad not in text
    assert _strict_load(text) == {"nan": None, "inf": None, "-inf": None, "np": None,
                                  "f32": None,
                                  "nested": [{"a": [1.0, None]}, [[1.5, None], [None, 2.0]]]}


def test_numpy_and_python_values_become_plain_json_types():
    out = jsonable({1: np.int64(7), "b": np.bool_(True), "f": np.float32(0.5),
                    "t": (1, 2), "p": Path("/x/y"), "s": "µ", "none": None, "i": True})
    assert out == {"1": 7, "b": True, "f": 0.5, "t": [1, 2], "p": "/x/y", "s": "µ",
                   "none": None, "i": True}
    assert [type(out[k]) for k in ("1", "b", "f", "t", "p")] == [int, bool, float, list, str]


@pytest.mark.parametrize("value", [{1, 2}, 1 + 2j, object(), b"bytes"])
def test_anything_else_is_refused_by_its_type(value):
    with pytest.raises(TypeError, match=f"not JSON serializable: {type(value).__name__}"):
        dumps({"x": [value]})


def test_finite_numbers_round_trip_exactly(tmp_path):
    values = [0.1 + 0.2, 1e-300, 5e-324, 1.7976931348623157e308, -0.0, 2**53 + 1,
              -(2**63), float(np.float32(0.1))]
    path = tmp_path / "v.json"
    write_json(path, {"values": values, "arr": np.array(values[:4])}, indent=None)
    text = path.read_text(encoding="utf-8")
    assert text.endswith("}\n") and text.count("\n") == 1
    back = _strict_load(text)
    assert back["values"] == values
    assert [math.copysign(1, v) for v in back["values"]] == [math.copysign(1, v)
                                                             for v in values]
    assert back["arr"] == values[:4]


def test_write_json_writes_utf8_with_the_indent_and_a_final_newline(tmp_path):
    path = tmp_path / "m.json"
    write_json(path, {"unit": "µm", "x": [1, 2]}, indent=1)
    assert path.read_bytes() == b'{\n "unit": "\\u00b5m",\n "x": [\n  1,\n  2\n ]\n}\n'
