"""Numerical verification of the Lyapunov learning-rate condition, eqs. (24)-(34).

For each step and actuator the PIDNNC records eps_j, S_j, q and eta.  With
A = sum_j eps_j K_j S_j and B = sum_j K_j^2 S_j^2, the predicted difference of eq. (25)
with eq. (33) is dV2(eta) = A q eta + B q^2 eta^2 / 2: non-positive exactly for eta between
0 and 2 eta*, eta* = -A / (B q) being eq. (34).  The *realized* difference
V2(t+1) - V2(t) comes from the simulated closed loop, where the inputs are measured errors
and not the functions of the weights that eqs. (28)-(30) assume.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from ..simulation import SimulationResult, simulate

__all__ = ["LyapunovReport", "lyapunov_check", "lyapunov_report", "ROUNDING"]

#: predicted dV2 up to ROUNDING * V2 counts as non-positive (floating-point rounding)
ROUNDING = 1e-10


@dataclass(frozen=True)
class LyapunovReport:
    """Summary of the check; ``ok`` when the predicted condition holds at every step."""

    case: str
    controller: str
    steps: int
    predicted_dV2_max: float
    predicted_nonpositive_fraction: float
    realized_nonpositive_fraction: float
    realized_nonpositive_fraction_after_transient: float
    transient_s: float
    eta_min: float
    eta_max: float
    eta_in_interval_fraction: float
    eta_interval_position_mean: float
    guard_hits: dict
    realized_positive_steps: int

    @property
    def ok(self) -> bool:
        return self.predicted_nonpositive_fraction == 1.0

    def to_dict(self) -> dict:
        d = asdict(self)
        d["ok"] = self.ok
        return d

    def verdict(self) -> str:
        lines = [f"predicted dV2 (eq. 25 with eq. 34) <= 0 at "
                 f"{self.predicted_nonpositive_fraction:.1%} of steps (max "
                 f"{self.predicted_dV2_max:.3g})"]
        r, ra = self.realized_nonpositive_fraction, \
            self.realized_nonpositive_fraction_after_transient
        lines.append(f"realized dV2 <= 0 at {r:.1%} of steps ({ra:.1%} after the first "
                     f"{self.transient_s:g} s)")
        if ra < 0.9:
            lines.append(f"The realized dV2 is positive at {1 - ra:.0%} of the steps after "
                         "the transient: eq. (34) does not make V2 decrease in the closed "
                         "loop.")
        return "\n".join(lines)


def lyapunov_check(case, controller="SYNC2", params=None, transient_s=1.0, **overrides):
    """Run ``case`` and check the learning-rate condition per step and actuator.

    Returns
    -------
    report : LyapunovReport
    result : SimulationResult
        The run, with ``internals['eta_interval']`` (steps, 3, 2) added.

    Raises
    ------
    ValueError
        If ``controller`` has no PIDNNC (only SYNC2 has), or for bad case settings.
    """
    if controller != "SYNC2":
        raise ValueError(f"controller {controller!r}: the Lyapunov learning rate belongs to "
                         "the PIDNNC of SYNC2")
    if not transient_s >= 0:
        raise ValueError(f"transient_s = {transient_s!r}: must be >= 0")
    result: SimulationResult = simulate(case, controller, params, **overrides)
    return lyapunov_report(result, transient_s), result


def lyapunov_report(result: SimulationResult, transient_s=1.0) -> LyapunovReport:
    """The check of :func:`lyapunov_check` on an existing SYNC2 run (adds
    ``internals['eta_interval']``)."""
    if result.controller != "SYNC2" or "pred_dV2" not in result.internals:
        raise ValueError(f"run of {result.controller!r}: the Lyapunov check needs a SYNC2 run")
    I = result.internals  # noqa: E741
    s = result.settings["control"].get("pidnn", {})
    eps_min, eps_max = s.get("eps_min", -0.05), s.get("eps_max", 0.05)
    Kj = (eps_max - eps_min) / 2.0
    A = np.sum(I["eps"] * Kj * I["S"], axis=2)
    B = np.sum((Kj * I["S"]) ** 2, axis=2)
    q, eta, pred, V2 = I["q"], I["eta"], I["pred_dV2"], I["V2"]
    with np.errstate(divide="ignore", invalid="ignore"):
        edge = np.where((q != 0) & (B != 0), -2 * A / (B * q), 0.0)  # 2 eta*
    lo, hi = np.minimum(0, edge), np.maximum(0, edge)
    I["eta_interval"] = np.stack([lo, hi], axis=-1)
    width = hi - lo
    inside = (eta >= lo) & (eta <= hi)
    pos = np.where(width > 0, (eta - lo) / np.where(width > 0, width, 1), np.nan)
    tol = ROUNDING * np.maximum(V2, np.finfo(float).tiny)
    realized = I["realized_dV2"]
    t = result.t[:-2]
    after = t >= transient_s
    rtol = ROUNDING * np.maximum(V2[:-1], np.finfo(float).tiny)
    return LyapunovReport(
        case=result.case, controller=result.controller, steps=int(pred.shape[0]),
        predicted_dV2_max=float(np.max(pred)),
        predicted_nonpositive_fraction=float(np.mean(pred <= tol)),
        realized_nonpositive_fraction=float(np.mean(realized <= rtol)),
        realized_nonpositive_fraction_after_transient=float(
            np.mean(realized[after] <= rtol[after])) if after.any() else float("nan"),
        transient_s=float(transient_s),
        eta_min=float(np.min(eta)), eta_max=float(np.max(eta)),
        eta_in_interval_fraction=float(np.mean(inside)),
        eta_interval_position_mean=float(np.nanmean(pos)) if np.any(np.isfinite(pos))
        else float("nan"),
        guard_hits=dict(result.guard_hits),
        realized_positive_steps=int(np.count_nonzero(realized > rtol)),
    )
