"""The same reference flown by the toolkit's own closed loop: the tracker on our plant model.

The bridge's figure of merit is how far Basilisk's flight departs from the toolkit's own.
:func:`fly_own_loop` flies the SAME tracker (same gains, model and reference) on the
toolkit's plant of the same vehicle, sampled exactly like the Basilisk task: the command
computed from the state at ``t_k`` is held over ``[t_k, t_k + h]`` while CVODES
(:func:`dynamics.integrators.cvodes_integrator`, BDF, tolerances 1e-13) integrates

- ideal actuation: :class:`dynamics.rigid_body.RigidBody6DOF` with the gravity Basilisk
  applies (point mass or point mass + J2, thesis eqs. 1-4), the tracker's force and torque
  applied as they are (Basilisk's ``extForceTorque``);
- VSCMG actuation: :class:`dynamics.vscmg_chaser.VscmgChaser` (thesis-form translation,
  Euler-Poincare rotation of hub, gimbals and wheels, eqs. 61-69) whose gimbal and wheel
  motor torques are the bridge's allocation of the held body torque
  (:attr:`~guidance.apps.bridge.vscmg_actuation.BridgeVscmg.allocation`), evaluated every
  allocation step on the state then and held over it, as Basilisk's module does
  (:class:`StepwiseAllocation`).

The two simulations then differ only by the integrators (Basilisk's RK4 against CVODES)
and the two implementations of the dynamics and gravity (cross-checked by ``arpo
validate``): the difference is what the bridge reports.

**Why step-wise.** The docking truth plant evaluates the same allocation continuously
inside its ODE (its drive electronics far faster than the guidance). With the drive limits
that right-hand side is discontinuous: a gimbal at its rate limit gets no torque driving it
further, so a gimbal riding the limit (the docking OCP's minimum-time plan does) slides
along it, and CVODES stalls there at the tolerances a cross-check needs (measured on the
docking_vscmg reference: BDF at 1e-10 ``CV_CONV_FAILURE`` at 3.3 s, Adams at 1e-12
``CV_TOO_MUCH_WORK`` at 62 s). Held over each step, the motor torques make the right-hand
side smooth, as in Basilisk. Relative 1e-13 of ``|b| ~ 7e6 m`` is 0.7 um per step (at
1e-12 the own loop itself moved by 0.19 mm over the 100 s docking, as much as its gap to
Basilisk).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from dynamics.errors import ModelParameterError, SolverError
from dynamics.gravity import GravityModel
from dynamics.hints import Arr
from dynamics.integrators import cvodes_integrator
from dynamics.rigid_body import RigidBody6DOF, RigidBodyParams
from dynamics.vscmg_chaser import VscmgChaser
from guidance.apps.bridge.basilisk_tracker import TrackedFlight, tracking_errors_along
from guidance.apps.bridge.vscmg_actuation import BridgeVscmg
from guidance.control.se3_tracker import SE3Tracker
from guidance.validation.basilisk_sim import BasiliskGravity

__all__ = [
    "OWN_LOOP_TOL",
    "OwnLoopRun",
    "StepwiseAllocation",
    "fly_own_loop",
    "rigid_loop_ode",
    "vscmg_loop",
]


#: CVODES tolerance (absolute and relative) of the own loop (module docstring).
OWN_LOOP_TOL = 1e-13


@dataclass(frozen=True, eq=False)
class StepwiseAllocation:
    """The VSCMG chaser's motor torques, recomputed every ``substeps``-th of a control step.

    Attributes:
        allocation: ``(x_vscmg, torque) -> tau`` (``BridgeVscmg.allocation``).
        chaser: the plant's :class:`~dynamics.vscmg_chaser.VscmgChaser` (its
            ``vscmg_state`` gives ``x_vscmg``).
        substeps: allocation steps per control step (Basilisk's task steps per tracker call).
    """

    allocation: ca.Function
    chaser: VscmgChaser
    substeps: int

    def plant_control(self, x: Arr, u: Arr) -> Arr:
        """``[phi_c, tau_gimbal, tau_rotor]`` for the plant state ``x`` and the held
        tracker command ``u = [phi_c, L]``."""
        xv = np.asarray(self.chaser.vscmg_state(x), dtype=float)
        tau = np.asarray(self.allocation(xv, u[3:6]), dtype=float).reshape(-1)
        return np.concatenate([u[0:3], tau])


@dataclass(frozen=True, eq=False)
class OwnLoopRun(TrackedFlight):
    """The own loop's flight at the Basilisk run's sample times: a
    :class:`~guidance.apps.bridge.basilisk_tracker.TrackedFlight` (the record Basilisk's
    :class:`~guidance.apps.bridge.basilisk_tracker.BridgeRun` is too, thesis Table 3
    errors) with the units' internal state.

    Attributes:
        internal: ``[alpha (n), alpha' (n), gamma' (n)]`` (N, 3n) with VSCMGs, else ``None``.
    """

    internal: Arr | None = None


def rigid_loop_ode(params: RigidBodyParams, gravity: BasiliskGravity) -> ca.Function:
    """``ode(x (13), u = [phi_c, tau_c] (6), p (0)) -> xdot``: the rigid chaser with the
    gravity Basilisk applies (no disturbance inputs)."""
    return RigidBody6DOF(params, gravity=GravityModel.parse(gravity.value), controlled=True,
                         disturbance=False).ode()  # fmt: skip


def vscmg_loop(vscmg: BridgeVscmg, gravity: BasiliskGravity,
               substeps: int) -> tuple[ca.Function, StepwiseAllocation]:  # fmt: skip
    """``(ode, allocation)``: the VSCMG chaser's ``ode(x (13 + 3n), u = [phi_c, tau_gimbal,
    tau_rotor] (3 + 2n), p (0))`` with the gravity Basilisk applies, and its
    :class:`StepwiseAllocation` every ``1 / substeps`` of a control step."""
    ch = vscmg.chaser(GravityModel.parse(gravity.value))
    return ch.ode, StepwiseAllocation(vscmg.allocation, ch, int(substeps))


def fly_own_loop(
    tracker: SE3Tracker, ode: ca.Function, x0: ArrayLike, t0: float, step_s: float,
    n_steps: int, sample_every: int, allocation: StepwiseAllocation | None = None,
) -> OwnLoopRun:  # fmt: skip
    """Fly ``tracker`` on the plant ``ode`` (module docstring) from ``x0`` at reference time
    ``t0`` [s] for ``n_steps`` control steps of ``step_s`` [s], recording every
    ``sample_every``-th step (and the start). The first 13 entries of the plant state are
    ``[b, q_wxyz, nu, Om]``, any further ones the VSCMG internal state; with
    ``allocation`` the plant's control is its motor torques for the held command, else the
    command itself.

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
    m = 1 if allocation is None else allocation.substeps
    if m < 1:
        raise ModelParameterError(f"fly_own_loop: allocation substeps = {m} must be >= 1")
    F = cvodes_integrator("bridge_own_loop", ode, step_s / m, OWN_LOOP_TOL, OWN_LOOP_TOL,
                          max_num_steps=100_000)  # fmt: skip
    p = np.zeros(int(ode.size1_in(2)))
    x = np.asarray(x0, dtype=float).reshape(-1).copy()
    ts, xs, us = [0.0], [x.copy()], []
    for k in range(n_steps):
        u = tracker(t0 + k * step_s, x[:13])
        us.append(u)
        for j in range(m):
            up = u if allocation is None else allocation.plant_control(x, u)
            try:
                x = np.asarray(F(x0=x, u=up, p=p)["xf"], dtype=float).reshape(-1)
            except RuntimeError as exc:
                t_fail = k * step_s + j * step_s / m
                raise SolverError(f"own loop: CVODES failed from {t_fail:g} s: "
                                  f"{str(exc).splitlines()[-1]}") from exc
        if (k + 1) % sample_every == 0:
            ts.append((k + 1) * step_s)
            xs.append(x.copy())
    t = np.array(ts)
    X = np.array(xs)
    return OwnLoopRun(
        t=t, X=X[:, :13], internal=X[:, 13:] if X.shape[1] > 13 else None,
        command_u=np.array(us), **tracking_errors_along(tracker, ref, t0 + t, X[:, :13]),
    )  # fmt: skip
