"""The report's analysis figures keep every text inside the canvas and no title runs into
the next panel, at their own size (PNG, SVG) and at the size the PDF lays them out at."""

import itertools

import pytest

import rrr_analysis as rrr
from rrr_analysis.analysis.smc import full_analysis
from rrr_analysis.report import analysis_figures as af
from rrr_analysis.report.pdf import figure_size


@pytest.fixture(scope="module")
def summary():
    return full_analysis(rrr.RobotParams.paper(), tracking=False)


@pytest.mark.parametrize("size", ["own", "pdf"])
@pytest.mark.parametrize("plot", [af.plot_pole_map, af.plot_mismatch, af.plot_dt_sweep,
                                  af.plot_coupling])
def test_texts_stay_on_the_canvas_and_titles_within_their_panels(summary, plot, size):
    fig = plot(summary)
    if size == "pdf":
        fig.set_size_inches(figure_size(fig.get_size_inches()))
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    drawn, w, h = fig.get_tightbbox(r), *fig.get_size_inches()  # inches
    assert drawn.x0 >= -0.01 and drawn.y0 >= -0.01, drawn
    assert drawn.x1 <= w + 0.01 and drawn.y1 <= h + 0.01, (drawn, (w, h))
    titles = [(ax, ax.title.get_window_extent(r)) for ax in fig.axes if ax.get_title()]
    for ax, bb in titles:
        assert bb.width <= ax.bbox.width + 1, (ax.get_title(), bb.width, ax.bbox.width)
    for (a, ba), (b, bb) in itertools.combinations(titles, 2):
        assert not ba.overlaps(bb), (a.get_title(), b.get_title())
