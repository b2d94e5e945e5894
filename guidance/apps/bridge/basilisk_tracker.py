"""Fly the project's SE(3) tracker inside a Basilisk simulation (needs ``bsk``).

**How** (the approach that works robustly in bsk 2.12): a Basilisk *Python module*
(``Basilisk.architecture.sysModel.SysModel`` subclass, :func:`make_tracker_module`) runs in
the simulation's task. Each task step at ``t_k`` it

1. reads the spacecraft's ``SCStatesMsg`` (``sigma_BN, omega_BN_B, r_BN_N, v_BN_N``, written
   by the spacecraft at ``t_k``) and maps it to the project's state ``[b, q_wxyz, nu, Om]``
   (``guidance.validation.conventions.basilisk_to_ours``: ``q = mrp_to_quat(sigma_BN)``,
   ``nu = R^T v_BN_N``);
2. calls ``SE3Tracker(t_ref, x)`` with ``t_ref = t0 + t_k``, the reference sampled through
   :class:`guidance.reference.adapter.ReferenceAdapter` (exported ``Reference`` in the
   inertial or target-LVLH frame);
3. writes ``u = [phi_c, tau_c]`` (body frame, N and N m) as ``CmdForceBodyMsg`` and
   ``CmdTorqueBodyMsg``, which an ``extForceTorque`` effector applies to the hub.

Order in the task: spacecraft, then the tracker module, then ``extForceTorque`` (same
priority, added in that order, or descending priorities). The spacecraft integrates
``[t_k-1, t_k]`` and writes the state at ``t_k``; the module reads it and writes ``u_k``;
``extForceTorque`` reads ``u_k``, which acts over ``[t_k, t_k+1]``: a zero-order hold with
period = task step and no delay (the same timing the validation cases check for the wheel
commands). At ``t = 0`` the state message is the initial state.

:func:`run_tracker_in_basilisk` builds the whole simulation (``basilisk_sim.run_basilisk``
with a :class:`TrackerAttachment`) and returns a :class:`BridgeRun` with the Basilisk states
in the project's layout, the commands and the tracking errors (thesis Table 3).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from dynamics.errors import ModelParameterError
from dynamics.hints import Arr
from guidance.control.se3_tracker import SE3Tracker
from guidance.reference.adapter import ReferenceAdapter
from guidance.validation.basilisk_sim import (
    BasiliskRun,
    BasiliskSpacecraft,
    BasiliskTrajectory,
    run_basilisk,
)
from guidance.validation.conventions import (
    attitude_error_angle,
    basilisk_to_ours,
    sigma_bn_from_quat,
)

__all__ = [
    "ERROR_NAMES",
    "BridgeRun",
    "TrackedFlight",
    "TrackerAttachment",
    "bridge_run_of",
    "check_run_span",
    "make_tracker_module",
    "run_tracker_in_basilisk",
    "spacecraft_on_reference",
    "tracking_errors_along",
    "worst_errors",
]

_NS = 1_000_000_000


def make_tracker_module(tracker: SE3Tracker, t0: float = 0.0) -> Any:
    """A Basilisk Python module running ``tracker`` each task step (module docstring).

    The instance has ``stateInMsg`` (``SCStatesMsgReader``: subscribe it to the
    spacecraft's ``scStateOutMsg``), ``forceOutMsg`` (``CmdForceBodyMsg``) and
    ``torqueOutMsg`` (``CmdTorqueBodyMsg``) (subscribe ``extForceTorque.cmdForceBodyInMsg``
    and ``cmdTorqueInMsg`` to them), and ``log``: a list of ``(t_ref [s], u (6,))`` per step.
    ``t0`` [s] is the reference time at Basilisk time 0. Add it to the task after the
    spacecraft and before ``extForceTorque``.

    Raises:
        ModelParameterError: the tracker has no reference.
        ImportError: Basilisk is not installed.
    """
    if not isinstance(tracker, SE3Tracker) or tracker.reference is None:
        raise ModelParameterError(
            "make_tracker_module: needs an SE3Tracker with a reference (e.g. "
            "tracker.with_reference(ReferenceAdapter(ref)))"
        )
    from Basilisk.architecture import messaging, sysModel

    class SE3TrackerModule(sysModel.SysModel):
        """Basilisk module: ``SCStatesMsg`` -> SE(3) tracker -> body force and torque."""

        def __init__(self) -> None:
            super().__init__()
            self.ModelTag = "se3_tracker"
            self.stateInMsg = messaging.SCStatesMsgReader()
            self.forceOutMsg = messaging.CmdForceBodyMsg()
            self.torqueOutMsg = messaging.CmdTorqueBodyMsg()
            self.log: list[tuple[float, Arr]] = []
            self._force = messaging.CmdForceBodyMsgPayload()
            self._torque = messaging.CmdTorqueBodyMsgPayload()

        def _write(self, u: Arr, t_ns: int) -> None:
            self._force.forceRequestBody = [float(a) for a in u[:3]]
            self._torque.torqueRequestBody = [float(a) for a in u[3:]]
            self.forceOutMsg.write(self._force, t_ns, self.moduleID)
            self.torqueOutMsg.write(self._torque, t_ns, self.moduleID)

        def Reset(self, CurrentSimNanos: int) -> None:  # noqa: N802,N803 (Basilisk API)
            self.log = []
            self._write(np.zeros(6), int(CurrentSimNanos))

        def UpdateState(self, CurrentSimNanos: int) -> None:  # noqa: N802,N803
            if not self.stateInMsg.isWritten():
                self._write(np.zeros(6), int(CurrentSimNanos))
                return
            s = self.stateInMsg()
            x = basilisk_to_ours(s.sigma_BN, s.omega_BN_B, s.r_BN_N, s.v_BN_N)
            t_ref = t0 + self.stateInMsg.timeWritten() / _NS
            u = np.asarray(tracker(t_ref, x), dtype=float)
            self.log.append((t_ref, u))
            self._write(u, int(CurrentSimNanos))

    return SE3TrackerModule()


@dataclass(eq=False)
class TrackerAttachment:
    """``basilisk_sim.BasiliskAttachment``: tracker module + ``extForceTorque`` on the hub.

    ``collect()`` returns ``force_B`` [N] and ``torque_B`` [N m] commanded at the hub
    sample times (recorders of the command messages).
    """

    tracker: SE3Tracker
    sample_ns: int
    t0: float = 0.0
    module: Any = field(default=None, repr=False)
    """The Basilisk module once attached (its ``log`` holds every command)."""
    _keep: list[Any] = field(default_factory=list, repr=False)

    def attach(self, sim: Any, spacecraft: Any, task_name: str) -> None:
        """Create the module and the effector, wire the messages, add them to the task."""
        from Basilisk.simulation import extForceTorque

        mod = make_tracker_module(self.tracker, self.t0)
        mod.stateInMsg.subscribeTo(spacecraft.scStateOutMsg)
        ext = extForceTorque.ExtForceTorque()
        ext.ModelTag = "tracker_force_torque"
        ext.cmdForceBodyInMsg.subscribeTo(mod.forceOutMsg)
        ext.cmdTorqueInMsg.subscribeTo(mod.torqueOutMsg)
        spacecraft.addDynamicEffector(ext)
        sim.AddModelToTask(task_name, mod)
        sim.AddModelToTask(task_name, ext)
        rf = mod.forceOutMsg.recorder(self.sample_ns)
        rt = mod.torqueOutMsg.recorder(self.sample_ns)
        sim.AddModelToTask(task_name, rf)
        sim.AddModelToTask(task_name, rt)
        self.module = mod
        self._keep += [mod, ext, rf, rt]

    def collect(self) -> dict[str, Arr]:
        """``force_B`` (N, 3) [N], ``torque_B`` (N, 3) [N m] at the sample times."""
        rf, rt = self._keep[2], self._keep[3]
        return {
            "force_B": np.asarray(rf.forceRequestBody, dtype=float),
            "torque_B": np.asarray(rt.torqueRequestBody, dtype=float),
        }


@dataclass(frozen=True, eq=False)
class TrackedFlight:
    """A flight of the SE(3) tracker at its sample times, with its tracking errors: the
    record both bridge simulations return (:class:`BridgeRun`, Basilisk;
    :class:`~guidance.apps.bridge.own_loop.OwnLoopRun`, the toolkit's own loop).

    Error arrays have one entry per sample (thesis Table 3): ``position_error`` ``|x|`` [m]
    with ``x = R_r^T (b - b_r)``; ``velocity_error`` ``|upsilon|`` [m/s];
    ``attitude_error`` the rotation angle of ``Q = R_r^T R`` [rad]; ``rate_error``
    ``|omega|`` [rad/s]; ``attitude_state`` ``sqrt(|e_R|^2 + |omega|^2)`` (the quantity the
    attitude certificate bounds).
    """

    t: Arr
    """Sample times [s] from the start (reference time ``t0 + t``)."""
    X: Arr
    """Chaser states in the project's layout ``[b, q_wxyz, nu, Om]``, (N, 13), inertial."""
    command_u: Arr
    """Every command ``[phi_c, tau_c]`` (K, 6) [N, N m], body frame."""
    position_error: Arr
    velocity_error: Arr
    x_err: Arr
    """Position error vectors ``x = R_r^T (b - b_r)`` [m], reference body frame, (N, 3)."""
    x_err_dot: Arr
    """Their rates ``x' = Q upsilon`` [m/s] (error kinematics, thesis eq. 9), (N, 3)."""
    attitude_error: Arr
    rate_error: Arr
    attitude_state: Arr

    def worst(self) -> dict[str, float]:
        """Maxima of the error arrays over the run."""
        return worst_errors(self)


@dataclass(frozen=True, eq=False)
class BridgeRun(TrackedFlight):
    """A Basilisk run flown by the SE(3) tracker, with its tracking errors
    (:class:`TrackedFlight`: ``t`` are Basilisk's sample times, ``command_u`` one command
    per task step)."""

    trajectory: BasiliskTrajectory
    """The raw Basilisk trajectory (``extras``: ``force_B``, ``torque_B``)."""
    command_t: Arr
    """Reference times [s] of every command (one per task step)."""
    t0: float = 0.0


#: The error arrays of a flown run (:class:`TrackedFlight`: Basilisk's, the own loop's).
ERROR_NAMES = ("position_error", "velocity_error", "attitude_error", "rate_error",
               "attitude_state")  # fmt: skip


def worst_errors(run: Any) -> dict[str, float]:
    """Maxima over the run of each of ``run``'s :data:`ERROR_NAMES` arrays."""
    return {name: float(np.max(getattr(run, name))) for name in ERROR_NAMES}


def tracking_errors_along(tracker: SE3Tracker, reference: Any, t_ref: Arr,
                          X: Arr) -> dict[str, Arr]:  # fmt: skip
    """The tracking errors (thesis Table 3) of the states ``X`` (N, 13) ``[b, q_wxyz, nu,
    Om]`` at the reference times ``t_ref`` (N,) [s]: the arrays of :class:`BridgeRun`
    (``position_error``, ``velocity_error``, ``x_err``, ``x_err_dot``, ``attitude_error``,
    ``rate_error``, ``attitude_state``), ``reference`` any ``ReferenceSource``."""
    pos, vel, ang, rate, zatt, xs, xds = [], [], [], [], [], [], []
    for tk, xk in zip(np.asarray(t_ref, dtype=float), np.asarray(X, dtype=float), strict=True):
        s = reference.sample_at(float(tk))
        e = tracker.errors(xk, s)
        xs.append(e["x_err"])
        xds.append(e["Q"] @ e["upsilon"])
        pos.append(float(np.linalg.norm(e["x_err"])))
        vel.append(float(np.linalg.norm(e["upsilon"])))
        rate.append(float(np.linalg.norm(e["omega"])))
        zatt.append(float(np.hypot(np.linalg.norm(e["e_R"]), np.linalg.norm(e["omega"]))))
        ang.append(float(np.asarray(attitude_error_angle(_quat(s.R_r), xk[3:7])).reshape(-1)[0]))
    return {
        "position_error": np.array(pos), "velocity_error": np.array(vel),
        "x_err": np.array(xs).reshape(-1, 3), "x_err_dot": np.array(xds).reshape(-1, 3),
        "attitude_error": np.array(ang), "rate_error": np.array(rate),
        "attitude_state": np.array(zatt),
    }  # fmt: skip


def spacecraft_on_reference(
    adapter: ReferenceAdapter,
    mass_kg: float,
    inertia_kgm2: Any,
    t0: float | None = None,
    position_offset_m: Any = (0.0, 0.0, 0.0),
    **craft_options: Any,
) -> BasiliskSpacecraft:
    """A ``BasiliskSpacecraft`` starting on the reference at ``t0`` (default: its start).

    ``position_offset_m`` [m] (reference body frame) displaces the initial position, to
    start with an error; ``craft_options`` go to ``BasiliskSpacecraft`` (``gravity``,
    ``central_body``, ...).
    """
    ts = adapter.t_span[0] if t0 is None else float(t0)
    s = adapter.sample_at(ts)
    q = sigma_bn_from_quat(_quat(s.R_r))
    off = np.asarray(position_offset_m, dtype=float).reshape(3)
    return BasiliskSpacecraft(
        mass_kg,
        inertia_kgm2,
        r_BN_N=np.asarray(s.b_r) + np.asarray(s.R_r) @ off,
        v_BN_N=np.asarray(s.R_r) @ np.asarray(s.nu_r),
        sigma_BN=q,
        omega_BN_B=np.asarray(s.Om_r),
        **craft_options,
    )


def _quat(R: Any) -> Arr:
    from dynamics.quaternion import rot_to_quat

    return np.asarray(rot_to_quat(np.asarray(R, dtype=float)), dtype=float).reshape(4)


def run_tracker_in_basilisk(
    tracker: SE3Tracker,
    craft: BasiliskSpacecraft,
    run: BasiliskRun,
    t0: float | None = None,
) -> BridgeRun:
    """Simulate ``craft`` in Basilisk with ``tracker`` in the loop (module docstring).

    Args:
        tracker: an ``SE3Tracker`` whose ``reference`` is a :class:`ReferenceAdapter` (or any
            ``ReferenceSource``); its model's mass and inertia should be the craft's.
        craft: the Basilisk hub (gravity, initial state; e.g. :func:`spacecraft_on_reference`).
        run: duration, task step (= control period) and sample interval.
        t0: reference time [s] at Basilisk time 0 (default: the reference's start).

    Raises:
        ModelParameterError: no reference, or the run outlasts the reference.
        ImportError: Basilisk is not installed.
    """
    ref = tracker.reference
    if ref is None:
        raise ModelParameterError("run_tracker_in_basilisk: the tracker has no reference")
    t_start = check_run_span(ref, run, t0)
    att = TrackerAttachment(tracker, run.sample_ns, t_start)
    traj = run_basilisk(craft, run, [att])
    return bridge_run_of(tracker, ref, traj, att.module.log, t_start)


def check_run_span(reference: Any, run: BasiliskRun, t0: float | None) -> float:
    """The reference time [s] at Basilisk time 0 (``t0``, default the reference's start),
    after checking that ``run`` ends within the reference.

    Raises:
        ModelParameterError: the run outlasts the reference.
    """
    span = getattr(reference, "t_span", None)
    t_start = (span[0] if span is not None else 0.0) if t0 is None else float(t0)
    if span is not None and t_start + run.stop_ns / _NS > span[1] + 1e-9:
        raise ModelParameterError(
            f"run_tracker_in_basilisk: the run ends at reference time "
            f"{t_start + run.stop_ns / _NS:g} s, after the reference's end {span[1]:g} s; "
            "shorten duration_s or extend the reference"
        )
    return t_start


def bridge_run_of(tracker: SE3Tracker, reference: Any, traj: BasiliskTrajectory,
                  log: list[tuple[float, Arr]], t_start: float) -> BridgeRun:  # fmt: skip
    """The :class:`BridgeRun` of a finished Basilisk trajectory ``traj`` whose module logged
    ``log`` (``(t_ref, u)`` per command), the reference time ``t_start`` at Basilisk 0."""
    X = traj.to_ours()
    return BridgeRun(
        t=traj.t, X=X, trajectory=traj,
        command_t=np.array([a for a, _ in log]),
        command_u=np.array([u for _, u in log]).reshape(-1, 6),
        t0=t_start, **tracking_errors_along(tracker, reference, t_start + traj.t, X),
    )  # fmt: skip
