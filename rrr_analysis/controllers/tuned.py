"""The paper's laws with tuned gains: ``NONSYNC-TUNED``, ``SYNC1-TUNED``, ``SYNC2-TUNED``.

Each is its law with the settings :func:`rrr_analysis.tune` found (:data:`TUNED`, written
by ``python scripts/tune_laws.py --write``, which records the scenarios, the tuned keys and
their bounds, the cost and the time).  The tuned keys take the tuned values (a scenario
that sets one of them to anything but its default is refused, naming it); every other
setting is the scenario's.  ``TUNED`` is data, not a hidden constant:
the report prints it, and ``tests/test_tuned.py`` checks that each tuned law's cost is below
its paper law's on the scenarios it was tuned for.
"""

from __future__ import annotations

import functools

__all__ = ["TUNED", "TUNED_SUFFIX", "tuned_settings", "tuned_law", "tuned_factory"]

#: the suffix of a tuned law's name
TUNED_SUFFIX = "-TUNED"

# <!-- generated: tuned (scripts/tune_laws.py --write) -->
TUNED: dict = {'NONSYNC': {'best_settings': {'control.smc.K': 722.2692720567923,
                               'control.smc.C': 111.76200055725467},
             'parameters': {'control.smc.K': [0.1, 1000.0],
                            'control.smc.C': [0.1, 1000.0]},
             'scenarios': ['2', '4'],
             'method': 'gradient',
             'cost_initial': 20.444657685094533,
             'cost_best': 1.8455825004759723,
             'wall_time_s': 1.0514522980010952,
             'evaluations': 28,
             'status': 'Solve_Succeeded',
             'cost_weights': {'sync_weight': 0.1, 'voltage_weight': 1.0}},
 'SYNC1': {'best_settings': {'control.fuzzy.bandwidth': 10.099421690919785,
                             'control.fuzzy.e_scale': 0.034923718734788674,
                             'control.anfis.gain_V': 0.18076800684422506},
           'parameters': {'control.fuzzy.bandwidth': [0.1, 30.0],
                          'control.fuzzy.e_scale': [0.002, 0.5],
                          'control.anfis.gain_V': [0.0, 2.0]},
           'scenarios': ['2', '4'],
           'method': 'Powell',
           'cost_initial': 4.000701590160573,
           'cost_best': 2.7093888967058994,
           'wall_time_s': 35.961284372999216,
           'evaluations': 200,
           'status': 'Maximum number of function evaluations has been exceeded.',
           'cost_weights': {'sync_weight': 0.1, 'voltage_weight': 1.0}},
 'SYNC2': {'best_settings': {'control.smc.K': 964.47793846548,
                             'control.smc.C': 61.03543631884135,
                             'control.pidnn.output_gain_V': 0.0011035318306416462},
           'parameters': {'control.smc.K': [0.1, 1000.0],
                          'control.smc.C': [0.1, 1000.0],
                          'control.pidnn.output_gain_V': [0.0, 1.0]},
           'scenarios': ['2', '4'],
           'method': 'Powell',
           'cost_initial': 23.21857005983405,
           'cost_best': 1.9946411800709847,
           'wall_time_s': 2.7856008859998838,
           'evaluations': 166,
           'status': 'Optimization terminated successfully.',
           'cost_weights': {'sync_weight': 0.1, 'voltage_weight': 1.0}}}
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


def _value(settings, key):
    group, name = key.removeprefix("control.").split(".", 1)
    return getattr(getattr(settings, group), name)


def tuned_law(name: str, settings):
    """``<name>-TUNED`` on ``settings``: the registered law ``name`` built with the tuned
    values over the scenario's settings.

    A scenario that sets a tuned key to anything but its default contradicts the tuned
    law: it is refused (ConfigError naming the key) rather than ignored, or silently run as
    another law than the one named."""
    from ..errors import ConfigError
    from . import LAWS, ControlSettings

    best = TUNED[name]["best_settings"]
    default = ControlSettings()
    clash = [k for k in best if _value(settings, k) != _value(default, k)]
    if clash:
        tuned = ", ".join(f"{k} = {best[k]:.6g}" for k in clash)
        raise ConfigError(f"{name}{TUNED_SUFFIX}: {', '.join(clash)} = "
                          f"{', '.join(repr(_value(settings, k)) for k in clash)}: a tuned "
                          f"setting of this law (tuned: {tuned}); set it on {name} "
                          "instead")
    return LAWS[name](tuned_settings(settings, best))


def tuned_factory(name: str):
    """The factory of ``<name>-TUNED``: :func:`tuned_law` with ``name`` bound.

    The factory is made when the package is imported; the law is built by
    :func:`tuned_law` when the factory is called."""
    # made at import (the law registry), before mutmut can switch a mutant in: not mutated
    law = functools.partial(tuned_law, name)  # pragma: no mutate
    law.__doc__ = f"{name} with the settings of rrr.tune (TUNED[{name!r}])."  # pragma: no mutate
    return law
