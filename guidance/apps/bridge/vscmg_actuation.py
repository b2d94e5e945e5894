"""The VSCMG chaser of the bridge: the units both simulations fly and their torque allocation.

A docking scenario with ``[actuators] type = "vscmg"`` gives the units
(:class:`~guidance.scenario.actuators.MomentumActuators`). Basilisk's ``vscmgStateEffector``
in its balanced model has no rotor offset and no bearing friction
(:mod:`guidance.validation.actuator_mapping`), so :class:`BridgeVscmg` flies the scenario's
units without them (``rotor_offset = 0``, ``Friction()``), in Basilisk and in the toolkit's
own loop alike; the gimbal positions are kept (the mapping checks that they leave the system
centre of mass at the hub's).

The torque allocation is the toolkit's on-board attitude-actuator loop
(:func:`~guidance.control.vscmg_realisation.continuous_motor_law`, which adds the gyroscopic
term of the units' momentum, as on the docking truth plant) fed the tracker's torque
``tau``. The tracker models the vehicle as
a rigid body, ``J Om' + Om x (J Om) = tau``; with units the rotation obeys ``J_lock(alpha)
Om' + Om x Pi = L`` (steering-law equation (★), thesis eq. 63; ``Pi = J_lock Om + h`` the
momentum of hub, gimbals and wheels, ``h`` the units' part, ``L`` the torque they exert),
so the units are asked for ``L = tau + Om x (Pi - J_lock Om)`` and the vehicle turns as the
rigid body the tracker was designed for (the compensation of the steering loop's
:class:`~guidance.control.attitude.QuaternionPD`, ``+ Om x Pi``). Then: the commanded
``L`` [N m] -> the singularity-robust steering law (Schaub, Vadali & Junkins 1998:
weighted minimum-norm gimbal rates and wheel accelerations, the wheels taking over as
``delta = det(C C^T)/h^6`` falls) -> gimbal-rate commands scaled into the drive's limit ->
the gimbal servo (computed torque through the model's mass matrix, bandwidth
``SERVO_BANDWIDTH_RAD_S``) -> gimbal and wheel motor torques, then the drive limits
(:func:`~guidance.plant.vscmg_chaser.limited_motor_torques`: motor torques clipped, no
torque driving a wheel past a speed bound or a gimbal past its rate limit). One SX
Function ``allocation(x, torque) -> tau``, evaluated each Basilisk task step by the bridge's
module and each allocation step of the toolkit's own loop, its output held over the step:
both sides run the same law on the same steps.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import cached_property

import casadi as ca
import numpy as np

from dynamics.errors import ScenarioError
from dynamics.gravity import GravityModel
from dynamics.hints import Arr
from dynamics.rigid_body import RigidBodyParams
from dynamics.vscmg import Friction, VscmgMode, VscmgSpacecraft
from dynamics.vscmg_chaser import VscmgChaser
from guidance.control.steering import GimbalRateServo, VscmgSteering
from guidance.control.vscmg_realisation import VscmgTorqueRealisation, continuous_motor_law
from guidance.plant.vscmg_chaser import VscmgDriveLimits, limited_motor_torques
from guidance.scenario.actuators import MomentumActuators
from ocp.problems.slew import vscmg_singularity_measure

__all__ = ["SERVO_BANDWIDTH_RAD_S", "BridgeVscmg"]

#: Gimbal-rate loop gain of the on-board servo [rad/s]: the value of the docking truth
#: plant (``guidance.apps.missions.vscmg``, which this layer cannot import; a test checks
#: that they are equal).
SERVO_BANDWIDTH_RAD_S = 20.0


@dataclass(frozen=True, eq=False)
class BridgeVscmg:
    """The bridge's VSCMG chaser (module docstring).

    Attributes:
        spacecraft: hub and units without rotor offset and friction (``VscmgMode.VSCMG``,
            quaternion attitude).
        limits: the drives' limits (motor torques, gimbal rate, wheel-speed bounds).
        internal0: initial ``[alpha (n) rad, alpha' (n) rad/s, gamma' (n) rad/s]``.
    """

    spacecraft: VscmgSpacecraft
    limits: VscmgDriveLimits
    internal0: Arr

    @classmethod
    def from_units(cls, units: MomentumActuators, thrust_max_N: object = 1.0) -> BridgeVscmg:
        """The bridge chaser of a scenario's ``[actuators]`` units (``thrust_max_N`` [N] is
        carried by the limits but the bridge does not clip the thrust).

        Raises:
            ScenarioError: the units are not VSCMGs (reaction wheels, constant-speed CMGs).
        """
        sc = units.spacecraft
        if sc.mode is not VscmgMode.VSCMG:
            raise ScenarioError(
                f"[actuators] type = {units.type.value!r}: the Basilisk bridge flies "
                "vscmgStateEffector, i.e. type = \"vscmg\" (or the ideal torque, "
                "attitude_actuator = \"ideal\")"
            )
        bare = tuple(replace(u, rotor_offset=0.0) for u in sc.units)
        flown = replace(sc, units=bare, friction=Friction())
        limits = VscmgDriveLimits(
            thrust_max_N=thrust_max_N, gimbal_torque_max_Nm=units.gimbal_torque_max_Nm,
            wheel_torque_max_Nm=units.wheel_torque_max_Nm,
            gimbal_rate_max_rad_s=units.gimbal_rate_max_rad_s,
            wheel_speed_bounds_rad_s=units.wheel_speed_bounds_rad_s,
        )  # fmt: skip
        n = sc.n
        internal0 = np.concatenate([np.asarray(units.gimbal0_rad, dtype=float), np.zeros(n),
                                    np.asarray(units.wheel_speed0_rad_s, dtype=float)])  # fmt: skip
        return cls(flown, limits, internal0)

    @property
    def n(self) -> int:
        """Number of units."""
        return self.spacecraft.n

    def whole_vehicle(self) -> RigidBodyParams:
        """Total mass [kg] and the locked inertia at the initial gimbal angles [kg m^2]
        (thesis eq. 87): the rigid body the tracker's model takes the vehicle for."""
        J = np.asarray(self.spacecraft.mass_matrix(self.internal0[: self.n]), dtype=float)
        return RigidBodyParams(self.spacecraft.total_mass, 0.5 * (J[:3, :3] + J[:3, :3].T),
                               name="chaser")  # fmt: skip

    def chaser(self, gravity: GravityModel | str) -> VscmgChaser:
        """The 6-DOF chaser (``dynamics.vscmg_chaser``) with ``gravity`` (a
        ``GravityModel`` or its name) and no disturbance inputs."""
        return VscmgChaser(self.spacecraft, gravity=GravityModel.parse(gravity),
                           disturbance=False)  # fmt: skip

    @cached_property
    def allocation(self) -> ca.Function:
        """``allocation(x, torque) -> tau`` (module docstring): ``x`` the
        ``VscmgSpacecraft`` state ``[q_wxyz, Om, alpha, alpha', gamma']``, ``torque`` the
        tracker's rigid-body torque [N m] (the gyroscopic term of the units' momentum is
        added here), ``tau = [tau_gimbal (n), tau_rotor (n)]`` [N m] after the drive
        limits."""
        sc, n = self.spacecraft, self.n
        real = VscmgTorqueRealisation(
            VscmgChaser(sc), VscmgSteering(sc),
            GimbalRateServo(sc, bandwidth_rad_s=SERVO_BANDWIDTH_RAD_S),
            self.limits.gimbal_rate_max_rad_s,
        )  # fmt: skip
        law = continuous_motor_law(real)  # adds the units' gyroscopic term itself
        x = ca.SX.sym("x", sc.nx)
        L = ca.SX.sym("torque", 3)
        sl = sc.state_slices
        tau = law(x, L, ca.DM.zeros(n))
        tg, tr = limited_motor_torques(self.limits, x[sl["alpha_dot"]], x[sl["gamma_dot"]],
                                       tau[0:n], tau[n:])  # fmt: skip
        return ca.Function("bridge_allocation", [x, L], [ca.vertcat(tg, tr)],
                           ["x", "torque"], ["tau"])  # fmt: skip

    @cached_property
    def singularity(self) -> ca.Function:
        """``m(alpha) = det(C C^T)`` of the unit gimbal-torque directions (the measure the
        docking OCP bounds, :func:`ocp.problems.slew.vscmg_singularity_measure`)."""
        return vscmg_singularity_measure(self.spacecraft)

    def singularity_of(self, alpha: Arr) -> Arr:
        """``m`` at each row of gimbal angles ``alpha`` (N, n) [rad], shape (N,)."""
        a = np.atleast_2d(np.asarray(alpha, dtype=float))
        f = self.singularity.map(a.shape[0])
        return np.asarray(f(a.T), dtype=float).reshape(-1)
