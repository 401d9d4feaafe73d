"""The closed-loop engine: a controller at the control period driving a plant.

Per sample k (t_k = k dt): measure the motor angles, speeds and currents; compute the
saturated voltages; hold them and the load torques over the sample; propagate the plant
exactly (the decoupled motors' ZOH discretization) or with a compiled fixed-step RK4
integrator (the multibody plant, ``substeps`` per sample).  Controllers work at the motor
shaft (theta_m = N theta); errors are reported at the joints.

Multirate (setting ``smc_substeps`` = m > 1): the tracking law runs every dt / m with the
synchronization law's voltage held over dt, as in a continuous-time SMC under a sampled
supervisor; results are still recorded every dt.

The decoupled plant's platform pose is the forward kinematics of the measured joint
angles, in the working mode of the reference; the multibody plant's pose is its state.
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import functools
import json
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from . import _interrupt
from . import kinematics as kin
from ._compile import compiled
from ._memory import check_memory
from .controllers import make_controller
from .dynamics import make_plant
from .errors import ConfigError, ForwardKinematicsError
from .jsonio import jsonable
from .params import RobotParams
from .scenarios import disturbance_torques, get_case, reference_circle

__all__ = ["SimulationResult", "SimulationDivergedError", "simulate", "check_run_size",
           "BAND_MM", "RK4_SUBSTEP_S"]

#: band of the "time to enter and stay" metric, mm
BAND_MM = 1.0
#: default initial transient excluded from the "after the transient" metrics, s: every run
#: starts 30 mm off the reference, so a maximum over the whole run is that offset
TRANSIENT_S = 1.0
#: RK4 substep of the multibody plant: 0.5 ms, against the fastest pole of about 3,700 1/s
#: (|lambda h| = 1.85, inside RK4's real stability interval of 2.78; the fast electrical
#: mode is damped by 0.29 per substep).  The simulator's agreement with a tight CVODES
#: integration of the same sampled loop is tested.
RK4_SUBSTEP_S = 5e-4


class SimulationDivergedError(RuntimeError):
    """The closed loop diverged: a state became non-finite or the pose left the workspace.

    Attributes: ``time_s``, ``where`` (which quantity, with its value) and ``partial``
    (the run up to the divergence, for plotting; None when nothing was recorded).
    """

    def __init__(self, time_s, where, partial=None):
        self.time_s, self.where = float(time_s), where
        #: the run up to the last sample before the divergence (a SimulationResult), or
        #: None when it diverged at the first sample
        self.partial = partial
        super().__init__(f"simulation diverged at t = {self.time_s:.4g} s: {where}")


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
            "saturated_fraction": float(np.mean(self.saturated)),
        }

    _ARRAYS = ("t", "pose_ref", "pose", "theta_ref", "theta", "omega_m", "current", "voltage",
               "voltage_track", "voltage_sync", "disturbance", "saturated")

    def to_npz(self, path):
        data = {name: getattr(self, name) for name in self._ARRAYS}
        data.update({f"internal__{k}": v for k, v in self.internals.items()})
        meta = {"case": self.case, "controller": self.controller, "settings": self.settings,
                "guard_hits": self.guard_hits}
        np.savez_compressed(path, meta=json.dumps(jsonable(meta)), **data)

    @classmethod
    def from_npz(cls, path) -> SimulationResult:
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
        pad = lambda a: np.vstack([a, np.full((1, a.shape[1]), np.nan)])  # noqa: E731
        for k in range(3):
            cols[f"V{k + 1}"] = pad(self.voltage)[:, k]
            cols[f"tau_L{k + 1}"] = pad(self.disturbance)[:, k]
        with open(path, "w", newline="", encoding="utf-8") as f:
            w = csv.writer(f)
            w.writerow(cols)
            for r in range(n):
                w.writerow([f"{cols[c][r]:.10g}" for c in cols])


def _plant_params(params: RobotParams, mismatch):
    if not mismatch:
        return params
    known = {"J", "Kt", "Ra", "Kb", "b", "La"}
    unknown = set(mismatch) - known
    if unknown:
        raise ValueError(f"unknown mismatch factor(s) {sorted(unknown)} (known: "
                         f"{', '.join(sorted(known))})")
    for k, v in mismatch.items():
        if not (isinstance(v, (int, float)) and v > 0):
            raise ValueError(f"mismatch.{k} = {v!r}: must be a positive factor")
    motor = dataclasses.replace(params.motor, **{k: getattr(params.motor, k) * v
                                                 for k, v in mismatch.items()})
    return dataclasses.replace(params, motor=motor)


@functools.lru_cache(maxsize=16)
def _cached_plant(name, params, gear_ratio, mode):
    return make_plant(name, params, gear_ratio=gear_ratio, mode=mode)


@functools.lru_cache(maxsize=16)
def _stepper(plant, dt, substeps, integrator):
    return _Stepper(plant, dt, substeps, integrator)


class _Stepper:
    """Propagates the plant over one sample with the input held.

    ``measure(x)`` returns (angle, omega_m, current, pose): the angle is the motor shaft
    angle theta_m for the decoupled plant (its state), and the joint angle theta folded
    into (-pi, pi] for the multibody plant (pose None and not None tell them apart).

    ``integrator``: 'rk4' (compiled fixed-step RK4, the default) or 'cvodes' (tight BDF,
    for checking); the decoupled plant is always propagated exactly (ZOH).
    """

    def __init__(self, plant, dt, substeps=None, integrator="rk4"):
        self.plant = plant
        if plant.name == "decoupled":
            self.Ad, self.Bd = plant.zoh(dt)
            self.step = lambda x, u: self.Ad @ x + self.Bd @ u
            self.measure = lambda x: (x[0:3], x[3:6], x[6:9], None)
        else:
            n = substeps or max(1, int(np.ceil(dt / RK4_SUBSTEP_S - 1e-9)))
            rhs = compiled(plant.rhs)
            x, u = ca.MX.sym("x", plant.nx), ca.MX.sym("u", plant.nu)
            if integrator == "rk4":
                F = ca.integrator(f"{plant.name}_rk4", "rk", {"x": x, "u": u,
                                                             "ode": rhs(x, u)},
                                  0.0, dt, {"number_of_finite_elements": n, "simplify": True})
            elif integrator == "cvodes":
                F = plant.integrator(dt, reltol=1e-11, abstol=1e-13)
            else:
                raise ValueError(f"integrator = {integrator!r}: choose 'rk4' or 'cvodes'")
            out = compiled(plant.output)
            names = F.name_in()
            ix, iu, ixf = names.index("x0"), names.index("u"), F.name_out().index("xf")
            args = [ca.DM()] * len(names)

            def step(x, u):
                args[ix], args[iu] = ca.DM(x), ca.DM(u)
                return np.asarray(F.call(args)[ixf]).ravel()

            self.step = step
            # the joint angles, not N theta: the IK folds theta into (-pi, pi], and only the
            # joint angle can be unwrapped by whole turns for any real gear ratio N
            idx = {name: plant.output_index(name) for name in ("theta1", "omega_m1", "i1",
                                                                 "x")}

            def measure(x):
                y = np.asarray(out(x, np.zeros(plant.nu))).ravel()
                return (y[idx["theta1"]:idx["theta1"] + 3],
                        y[idx["omega_m1"]:idx["omega_m1"] + 3], y[idx["i1"]:idx["i1"] + 3],
                        y[idx["x"]:idx["x"] + 3])

            self.measure = measure


#: memory a run holds per control period (records of every law included) and per
#: tracking-law period, bytes: measured peaks (tracemalloc) of 2.1 kB and 0.3 kB, with margin
_BYTES_PER_SAMPLE, _BYTES_PER_FINE_SAMPLE = 2500, 400


def check_run_size(dt_s, duration_s, smc_substeps=1, available_bytes=None) -> int:
    """The number of control periods of a run, after checking that its arrays fit in
    memory.

    Raises
    ------
    RunTooLargeError
        When the run would need more than 80 % of the memory available now, naming
        ``duration_s``, ``dt_s`` and the memory.
    """
    n = int(round(duration_s / dt_s))
    if n < 1:
        raise ConfigError(f"duration_s = {duration_s!r} is shorter than one control period "
                          f"(dt_s = {dt_s!r})")
    need = n * _BYTES_PER_SAMPLE + n * smc_substeps * _BYTES_PER_FINE_SAMPLE
    check_memory(need, f"duration_s = {duration_s!r} with dt_s = {dt_s!r} (smc_substeps = "
                       f"{smc_substeps}) is {n:.3g} control periods: the run",
                 available=available_bytes)
    return n


def simulate(case, controller, params=None, **overrides) -> SimulationResult:
    """Run one controller through one case.

    Parameters
    ----------
    case : str or int
        A key of :data:`rrr_analysis.scenarios.CASES`.
    controller : {'NONSYNC', 'SYNC1', 'SYNC2'}
    params : RobotParams, optional
        The nominal robot (the controller's model); defaults to the paper's.
    **overrides
        Any case setting (``dt_s``, ``duration_s``, ``seed``, ``plant``, ``gear_ratio``,
        ``initial_pose``, ``disturbance``, ``mismatch``, ``control``) or dotted path
        (pass a dict: ``simulate(2, "SYNC2", **{"control.smc.K": 20.0})``).

    Raises
    ------
    SimulationDivergedError
        When a state becomes non-finite or the platform leaves the workspace.
    ValueError
        For an unknown case, controller or setting.
    """
    base = get_case(case)
    s = base.resolved(overrides)
    params = params if params is not None else RobotParams.paper()
    dt, T = float(s["dt_s"]), float(s["duration_s"])
    if not (dt > 0 and T > 0):
        raise ValueError(f"dt_s = {dt!r} and duration_s = {T!r} must be positive")
    m_in = s["smc_substeps"]
    n = check_run_size(dt, T, m_in)
    t = np.arange(n + 1) * dt
    h = dt / m_in  # period of the tracking law; the sync law runs every dt
    t_fine = np.arange(n * m_in + 1) * h
    mode = params.geometry.mode
    plant = _cached_plant(s["plant"], _plant_params(params, s["mismatch"]), s["gear_ratio"],
                          tuple(mode))
    N = plant.gear_ratio
    ctrl = make_controller(controller, params.motor, dt, s["control"], gear_ratio=N)
    rng = np.random.default_rng(s["seed"])
    tau = disturbance_torques(s, t[:-1], rng)

    pose_f, vel, acc = reference_circle(t_fine)
    th_r, dth_r, ddth_r = kin.actuator_trajectory(pose_f, vel, acc, params, mode)
    pose_ref = pose_f[::m_in]
    x = plant.rest_state(s["initial_pose"])
    substeps = s.get("substeps")
    if substeps is None and plant.name == "multibody":
        substeps = max(1, int(np.ceil(h / RK4_SUBSTEP_S - 1e-9)))
    stepper = _stepper(plant, h, substeps, s.get("integrator", "rk4"))
    angle0, _, _, pose0 = stepper.measure(x)
    th_m0 = angle0 if pose0 is None else N * angle0
    # put the reference on the measured angles' branch (the same turn)
    th_r = th_r + 2 * np.pi * np.round((th_m0 / N - th_r[0]) / (2 * np.pi))
    th_r_out = th_r[::m_in]

    rec = {k: np.empty((n + 1, 3)) for k in ("theta_m", "omega_m", "current", "pose")}
    volt, v_track, v_sync = (np.zeros((n, 3)) for _ in range(3))
    sat = np.zeros((n, 3), dtype=bool)
    records = []
    last = [th_m0 / N]  # the last joint angle, unwrapped
    km = kin.model(params)  # the workspace check of each multibody sample
    u = np.zeros(6)  # (voltages, load torques) held over each step

    def read(x):
        th_m, w_m, cur, pose = stepper.measure(x)
        if pose is not None:
            # a joint angle folded into (-pi, pi]: unwrap it by whole turns of the joint,
            # then gear it (unwrapping N theta by turns of the shaft is wrong for
            # non-integer N: a joint turn is N shaft turns)
            th = last[0] + np.angle(np.exp(1j * (th_m - last[0])))
            last[0] = th
            th_m = N * th
        return th_m, w_m, cur, pose

    def result(keep, pose):
        """The run's first ``keep`` samples (all of them: n + 1) as a SimulationResult."""
        periods = min(keep, n)
        internals = ctrl.sync.unpack(records[:periods]) \
            if ctrl.sync is not None and records[:periods] else {}
        if "V2" in internals:
            internals["realized_dV2"] = np.diff(internals["V2"], axis=0)
        return SimulationResult(
            case=base.key, controller=controller, settings=_settings_record(s, N),
            t=t[:keep], pose_ref=pose_ref[:keep], pose=pose[:keep],
            theta_ref=th_r_out[:keep], theta=rec["theta_m"][:keep] / N,
            omega_m=rec["omega_m"][:keep], current=rec["current"][:keep],
            voltage=volt[:periods], voltage_track=v_track[:periods],
            voltage_sync=v_sync[:periods], disturbance=tau[:periods], saturated=sat[:periods],
            internals=internals, guard_hits=ctrl.guard_hits)

    def diverged(k, where):
        """The error for a divergence found at sample k, carrying the run up to k - 1."""
        exc = SimulationDivergedError(t[k], where)
        if k > 0:
            if plant.name == "decoupled":
                with contextlib.suppress(SimulationDivergedError):
                    exc.partial = result(k, _platform_pose(t[:k], rec["theta_m"][:k] / N,
                                                           pose_ref[:k], params))
            else:
                exc.partial = result(k, rec["pose"])
        return exc

    for k in range(n + 1):
        th_m, w_m, cur, pose = read(x)
        if not np.isfinite(x.sum() + th_m.sum()):  # one reduction: NaN/inf anywhere
            bad = int(np.argmax(~np.isfinite(x)))
            raise diverged(k, f"state {plant.state_names[bad]} = {x[bad]!r}")
        rec["theta_m"][k], rec["omega_m"][k], rec["current"][k] = th_m, w_m, cur
        if pose is not None:
            rec["pose"][k] = pose
            margin = km.evaluate(km.reach, pose)[0]
            if np.any(margin < 0):
                raise diverged(k, f"platform pose {np.round(pose, 6).tolist()} left the "
                                  f"workspace (chain {int(np.argmin(margin)) + 1})")
        if k == n:
            break
        if not k % 64:
            _interrupt.check()  # a signal swallowed by CasADi's C++ code stops the run here
        f = k * m_in  # index of t_k on the fine grid
        # the sync law once per dt (its voltage held), the tracking law every h = dt / m_in
        sync = ctrl.sync_voltage(N * th_r[f], th_m)
        u[3:] = tau[k]
        for j in range(m_in):
            if j:
                th_m, w_m, cur, _ = read(x)
            vj, pj = ctrl.step(N * th_r[f + j], N * dth_r[f + j], N * ddth_r[f + j], th_m, w_m,
                               cur, sync=sync)
            if j == 0:
                v, parts = vj, pj
            u[:3] = vj
            x = stepper.step(x, u)
        volt[k], v_track[k], sat[k] = v, parts["v_track_V"], parts["saturated"]
        if "v_sync_V" in parts:
            v_sync[k] = parts["v_sync_V"]
            records.append(parts["record"])

    if plant.name == "decoupled":
        try:
            pose = _platform_pose(t, rec["theta_m"] / N, pose_ref, params)
        except SimulationDivergedError as exc:
            k = int(round(exc.time_s / dt))
            raise diverged(k, exc.where) from exc
    else:
        pose = rec["pose"]
    return result(n + 1, pose)


def _settings_record(s, N):
    out = dict(s)
    out["gear_ratio"] = N
    return out


def _platform_pose(t, theta, pose_ref, params):
    """Forward kinematics of the measured joint angles, started at the reference pose."""
    try:
        pose = kin.forward_kinematics(theta, pose_ref, params, compiled=True)
    except ForwardKinematicsError as exc:
        k = exc.index or 0
        raise SimulationDivergedError(
            t[k], f"the measured joint angles {np.round(theta[k], 6).tolist()} rad assemble "
                  "no platform pose near the reference (the platform left the workspace)") \
            from exc
    mode = np.asarray(params.geometry.mode)
    modes = kin.working_mode(pose, theta, params)
    bad = np.flatnonzero(np.any(modes != mode, axis=1))
    if bad.size:
        k = int(bad[0])
        raise SimulationDivergedError(
            t[k], f"the measured joint angles assemble only in working mode "
                  f"{modes[k].tolist()}, not {mode.tolist()}")
    return pose
