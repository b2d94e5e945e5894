"""The SE(3) tracker flying a VSCMG chaser inside Basilisk: ``vscmgStateEffector`` on the
hub, the toolkit's steering law and gimbal servo as the module's torque allocation.

**Vehicle.** Basilisk's hub carries the hub mass and inertia of the units' mapping
(:func:`guidance.validation.actuator_mapping.vscmg_mapping`: ``gsHat0_B = beta0``,
``gtHat0_B = g x beta0``, ``ggHat_B = g``, gimbal angle ``gamma = alpha``, wheel speed
``Omega = gamma'``; validation cases ``vscmg_torque_free``, ``vscmg_torqued``) and a
``vscmgStateEffector`` (balanced units, no Basilisk-side limits) adds the units; an
``extForceTorque`` applies the thrust (body frame, no torque). Gravity as in the ideal
bridge (point mass or point mass + J2).

**The module** (:func:`make_vscmg_tracker_module`), each task step ``t_k`` (period ``h``,
the allocation rate):

1. reads the hub state from ``scStateOutMsg`` (written by the spacecraft at ``t_k``) and
   the units' gimbal angles, gimbal rates and wheel speeds from the spacecraft's state
   manager (``VSCMGGammas``, ``VSCMGGammaDots``, ``VSCMGOmegas``: the integrated states
   at ``t_k``; the effector's ``speedOutMsg`` is written only when the effector runs, after
   this module, so it would be one step old);
2. every ``guidance_every``-th step runs ``SE3Tracker`` on the hub state (the control
   period ``guidance_every h``, the command ``[phi_c, L]`` held in between);
3. every step maps the held body torque ``L`` to gimbal and wheel motor torques with the
   bridge's allocation (:class:`~guidance.apps.bridge.vscmg_actuation.BridgeVscmg`:
   steering, rate scaling, servo, drive limits) on the state at ``t_k``, and writes them
   (``VSCMGArrayTorqueMsg``) and the thrust (``CmdForceBodyMsg``).

Task order: spacecraft, module, ``extForceTorque``, ``vscmgStateEffector``: the effectors
read the commands of ``t_k`` and Basilisk integrates them over ``[t_k, t_k + h]`` (zero-order
hold, no delay).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from dynamics.errors import ModelParameterError
from dynamics.hints import Arr
from guidance.apps.bridge.basilisk_tracker import BridgeRun, bridge_run_of, check_run_span
from guidance.apps.bridge.vscmg_actuation import BridgeVscmg
from guidance.control.se3_tracker import SE3Tracker
from guidance.validation.actuator_basilisk import padded_torques, vscmg_effector
from guidance.validation.actuator_mapping import BasiliskVscmgUnit, vscmg_mapping
from guidance.validation.basilisk_sim import BasiliskRun, BasiliskSpacecraft, run_basilisk
from guidance.validation.conventions import basilisk_to_ours

__all__ = ["VscmgTrackerAttachment", "make_vscmg_tracker_module", "run_vscmg_tracker_in_basilisk"]

_NS = 1_000_000_000


def make_vscmg_tracker_module(tracker: SE3Tracker, vscmg: BridgeVscmg, spacecraft: Any,
                              effector: Any, step_ns: int, guidance_every: int,
                              t0: float = 0.0) -> Any:  # fmt: skip
    """A Basilisk Python module: tracker + allocation each task step (module docstring).

    ``stateInMsg`` (subscribe it to ``spacecraft.scStateOutMsg``), ``forceOutMsg``
    (``CmdForceBodyMsg``) and ``torqueOutMsg`` (``VSCMGArrayTorqueMsg``); ``log`` holds
    ``(t_ref [s], [phi_c, L] (6))`` per tracker call and ``alloc_log`` ``(t_ref, tau (2n))``
    per step. ``effector`` is the ``VSCMGStateEffector`` on ``spacecraft``; ``step_ns`` the
    task period; ``t0`` [s] the reference time at Basilisk time 0.

    Raises:
        ModelParameterError: no reference, or ``guidance_every < 1``.
        ImportError: Basilisk is not installed.
    """
    if tracker.reference is None:
        raise ModelParameterError("make_vscmg_tracker_module: the tracker has no reference")
    if guidance_every < 1:
        raise ModelParameterError(
            f"make_vscmg_tracker_module: guidance_every = {guidance_every} must be >= 1"
        )
    from Basilisk.architecture import messaging, sysModel

    n = vscmg.n
    alloc = vscmg.allocation
    names = (effector.nameOfVSCMGGammasState, effector.nameOfVSCMGGammaDotsState,
             effector.nameOfVSCMGOmegasState)  # fmt: skip
    manager = spacecraft.dynManager

    class VscmgTrackerModule(sysModel.SysModel):
        """Basilisk module: hub and unit states -> SE(3) tracker -> steering + servo."""

        def __init__(self) -> None:
            super().__init__()
            self.ModelTag = "se3_tracker_vscmg"
            self.stateInMsg = messaging.SCStatesMsgReader()
            self.forceOutMsg = messaging.CmdForceBodyMsg()
            self.torqueOutMsg = messaging.VSCMGArrayTorqueMsg()
            self.log: list[tuple[float, Arr]] = []
            self.alloc_log: list[tuple[float, Arr]] = []
            self._u = np.zeros(6)
            self._force = messaging.CmdForceBodyMsgPayload()
            self._torque = messaging.VSCMGArrayTorqueMsgPayload()

        def _write(self, force: Arr, tau: Arr, t_ns: int) -> None:
            self._force.forceRequestBody = [float(a) for a in force]
            self._torque.gimbalTorque = padded_torques(tau[:n])
            self._torque.wheelTorque = padded_torques(tau[n:])
            self.forceOutMsg.write(self._force, t_ns, self.moduleID)
            self.torqueOutMsg.write(self._torque, t_ns, self.moduleID)

        def Reset(self, CurrentSimNanos: int) -> None:  # noqa: N802,N803 (Basilisk API)
            self.log, self.alloc_log = [], []
            self._u = np.zeros(6)
            self._write(np.zeros(3), np.zeros(2 * n), int(CurrentSimNanos))

        def UpdateState(self, CurrentSimNanos: int) -> None:  # noqa: N802,N803
            t_ns = int(CurrentSimNanos)
            if not self.stateInMsg.isWritten():
                self._write(np.zeros(3), np.zeros(2 * n), t_ns)
                return
            s = self.stateInMsg()
            x = np.asarray(basilisk_to_ours(s.sigma_BN, s.omega_BN_B, s.r_BN_N, s.v_BN_N),
                           dtype=float).reshape(13)  # fmt: skip
            internal = np.concatenate([np.asarray(manager.getStateObject(name).getState(),
                                                  dtype=float).reshape(n) for name in names])
            t_ref = t0 + t_ns / _NS
            if round(t_ns / step_ns) % guidance_every == 0:
                self._u = np.asarray(tracker(t_ref, x), dtype=float)
                self.log.append((t_ref, self._u.copy()))
            xv = np.concatenate([x[3:7], x[10:13], internal])
            tau = np.asarray(alloc(xv, self._u[3:6]), dtype=float).reshape(2 * n)
            self.alloc_log.append((t_ref, tau))
            self._write(self._u[:3], tau, t_ns)

    return VscmgTrackerModule()


@dataclass(eq=False)
class VscmgTrackerAttachment:
    """``basilisk_sim.BasiliskAttachment``: the VSCMG effector, the thrust effector and the
    tracker/allocation module (module docstring).

    ``collect()`` returns ``gimbal_angles`` [rad], ``gimbal_rates`` [rad/s], ``wheel_speeds``
    [rad/s] (each ``(N, n)``, the effector's ``speedOutMsg``) and ``force_B`` [N] at the hub
    sample times.
    """

    tracker: SE3Tracker
    vscmg: BridgeVscmg
    units: tuple[BasiliskVscmgUnit, ...]
    step_ns: int
    sample_ns: int
    guidance_every: int
    t0: float = 0.0
    module: Any = field(default=None, repr=False)
    _keep: list[Any] = field(default_factory=list, repr=False)
    _rec: dict[str, Any] = field(default_factory=dict, repr=False)

    def attach(self, sim: Any, spacecraft: Any, task_name: str) -> None:
        """Create the effectors and the module, wire the messages, add them to the task."""
        from Basilisk.simulation import extForceTorque

        v = self.vscmg
        n = v.n
        eff = vscmg_effector(self.units, v.internal0[:n], v.internal0[n : 2 * n],
                             v.internal0[2 * n :], self._keep)  # fmt: skip
        spacecraft.addStateEffector(eff)
        mod = make_vscmg_tracker_module(self.tracker, v, spacecraft, eff, self.step_ns,
                                        self.guidance_every, self.t0)  # fmt: skip
        mod.stateInMsg.subscribeTo(spacecraft.scStateOutMsg)
        ext = extForceTorque.ExtForceTorque()
        ext.ModelTag = "thrusters"
        ext.cmdForceBodyInMsg.subscribeTo(mod.forceOutMsg)
        spacecraft.addDynamicEffector(ext)
        eff.cmdsInMsg.subscribeTo(mod.torqueOutMsg)
        sim.AddModelToTask(task_name, mod)
        sim.AddModelToTask(task_name, ext)
        sim.AddModelToTask(task_name, eff)
        self._rec = {"speeds": eff.speedOutMsg.recorder(self.sample_ns),
                     "force": mod.forceOutMsg.recorder(self.sample_ns)}  # fmt: skip
        for rec in self._rec.values():
            sim.AddModelToTask(task_name, rec)
        self.module = mod
        self._keep += [eff, mod, ext, *self._rec.values()]

    def collect(self) -> dict[str, Arr]:
        """The unit states and the thrust at the sample times (class docstring)."""
        n = self.vscmg.n
        sp = self._rec["speeds"]
        return {
            "gimbal_angles": np.asarray(sp.gimbalAngles, dtype=float)[:, :n],
            "gimbal_rates": np.asarray(sp.gimbalRates, dtype=float)[:, :n],
            "wheel_speeds": np.asarray(sp.wheelSpeeds, dtype=float)[:, :n],
            "force_B": np.asarray(self._rec["force"].forceRequestBody, dtype=float),
        }


def run_vscmg_tracker_in_basilisk(
    tracker: SE3Tracker, vscmg: BridgeVscmg, craft: BasiliskSpacecraft, run: BasiliskRun,
    guidance_every: int, t0: float | None = None,
) -> BridgeRun:  # fmt: skip
    """Simulate the VSCMG chaser in Basilisk with the tracker and the allocation in the loop.

    Args:
        tracker: an ``SE3Tracker`` with a reference; its model is the whole vehicle
            (:meth:`BridgeVscmg.whole_vehicle`).
        vscmg: the units and their allocation.
        craft: the initial hub state and gravity (its mass and inertia are replaced by the
            hub's of the mapping: the effector adds the units').
        run: duration, task step (= allocation period) and sample interval.
        guidance_every: task steps per tracker call (control period ``guidance_every *
            run.step_s``).
        t0: reference time [s] at Basilisk time 0 (default: the reference's start).

    Raises:
        ModelParameterError: no reference, a run past the reference's end, units Basilisk's
            balanced model cannot carry (:func:`vscmg_mapping`).
        ImportError: Basilisk is not installed.
    """
    ref = tracker.reference
    if ref is None:
        raise ModelParameterError("run_vscmg_tracker_in_basilisk: the tracker has no reference")
    t_start = check_run_span(ref, run, t0)
    hub_inertia, units = vscmg_mapping(vscmg.spacecraft)
    hub = BasiliskSpacecraft(
        vscmg.spacecraft.hub_mass, hub_inertia, r_BN_N=craft.r_BN_N, v_BN_N=craft.v_BN_N,
        sigma_BN=craft.sigma_BN, omega_BN_B=craft.omega_BN_B, gravity=craft.gravity,
        central_body=craft.central_body,
    )  # fmt: skip
    att = VscmgTrackerAttachment(tracker, vscmg, units, run.step_ns, run.sample_ns,
                                 guidance_every, t_start)  # fmt: skip
    traj = run_basilisk(hub, run, [att])
    return bridge_run_of(tracker, ref, traj, att.module.log, t_start)
