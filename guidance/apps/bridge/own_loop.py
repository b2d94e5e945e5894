"""The same reference flown by the toolkit's own closed loop: the tracker on our plant model.

The bridge's figure of merit is how far Basilisk's flight departs from the toolkit's own.
:func:`fly_own_loop` flies the SAME tracker (same gains, model and reference) on the
toolkit's plant of the same vehicle, sampled exactly like the Basilisk task: the command
computed from the state at ``t_k`` is held over ``[t_k, t_k + h]`` while CVODES
(:class:`~guidance.sim.state_plant.StatePlant`, tolerances 1e-12) integrates

- ideal actuation: :class:`dynamics.rigid_body.RigidBody6DOF` with the gravity Basilisk
  applies (point mass or point mass + J2, thesis eqs. 1-4), the tracker's force and torque
  applied as they are (Basilisk's ``extForceTorque``);
- VSCMG actuation (:func:`vscmg_loop_ode`): :class:`dynamics.vscmg_chaser.VscmgChaser`
  (thesis-form translation, Euler-Poincare rotation of hub, gimbals and wheels, eqs.
  61-69) whose gimbal and wheel motor torques are the bridge's allocation of the held
  body torque evaluated continuously inside the ODE
  (:attr:`~guidance.apps.bridge.vscmg_actuation.BridgeVscmg.allocation`, the docking truth
  plant's on-board loop), where Basilisk's module evaluates it once per task step.

The two simulations then differ by the integrators (Basilisk's RK4 against CVODES), the
two implementations of the dynamics and gravity (cross-checked by ``arpo validate``) and,
with VSCMGs, the sampling of the allocation: the difference is what the bridge reports.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from dynamics.errors import ModelParameterError
from dynamics.gravity import GravityModel
from dynamics.hints import Arr
from dynamics.rigid_body import RigidBody6DOF, RigidBodyParams
from guidance.apps.bridge.basilisk_tracker import tracking_errors_along, worst_errors
from guidance.apps.bridge.vscmg_actuation import BridgeVscmg
from guidance.control.se3_tracker import SE3Tracker
from guidance.sim.state_plant import StatePlant
from guidance.validation.basilisk_sim import BasiliskGravity

__all__ = ["OwnLoopRun", "fly_own_loop", "rigid_loop_ode", "vscmg_loop_ode"]

#: CVODES tolerances of the own loop (positions ~7e6 m: 1e-12 is ~7 um per unit time).
OWN_LOOP_TOL = 1e-12


@dataclass(frozen=True, eq=False)
class OwnLoopRun:
    """The own loop's flight at the Basilisk run's sample times; error arrays as in
    :class:`~guidance.apps.bridge.basilisk_tracker.BridgeRun` (thesis Table 3).

    Attributes:
        t: sample times [s] from the start (reference time ``t0 + t``).
        X: chaser states ``[b, q_wxyz, nu, Om]`` (N, 13), inertial position and attitude.
        internal: ``[alpha (n), alpha' (n), gamma' (n)]`` (N, 3n) with VSCMGs, else ``None``.
        command_u: the tracker's command ``[phi_c, tau_c]`` at every control step (K, 6).
    """

    t: Arr
    X: Arr
    internal: Arr | None
    command_u: Arr
    position_error: Arr
    velocity_error: Arr
    x_err: Arr
    x_err_dot: Arr
    attitude_error: Arr
    rate_error: Arr
    attitude_state: Arr

    def worst(self) -> dict[str, float]:
        """Maxima of the error arrays over the run."""
        return worst_errors(self)


def rigid_loop_ode(params: RigidBodyParams, gravity: BasiliskGravity) -> ca.Function:
    """``ode(x (13), u = [phi_c, tau_c] (6), p (0)) -> xdot``: the rigid chaser with the
    gravity Basilisk applies (no disturbance inputs)."""
    return RigidBody6DOF(params, gravity=GravityModel.parse(gravity.value), controlled=True,
                         disturbance=False).ode()  # fmt: skip


def vscmg_loop_ode(vscmg: BridgeVscmg, gravity: BasiliskGravity) -> ca.Function:
    """``ode(x (13 + 3n), u = [phi_c, L] (6), p (0)) -> xdot``: the VSCMG chaser whose motor
    torques are ``allocation(x_vscmg, L)`` (module docstring); ``x`` is the ``VscmgChaser``
    state ``[b, q_wxyz, nu, Om, alpha, alpha', gamma']``."""
    ch = vscmg.chaser(gravity.value)
    x = ca.SX.sym("x", ch.nx)
    u = ca.SX.sym("u", 6)
    p = ca.SX.sym("p", ch.np)
    tau = vscmg.allocation(ch.vscmg_state(x), u[3:6])
    xdot = ch.xdot(x, ca.vertcat(u[0:3], tau), p)
    return ca.Function("bridge_vscmg_loop_ode", [x, u, p], [xdot], ["x", "u", "p"], ["xdot"])


def fly_own_loop(
    tracker: SE3Tracker, ode: ca.Function, x0: ArrayLike, t0: float, step_s: float,
    n_steps: int, sample_every: int,
) -> OwnLoopRun:  # fmt: skip
    """Fly ``tracker`` on the plant ``ode`` (module docstring) from ``x0`` at reference time
    ``t0`` [s] for ``n_steps`` control steps of ``step_s`` [s], recording every
    ``sample_every``-th step (and the start). The first 13 entries of the plant state are
    ``[b, q_wxyz, nu, Om]``, any further ones the VSCMG internal state.

    Raises:
        ModelParameterError: the tracker has no reference, or non-positive counts.
        SolverError: CVODES failed on a step.
    """
    ref = tracker.reference
    if ref is None:
        raise ModelParameterError("fly_own_loop: the tracker has no reference")
    if n_steps < 1 or sample_every < 1:
        raise ModelParameterError(
            f"fly_own_loop: n_steps = {n_steps} and sample_every = {sample_every} must be >= 1"
        )
    plant = StatePlant(ode, x0, np.zeros(int(ode.size1_in(2))), 0.0, 6, abstol=OWN_LOOP_TOL,
                       reltol=OWN_LOOP_TOL, name="bridge_own_loop")  # fmt: skip
    ts, xs, us = [0.0], [plant.x.copy()], []
    for k in range(n_steps):
        u = tracker(t0 + k * step_s, plant.x[:13])
        us.append(u)
        plant.apply(u, step_s)
        if (k + 1) % sample_every == 0:
            ts.append((k + 1) * step_s)
            xs.append(plant.x.copy())
    t = np.array(ts)
    X = np.array(xs)
    return OwnLoopRun(
        t=t, X=X[:, :13], internal=X[:, 13:] if X.shape[1] > 13 else None,
        command_u=np.array(us), **tracking_errors_along(tracker, ref, t0 + t, X[:, :13]),
    )  # fmt: skip
