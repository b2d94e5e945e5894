"""The tracking error the SE(3) tracker guarantees inside Basilisk, from its stated bounds.

``guidance.control.SE3Tracker`` cancels its model exactly, so its errors obey
(``guidance.control.se3_analysis``, thesis Table 3 / eq. 9)

    x'' + k_v x' + k_x x = Q phi_d / m                                  (translation)
    omega' = -k_R e_R - k_omega omega + J^-1 tau_d                      (attitude)

for whatever body-frame force and moment ``phi_d``, ``tau_d`` its model misses. Started on
the reference (zero error), ``|x(t)| <= ||h||_1 w``, ``|x'(t)| <= ||h'||_1 w`` for all
``t >= 0`` when ``|phi_d| / m <= w`` (convolution with the impulse response ``h`` of
``1 / (s^2 + k_v s + k_x)``, Young's inequality), and ``|(e_R, omega)| <= M w_gain w_a``
(the Lyapunov certificate's sublevel set, ``V(0) = 0``) when ``|J^-1 tau_d| <= w_a``:
``SE3Tracker.disturbance_bounds``. Inside Basilisk, three things are missed:

1. **gravity** the tracker's model does not cancel: the plant's acceleration (Basilisk's
   point mass or point mass + J2) minus the model's (``compensate_gravity`` and
   ``model.gravity``), evaluated along the reference (``max_t |a_plant(b_r) - a_model(b_r)|``,
   +0.1 % for the chaser's distance from ``b_r``: the J2 field changes by ``4 |a_J2| / r``
   per metre, 6e-7 of itself); e.g. an uncompensated J2 is ~0.01-0.02 m/s^2 in LEO;
2. **the reference's own inconsistency**: ``Reference.sample`` interpolates the pose with
   cubic Hermite and ``xi_r'`` linearly, so ``d/dt nu_r`` and the sampled ``nu_r'`` differ
   by O(h_knot^2) (likewise ``Om_r``); the maximum over a fine grid (central differences);
3. **the zero-order hold**: the command computed at ``t_k`` is held for one task step
   ``h``; on the reference the continuous law is the feed-forward ``u_ff(t)`` (body frame),
   so the held command is off by at most ``h max_t |d/dt u_ff|`` (per unit mass / inertia);
   the feedback part of the hold, ``h k |error rate|``, is second order in the (small)
   errors and left out.

Basilisk's own RK4 error (orbit at ``n h = 1e-4``) is far below these and left out too.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from dynamics.errors import ModelParameterError
from dynamics.gravity import (
    EARTH,
    CentralBody,
    GravityModel,
    j2_acceleration,
    point_mass_acceleration,
)
from dynamics.hints import Arr
from dynamics.validation import check_positive
from guidance.control.se3_tracker import SE3Tracker
from guidance.reference.adapter import ReferenceAdapter, to_tracker_samples
from guidance.validation.basilisk_sim import BasiliskGravity

__all__ = ["TrackingBound", "gravity_acceleration", "stated_bound", "transient_response"]

#: Relative margin on the gravity mismatch for the chaser's distance from the reference.
GRAVITY_MARGIN = 1e-3
#: Central-difference step [s] for the derivatives along the reference.
_FD_STEP = 1e-4


def gravity_acceleration(
    b: ArrayLike, model: GravityModel | BasiliskGravity, body: CentralBody = EARTH
) -> Arr:
    """Centre-of-mass gravity acceleration [m/s^2] at inertial ``b`` [m], shape (N, 3).

    ``model``: a project ``GravityModel`` (``NONE``, ``POINT_MASS``, ``J2``) or a
    ``BasiliskGravity`` (same names); ``dynamics.gravity``'s closed forms (equations.md §3),
    which the validation case ``conventions`` checks against Basilisk's field.
    """
    pts = np.atleast_2d(np.asarray(b, dtype=float))
    name = model.value
    if name == GravityModel.FULL_BODY.value:
        raise ModelParameterError(
            "gravity_acceleration: FULL_BODY is attitude dependent and adds a gravity-gradient "
            "moment the Basilisk bridge does not simulate; use POINT_MASS or J2"
        )
    if name == "none":
        return np.zeros_like(pts)
    bs = ca.SX.sym("b", 3)
    a = point_mass_acceleration(bs, body.mu)
    if name == "j2":
        a = a + j2_acceleration(bs, body)
    f = ca.Function("gravity_acceleration", [bs], [a]).map(pts.shape[0])
    return np.asarray(f(pts.T), dtype=float).T


@dataclass(frozen=True)
class TrackingBound:
    """Stated bounds of the tracking errors inside Basilisk, and where they come from.

    ``position_m``, ``velocity_mps`` bound ``|x| = |R_r^T (b - b_r)|`` and ``|upsilon|``
    (reference-body loop) or ``|a'|`` (inertial loop); ``attitude`` bounds
    ``sqrt(|e_R|^2 + |omega|^2)``; all hold for ``t >= 0`` from a start on the reference.
    The components are per unit mass [m/s^2] or inertia [rad/s^2].
    """

    position_m: float
    velocity_mps: float
    attitude: float
    accel_gravity: float
    """Uncompensated gravity, ``max |a_plant - a_model|`` (+ margin)."""
    accel_reference: float
    """``max |d/dt nu_r - nu_r'|`` of the sampled reference."""
    accel_hold: float
    """``h max |d/dt phi_ff| / m``."""
    angular_reference: float
    """``max |d/dt Om_r - Om_r'|``."""
    angular_hold: float
    """``h max |J^-1 d/dt tau_ff|``."""

    @property
    def accel_total(self) -> float:
        """``w`` [m/s^2]: the sum of the translational components."""
        return self.accel_gravity + self.accel_reference + self.accel_hold

    @property
    def angular_total(self) -> float:
        """``w_a`` [rad/s^2]: the sum of the rotational components."""
        return self.angular_reference + self.angular_hold

    def describe(self) -> list[str]:
        """Human-readable lines (units included)."""
        return [
            f"position bound {self.position_m:.4g} m, velocity bound {self.velocity_mps:.4g} "
            f"m/s, attitude bound {self.attitude:.4g} (|(e_R, omega)|)",
            f"translational disturbance w = {self.accel_total:.4g} m/s^2 = gravity "
            f"{self.accel_gravity:.4g} + reference {self.accel_reference:.3g} + hold "
            f"{self.accel_hold:.3g}",
            f"rotational disturbance w_a = {self.angular_total:.4g} rad/s^2 = reference "
            f"{self.angular_reference:.3g} + hold {self.angular_hold:.3g}",
        ]


def _deriv(adapter: ReferenceAdapter, t: Arr) -> tuple[Arr, Arr]:
    lo, hi = adapter.t_span
    tp = np.minimum(t + _FD_STEP, hi)
    tm = np.maximum(t - _FD_STEP, lo)
    sp, sm = adapter.sample_inertial(tp), adapter.sample_inertial(tm)
    dt = (tp - tm)[:, None]
    return (sp.nu - sm.nu) / dt, (sp.Om - sm.Om) / dt


def stated_bound(
    tracker: SE3Tracker,
    adapter: ReferenceAdapter,
    control_step_s: float,
    plant_gravity: BasiliskGravity,
    body: CentralBody = EARTH,
    n_grid: int = 1001,
) -> TrackingBound:
    """The :class:`TrackingBound` of ``tracker`` following ``adapter`` in Basilisk.

    Args:
        tracker: the controller (its model's mass, inertia, gravity and gains).
        adapter: the reference it follows.
        control_step_s: zero-order-hold period ``h`` [s] (the Basilisk task step).
        plant_gravity: gravity of the Basilisk spacecraft.
        body: central body of both (same constants).
        n_grid: grid points over the reference span for the maxima.
    """
    h = check_positive(control_step_s, "control_step_s", "s")
    lo, hi = adapter.t_span
    t = np.linspace(lo, hi, int(n_grid))
    smp = adapter.sample_inertial(t)
    model_g = tracker.model.gravity if tracker.compensate_gravity else GravityModel.NONE
    a_plant = gravity_acceleration(smp.b, plant_gravity, body)
    a_model = gravity_acceleration(smp.b, model_g, tracker.model.central_body)
    w_grav = float(np.max(np.linalg.norm(a_plant - a_model, axis=1))) * (1.0 + GRAVITY_MARGIN)
    dnu, dOm = _deriv(adapter, t)
    w_ref = float(np.max(np.linalg.norm(dnu - smp.nu_dot, axis=1)))
    a_ref = float(np.max(np.linalg.norm(dOm - smp.Om_dot, axis=1)))
    samples = to_tracker_samples(smp)
    ff = np.array([tracker.feedforward(s) for s in samples])
    dff = np.gradient(ff, t, axis=0)
    m = tracker.model.params.mass_kg
    Jinv = tracker.model.params.inertia_inv
    w_hold = h * float(np.max(np.linalg.norm(dff[:, :3], axis=1))) / m
    a_hold = h * float(np.max(np.linalg.norm(dff[:, 3:] @ Jinv.T, axis=1)))
    w = w_grav + w_ref + w_hold
    wa = a_ref + a_hold
    J_min = float(np.linalg.eigvalsh(tracker.model.params.inertia_kgm2)[0])
    db = tracker.disturbance_bounds(max(w, 1e-300) * m, max(wa, 1e-300) * J_min)
    return TrackingBound(
        position_m=db.position_m,
        velocity_mps=db.velocity_mps,
        attitude=db.attitude,
        accel_gravity=w_grav,
        accel_reference=w_ref,
        accel_hold=w_hold,
        angular_reference=a_ref,
        angular_hold=a_hold,
    )


def transient_response(tracker: SE3Tracker, z0: ArrayLike, z0_dot: ArrayLike, t: ArrayLike) -> Arr:
    """Free response ``z(t)`` (N, 3) of ``z'' + k_v z' + k_x z = 0`` from ``(z0, z0')``.

    The undisturbed translational error of the tracker (``z = x`` for the reference-body
    loop, ``z = a = b - b_r`` for the inertial loop); with a disturbance ``|phi_d| / m <= w``
    the error stays within ``||h||_1 w`` of it (linearity; :class:`TrackingBound`'s
    ``position_m``). Exact: ``[z; z'](t) = expm(A t) [z0; z0']``, ``A = [[0, 1], [-k_x,
    -k_v]]`` per component.
    """
    from scipy.linalg import expm

    g = tracker.gains
    A = np.array([[0.0, 1.0], [-g.k_x, -g.k_v]])
    z = np.asarray(z0, dtype=float).reshape(3)
    zd = np.asarray(z0_dot, dtype=float).reshape(3)
    out = []
    for tk in np.atleast_1d(np.asarray(t, dtype=float)):
        phi = expm(A * tk)
        out.append(phi[0, 0] * z + phi[0, 1] * zd)
    return np.array(out)
