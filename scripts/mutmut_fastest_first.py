"""``mutmut`` whose fork server hands each mutant's tests to pytest fastest first.

mutmut's fork runner sorts a mutant's tests by their measured duration, so that a killed
mutant dies at the fastest test that catches it; its fork-server runner
(``process_isolation = "forkserver"``, which ``pyproject.toml`` sets for the Dask tests)
sends them in the order of a Python set.  A killed mutant of a function that hundreds of
tests call then runs, on average, half of them first: minutes instead of seconds.  This
wrapper sorts them as the fork runner does, then runs mutmut's command line unchanged
(``python scripts/mutmut_fastest_first.py run NAME ...``); ``scripts/mutation.py run``
starts mutmut through it.
"""

from __future__ import annotations

import sys


def fastest_first(tests, duration_by_test: dict[str, float]) -> list[str]:
    """The test ids ``tests`` sorted by measured duration, fastest first (a test not
    measured yet first, as taking no time); ties by id, so the order is reproducible."""
    return sorted(tests, key=lambda t: (duration_by_test.get(t, 0.0), t))


def patch(runner_class, durations) -> None:
    """Make ``runner_class.submit(self, mutant_name, tests, ...)`` pass ``tests`` fastest
    first, by the durations ``durations()`` returns when it is called."""
    submit = runner_class.submit

    def submit_fastest_first(self, mutant_name, tests, *args, **kwargs):
        return submit(self, mutant_name, fastest_first(tests, durations()), *args, **kwargs)

    runner_class.submit = submit_fastest_first


def main() -> int:
    from mutmut.__main__ import cli
    from mutmut.state import state
    from mutmut.workers import isolation

    patch(isolation.ForkServerRunner, lambda: state().duration_by_test)
    sys.argv[0] = "mutmut"
    return cli()


if __name__ == "__main__":
    sys.exit(main())
