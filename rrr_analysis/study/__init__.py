"""Robustness studies: Monte-Carlo, Latin-hypercube, grid and Sobol sweeps of the closed
loop, run in chunks on Dask (or in this process) with every finished chunk saved.

Declare a study in TOML (or as a :class:`Study`), run it with :func:`run_study` or
``rrr-sweep STUDY.toml --out DIR``.  Needs the ``study`` extra (``pip install
"rrr_analysis[study]"``: dask, distributed, pyarrow, SALib, pandas), imported only here.
"""

from .run import StudyResult, run_study
from .spec import Study, Vary

__all__ = ["Study", "Vary", "run_study", "StudyResult"]
