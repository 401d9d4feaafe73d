"""Settings for the whole test session."""

import os
import sys

import pytest


@pytest.fixture(autouse=True)
def _compile_into_tmpdir_where_it_is_watched(request, monkeypatch, tmp_path_factory):
    """Tests that watch a private TMPDIR for a compile folder (tests/test_cli.py's ``tmpenv``)
    get an unusable cache: their commands compile into TMPDIR, as without a cache, and the
    test sees the compile folder appear and go."""
    if "tmpenv" in request.fixturenames:
        blocker = tmp_path_factory.mktemp("no_cache") / "a_file"
        blocker.write_text("")
        monkeypatch.setenv("RRR_ANALYSIS_CACHE", str(blocker / "cache"))


def clear_model_caches(environ) -> int:
    """Under mutmut (``MUTANT_UNDER_TEST`` in ``environ``), empty every cache
    (a ``functools`` one, or another with its ``cache_clear``) that a module of the package
    defines (the built kinematic and dynamic models, the compiled plants, the settings, the
    paper's scenarios); returns how many (0 without mutmut)."""
    if "MUTANT_UNDER_TEST" not in environ:
        return 0
    cleared = 0
    for name, module in list(sys.modules.items()):
        if name == "rrr_analysis" or name.startswith("rrr_analysis."):
            for obj in list(vars(module).values()):
                if callable(getattr(obj, "cache_clear", None)) and getattr(
                        obj, "__module__", None) == name:
                    obj.cache_clear()
                    cleared += 1
    return cleared


@pytest.fixture(autouse=True)
def _models_built_afresh_under_mutmut():
    """Under mutmut (which sets ``MUTANT_UNDER_TEST``, to "stats" while it maps tests to the
    functions they call), each test builds the models it uses: a cached model is built once,
    by the first test that asks for it, so mutmut would credit that test alone with covering
    the builder (``KinematicModel.__init__``, the dynamics builders), and a model cached
    before a mutant's tests run would not carry the mutant.  Without mutmut, nothing."""
    clear_model_caches(os.environ)
