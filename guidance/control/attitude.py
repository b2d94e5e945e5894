"""Quaternion PD attitude laws (Wie & Barba 1985; Wie, *Space Vehicle Dynamics and
Control*, ch. 7; Schaub & Junkins, *Analytical Mechanics of Space Systems*, ch. 8).

One symbolic law, :func:`quaternion_pd_torque`,
``L = -k_p sgn(dq_w) dq_v - k_d Om [+ Om x Pi]`` with the body error ``dq = q_ref^* (x) q``
(the sign picks the shorter rotation), serves both users:

* :class:`QuaternionPD`: the torque law of the VSCMG steering loop, with the gyroscopic
  term ``Om x Pi`` of the full VSCMG momentum (a :data:`TorqueLaw`);
* :func:`attitude_hold_torque`: the reference motion of the spacecraft an ARPOS simulator
  mimics (no gyroscopic term), a CasADi expression of symbolic time and state.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from dynamics.errors import ModelParameterError
from dynamics.quaternion import quat_conj, quat_mul
from dynamics.rigid_body import RigidBody6DOF
from dynamics.validation import as_vector, check_nonnegative, check_positive, check_unit_quaternion
from dynamics.vscmg import VscmgSpacecraft

__all__ = [
    "SpacecraftTorque",
    "QuaternionPD",
    "TorqueLaw",
    "attitude_hold_torque",
    "quaternion_pd_torque",
]

#: A torque command ``L_r(t [s], x) -> (3,)`` [N m], body frame.
TorqueLaw = Callable[[float, NDArray[np.float64]], ArrayLike]
#: ``tau_c(t, x_s)`` [N m], body frame, of symbolic time and spacecraft state.
SpacecraftTorque = Callable[[Any, Any], Any]


def quaternion_pd_torque(q: Any, om: Any, q_ref_wxyz: ArrayLike, kp: float, kd: float) -> Any:
    """``-kp sgn(dq_w) dq_v - kd om`` [N m], body frame, with ``dq = q_ref^* (x) q``.

    Args:
        q: attitude (body -> inertial), scalar first, a CasADi expression (4).
        om: body angular velocity w.r.t. inertial [rad/s] (3).
        q_ref_wxyz: reference attitude, unit quaternion (numbers).
        kp: proportional gain [N m]; kd: derivative gain [N m s].
    """
    dq = quat_mul(quat_conj(ca.DM(np.asarray(q_ref_wxyz, dtype=float))), q)
    sgn = ca.if_else(dq[0] >= 0, 1.0, -1.0)
    return -kp * sgn * dq[1:4] - kd * om


@dataclass(frozen=True, eq=False)
class QuaternionPD:
    """Quaternion PD attitude regulator with gyroscopic compensation (module docstring).

    ``L_r = −k_p sgn(δq_w) δq_v − k_d Om + Om × Π``, ``δq = q_ref⁻¹ ⊗ q`` (body error), so
    that by (★) of ``vscmg_steering`` ``J_lock Om' = −k_p sgn(δq_w) δq_v − k_d Om``.
    Callable as a :data:`TorqueLaw`.

    Attributes:
        model: the spacecraft (quaternion attitude).
        kp_Nm: proportional gain [N m], > 0.
        kd_Nms: derivative gain [N m s], > 0.
        q_ref_wxyz: target attitude (unit quaternion, scalar first), identity by default.
        parameters: the model's parameter vector ``p`` used when called as a ``TorqueLaw``
            (``tau_ext`` and, in constant-speed-CMG mode, the rotor speeds that enter Π);
            ``None`` means zeros, which is right only when ``p`` carries no rotor speed.
    """

    model: VscmgSpacecraft
    kp_Nm: float
    kd_Nms: float
    q_ref_wxyz: NDArray[np.float64] = field(default_factory=lambda: np.array([1.0, 0, 0, 0]))
    parameters: NDArray[np.float64] | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.model, VscmgSpacecraft):
            raise ModelParameterError("QuaternionPD.model must be a VscmgSpacecraft")
        if "q_wxyz" not in dict(self.model.state_layout):
            raise ModelParameterError(
                "QuaternionPD needs a model with Attitude.QUATERNION (state block q_wxyz)"
            )
        object.__setattr__(self, "kp_Nm", check_positive(self.kp_Nm, "QuaternionPD.kp_Nm", "N m"))
        object.__setattr__(
            self, "kd_Nms", check_positive(self.kd_Nms, "QuaternionPD.kd_Nms", "N m s")
        )
        q = check_unit_quaternion(self.q_ref_wxyz, "QuaternionPD.q_ref_wxyz")
        object.__setattr__(self, "q_ref_wxyz", q)
        p = np.zeros(self.model.np) if self.parameters is None else self.parameters
        object.__setattr__(
            self, "parameters", as_vector(p, self.model.np, "QuaternionPD.parameters")
        )

    @cached_property
    def function(self) -> ca.Function:
        """SX Function ``(x, p) -> torque`` [N m]."""
        m = self.model
        x = ca.SX.sym("x", m.nx)
        p = ca.SX.sym("p", m.np)
        om = x[m.state_slice("omega")]
        Pi = m.momenta(x, p)[0]
        pd = quaternion_pd_torque(x[m.state_slice("q_wxyz")], om, self.q_ref_wxyz,
                                  self.kp_Nm, self.kd_Nms)
        return ca.Function("quaternion_pd", [x, p], [pd + ca.cross(om, Pi)], ["x", "p"],
                           ["torque"])

    def __call__(self, t: float, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """``L_r`` at state ``x`` with ``p = parameters`` (the time ``t`` [s] is unused)."""
        del t
        p = ca.DM(self.parameters if self.parameters is not None else np.zeros(self.model.np))
        return np.array(self.function(x, p), dtype=np.float64).reshape(-1)


def attitude_hold_torque(
    spacecraft: RigidBody6DOF, q_ref_wxyz: ArrayLike, kp: float, kd: float
) -> SpacecraftTorque:
    """A simple reference for a mimicked spacecraft: PD hold of a fixed inertial attitude,
    ``tau_c = -kp sgn(dq_w) dq_v - kd Om`` with ``dq = q_ref^* (x) q`` (Wie & Barba 1985).

    Args:
        spacecraft: the (quaternion-attitude) spacecraft model.
        q_ref_wxyz: reference attitude (body -> inertial), unit quaternion.
        kp [N m], kd [N m s]: gains >= 0.

    Returns:
        ``tau_c(t, x_s)`` [N m], body frame, as a CasADi expression.
    """
    kp = check_nonnegative(kp, "kp", "N m")
    kd = check_nonnegative(kd, "kd", "N m s")
    q_ref = np.asarray(as_vector(q_ref_wxyz, 4, "q_ref_wxyz"))
    sl = spacecraft.state_slices

    def torque(t: Any, x_s: Any) -> Any:
        return quaternion_pd_torque(x_s[sl["q_wxyz"]], x_s[sl["Om"]], q_ref, kp, kd)

    return torque
