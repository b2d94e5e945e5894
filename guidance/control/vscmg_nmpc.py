"""The NMPC on the VSCMG chaser model as a closed-loop controller (way (a)): the plan moves
the gimbals and the wheels, no steering law in the loop.

:class:`VscmgNmpcController` is :class:`~guidance.control.nmpc.NmpcDockingController` (the
same approach phases, goal, docking weights, authority check, hemisphere continuity and
fallback chain) flying :class:`~ocp.problems.docking.vscmg_nmpc.VscmgDockingNmpc`:

* its measured state is the relative state of the docking loop (:func:`model_state`) and
  the units read by ``unit_sensor()`` (``[alpha (n), alpha' (n), Omega (n)]``: gimbal
  encoders with their noise, gimbal-rate and wheel tachometers; the plant's
  :meth:`~guidance.plant.vscmg_unit_truth.VscmgUnitTruthPlant.measure_units`);
* its command is ``[phi_c (3) N, alpha'' (n), Omega' (n) rad/s^2]``, realised on board by
  the computed-torque servo (:func:`servo_acceleration_law`);
* the safe fallback (:class:`VscmgSafeHold`) is the PD hold's thrust with the gimbals
  braked (``alpha'' = -alpha' / h`` within the servo limit, so the gimbals stop within a
  sample) and the wheels held: the PD's body torque cannot be realised without a steering
  law, so the attitude is left to drift with the momentum the units hold.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import casadi as ca
import numpy as np

from dynamics.hints import Arr
from guidance.control.base import MEASUREMENT_SIZE, ControlDecision, ControlStatus
from guidance.control.nmpc import FallbackPolicy, NmpcDockingController, model_state
from guidance.control.pd import PDRegulator
from guidance.control.phases import ApproachPlan, ApproachScheduler
from guidance.control.steering.gimbal_servo import GimbalRateServo
from guidance.plant.ports import DockingPort
from guidance.plant.state import RelativeState
from ocp.problems.docking.nmpc_stage import NX_MODEL
from ocp.problems.docking.nmpc_types import NmpcSolution
from ocp.problems.docking.vscmg_nmpc import VscmgDockingNmpc

__all__ = [
    "UnitSensor",
    "VscmgNmpcController",
    "VscmgSafeHold",
    "servo_acceleration_law",
    "unit_command_stat_names",
    "unit_command_stats",
]

#: ``() -> [alpha (n) rad, alpha' (n) rad/s, Omega (n) rad/s]``: the units read now.
UnitSensor = Callable[[], Arr]


def unit_command_stat_names(n: int) -> tuple[str, ...]:
    """The stats names of the servo accelerations of ``n`` units [rad/s^2]."""
    return (*(f"alpha_ddot_{i}_rad_s2" for i in range(n)),
            *(f"Omega_dot_{i}_rad_s2" for i in range(n)))  # fmt: skip


def unit_command_stats(u: Arr) -> dict[str, float]:
    """The stats of a unit command ``[F (3), alpha'' (n), Omega' (n)]``: its accelerations by
    :func:`unit_command_stat_names`."""
    v = np.asarray(u, dtype=float).reshape(-1)
    n = (v.size - 3) // 2
    return dict(zip(unit_command_stat_names(n), (float(a) for a in v[3:]), strict=True))


def servo_acceleration_law(servo: GimbalRateServo) -> ca.Function:
    """The on-board loop of a VSCMG chaser commanded at its units, in continuous time: SX
    Function ``(x, acc, alpha_noise) -> tau`` with ``x`` the ``VscmgSpacecraft`` state,
    ``acc = [alpha'' (n), Omega' (n)]`` [rad/s^2] the commanded servo accelerations,
    ``alpha_noise`` (n) the gimbal-angle sensor error [rad] and ``tau`` the gimbal and wheel
    motor torques (2n) [N m]: the computed-torque servo (the model's own mass matrix) with
    the commanded acceleration as feed-forward and the measured gimbal rate as its rate
    command, so it imposes ``alpha'' = acc[:n]``, ``Omega' = acc[n:]`` exactly on the
    sensed state (:class:`~guidance.control.steering.GimbalRateServo`)."""
    sc = servo.model
    n = sc.n
    x = ca.SX.sym("x", sc.nx)
    acc = ca.SX.sym("acc", 2 * n)
    e = ca.SX.sym("alpha_noise", n)
    a = sc.state_slices["alpha"]
    sensed = ca.vertcat(x[: a.start], x[a] + e, x[a.stop :])
    rate = sensed[sc.state_slice("alpha_dot")]
    tau = servo.function(sensed, ca.DM.zeros(sc.np), rate, acc[n:], acc[:n])[0]
    return ca.Function("on_board_servo_law", [x, acc, e], [tau], ["x", "acc", "alpha_noise"],
                       ["tau"])  # fmt: skip


class VscmgSafeHold:
    """The safe fallback of the VSCMG NMPC (module docstring): a controller with the
    command ``[F_pd (3), alpha'' (n), 0 (n)]``.

    Args:
        pd: the PD hold (its thrust is used).
        unit_sensor: the units' sensor.
        nmpc: the VSCMG NMPC (its servo limits and sample period).
    """

    measurement_size = MEASUREMENT_SIZE

    def __init__(self, pd: PDRegulator, unit_sensor: UnitSensor, nmpc: VscmgDockingNmpc) -> None:
        self.pd = pd
        self.unit_sensor = unit_sensor
        self.n = nmpc.n
        self.h = nmpc.sample_time_s
        self.gimbal_accel_max = nmpc.spec.gimbal_accel_max_rad_s2
        self.hold = pd.hold

    @property
    def sample_time(self) -> float | None:
        """The PD hold's (any rate)."""
        return self.pd.sample_time

    @property
    def control_size(self) -> int:
        """``3 + 2 n``."""
        return 3 + 2 * self.n

    def reset(self, t0: float, measurement: RelativeState) -> None:
        """The PD hold's reset."""
        self.pd.reset(t0, measurement)

    def step(self, t: float, measurement: RelativeState) -> ControlDecision:
        """PD thrust, gimbals braked, wheels held."""
        d = self.pd.step(t, measurement)
        n = self.n
        units = np.asarray(self.unit_sensor(), dtype=float).reshape(-1)
        brake = np.clip(-units[n : 2 * n] / self.h, -self.gimbal_accel_max, self.gimbal_accel_max)
        u = np.concatenate([np.asarray(d.u_body, dtype=float)[:3], brake, np.zeros(n)])
        return ControlDecision(u, d.status, {**d.stats, **unit_command_stats(u)}, d.events,
                               None, control_size=3 + 2 * n)  # fmt: skip


class _DockingStateScheduler(ApproachScheduler):
    """The approach phases on the docking part (the first 20 entries) of the VSCMG NMPC's
    measured state."""

    def update(self, t: float, x: Arr) -> list[str]:
        """:meth:`ApproachScheduler.update` on ``x[:20]``."""
        return super().update(t, np.asarray(x, dtype=float)[:NX_MODEL])


class VscmgNmpcController(NmpcDockingController):
    """The docking controller flying the VSCMG NMPC (module docstring).

    Args:
        nmpc: the VSCMG NMPC.
        unit_sensor: reads the units at the sample.
        port_chaser, port_target, plan, chaser, policy, check_reachability,
            scale_approach: as :class:`~guidance.control.nmpc.NmpcDockingController`.
    """

    nmpc_type = VscmgDockingNmpc

    def __init__(self, nmpc: VscmgDockingNmpc, unit_sensor: UnitSensor,
                 port_chaser: DockingPort, port_target: DockingPort,
                 plan: ApproachPlan | None = None, chaser: Any = None,
                 policy: FallbackPolicy | None = None, check_reachability: bool = True,
                 scale_approach: bool = True) -> None:  # fmt: skip
        self.unit_sensor = unit_sensor
        super().__init__(nmpc, port_chaser, port_target, plan, chaser, policy,  # type: ignore[arg-type]
                         check_reachability, scale_approach)  # fmt: skip
        self.vscmg_nmpc = nmpc
        self.safe = VscmgSafeHold(self.safe, unit_sensor, nmpc)  # type: ignore[assignment]

    @property
    def control_size(self) -> int:  # type: ignore[override]
        """``3 + 2 n``: ``[phi_c, alpha'', Omega']``."""
        return 3 + 2 * self.vscmg_nmpc.n

    def _scheduler(self, plan: ApproachPlan) -> ApproachScheduler:
        """The parent's scheduler, reading the docking part of the measured state."""
        cons = self.nmpc.constraints
        cone = cons.approach_cone
        return _DockingStateScheduler(plan, self.nmpc.model, self.nmpc.N,
                                      self.nmpc.sample_time_s, cons.keep_out,
                                      cone.half_angle_rad if cone is not None else None)

    def _decision(self, u: Arr, status: ControlStatus, sol: NmpcSolution | None,
                  events: list[str], extra: dict[str, Any] | None = None) -> ControlDecision:
        """The parent's decision with the servo accelerations in the stats
        (:func:`unit_command_stats`)."""
        return super()._decision(u, status, sol, events,
                                 {**(extra or {}), **unit_command_stats(u)})  # fmt: skip

    def _model_state(self, measurement: RelativeState) -> Arr:
        """The relative state (:func:`model_state`) and the units read now."""
        return np.concatenate([model_state(measurement),
                               np.asarray(self.unit_sensor(), dtype=float).reshape(-1)])
