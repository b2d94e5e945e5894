"""A reference given by a closed-form pose ``g_r(t) = (R_r(t), b_r(t))``, exact twists by AD.

For a smooth closed-form pose (CasADi expressions of a scalar time ``t``), the body twist
and its derivative follow from automatic differentiation in ``t`` (thesis eqs. 7-8):

    Om_r = vee(R_r^T R_r'),   nu_r = R_r^T b_r',   Om_r', nu_r' = d/dt of those

so ``g_r' = g_r xi_r`` holds exactly (no integration error). The feed-forward wrench is
the thesis-form rigid body (eqs. 3-4, equations.md §2) solved for the control along the
reference, with the model's gravity evaluated at ``g_r``:

    force_ff  = m nu_r' - m nu_r x Om_r - F_g(b_r, R_r)
    moment_ff = J Om_r' - (J Om_r) x Om_r - M_g(b_r, R_r)

Used to test trackers against dynamically consistent references, and as a simple
analytic reference (e.g. screw motions, station keeping in a rotating frame).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import casadi as ca
import numpy as np

from dynamics.errors import DimensionError, ModelParameterError
from dynamics.rigid_body import RigidBody6DOF
from dynamics.so3 import vee
from guidance.reference.protocol import ReferenceSample

__all__ = ["AnalyticReference"]

#: Output names of :attr:`AnalyticReference.function` (the fields of ReferenceSample).
SAMPLE_FIELDS = ReferenceSample._fields

PoseExpr = Callable[[Any], tuple[Any, Any]]


@dataclass(frozen=True, eq=False)
class AnalyticReference:
    """Closed-form reference pose with exact twist, twist rate and feed-forward wrench.

    Attributes:
        pose: ``t -> (R_r, b_r)`` mapping a CasADi SX scalar ``t`` [s] to the reference
            attitude (3x3, body -> inertial, must be a rotation for every ``t``, e.g. a
            product of ``dynamics.so3.exp_so3`` factors) and position (3) [m], inertial.
        model: the rigid body whose dynamics define the feed-forward wrench (mass,
            inertia, gravity option).
    """

    pose: PoseExpr
    model: RigidBody6DOF

    def __post_init__(self) -> None:
        if not callable(self.pose):
            raise ModelParameterError("AnalyticReference: pose must be callable t -> (R_r, b_r)")
        if not isinstance(self.model, RigidBody6DOF):
            raise ModelParameterError(
                f"AnalyticReference: model must be a RigidBody6DOF, got {type(self.model)}"
            )

    @cached_property
    def function(self) -> ca.Function:
        """``reference(t) -> (R_r, b_r, Om_r, nu_r, Om_r_dot, nu_r_dot, force_ff, moment_ff)``
        (SX, built on first use)."""
        t = ca.SX.sym("t")
        R_r, b_r = self.pose(t)
        R_r = ca.SX(R_r)
        b_r = ca.reshape(ca.SX(b_r), -1, 1)
        if R_r.shape != (3, 3) or b_r.shape != (3, 1):
            raise DimensionError(
                f"AnalyticReference: pose(t) must return (3x3, 3), got {R_r.shape}, "
                f"{b_r.shape}"
            )
        R_dot = ca.reshape(ca.jacobian(ca.vec(R_r), t), 3, 3)
        Om_r = vee(R_r.T @ R_dot)
        nu_r = R_r.T @ ca.jacobian(b_r, t)
        Om_r_dot = ca.jacobian(Om_r, t)
        nu_r_dot = ca.jacobian(nu_r, t)
        m = self.model.params.mass_kg
        J = ca.DM(self.model.params.inertia_kgm2)
        F_g, M_g, _ = self.model.gravity_terms(b_r, R_r)
        force_ff = m * nu_r_dot - m * ca.cross(nu_r, Om_r) - F_g
        moment_ff = J @ Om_r_dot - ca.cross(J @ Om_r, Om_r) - M_g
        outs = [R_r, b_r, Om_r, nu_r, Om_r_dot, nu_r_dot, force_ff, moment_ff]
        return ca.Function("reference", [t], outs, ["t"], list(SAMPLE_FIELDS))

    def sample_symbolic(self, t: Any) -> ReferenceSample:
        """The reference at a symbolic time ``t`` (SX or MX scalar), as expressions."""
        return ReferenceSample(*self.function(t))

    def sample_at(self, t: float) -> ReferenceSample:
        """The reference at time ``t`` [s] (numpy: ``R_r`` (3, 3), vectors (3,))."""
        out = self.function(float(t))
        R_r = np.asarray(out[0], dtype=float)
        vecs = [np.asarray(o, dtype=float).reshape(3) for o in out[1:]]
        return ReferenceSample(R_r, *vecs)
