"""Comparison figures of the controllers on one case (the paper's Figs. 7-9)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

__all__ = ["COLORS", "case_figures"]

COLORS = {"NONSYNC": "tab:blue", "SYNC1": "tab:green", "SYNC2": "tab:red"}


def _each(ax_list, results, fn):
    for name, r in results.items():
        for k, ax in enumerate(ax_list):
            fn(ax, k, name, r, COLORS.get(name, None))


def fig_platform(results, title):
    """(a) the platform path against the reference, and its error over time."""
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(11, 4.4))
    ref = next(iter(results.values())).pose_ref
    ax.plot(ref[:, 0] * 1e3, ref[:, 1] * 1e3, "k--", lw=1.2, label="reference")
    for name, r in results.items():
        ax.plot(r.pose[:, 0] * 1e3, r.pose[:, 1] * 1e3, color=COLORS.get(name), lw=1,
                label=name)
        ax2.semilogy(r.t, np.maximum(r.platform_error_m * 1e3, 1e-4), color=COLORS.get(name),
                     lw=1, label=name)
    ax.set_aspect("equal")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_title(f"{title}: (a) platform path")
    ax.legend(fontsize=8)
    ax2.axhline(1.0, color="0.5", ls=":", lw=1)
    ax2.set_xlabel("t (s)")
    ax2.set_ylabel("platform position error (mm)")
    ax2.set_title("(a) platform error")
    fig.tight_layout()
    return fig


def _three(results, title, ylabel, series, ref=None):
    fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True)

    def draw(ax, k, name, r, c):
        ax.plot(r.t[: len(series(r))], series(r)[:, k], color=c, lw=1, label=name)

    _each(axes, results, draw)
    if ref is not None:
        r0 = next(iter(results.values()))
        for k, ax in enumerate(axes):
            ax.plot(r0.t, ref(r0)[:, k], "k--", lw=1, label="reference")
    for k, ax in enumerate(axes):
        ax.set_ylabel(f"{ylabel} {k + 1}", fontsize=8)
    axes[0].legend(fontsize=7, ncol=4)
    axes[0].set_title(title)
    axes[-1].set_xlabel("t (s)")
    fig.tight_layout()
    return fig


def fig_lyapunov(result, report, title):
    t = result.t[:-1]
    internals = result.internals
    fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    for k in range(3):
        axes[0].plot(t, internals["eta"][:, k], lw=0.8, label=f"actuator {k + 1}")
        axes[1].plot(t, internals["pred_dV2"][:, k], lw=0.8)
        axes[2].plot(t[:-1], internals["realized_dV2"][:, k], lw=0.8)
    axes[0].set_yscale("symlog", linthresh=1e-3)
    axes[0].set_ylabel("eta (eq. 34)", fontsize=8)
    axes[1].set_ylabel("predicted dV2", fontsize=8)
    axes[2].set_ylabel("realized dV2", fontsize=8)
    axes[2].axhline(0, color="0.5", lw=0.8)
    axes[0].legend(fontsize=7, ncol=3)
    axes[0].set_title(f"{title}: SYNC2 learning rate; realized dV2 <= 0 at "
                      f"{report.realized_nonpositive_fraction:.0%} of steps")
    axes[-1].set_xlabel("t (s)")
    fig.tight_layout()
    return fig


def _grid(results, title, left, right):
    """Two quantities side by side, one row per actuator: (label, unit, series) each."""
    fig, axes = plt.subplots(3, 2, figsize=(11, 7), sharex=True)
    for col, (label, series, ref) in enumerate((left, right)):
        for name, r in results.items():
            data = series(r)
            for k in range(3):
                axes[k, col].plot(r.t[: len(data)], data[:, k], color=COLORS.get(name), lw=1,
                                  label=name)
        if ref is not None:
            r0 = next(iter(results.values()))
            for k in range(3):
                axes[k, col].plot(r0.t, ref(r0)[:, k], "k--", lw=1, label="reference")
        for k in range(3):
            axes[k, col].set_ylabel(f"{label} {k + 1}", fontsize=8)
        axes[-1, col].set_xlabel("t (s)")
    axes[0, 0].legend(fontsize=7, ncol=4)
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def case_figures(case, results, lyapunov=None):
    """All figures of one case: a list of (name, caption, figure)."""
    title = f"Case {case}"
    figs = [
        ("platform", "Platform path against the reference, and the position error "
                     "(Fig. 8/9 (a)).", fig_platform(results, title)),
        ("actuators", "Actuator angles against their references, and the tracking errors "
                      "(Fig. 8/9 (b), (c)).",
         _grid(results, f"{title}: (b) actuator angles and (c) tracking errors",
               ("theta (rad)", lambda r: r.theta, lambda r: r.theta_ref),
               ("e (mrad)", lambda r: r.tracking_error * 1e3, None))),
        ("sync_voltage", "Synchronization errors (Fig. 8/9 (d)) and the motor voltages.",
         _grid(results, f"{title}: (d) synchronization errors and voltages",
               ("e_k - e_k+1 (mrad)", lambda r: r.sync_error * 1e3, None),
               ("V (V)", lambda r: r.voltage, None))),
    ]
    first = next(iter(results.values()))
    if np.any(first.disturbance != 0):
        figs.insert(0, ("disturbance", "Load torques at the motor shafts (Fig. 7).",
                        _three({"load": first}, f"{title}: disturbances (Fig. 7)",
                               "tau_L (uN m)", lambda r: r.disturbance * 1e6)))
    if lyapunov is not None and "SYNC2" in results:
        figs.append(("lyapunov", "SYNC2: eta of eq. (34), predicted and realized dV2.",
                     fig_lyapunov(results["SYNC2"], lyapunov, title)))
    return figs
