"""Attitude samples of a torque-free tumbling target: the truth the inertia MHE is tested and
benchmarked against.

The target is the project's own model, :class:`dynamics.rigid_body.TumblingTarget`
(thesis eqs. 5-6 with no gravity and no disturbance: ``J Om' = (J Om) x Om``,
``q' = q ⊗ (0, Om) / 2``), integrated by the project's fixed-step RK4 map
(:func:`dynamics.integrators.rk_integrator`) and sampled every ``dt``; the quaternion is
renormalised at each sample (RK4 does not keep the unit norm exactly). This is independent
of the MHE's own shooting (rotation matrices, :mod:`guidance.navigation.mhe`), so a test
that fits the MHE to these samples checks it against a second integration of the same
physics.

:func:`noisy_attitudes` adds the pose sensor's attitude noise: a rotation vector drawn from
``N(0, sigma^2 I)`` composed on the right (body side) of each sample, as
:mod:`guidance.navigation.sensors` does.
"""

from __future__ import annotations

import math

import numpy as np

from dynamics.batched import quat_exp, quat_mul
from dynamics.errors import DimensionError, ModelParameterError
from dynamics.gravity import GravityModel
from dynamics.hints import Arr
from dynamics.integrators import rk_integrator
from dynamics.rigid_body import RigidBodyParams, TumblingTarget

__all__ = ["noisy_attitudes", "torque_free_attitudes"]


def torque_free_attitudes(q0_wxyz: Arr, om0_rad_s: Arr, inertia_kgm2: Arr, n_samples: int,
                          dt_s: float = 1.0, step_s: float = 0.05) -> tuple[Arr, Arr]:
    """``n_samples`` attitudes ``dt_s`` apart of a torque-free rigid body.

    Args:
        q0_wxyz: initial attitude, body -> frame of the samples (scalar first; normalised).
        om0_rad_s: initial body rate [rad/s], body axes.
        inertia_kgm2: principal moments (3,) or the inertia matrix (3, 3) [kg m^2], body axes.
        n_samples: number of samples (the first is ``q0``).
        dt_s: sample interval [s].
        step_s: RK4 step [s]; ``dt_s / step_s`` is rounded to the nearest integer >= 1.

    Returns:
        ``(q (n_samples, 4), om (n_samples, 3))``: the unit quaternions and the body rates
        [rad/s] at the samples.

    Raises:
        DimensionError: a vector or the inertia of the wrong shape.
        ModelParameterError: ``n_samples < 1``, non-positive ``dt_s`` or ``step_s``, or an
            inertia that is not a valid rigid body's.
    """
    q0 = np.asarray(q0_wxyz, dtype=float).reshape(-1)
    om0 = np.asarray(om0_rad_s, dtype=float).reshape(-1)
    if q0.shape != (4,) or om0.shape != (3,):
        raise DimensionError(f"q0_wxyz must have 4 entries and om0_rad_s 3, got {q0.size} and "
                             f"{om0.size}")
    J = np.asarray(inertia_kgm2, dtype=float)
    J = np.diag(J) if J.shape == (3,) else J
    if J.shape != (3, 3):
        raise DimensionError(f"inertia_kgm2 must be (3,) principal moments or (3, 3), got "
                             f"shape {np.asarray(inertia_kgm2).shape}")
    if isinstance(n_samples, bool) or not isinstance(n_samples, int) or n_samples < 1:
        raise ModelParameterError(f"n_samples = {n_samples!r} must be an integer >= 1")
    for name, v in (("dt_s", dt_s), ("step_s", step_s)):
        if not (math.isfinite(v) and v > 0):
            raise ModelParameterError(f"{name} = {v!r} s must be a finite number > 0")
    # mass is irrelevant here (no force); 1 kg keeps the model's checks satisfied
    body = TumblingTarget(RigidBodyParams(1.0, J), gravity=GravityModel.NONE, disturbance=False)
    sl = body.state_slices
    step = rk_integrator("torque_free_sample", body.ode(), dt_s,
                         n_steps=max(1, round(dt_s / step_s)))
    x = np.zeros(body.nx)
    x[sl["q_wxyz"]] = q0 / np.linalg.norm(q0)
    x[sl["Om"]] = om0
    q, om = np.empty((n_samples, 4)), np.empty((n_samples, 3))
    for k in range(n_samples):
        q[k], om[k] = x[sl["q_wxyz"]], x[sl["Om"]]
        if k + 1 < n_samples:
            x = np.asarray(step(x0=x)["xf"]).reshape(-1)
            x[sl["q_wxyz"]] /= np.linalg.norm(x[sl["q_wxyz"]])
    return q, om


def noisy_attitudes(q_wxyz: Arr, sigma_rad: float, rng: np.random.Generator) -> Arr:
    """Each quaternion of ``q_wxyz`` (n, 4) composed with ``exp`` of a rotation vector drawn
    from ``N(0, sigma_rad^2 I)`` [rad] on the body side: ``q_k ⊗ exp(w_k)``."""
    q = np.asarray(q_wxyz, dtype=float)
    if q.ndim != 2 or q.shape[1] != 4:
        raise DimensionError(f"q_wxyz must be (n, 4), got shape {q.shape}")
    return np.array([quat_mul(qk, quat_exp(sigma_rad * rng.standard_normal(3))) for qk in q])
