"""Internal-torque schedules of the actuator cases and the Basilisk effectors that fly them.

:class:`TorqueSchedule` holds piecewise-constant motor torques; :func:`propagate_schedule`
flies them on the project's model (CVODES Adams, one run per segment);
:class:`ReactionWheelAttachment` and :class:`VscmgAttachment` attach Basilisk's
``reactionWheelStateEffector`` / ``vscmgStateEffector`` (balanced) with the same schedule
(the mapping: :mod:`guidance.validation.actuator_mapping`).

**Timing.** The internal torques follow a :class:`TorqueSchedule`, piecewise constant with
switch times on the sample grid. A Python module writes the command message each task
step; it and the effector run after the spacecraft in the task (same priority, added
later), so the command written at ``t_k`` is the one Basilisk integrates over ``[t_k,
t_k+1]`` (a zero-order hold without delay), as the project side does segment by segment.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from dynamics.errors import DimensionError, ModelParameterError
from dynamics.hints import Arr
from dynamics.vscmg import VscmgSpacecraft
from guidance.validation.actuator_mapping import BasiliskVscmgUnit, BasiliskWheel
from guidance.validation.propagation import propagate_adams

__all__ = [
    "ReactionWheelAttachment",
    "TorqueSchedule",
    "VscmgAttachment",
    "column3",
    "padded_torques",
    "propagate_schedule",
    "vscmg_effector",
]

_NS = 1_000_000_000
#: Basilisk's message arrays hold up to 36 devices (``MAX_EFF_CNT``).
_MAX_EFF = 36


# --------------------------------------------------------------------------- torque schedule


@dataclass(frozen=True, eq=False)
class TorqueSchedule:
    """Piecewise-constant internal torques [N m]: ``values[k]`` on ``[times[k], times[k+1])``.

    ``times[0] = 0``, strictly increasing; ``values`` has one row per segment and one column
    per torque (the model's control layout: RW ``tau_rotor``; VSCMG ``[tau_gimbal,
    tau_rotor]``). The last segment lasts to the end of the run.
    """

    times: Arr
    values: Arr

    def __post_init__(self) -> None:
        t = np.asarray(self.times, dtype=float).reshape(-1)
        v = np.asarray(self.values, dtype=float)
        if v.ndim == 1:
            v = v.reshape(1, -1)
        if v.ndim != 2 or v.shape[0] != t.size or t.size == 0:
            raise DimensionError(
                f"TorqueSchedule: values must have one row per segment start ({t.size}), "
                f"got shape {v.shape}"
            )
        if t[0] != 0.0 or np.any(np.diff(t) <= 0.0) or not np.all(np.isfinite(v)):
            raise ModelParameterError(
                f"TorqueSchedule: times {t} must start at 0 and increase strictly, values "
                "must be finite"
            )
        object.__setattr__(self, "times", t)
        object.__setattr__(self, "values", v)

    @classmethod
    def constant(cls, values: ArrayLike) -> TorqueSchedule:
        """One segment for the whole run."""
        return cls(np.zeros(1), np.asarray(values, dtype=float).reshape(1, -1))

    @property
    def size(self) -> int:
        """Number of torques per row."""
        return int(self.values.shape[1])

    def at(self, t: float) -> Arr:
        """Torques [N m] holding at time ``t`` [s] (the segment that starts at or before)."""
        k = int(np.searchsorted(self.times, float(t) + 1e-9, side="right")) - 1
        return np.asarray(self.values[max(k, 0)], dtype=float)

    def check_grid(self, step_s: float) -> None:
        """Raise unless every switch time is a whole number of ``step_s``."""
        n = self.times / step_s
        if np.any(np.abs(n - np.round(n)) > 1e-6):
            raise ModelParameterError(
                f"TorqueSchedule: switch times {self.times} s must be whole multiples of "
                f"{step_s:g} s (the sample and task grid)"
            )


def propagate_schedule(
    sc: VscmgSpacecraft, x0: ArrayLike, t: ArrayLike, schedule: TorqueSchedule
) -> Arr:
    """Project side: ``sc.ode`` from ``x0`` on the grid ``t`` [s], segment by segment.

    Each segment of ``schedule`` is one CVODES (Adams) run with constant ``u``; switch times
    must lie on ``t``. ``p = tau_ext = 0``. Returns ``(len(t), nx)``.
    """
    tt = np.asarray(t, dtype=float)
    if schedule.size != sc.nu:
        raise DimensionError(f"propagate_schedule: {schedule.size} torques for nu = {sc.nu}")
    inside = schedule.times[schedule.times < tt[-1] - 1e-9]
    starts = [int(np.argmin(np.abs(tt - s))) for s in inside]
    if any(abs(tt[k] - s) > 1e-9 for k, s in zip(starts, inside, strict=True)):
        raise ModelParameterError(
            f"propagate_schedule: switch times {inside} s must lie on the time grid"
        )
    bounds = starts + [tt.size - 1]
    X = [np.asarray(x0, dtype=float).reshape(1, -1)]
    for k0, k1, u in zip(bounds[:-1], bounds[1:], schedule.values, strict=False):
        seg = propagate_adams(sc.ode, X[-1][-1], tt[k0 : k1 + 1], u=u)
        X.append(seg[1:])
    return np.vstack(X)


# --------------------------------------------------------------------------- Basilisk side


def column3(v: ArrayLike) -> list[list[float]]:
    """A 3-vector as Basilisk's column (``[[x], [y], [z]]``)."""
    return [[float(a)] for a in np.asarray(v, dtype=float).reshape(3)]


def _command_module(write: Callable[[float, int], None]) -> Any:
    """A Basilisk Python module calling ``write(t [s], t [ns])`` each task step."""
    from Basilisk.architecture import sysModel

    class _ScheduleModule(sysModel.SysModel):
        def __init__(self) -> None:
            super().__init__()
            self.ModelTag = "torque_schedule"

        def Reset(self, CurrentSimNanos: int) -> None:  # noqa: N802,N803 (Basilisk API)
            write(CurrentSimNanos / _NS, int(CurrentSimNanos))

        def UpdateState(self, CurrentSimNanos: int) -> None:  # noqa: N802,N803
            write(CurrentSimNanos / _NS, int(CurrentSimNanos))

    return _ScheduleModule()


def _wire(
    sim: Any, spacecraft: Any, task_name: str, effector: Any, command_in: Any,
    command_msg: Any, output_msg: Any, write: Callable[[float, int], None], sample_ns: int,
    keep: list[Any],
) -> Any:  # fmt: skip
    """Attach ``effector`` to ``spacecraft`` and the task, fed by ``command_msg`` (written
    by ``write`` each task step, :func:`_command_module`, added before the effector) and
    with ``output_msg`` recorded every ``sample_ns``; returns the recorder. The Basilisk
    objects are appended to ``keep`` (SWIG objects must outlive the simulation)."""
    module = _command_module(write)
    command_in.subscribeTo(command_msg)
    spacecraft.addStateEffector(effector)
    sim.AddModelToTask(task_name, module)
    sim.AddModelToTask(task_name, effector)
    recorder = output_msg.recorder(sample_ns)
    sim.AddModelToTask(task_name, recorder)
    keep += [effector, command_msg, module, write]
    return recorder


def _padded(values: Arr) -> list[float]:
    out = [0.0] * _MAX_EFF
    out[: values.size] = [float(a) for a in values]
    return out


def vscmg_effector(units: tuple[BasiliskVscmgUnit, ...], gimbal_angles: ArrayLike,
                   gimbal_rates: ArrayLike, wheel_speeds: ArrayLike, keep: list[Any]) -> Any:
    """A Basilisk ``VSCMGStateEffector`` (balanced, no friction, no Basilisk-side limits)
    with ``units`` at their initial gimbal angles ``gamma = alpha`` [rad], rates
    ``gammaDot = alpha'`` and wheel speeds ``Omega = gamma'`` [rad/s]; the configuration
    payloads are appended to ``keep`` (SWIG objects must outlive the simulation)."""
    from Basilisk.architecture import messaging
    from Basilisk.simulation import vscmgStateEffector as vse

    n = len(units)
    eff = vse.VSCMGStateEffector()
    eff.ModelTag = "vscmgs"
    init = zip(
        units,
        np.asarray(gimbal_angles, dtype=float).reshape(n),
        np.asarray(gimbal_rates, dtype=float).reshape(n),
        np.asarray(wheel_speeds, dtype=float).reshape(n),
        strict=True,
    )
    for u, gam, gam_dot, om in init:
        c = messaging.VSCMGConfigMsgPayload()
        c.gsHat0_B = column3(u.gsHat0_B)
        c.gtHat0_B = column3(u.gtHat0_B)
        c.ggHat_B = column3(u.ggHat_B)
        c.rGB_B = column3(u.rGB_B)
        c.IG1, c.IG2, c.IG3 = u.IG1, u.IG2, u.IG3
        c.IW1, c.IW2, c.IW3 = u.IW1, u.IW2, u.IW3
        c.massG, c.massW = u.massG, u.massW
        c.gamma, c.gammaDot, c.Omega = float(gam), float(gam_dot), float(om)
        c.VSCMGModel = vse.vscmgBalancedWheels
        c.u_s_max, c.u_s_min, c.u_s_f, c.wheelLinearFrictionRatio = -1.0, -1.0, 0.0, -1.0
        c.u_g_max, c.u_g_min, c.u_g_f, c.gimbalLinearFrictionRatio = -1.0, -1.0, 0.0, -1.0
        c.Omega_max, c.gammaDot_max = -1.0, -1.0
        eff.AddVSCMG(c)
        keep.append(c)
    return eff


def padded_torques(values: ArrayLike) -> list[float]:
    """``values`` as a Basilisk motor-torque array (``MAX_EFF_CNT`` entries, zero-padded)."""
    return _padded(np.asarray(values, dtype=float).reshape(-1))


@dataclass(eq=False)
class ReactionWheelAttachment:
    """Basilisk ``reactionWheelStateEffector`` with a motor-torque schedule and a recorder.

    Implements ``basilisk_sim.BasiliskAttachment``. ``wheel_speeds`` [rad/s] are the initial
    ``Omega`` (wheel relative to the body); ``collect()`` returns ``{"wheel_speeds": (N,
    n)}`` sampled every ``sample_ns``.
    """

    wheels: tuple[BasiliskWheel, ...]
    wheel_speeds: Arr
    schedule: TorqueSchedule
    sample_ns: int
    _keep: list[Any] = field(default_factory=list, repr=False)
    _rec: Any = field(default=None, repr=False)

    def attach(self, sim: Any, spacecraft: Any, task_name: str) -> None:
        """Create the effector, the command module and the speed recorder."""
        from Basilisk.architecture import messaging
        from Basilisk.simulation import reactionWheelStateEffector as rwse

        n = len(self.wheels)
        if self.schedule.size != n or np.size(self.wheel_speeds) != n:
            raise DimensionError("ReactionWheelAttachment: one torque and speed per wheel")
        eff = rwse.ReactionWheelStateEffector()
        eff.ModelTag = "reaction_wheels"
        if hasattr(eff, "includeWheelMassProperties"):  # bsk > 2.12: keep the lumped hub
            eff.includeWheelMassProperties = False
        for w, om in zip(self.wheels, np.asarray(self.wheel_speeds, dtype=float), strict=True):
            c = rwse.RWConfigPayload()
            c.gsHat_B = column3(w.gsHat_B)
            c.w2Hat0_B = column3(w.w2Hat0_B)
            c.w3Hat0_B = column3(w.w3Hat0_B)
            c.rWB_B = column3(w.rWB_B)
            c.Js, c.Jt, c.Jg, c.mass = w.Js, w.Jt, w.Jg, w.mass
            c.Omega = float(om)
            c.RWModel = rwse.BalancedWheels
            c.u_max, c.u_min, c.Omega_max, c.P_max = -1.0, 0.0, -1.0, -1.0
            c.fCoulomb, c.fStatic, c.cViscous, c.betaStatic = 0.0, 0.0, 0.0, -1.0
            eff.addReactionWheel(c)
            self._keep.append(c)
        msg = messaging.ArrayMotorTorqueMsg()
        payload = messaging.ArrayMotorTorqueMsgPayload()

        def write(t: float, t_ns: int) -> None:
            payload.motorTorque = _padded(self.schedule.at(t))
            msg.write(payload, t_ns)

        self._rec = _wire(sim, spacecraft, task_name, eff, eff.rwMotorCmdInMsg, msg,
                          eff.rwSpeedOutMsg, write, self.sample_ns, self._keep)  # fmt: skip
        self._keep.append(payload)

    def collect(self) -> dict[str, Arr]:
        """``{"wheel_speeds": (N, n)}`` [rad/s]."""
        n = len(self.wheels)
        return {"wheel_speeds": np.asarray(self._rec.wheelSpeeds, dtype=float)[:, :n]}


@dataclass(eq=False)
class VscmgAttachment:
    """Basilisk ``vscmgStateEffector`` (balanced) with a gimbal/wheel torque schedule.

    Implements ``basilisk_sim.BasiliskAttachment``. Initial ``gimbal_angles`` (= ``α``) [rad],
    ``gimbal_rates`` (= ``α'``) and ``wheel_speeds`` (= ``γ'``) [rad/s]; ``schedule`` rows are
    ``[tau_gimbal (n), tau_rotor (n)]`` as in our control layout. ``collect()`` returns
    ``gimbal_angles``, ``gimbal_rates``, ``wheel_speeds`` (each ``(N, n)``).
    """

    units: tuple[BasiliskVscmgUnit, ...]
    gimbal_angles: Arr
    gimbal_rates: Arr
    wheel_speeds: Arr
    schedule: TorqueSchedule
    sample_ns: int
    _keep: list[Any] = field(default_factory=list, repr=False)
    _rec: Any = field(default=None, repr=False)
    effector: Any = field(default=None, repr=False)
    """The ``VSCMGStateEffector`` once attached (e.g. to read ``VSCMGData``)."""

    def attach(self, sim: Any, spacecraft: Any, task_name: str) -> None:
        """Create the effector, the command module and the state recorder."""
        from Basilisk.architecture import messaging

        n = len(self.units)
        if self.schedule.size != 2 * n:
            raise DimensionError("VscmgAttachment: schedule rows are [tau_gimbal, tau_rotor]")
        eff = vscmg_effector(self.units, self.gimbal_angles, self.gimbal_rates,
                             self.wheel_speeds, self._keep)  # fmt: skip
        msg = messaging.VSCMGArrayTorqueMsg()
        payload = messaging.VSCMGArrayTorqueMsgPayload()

        def write(t: float, t_ns: int) -> None:
            u = self.schedule.at(t)
            payload.gimbalTorque = _padded(u[:n])
            payload.wheelTorque = _padded(u[n:])
            msg.write(payload, t_ns)

        self._rec = _wire(sim, spacecraft, task_name, eff, eff.cmdsInMsg, msg, eff.speedOutMsg,
                          write, self.sample_ns, self._keep)  # fmt: skip
        self._keep.append(payload)
        self.effector = eff

    def collect(self) -> dict[str, Arr]:
        """``gimbal_angles`` [rad], ``gimbal_rates``, ``wheel_speeds`` [rad/s], ``(N, n)``."""
        n = len(self.units)
        r = self._rec
        return {
            "gimbal_angles": np.asarray(r.gimbalAngles, dtype=float)[:, :n],
            "gimbal_rates": np.asarray(r.gimbalRates, dtype=float)[:, :n],
            "wheel_speeds": np.asarray(r.wheelSpeeds, dtype=float)[:, :n],
        }
