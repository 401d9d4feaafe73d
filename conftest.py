"""Settings for the whole test session: the tests in tests/ and the doctests of the package."""

import os

import pytest


@pytest.fixture(scope="session", autouse=True)
def compile_cache(tmp_path_factory):
    """A cache of compiled libraries of the session's own (inherited by every subprocess), so
    that the tests never write to, nor read from, the user's cache.  Under pytest-xdist the
    workers share one (the cache is safe for processes that build the same library at once),
    so that each library is compiled once per session, not once per worker."""
    mp = pytest.MonkeyPatch()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        folder = tmp_path_factory.getbasetemp().parent / "compile_cache"
        folder.mkdir(exist_ok=True)
    else:
        folder = tmp_path_factory.mktemp("compile_cache")
    mp.setenv("RRR_ANALYSIS_CACHE", str(folder))
    mp.delenv("RRR_ANALYSIS_QUIET", raising=False)
    yield folder
    mp.undo()
