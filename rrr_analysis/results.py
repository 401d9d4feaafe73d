"""The result of a closed-loop run: :class:`SimulationResult`, its metrics, its files
(npz, CSV) and its forms for the ecosystem (a pandas DataFrame, a python-control
``TimeResponseData``, matplotlib figures).  The engine that makes it is
:mod:`rrr_analysis.simulation`."""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass, field

import numpy as np

from .jsonio import jsonable

__all__ = ["SimulationResult", "METRICS", "LIST_METRICS", "BAND_MM", "TRANSIENT_S"]

#: band of the "time to enter and stay" metric, mm
BAND_MM = 1.0
#: the names of :meth:`SimulationResult.metrics`, in its order
METRICS = ("rms_platform_error_mm", "max_platform_error_mm",
           "max_platform_error_after_transient_mm", "transient_s", "final_platform_error_mm",
           "rms_orientation_error_rad", "rms_tracking_error_rad", "max_tracking_error_rad",
           "rms_sync_error_rad", "time_to_band_s", "band_mm", "rms_voltage_V", "max_voltage_V",
           "energy_J", "saturated_fraction")
#: the metrics that are one value per actuator (lists of 3)
LIST_METRICS = ("rms_tracking_error_rad", "max_tracking_error_rad")
#: default initial transient excluded from the "after the transient" metrics, s: every run
#: starts 30 mm off the reference, so a maximum over the whole run is that offset
TRANSIENT_S = 1.0


@dataclass
class SimulationResult:
    """Arrays over time of one closed-loop run.

    Samples ``t`` (n + 1); angles in rad at the joints unless named ``_m`` (motor shaft);
    voltages, load torques and controller internals per control period (n rows).
    """

    case: str
    controller: str
    settings: dict
    t: np.ndarray
    pose_ref: np.ndarray
    pose: np.ndarray
    theta_ref: np.ndarray
    theta: np.ndarray
    omega_m: np.ndarray
    current: np.ndarray
    voltage: np.ndarray
    voltage_track: np.ndarray
    voltage_sync: np.ndarray
    disturbance: np.ndarray
    saturated: np.ndarray
    internals: dict = field(default_factory=dict)
    guard_hits: dict = field(default_factory=dict)

    @property
    def tracking_error(self) -> np.ndarray:
        """e_k = theta_r - theta at the joints, rad, (n + 1, 3)."""
        return self.theta_ref - self.theta

    @property
    def sync_error(self) -> np.ndarray:
        """Pairwise synchronization errors (e1 - e2, e2 - e3, e3 - e1), rad, (n + 1, 3)."""
        e = self.tracking_error
        return e - np.roll(e, -1, axis=1)

    @property
    def platform_error_m(self) -> np.ndarray:
        return np.linalg.norm(self.pose[:, :2] - self.pose_ref[:, :2], axis=1)

    def energy_J(self) -> float:
        """The electrical energy the amplifiers deliver to the three motors, J: the integral
        of sum_j V_j i_j over the run, with each held voltage times the trapezoid of the
        current over its period (regeneration counts negative).  A run cut short by a
        divergence (``.partial``) holds the voltage applied after its last sample too: the
        periods counted are those between samples."""
        n = min(len(self.voltage), len(self.t) - 1)
        dt = np.diff(self.t[:n + 1])
        i_mean = 0.5 * (self.current[:n] + self.current[1:n + 1])
        return float(np.sum(self.voltage[:n] * i_mean * dt[:, None]))

    def metrics(self, transient_s: float = TRANSIENT_S) -> dict:
        """Figures of merit (see README "Metrics").

        ``max_platform_error_mm`` is the initial offset for every controller; the maximum
        over the samples at t >= ``transient_s`` (None when the run is shorter) is
        ``max_platform_error_after_transient_mm``, and ``transient_s`` is recorded.

        Raises
        ------
        ValueError
            If ``transient_s`` is negative or not a number.
        """
        if not transient_s >= 0:
            raise ValueError(f"transient_s = {transient_s!r}: must be >= 0")
        err_mm = self.platform_error_m * 1e3
        late = err_mm[self.t >= transient_s - 1e-9]  # 1 ns: t = k dt in floating point
        e = self.tracking_error
        outside = np.flatnonzero(err_mm >= BAND_MM)
        if len(outside) == 0:
            t_band = float(self.t[0])
        elif outside[-1] == len(err_mm) - 1:
            t_band = None
        else:
            t_band = float(self.t[outside[-1] + 1])
        rms = lambda a, axis=None: np.sqrt(np.mean(np.square(a), axis=axis))  # noqa: E731
        return {
            "rms_platform_error_mm": float(rms(err_mm)),
            "max_platform_error_mm": float(np.max(err_mm)),
            "max_platform_error_after_transient_mm": float(np.max(late)) if late.size
            else None,
            "transient_s": float(transient_s),
            "final_platform_error_mm": float(err_mm[-1]),
            "rms_orientation_error_rad": float(rms(self.pose[:, 2] - self.pose_ref[:, 2])),
            "rms_tracking_error_rad": rms(e, axis=0).tolist(),
            "max_tracking_error_rad": np.max(np.abs(e), axis=0).tolist(),
            "rms_sync_error_rad": float(rms(self.sync_error)),
            "time_to_band_s": t_band,
            "band_mm": BAND_MM,
            "rms_voltage_V": float(rms(self.voltage)),
            "max_voltage_V": float(np.max(np.abs(self.voltage))),
            "energy_J": self.energy_J(),
            "saturated_fraction": float(np.mean(self.saturated)),
        }

    def _held(self, a) -> np.ndarray:
        """A per-period array (voltages, load torques) on the samples: row k is what is
        applied from t_k on; NaN where no period starts (the last sample of a full run)."""
        n = len(self.t)
        out = np.full((n, a.shape[1]), np.nan)
        m = min(len(a), n)
        out[:m] = a[:m]
        return out

    def to_pandas(self):
        """The run as a tidy table: one row per sample, units in the column names.

        Columns: ``t_s``; the platform pose ``x_m``, ``y_m``, ``phi_rad`` and its reference
        ``x_ref_m``, ``y_ref_m``, ``phi_ref_rad``; per joint k = 1, 2, 3 the angle
        ``thetak_rad``, its reference ``thetak_ref_rad``, the tracking error ``ek_rad``
        (reference minus measured), the motor speed ``omega_mk_rad_s`` (at the motor shaft),
        the current ``ik_A``, the voltage ``Vk_V`` and the load torque ``tau_Lk_Nm`` applied
        from that sample on (held over the period; NaN on the last sample, from which no
        period starts); and ``platform_error_mm``, the distance of the platform's centre
        from its reference.

        Returns
        -------
        pandas.DataFrame
            ``len(self.t)`` rows.

        Raises
        ------
        ImportError
            If pandas is not installed (it is an optional extra, imported only here).
        """
        import pandas as pd

        cols = {"t_s": self.t}
        for i, (name, unit) in enumerate((("x", "m"), ("y", "m"), ("phi", "rad"))):
            cols[f"{name}_{unit}"] = self.pose[:, i]
        for i, (name, unit) in enumerate((("x", "m"), ("y", "m"), ("phi", "rad"))):
            cols[f"{name}_ref_{unit}"] = self.pose_ref[:, i]
        e, volt, tau = self.tracking_error, self._held(self.voltage), self._held(self.disturbance)
        for k in range(3):
            j = k + 1
            cols[f"theta{j}_rad"] = self.theta[:, k]
            cols[f"theta{j}_ref_rad"] = self.theta_ref[:, k]
            cols[f"e{j}_rad"] = e[:, k]
            cols[f"omega_m{j}_rad_s"] = self.omega_m[:, k]
            cols[f"i{j}_A"] = self.current[:, k]
            cols[f"V{j}_V"] = volt[:, k]
            cols[f"tau_L{j}_Nm"] = tau[:, k]
        cols["platform_error_mm"] = self.platform_error_m * 1e3
        return pd.DataFrame(cols)

    #: the labels of :meth:`to_timeresponse` (the state names are the plants')
    OUTPUT_LABELS = ("theta1", "theta2", "theta3", "x", "y", "phi")
    INPUT_LABELS = ("V1", "V2", "V3")
    STATE_LABELS = ("theta_m1", "theta_m2", "theta_m3", "omega_m1", "omega_m2", "omega_m3",
                    "i1", "i2", "i3")

    def to_timeresponse(self):
        """The run as python-control's time response.

        Outputs: the measured joint angles ``theta1..3`` (rad) and the platform pose ``x``,
        ``y`` (m), ``phi`` (rad); inputs: the voltages ``V1..3`` (V), each sample's the one
        applied from it on, NaN on the last sample of a full run (python-control takes
        inputs on the samples, and no period starts there); states: the motor angles
        ``theta_m1..3`` (rad, the joint angles times the gear ratio), speeds ``omega_m1..3``
        (rad/s) and currents ``i1..3`` (A): the decoupled plant's states, by the names of
        its :meth:`Plant.nlsys` (on the multibody plant, whose state is the platform's, these
        are the measured motor quantities).

        Returns
        -------
        control.TimeResponseData
            With ``time`` (s), ``outputs`` (6, n + 1), ``inputs`` (3, n + 1), ``states``
            (9, n + 1), the labels above, ``title`` naming the case and the controller and
            ``sysname`` the plant.
        """
        import control

        N = float(self.settings.get("gear_ratio", 1.0))
        outputs = np.hstack([self.theta, self.pose]).T
        states = np.hstack([self.theta * N, self.omega_m, self.current]).T
        inputs = self._held(self.voltage).T
        return control.TimeResponseData(
            np.asarray(self.t, dtype=float), outputs, states=states, inputs=inputs,
            output_labels=list(self.OUTPUT_LABELS), input_labels=list(self.INPUT_LABELS),
            state_labels=list(self.STATE_LABELS),
            title=f"case {self.case}, {self.controller}",
            sysname=str(self.settings.get("plant", "plant")), issiso=False)

    #: the kinds of :meth:`plot`
    PLOT_KINDS = ("tracking", "errors", "voltages", "currents")

    def plot(self, kind="tracking", ax=None):
        """One figure of the run against time.

        Parameters
        ----------
        kind : {"tracking", "errors", "voltages", "currents"}
            ``"tracking"``: the joint angles (solid) and their references (dashed), rad,
            six lines; ``"errors"``: the tracking errors e1..3, rad; ``"voltages"``: the
            voltages V1..3 as held over each period (steps), V; ``"currents"``: the
            currents i1..3, A.  Three lines each but ``"tracking"``.
        ax : matplotlib.axes.Axes, optional
            Draw on these axes; by default on those of a new figure (made with
            ``matplotlib.figure.Figure``, so pyplot's state is left alone).

        Returns
        -------
        matplotlib.figure.Figure
            The new figure, or the figure of ``ax``.

        Raises
        ------
        ValueError
            For a kind not in :attr:`PLOT_KINDS`.
        """
        if kind not in self.PLOT_KINDS:
            raise ValueError(f"plot kind {kind!r}: must be one of "
                             f"{', '.join(map(repr, self.PLOT_KINDS))}")
        if ax is None:
            from matplotlib.figure import Figure

            fig = Figure(figsize=(7, 4))
            ax = fig.add_subplot()
        else:
            fig = ax.figure
        t = self.t
        for k in range(3):
            j = k + 1
            if kind == "tracking":
                (line,) = ax.plot(t, self.theta[:, k], label=f"theta{j}")
                ax.plot(t, self.theta_ref[:, k], "--", color=line.get_color(),
                        label=f"theta{j} ref")
            elif kind == "errors":
                ax.plot(t, self.tracking_error[:, k], label=f"e{j}")
            elif kind == "voltages":
                ax.plot(t, self._held(self.voltage)[:, k], drawstyle="steps-post",
                        label=f"V{j}")
            else:
                ax.plot(t, self.current[:, k], label=f"i{j}")
        ylabel = {"tracking": "joint angle (rad)", "errors": "tracking error (rad)",
                  "voltages": "voltage (V)", "currents": "current (A)"}[kind]
        ax.set_xlabel("t (s)")
        ax.set_ylabel(ylabel)
        ax.set_title(f"case {self.case}, {self.controller}: {kind}")
        ax.legend(fontsize="small", ncol=2 if kind == "tracking" else 1)
        ax.grid(True, alpha=0.3)
        return fig

    _ARRAYS = ("t", "pose_ref", "pose", "theta_ref", "theta", "omega_m", "current", "voltage",
               "voltage_track", "voltage_sync", "disturbance", "saturated")

    def to_npz(self, path):
        """Write every array, the internals and the settings to ``path`` (compressed .npz;
        :meth:`from_npz` reads it back)."""
        data = {name: getattr(self, name) for name in self._ARRAYS}
        data.update({f"internal__{k}": v for k, v in self.internals.items()})
        meta = {"case": self.case, "controller": self.controller, "settings": self.settings,
                "guard_hits": self.guard_hits}
        np.savez_compressed(path, meta=json.dumps(jsonable(meta)), **data)

    @classmethod
    def from_npz(cls, path) -> SimulationResult:
        """The result that :meth:`to_npz` wrote to ``path``."""
        with np.load(path) as d:
            meta = json.loads(str(d["meta"]))
            arrays = {name: d[name] for name in cls._ARRAYS}
            internals = {k[len("internal__"):]: d[k] for k in d.files
                         if k.startswith("internal__")}
        return cls(meta["case"], meta["controller"], meta["settings"], internals=internals,
                   guard_hits=meta["guard_hits"], **arrays)

    def to_csv(self, path):
        """One row per sample: t, reference and measured pose, joint angles, errors, and
        the voltages and load torques applied from that sample on."""
        n = len(self.t)
        cols = {"t": self.t}
        for i, name in enumerate(("x", "y", "phi")):
            cols[f"{name}_ref"], cols[name] = self.pose_ref[:, i], self.pose[:, i]
        for k in range(3):
            cols[f"theta{k + 1}_ref"] = self.theta_ref[:, k]
            cols[f"theta{k + 1}"] = self.theta[:, k]
            cols[f"e{k + 1}"] = self.tracking_error[:, k]
            cols[f"i{k + 1}"] = self.current[:, k]
        volt, tau = self._held(self.voltage), self._held(self.disturbance)
        for k in range(3):
            cols[f"V{k + 1}"] = volt[:, k]
            cols[f"tau_L{k + 1}"] = tau[:, k]
        with open(path, "w", newline="", encoding="utf-8") as f:
            w = csv.writer(f)
            w.writerow(cols)
            for r in range(n):
                w.writerow([f"{cols[c][r]:.10g}" for c in cols])
