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

#: band of the "time to enter and stay" metric (``time_to_band_s``) [mm]
BAND_MM = 1.0
#: the names of :meth:`SimulationResult.metrics`, in its order
METRICS = ("rms_platform_error_mm", "max_platform_error_mm",
           "max_platform_error_after_transient_mm", "transient_s", "final_platform_error_mm",
           "rms_orientation_error_rad", "rms_tracking_error_rad", "max_tracking_error_rad",
           "rms_sync_error_rad", "time_to_band_s", "band_mm", "rms_voltage_V", "max_voltage_V",
           "energy_J", "saturated_fraction")
#: the metrics that are one value per actuator (lists of 3)
LIST_METRICS = ("rms_tracking_error_rad", "max_tracking_error_rad")
#: default initial transient excluded from the "after the transient" metrics [s]: every run
#: starts 30 mm off the reference, so a maximum over the whole run is that offset
TRANSIENT_S = 1.0


def check_plot_kind(kind, kinds) -> None:
    """Raise the ``ValueError`` of every result's ``plot`` for a ``kind`` not in ``kinds``."""
    if kind not in kinds:
        raise ValueError(f"plot kind {kind!r}: must be one of {', '.join(map(repr, kinds))}")


@dataclass
class SimulationResult:
    """Arrays over time of one closed-loop run, as :func:`rrr_analysis.simulate` returns it.

    A run of n control periods of dt has n + 1 samples t_k = k dt, k = 0 .. n: the sampled
    quantities (poses, angles, speeds, currents) have n + 1 rows; the quantities held over a
    period (voltages, load torques, saturation flags, the law's internals) have n rows, row
    k the one applied from t_k to t_{k+1}.  Angles and their errors are those of the
    actuated joints A_i of the paper's Fig. 1, in rad; ``omega_m`` is the motor shaft's
    speed, the joint's times the gear ratio N = ``settings["gear_ratio"]``.  A run cut
    short by a divergence (the ``partial`` of a
    :class:`~rrr_analysis.errors.SimulationDivergedError`) holds its first k samples and k
    periods, the last one the voltage applied after its last sample.

    Parameters
    ----------
    case : str
        The key of the scenario that ran (:attr:`rrr_analysis.Scenario.key`: ``"1"`` to
        ``"4"`` for the paper's cases and their replacements, ``"custom"`` for a scenario
        built by hand).
    controller : str
        The law's name: the registered name it was made from, else its ``name`` attribute,
        else its class name.
    settings : dict
        Every setting of the scenario as plain data (:meth:`rrr_analysis.Scenario.settings`:
        ``dt_s``, ``duration_s``, ``plant``, ``disturbance``, ``mismatch``, ``control``,
        ...), plus the plant's ``gear_ratio`` [-].
    t : numpy.ndarray
        Sample times, shape (n + 1,) [s].
    pose_ref : numpy.ndarray
        Reference platform pose at each sample, shape (n + 1, 3): the position x [m], y [m]
        of the platform's centre P and its orientation phi [rad], in the fixed base frame
        (the paper's Fig. 1).
    pose : numpy.ndarray
        Platform pose (x [m], y [m], phi [rad]) as ``pose_ref``, shape (n + 1, 3): on the
        decoupled plant the forward kinematics of the measured joint angles in the working
        mode of the reference; on the multibody plant the plant's own state.
    theta_ref : numpy.ndarray
        Reference joint angles, the inverse kinematics (eq. (1)) of ``pose_ref``, shape
        (n + 1, 3) [rad], shifted by whole turns to the turn of the measured angles at
        t = 0.
    theta : numpy.ndarray
        Measured joint angles, shape (n + 1, 3) [rad] (the motor shaft angles divided by
        the gear ratio).
    omega_m : numpy.ndarray
        Measured motor shaft speeds, shape (n + 1, 3) [rad/s].
    current : numpy.ndarray
        Measured armature currents, shape (n + 1, 3) [A].
    voltage : numpy.ndarray
        Armature voltages applied over each period, after the amplifier's limit
        +/- ``control.v_max_V``, shape (n, 3) [V].
    voltage_track : numpy.ndarray
        The tracking law's part of the voltage (the SMC's eq. (12) for the paper's laws),
        shape (n, 3) [V]; the applied voltage for a law that records no such part.
    voltage_sync : numpy.ndarray
        The synchronization law's part of the voltage (SYNC1's ANFIS, SYNC2's PIDNN, eq.
        (18)), shape (n, 3) [V]; zeros for a law without one.
    disturbance : numpy.ndarray
        External load torques tau_L at the motor shafts, held over each period, shape
        (n, 3) [N m].
    saturated : numpy.ndarray
        Whether the law asked for more than the amplifier's limit in each period, boolean,
        shape (n, 3) [-].
    internals : dict, optional
        The law's other records, stacked per period (n rows each): for SYNC2 e.g. the
        learning rate ``eta`` (eq. (34)), the predicted and realized Lyapunov differences
        ``pred_dV2`` and ``realized_dV2`` (eq. (25)).  Default empty.
    guard_hits : dict, optional
        How often each of the law's numerical guards fired over the run (name -> count),
        empty for a law without guards.  Default empty.

    Examples
    --------
    >>> import rrr_analysis as rrr
    >>> r = rrr.simulate("2", "SYNC2", duration_s=0.5)
    >>> r.case, r.controller, r.settings["dt_s"]
    ('2', 'SYNC2', 0.01)
    >>> r.t.shape, r.pose.shape, r.voltage.shape
    ((51,), (51, 3), (50, 3))
    >>> print(f"{r.metrics()['rms_platform_error_mm']:.2f} mm")
    26.91 mm
    >>> r.internals["eta"].shape
    (50, 3)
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
        """Tracking errors e = theta_ref - theta at the joints, shape (n + 1, 3) [rad]."""
        return self.theta_ref - self.theta

    @property
    def sync_error(self) -> np.ndarray:
        """Synchronization errors (e1 - e2, e2 - e3, e3 - e1), shape (n + 1, 3) [rad].

        The pairwise differences of :attr:`tracking_error` (eq. (13) of the paper) between
        neighbouring actuators, cyclically.
        """
        e = self.tracking_error
        return e - np.roll(e, -1, axis=1)

    @property
    def platform_error_m(self) -> np.ndarray:
        """Distance of the platform's centre from its reference, shape (n + 1,) [m].

        The Euclidean norm of the (x, y) error of :attr:`pose` against :attr:`pose_ref`;
        the orientation error is not part of it.
        """
        return np.linalg.norm(self.pose[:, :2] - self.pose_ref[:, :2], axis=1)

    def energy_J(self) -> float:
        """Compute the electrical energy the amplifiers deliver to the three motors [J].

        The integral of sum_j V_j i_j over the run, with each held voltage times the
        trapezoid of the current over its period; regeneration counts negative.  A run cut
        short by a divergence (``.partial``) holds the voltage applied after its last
        sample too: the periods counted are those between samples.

        Returns
        -------
        float
            The energy [J] (the ``energy_J`` of :meth:`metrics`).

        Examples
        --------
        >>> import rrr_analysis as rrr
        >>> r = rrr.simulate("1", "NONSYNC", duration_s=0.5)
        >>> print(f"{r.energy_J():.3e} J")
        3.282e-07 J
        """
        n = min(len(self.voltage), len(self.t) - 1)
        dt = np.diff(self.t[:n + 1])
        i_mean = 0.5 * (self.current[:n] + self.current[1:n + 1])
        return float(np.sum(self.voltage[:n] * i_mean * dt[:, None]))

    def metrics(self, transient_s: float = TRANSIENT_S) -> dict:
        """Compute the run's figures of merit, the numbers the report's tables give.

        ``max_platform_error_mm`` is the initial offset for every controller (each case
        starts 30 mm off its reference); the maximum over the samples at t >=
        ``transient_s`` (None when the run is shorter) is
        ``max_platform_error_after_transient_mm``, and ``transient_s`` is recorded.

        Parameters
        ----------
        transient_s : float, optional
            Initial transient left out of ``max_platform_error_after_transient_mm`` [s].
            Default :data:`~rrr_analysis.results.TRANSIENT_S` (1 s).

        Returns
        -------
        dict
            The keys of :data:`~rrr_analysis.results.METRICS`, in that order, units in the
            names; floats unless said:

            - ``rms_platform_error_mm``, ``max_platform_error_mm``,
              ``max_platform_error_after_transient_mm`` (None for a run shorter than
              ``transient_s``), ``final_platform_error_mm``: RMS, maximum and last value of
              :attr:`platform_error_m` [mm]; ``transient_s`` [s] as given;
            - ``rms_orientation_error_rad``: RMS of phi - phi_ref [rad];
            - ``rms_tracking_error_rad``, ``max_tracking_error_rad``: per joint (lists of 3,
              :data:`~rrr_analysis.results.LIST_METRICS`), RMS and maximum absolute
              value of :attr:`tracking_error` [rad];
            - ``rms_sync_error_rad``: RMS of :attr:`sync_error` over all three pairs [rad];
            - ``time_to_band_s``: the first time from which the platform error stays below
              ``band_mm`` (:data:`~rrr_analysis.results.BAND_MM`, 1 mm) to the end [s],
              None if it is still outside at the last sample;
            - ``rms_voltage_V``, ``max_voltage_V``: RMS and maximum absolute value of
              the applied voltages [V];
            - ``energy_J``: :meth:`energy_J` [J];
            - ``saturated_fraction``: share of the (period, motor) pairs in which the law
              asked for more than the voltage limit (:attr:`saturated`) [-].

        Raises
        ------
        ValueError
            If ``transient_s`` is negative or not a number.

        Examples
        --------
        >>> import rrr_analysis as rrr
        >>> m = rrr.simulate("1", "SYNC2").metrics()  # the case's 6 s
        >>> print(f"{m['max_platform_error_mm']:.1f} mm, then "
        ...       f"{m['max_platform_error_after_transient_mm']:.2f} mm after 1 s")
        30.0 mm, then 19.96 mm after 1 s
        >>> [round(e, 4) for e in m["rms_tracking_error_rad"]]
        [0.0372, 0.0493, 0.0532]
        >>> print(m["time_to_band_s"])
        None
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

        Examples
        --------
        >>> import rrr_analysis as rrr
        >>> df = rrr.simulate("1", "NONSYNC", duration_s=0.5).to_pandas()
        >>> df.shape
        (51, 29)
        >>> list(df.columns[:7])
        ['t_s', 'x_m', 'y_m', 'phi_rad', 'x_ref_m', 'y_ref_m', 'phi_ref_rad']
        >>> print(f"{df['platform_error_mm'].iloc[-1]:.4f} mm")
        21.3305 mm
        >>> df["V1_V"].isna().tolist()[-2:]  # no period starts at the last sample
        [False, True]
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

    #: the output labels of :meth:`to_timeresponse`: joint angles [rad], pose x, y [m] and
    #: phi [rad] (the state names are the plants')
    OUTPUT_LABELS = ("theta1", "theta2", "theta3", "x", "y", "phi")
    #: the input labels of :meth:`to_timeresponse`: the armature voltages [V]
    INPUT_LABELS = ("V1", "V2", "V3")
    #: the state labels of :meth:`to_timeresponse`: motor angles [rad], speeds [rad/s] and
    #: currents [A]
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
        its :meth:`rrr_analysis.Plant.nlsys` (on the multibody plant, whose state is the
        platform's, these are the measured motor quantities).

        Returns
        -------
        control.TimeResponseData
            With ``time`` (s), ``outputs`` (6, n + 1), ``inputs`` (3, n + 1), ``states``
            (9, n + 1), the labels above, ``title`` naming the case and the controller and
            ``sysname`` the plant.

        Examples
        --------
        >>> import rrr_analysis as rrr
        >>> resp = rrr.simulate("1", "NONSYNC", duration_s=0.5).to_timeresponse()
        >>> resp.outputs.shape, resp.states.shape, resp.inputs.shape
        ((6, 51), (9, 51), (3, 51))
        >>> resp.output_labels[3:], resp.sysname
        (['x', 'y', 'phi'], 'decoupled')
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

        Examples
        --------
        >>> import rrr_analysis as rrr
        >>> fig = rrr.simulate("1", "NONSYNC", duration_s=0.5).plot("errors")
        >>> [line.get_label() for line in fig.axes[0].lines]
        ['e1', 'e2', 'e3']
        >>> fig.savefig("errors.png")  # doctest: +SKIP
        """
        check_plot_kind(kind, self.PLOT_KINDS)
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
        """Write every array, the internals and the settings to a compressed ``.npz`` file.

        :meth:`from_npz` reads it back, equal array for array.

        Parameters
        ----------
        path : str or path-like
            The file to write (overwritten); numpy appends ``.npz`` to a name without it.

        Examples
        --------
        >>> import os, tempfile
        >>> import numpy as np
        >>> import rrr_analysis as rrr
        >>> r = rrr.simulate("1", "NONSYNC", duration_s=0.2)
        >>> with tempfile.TemporaryDirectory() as tmp:
        ...     r.to_npz(os.path.join(tmp, "run.npz"))
        ...     back = rrr.SimulationResult.from_npz(os.path.join(tmp, "run.npz"))
        >>> back.controller, np.array_equal(back.theta, r.theta)
        ('NONSYNC', True)
        """
        data = {name: getattr(self, name) for name in self._ARRAYS}
        data.update({f"internal__{k}": v for k, v in self.internals.items()})
        meta = {"case": self.case, "controller": self.controller, "settings": self.settings,
                "guard_hits": self.guard_hits}
        np.savez_compressed(path, meta=json.dumps(jsonable(meta)), **data)

    @classmethod
    def from_npz(cls, path) -> SimulationResult:
        """Read the result that :meth:`to_npz` wrote.

        Parameters
        ----------
        path : str or path-like
            The ``.npz`` file.

        Returns
        -------
        SimulationResult
            The run as it was written (its settings and guard hits through JSON: tuples
            come back as lists).
        """
        with np.load(path) as d:
            meta = json.loads(str(d["meta"]))
            arrays = {name: d[name] for name in cls._ARRAYS}
            internals = {k[len("internal__"):]: d[k] for k in d.files
                         if k.startswith("internal__")}
        return cls(meta["case"], meta["controller"], meta["settings"], internals=internals,
                   guard_hits=meta["guard_hits"], **arrays)

    def to_csv(self, path):
        """Write the run to a CSV file, one row per sample, in SI units.

        Columns: ``t`` [s]; ``x_ref``, ``x``, ``y_ref``, ``y`` [m], ``phi_ref``, ``phi``
        [rad]; per joint k = 1, 2, 3 ``thetak_ref``, ``thetak``, the tracking error ``ek``
        [rad] and the current ``ik`` [A]; then per joint the voltage ``Vk`` [V] and the load
        torque ``tau_Lk`` [N m] applied from that sample on (``nan`` on the last sample of a
        full run).  Values are written with 10 significant digits.  For the same data with
        units in the column names, see :meth:`to_pandas`.

        Parameters
        ----------
        path : str or path-like
            The file to write (overwritten).
        """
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
