"""The paper's laws with tuned gains: ``NONSYNC-TUNED``, ``SYNC1-TUNED``, ``SYNC2-TUNED``.

Each is its law with the settings :func:`rrr_analysis.tune` found (:data:`TUNED`, written
by ``python scripts/tune_laws.py --write``, which records the scenarios, the tuned keys and
their bounds, the cost and the time).  The tuned keys override the scenario's values of the
same keys; every other setting is the scenario's.  ``TUNED`` is data, not a hidden constant:
the report prints it, and ``tests/test_tuned.py`` checks that each tuned law's cost is below
its paper law's on the scenarios it was tuned for.
"""

from __future__ import annotations

__all__ = ["TUNED", "TUNED_SUFFIX", "tuned_settings", "tuned_factory"]

#: the suffix of a tuned law's name
TUNED_SUFFIX = "-TUNED"

# <!-- generated: tuned (scripts/tune_laws.py --write) -->
TUNED: dict = {}
# <!-- end: tuned -->


def tuned_settings(settings, overrides: dict):
    """``settings`` (a ControlSettings) with the dotted ``control.*`` keys of ``overrides``
    set."""
    from . import ControlSettings

    data = settings.to_dict()
    for key, value in overrides.items():
        group, name = key.removeprefix("control.").split(".", 1)
        data[group] = {**data[group], name: value}
    return ControlSettings.from_dict(data)


def tuned_factory(name: str):
    """The factory of ``<name>-TUNED``: the registered law ``name`` built with the tuned
    values over the scenario's settings."""
    def factory(settings):
        from . import LAWS

        return LAWS[name](tuned_settings(settings, TUNED[name]["best_settings"]))
    factory.__doc__ = f"{name} with the settings of rrr.tune (TUNED[{name!r}])."
    return factory
