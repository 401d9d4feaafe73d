"""Figures outside pyplot, for every plotting function of the report package.

A :class:`matplotlib.figure.Figure` on its own Agg canvas renders to PNG, SVG and PDF
whatever backend the user chose (or none, on a machine without a display), never selects
or changes one, and is freed with its last reference: there is nothing to close.
"""

from __future__ import annotations

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

__all__ = ["new_figure"]


def new_figure(figsize, layout="constrained") -> Figure:
    """A figure of ``figsize`` (in) on an Agg canvas; constrained layout by default, so
    labels, legends and titles stay inside it when saved without ``bbox_inches``."""
    fig = Figure(figsize=figsize, layout=layout)
    FigureCanvasAgg(fig)
    return fig
