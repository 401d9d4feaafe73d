"""Figures of the SMC loop analysis (matplotlib figures outside pyplot).

Every figure uses constrained layout, so labels, legends and titles stay inside the canvas
also when it is saved without ``bbox_inches="tight"``.
"""

from __future__ import annotations

import control
import numpy as np
from matplotlib.ticker import NullFormatter

from ._figure import new_figure

__all__ = ["plot_pole_map", "plot_loop_bode_nyquist", "plot_dt_sweep", "plot_mismatch",
           "plot_coupling"]


def _poles(rows):
    return np.array([complex(*p) for p in rows if p is not None])


def plot_pole_map(summary):
    """Design poles, continuous closed loop and the sampled loop's s-equivalents."""
    loop = summary["loop"]
    fig = new_figure((6.4, 4.8))
    ax = fig.subplots()
    d = np.array(loop["design_poles_per_s"])
    ax.plot(d, np.zeros_like(d), "k+", ms=14, mew=2, label="design (-C, -K)")
    c = _poles(loop["continuous_poles_per_s"])
    ax.plot(c.real, c.imag, "o", mfc="none", label="continuous closed loop")
    s = _poles(loop["sampled_poles_s_equivalent_per_s"])
    ax.plot(s.real, s.imag, "x", label=f"sampled, dt = {loop['sampled_dt_s']:g} s (ln z / dt)")
    ax.set_xlim(-15, 1)
    ax.set_ylim(-5, 5)
    ax.axvline(0, color="0.6", lw=0.8)
    ax.set_xlabel("Re s (1/s)")
    ax.set_ylabel("Im s (rad/s)")
    ax.set_title("SMC closed-loop poles\n(slow region; the electrical pole is off-scale)",
                 fontsize=10)
    ax.legend(fontsize=8)
    return fig


def plot_loop_bode_nyquist(loop):
    """Bode and Nyquist plots of the loop broken at the plant input."""
    L = control.ss(loop.A, loop.B, -loop.F, 0)
    omega = np.logspace(-2, 5, 800)
    resp = L.frequency_response(omega)
    g = np.squeeze(resp.frdata)
    fig = new_figure((11, 4.2))
    axes = fig.subplots(1, 2)
    ax = axes[0]
    ax.semilogx(omega, 20 * np.log10(np.abs(g)), label="|L(jω)| (dB)")
    ax2 = ax.twinx()
    ax2.semilogx(omega, np.degrees(np.unwrap(np.angle(g))), color="tab:orange")
    ax.set_xlabel(r"$\omega$ (rad/s)")
    ax.set_ylabel("|L| (dB)")
    ax2.set_ylabel("phase (deg)", color="tab:orange")
    ax.axhline(0, color="0.6", lw=0.8)
    ax.set_title("Loop at the plant input: Bode")
    ax = axes[1]
    ax.plot(g.real, g.imag, label="L(jω), ω > 0")
    ax.plot(g.real, -g.imag, ls="--", color="tab:blue", alpha=0.5)
    ax.plot([-1], [0], "r+", ms=12, mew=2)
    ax.set_xlim(-3, 2)
    ax.set_ylim(-3, 3)
    ax.set_aspect("equal")
    ax.set_xlabel(r"Re $L(j\omega)$ (V/V)")
    ax.set_ylabel(r"Im $L(j\omega)$ (V/V)")
    ax.set_title("Nyquist (-1 marked)")
    return fig


def plot_dt_sweep(summary):
    sw = summary["dt_sweep"]
    dts = np.array(sw["dt_s"])
    fig = new_figure((11, 4.2))
    axes = fig.subplots(1, 2)
    ax = axes[0]
    ax.loglog(dts, np.maximum(sw["design_deviation"], 1e-6))
    ax.axhline(sw["tolerance"], color="r", ls="--", label=f"tolerance {sw['tolerance']:.0%}")
    if sw["design_lost_beyond_dt_s"]:
        ax.axvline(sw["design_lost_beyond_dt_s"], color="0.5", ls=":",
                   label=f"design lost beyond {sw['design_lost_beyond_dt_s']:.3g} s "
                         "(bisected)")
    ax.set_xlabel("sample time dt (s)")
    ax.set_ylabel("relative deviation of slow poles from -C, -K (-)")
    ax.legend(fontsize=8)
    ax.set_title("Closed-loop poles against dt")
    ax = axes[1]
    tr = sw["tracking"]
    if not tr:
        ax.text(0.5, 0.5, "tracking simulations skipped", ha="center", transform=ax.transAxes)
        return fig
    ax.loglog([r["dt_s"] for r in tr], [r["rms_platform_error_mm"] for r in tr], "o-",
              label="RMS")
    ax.loglog([r["dt_s"] for r in tr], [r["final_platform_error_mm"] for r in tr], "s-",
              label="final")
    ax.set_xlabel("sample time dt (s)")
    ax.set_ylabel("platform error, case 1, NONSYNC (mm)")
    ax.legend(fontsize=8)
    ax.set_title("Tracking of the paper's circle against dt")
    return fig


def plot_mismatch(summary, dt=None):
    """Root-locus-like view: the slow closed-loop poles against each mismatch factor.

    Continuous poles and the sampled loop's s-equivalents ln(z)/dt, real parts (solid)
    and imaginary parts (dotted); the x axis is the true/nominal factor.
    """
    mm = {k: v for k, v in summary["mismatch"].items() if k != "direct_drive"}
    dt = dt or summary["loop"]["sampled_dt_s"]
    fig = new_figure((10, 7.5))
    axes = fig.subplots(2, 2)
    for ax, (name, data) in zip(axes.ravel(), mm.items(), strict=False):
        f = np.array([p["factor"] for p in data["points"]])
        cont = np.array([sorted(_poles(p["continuous_poles_per_s"]), key=abs)[:2]
                         for p in data["points"]])
        samp = np.array([sorted(np.log(_poles(p["sampled_poles_z"]).astype(complex)) / dt,
                                key=abs)[:2] for p in data["points"]])
        for k in range(2):
            ax.semilogx(f, cont[:, k].real, color="tab:blue",
                        label="continuous" if k == 0 else None)
            ax.semilogx(f, samp[:, k].real, color="tab:red",
                        label=f"sampled at {dt:g} s" if k == 0 else None)
            ax.semilogx(f, samp[:, k].imag, color="tab:red", ls=":")
        ax.axhline(0, color="0.5", lw=0.8)
        ax.axvline(1, color="0.7", lw=0.8)
        ax.set_ylim(-15, 5)
        ax.xaxis.set_minor_formatter(NullFormatter())
        ticks = [t for t in (0.2, 0.5, 1, 2, 5) if f[0] <= t <= f[-1]]
        ax.set_xticks(ticks, [f"{t:g}" for t in ticks])
        for kind, color, ls in (("continuous", "tab:blue", "--"), ("sampled", "tab:red", "-.")):
            for limit in data[f"{kind}_stable_limits"]:
                if limit is not None:
                    ax.axvline(limit, color=color, ls=ls, lw=1.0,
                               label=f"{kind} stability limit {limit:.4g}")
        rng = data["sampled_stable_range"]
        stable = ("over the whole sweep" if data["sampled_all_stable"]
                  else f"{rng[0]:.4g} to {rng[1]:.4g}" if rng else "not at the nominal")
        ax.set_title(f"true {name} / nominal\nsampled loop stable {stable}", fontsize=9)
        ax.set_xlabel(f"true {name} / nominal {name} (-)")
        ax.set_ylabel("slow poles (1/s)\nRe s solid, Im s dotted")
        ax.legend(fontsize=7)
    return fig


def plot_coupling(summary):
    c = summary["coupling"]
    fig = new_figure((6.4, 4.2))
    ax = fig.subplots()
    ax.loglog(c["freqs_hz"], c["max_offdiagonal_ratio"])
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("max |G_ij| / |G_ii| over the circle (-)")
    ax.set_title(f"Coupling V_j -> theta_m,i of the multibody plant (N = {c['gear_ratio']:g})",
                 fontsize=10)
    return fig
