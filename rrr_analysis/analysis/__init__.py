"""Analyses: the SMC loop with python-control, and the Lyapunov learning-rate check."""

from .lyapunov import LyapunovReport, lyapunov_check, lyapunov_report
from .smc import (
    SMCLoop,
    closed_loop_poles,
    coupling_along_trajectory,
    dt_sweep,
    full_analysis,
    loop_analysis,
    mismatch_sweep,
    smc_loop,
)

__all__ = ["SMCLoop", "smc_loop", "closed_loop_poles", "loop_analysis", "dt_sweep",
           "mismatch_sweep", "coupling_along_trajectory", "LyapunovReport", "lyapunov_check",
           "lyapunov_report", "full_analysis"]
