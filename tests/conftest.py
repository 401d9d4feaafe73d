"""Settings for the whole test session."""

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
