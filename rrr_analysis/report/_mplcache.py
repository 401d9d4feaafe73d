"""Caches of matplotlib's text measurements shared by every figure of a report.

matplotlib measures each piece of text anew for every renderer (one per figure and
format) and keeps only the last 50 parsed math expressions; a report's two dozen figures
repeat the same tick labels, axis labels and mathtext in each format.  Inside
:func:`shared_text_caches` the measurements are kept per renderer *class* and dpi (what
they depend on), and the parsed mathtext in a larger cache.  Both are matplotlib
internals: where they are not as expected, nothing is changed.
"""

from __future__ import annotations

import contextlib
import functools

import matplotlib.mathtext as _mathtext
import matplotlib.text as _text

__all__ = ["shared_text_caches"]

#: parsed math expressions kept (matplotlib keeps 50)
MATHTEXT_CACHE = 4096
_METRICS: dict = {}


def _shared_metrics_function(original):
    def get(renderer):
        own = original(renderer)
        store = _METRICS.setdefault(type(renderer), {})

        def metrics(text, fontprop, ismath, dpi):
            key = (text, fontprop, ismath, dpi)
            try:
                return store[key]
            except KeyError:
                value = store[key] = own(text, fontprop, ismath, dpi)
                return value
            except TypeError:  # unhashable: no cache
                return own(text, fontprop, ismath, dpi)

        return metrics

    return get


@contextlib.contextmanager
def shared_text_caches():
    """Share text measurements between the figures drawn inside; restore on exit."""
    original_fn = getattr(_text, "_get_text_metrics_function", None)
    parser = getattr(_mathtext, "MathTextParser", None)
    original_parse = getattr(parser, "_parse_cached", None) if parser else None
    if original_fn is not None:
        _text._get_text_metrics_function = _shared_metrics_function(original_fn)
    if original_parse is not None and hasattr(original_parse, "__wrapped__"):
        parser._parse_cached = functools.lru_cache(MATHTEXT_CACHE)(original_parse.__wrapped__)
    try:
        yield
    finally:
        if original_fn is not None:
            _text._get_text_metrics_function = original_fn
        if original_parse is not None:
            parser._parse_cached = original_parse
        _METRICS.clear()
