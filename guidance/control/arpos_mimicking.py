"""The ARPOS simulator's laws as one controller: mimic an orbiting spacecraft
(thesis ch. 4; equations.md §6).

* :class:`MimickedSpacecraft`: the spacecraft being mimicked, a thesis-form
  ``RigidBody6DOF`` (quaternion attitude) driven by its own torque ``tau_c(t, x_s)`` and a
  constant disturbance. Its symbolic state derivative :meth:`MimickedSpacecraft.xdot` is
  used both by the law (the exact feed-forward ``Om_s'`` of thesis eq. 14: gravity
  gradient, control and disturbance included) and by the simulator that propagates it.
* :class:`ArposMimicking`: the attitude stage follows
  :class:`~guidance.control.arpos.ArposAttitudeLaw` with ``Om_s`` and ``Om_s'``; the base
  heading follows :class:`~guidance.control.arpos.ArposHeadingLaw` (reference rate
  ``psi_r'(t)``, default 0 as in thesis eq. 16); the base translation follows
  :class:`~guidance.control.arpos.ArposTranslationLaw`, holding the offset ``p`` from a
  target simulator whose lab position ``b0_g(t)`` is given (velocity and acceleration by
  automatic differentiation).

The controller's measurement is the combined state ``z = [x_s (13), x_a (15), t (1)]``
(spacecraft in the ``dynamics.rigid_body`` quaternion layout, ARPOS in the
``dynamics.arpos`` layout, clock [s]); its command ``[tau_u (3) N m, f (3) N,
tau_psi (1) N m]`` (attitude-stage torque in the supported-body frame, base force in the
base frame, heading torque). :attr:`ArposMimicking.function` is the law as a CasADi
Function of ``z``, so a simulator can close the loop inside its ODE (continuous feedback:
Theorem 1's error equation ``J_b e' = -L e`` is exact only without hold).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from dynamics.errors import DimensionError, ModelParameterError
from dynamics.hints import Arr
from dynamics.quaternion import quat_to_rot
from dynamics.rigid_body import Attitude, RigidBody6DOF
from dynamics.so3 import vee
from dynamics.validation import as_vector, check_rotation
from guidance.control.arpos import ArposAttitudeLaw, ArposHeadingLaw, ArposTranslationLaw
from guidance.control.attitude import SpacecraftTorque
from guidance.control.base import ControlDecision

__all__ = ["ARPOS_CONTROL_SIZE", "ArposMimicking", "MimickedSpacecraft", "TimeFunction"]

#: ``f(t)`` of a symbolic scalar time [s], returning a CasADi expression.
TimeFunction = Callable[[Any], Any]

#: Size of the ARPOS command ``[tau_u (3), f (3), tau_psi (1)]``.
ARPOS_CONTROL_SIZE = 7


def _time_vector(fn: TimeFunction | None, t: Any, name: str, size: int) -> Any:
    if fn is None:
        return ca.SX.zeros(size, 1)
    val = ca.SX(fn(t))
    if val.numel() != size:
        raise DimensionError(f"{name}(t) must return {size} entries, got shape {val.shape}")
    return ca.reshape(val, size, 1)


@dataclass(frozen=True, eq=False)
class MimickedSpacecraft:
    """The spacecraft an ARPOS simulator mimics (module docstring).

    Attributes:
        spacecraft: quaternion-attitude ``RigidBody6DOF`` (controlled or not; a full-body
            gravity option gives the gravity-gradient moment ``M_g``).
        torque: ``tau_c(t, x_s)`` [N m], body frame, a CasADi expression (``None``: 0), e.g.
            :func:`guidance.control.attitude.attitude_hold_torque`; no force is applied.
        disturbance: the spacecraft model's ``p = [phi_d, tau_d]`` (constant; ``None``: 0).
    """

    spacecraft: RigidBody6DOF
    torque: SpacecraftTorque | None = None
    disturbance: ArrayLike | None = None

    def __post_init__(self) -> None:
        sc = self.spacecraft
        if not isinstance(sc, RigidBody6DOF):
            raise ModelParameterError(
                f"spacecraft must be a RigidBody6DOF, got {type(sc).__name__}"
            )
        if sc.attitude is not Attitude.QUATERNION:
            raise ModelParameterError("spacecraft must use Attitude.QUATERNION")
        if self.torque is not None and not sc.controlled:
            raise ModelParameterError("spacecraft_torque given for an uncontrolled spacecraft")
        ps = (as_vector(self.disturbance, sc.np, "spacecraft_disturbance")
              if self.disturbance is not None else np.zeros(sc.np))
        object.__setattr__(self, "disturbance", ps)

    @property
    def nx(self) -> int:
        """Spacecraft state size."""
        return int(self.spacecraft.nx)

    def control_torque(self, t: Any, x_s: Any) -> Any:
        """``tau_c(t, x_s)`` [N m] as a (3, 1) expression."""
        fn = self.torque
        return _time_vector((lambda tt: fn(tt, x_s)) if fn is not None else None, t,
                            "spacecraft_torque", 3)

    def xdot(self, t: Any, x_s: Any) -> Any:
        """``x_s'`` (thesis eq. 14 and the kinematics) under ``tau_c`` and the disturbance."""
        sc = self.spacecraft
        tau_c = self.control_torque(t, x_s)
        u_s = ca.vertcat(ca.SX.zeros(3, 1), tau_c) if sc.controlled else ca.SX(0, 1)
        return sc.xdot(x_s, u_s, ca.DM(np.asarray(self.disturbance, dtype=float)))

    def rotation(self, x_s: Any) -> Any:
        """``R_s`` (body -> inertial) of state ``x_s``."""
        return quat_to_rot(x_s[self.spacecraft.state_slices["q_wxyz"]])


class ArposMimicking:
    """The ARPOS laws mimicking a spacecraft, as a sampled controller of ``z`` (module
    docstring).

    Args:
        attitude_law, translation_law: the ARPOS laws (same ``ArposModel``).
        mimicked: the spacecraft and its own torque.
        attitude_offset: ``R_off`` (3x3) with ``R_d = R_off R_s`` (inertial -> lab map of the
            mimicked attitude).
        target_position: ``b0_g(t)`` [m], lab, of the target simulator; None -> at rest at 0.
        heading_law: base heading law; None -> ``ArposHeadingLaw(model, 1.0)``.
        heading_rate_ref: ``psi_r'(t)`` [rad/s]; None -> 0 (thesis eq. 16).

    Raises:
        ModelParameterError: laws on different models.
        DimensionError: ``target_position`` or ``heading_rate_ref`` of the wrong size.
    """

    sample_time: float | None = None
    control_size = ARPOS_CONTROL_SIZE

    def __init__(
        self,
        attitude_law: ArposAttitudeLaw,
        translation_law: ArposTranslationLaw,
        mimicked: MimickedSpacecraft,
        attitude_offset: ArrayLike,
        *,
        target_position: TimeFunction | None = None,
        heading_law: ArposHeadingLaw | None = None,
        heading_rate_ref: TimeFunction | None = None,
    ) -> None:
        model = attitude_law.model
        if translation_law.model is not model:
            raise ModelParameterError(
                "attitude_law and translation_law must share one ArposModel"
            )
        heading = heading_law if heading_law is not None else ArposHeadingLaw(model, 1.0)
        if heading.model is not model:
            raise ModelParameterError(
                "heading_law must use the same ArposModel as the other laws"
            )
        self.model = model
        self.attitude_law = attitude_law
        self.translation_law = translation_law
        self.heading_law = heading
        self.mimicked = mimicked
        self.attitude_offset: Arr = check_rotation(attitude_offset, "attitude_offset")
        self._build(target_position, heading_rate_ref)

    @property
    def measurement_size(self) -> int:
        """``nx_s + nx_a + 1`` (``z``)."""
        return self.mimicked.nx + int(self.model.nx) + 1

    def _build(self, target_position: TimeFunction | None,
               heading_rate_ref: TimeFunction | None) -> None:
        model, ms = self.model, self.mimicked
        ns = ms.nx
        z = ca.SX.sym("z", self.measurement_size)
        x_s, x_a, t = z[:ns], z[ns : ns + model.nx], z[ns + model.nx]
        sl_s = ms.spacecraft.state_slices
        xs_dot = ms.xdot(t, x_s)
        Om_s = x_s[sl_s["Om"]]
        Om_s_dot = xs_dot[sl_s["Om"]]
        R_d = ca.mtimes(ca.DM(self.attitude_offset), ms.rotation(x_s))
        b0 = _time_vector(target_position, t, "target_position", 3)
        v0 = ca.jacobian(b0, t)
        a0 = ca.jacobian(v0, t)
        f = self.translation_law.force(x_a, b0, v0, a0)
        psi_r_dot = _time_vector(heading_rate_ref, t, "heading_rate_ref", 1)
        psi_r_ddot = ca.jacobian(psi_r_dot, t)
        tau_psi = self.heading_law.torque(x_a, psi_r_dot, psi_r_ddot)
        tau_u = self.attitude_law.torque(x_a, Om_s, Om_s_dot, R_d, f)
        self._function = ca.Function("arpos_law", [z], [ca.vertcat(tau_u, f, tau_psi)],
                                     ["z"], ["u"])
        e = model.total_rate(x_a) - Om_s
        e_W, _, V = self.attitude_law.errors(x_a, Om_s, R_d)
        Q = ca.mtimes(R_d.T, model.attitude_lab(x_a))
        angle = ca.atan2(0.5 * ca.norm_2(vee(Q - Q.T)), 0.5 * (ca.trace(Q) - 1.0))
        p_off = ca.DM(np.asarray(self.translation_law.offset_p_m))
        pos_err = x_a[model.state_slices["b_g"]] - b0 - p_off
        self._diagnostics = ca.Function(
            "arpos_outputs", [z],
            [e, e_W, angle, V, pos_err, tau_u, f, tau_psi, ms.control_torque(t, x_s)],
        )

    @property
    def function(self) -> ca.Function:
        """SX Function ``z -> u = [tau_u, f, tau_psi]`` (module docstring)."""
        return self._function

    @cached_property
    def diagnostics(self) -> ca.Function:
        """SX Function ``z -> (e, e_W, angle, V, x_g - p, tau_u, f, tau_psi, tau_c)``: the
        rate error ``e = Om_g + psi' Gamma - Om_s`` [rad/s] (Theorem 1), the law's ``e_W``,
        the attitude error angle of ``Q = R_d^T R`` [rad], the Lyapunov function ``V``
        [J], the position error [m] (lab), the commands and the spacecraft's torque."""
        return self._diagnostics

    def reset(self, t0: float, measurement: NDArray[np.float64]) -> None:
        """Stateless: nothing to reset."""

    def step(self, t: float, measurement: NDArray[np.float64]) -> ControlDecision:
        """The law at ``z`` (the value the continuous loop applies at ``t`` [s])."""
        u = np.asarray(self._function(np.asarray(measurement, dtype=float)),
                       dtype=float).reshape(-1)
        return ControlDecision(u, control_size=ARPOS_CONTROL_SIZE)
