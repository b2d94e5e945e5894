"""Continuous-time closed loop of a plant and a tracker, free of sample-and-hold effects.

The tracker's law (a CasADi expression of the plant state) is substituted into the plant's
ODE together with a symbolic reference ``t -> ReferenceSample``; time is appended to the
state as a clock (``t' = 1``), so the result keeps the project's ODE contract
``ode(x, u, p) -> xdot`` (equations.md §0) with ``x = [x_plant, t]``, ``u`` of size 0 and
``p`` the plant's constant disturbance ``[phi_d, tau_d]`` (body frame), and runs in
``dynamics.integrators.cvodes_integrator`` unchanged.

Why this is not a :class:`~guidance.sim.runner.ClosedLoopRun`: nothing here is sampled.
The law is part of the ODE, there is no command held over an interval, no measurement, no
guard decision and no log to write: the whole loop is one ``casadi.Function`` integrated in
one CVODES run (and usable symbolically, e.g. to linearise the closed loop). It is the
sample-free reference the sampled loops are compared with (the SE(3) tracker's stated
exponential rates hold for it exactly).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from dynamics.errors import DimensionError, ModelParameterError, SolverError
from dynamics.integrators import cvodes_integrator
from dynamics.rigid_body import RigidBody6DOF
from dynamics.validation import as_vector
from guidance.control.se3_tracker import SE3Tracker
from guidance.reference.protocol import SymbolicReferenceSource

__all__ = ["closed_loop_ode", "simulate_closed_loop"]

#: ``t -> (phi_d(t), tau_d(t))``: a time-varying body-frame disturbance as SX expressions.
DisturbanceExpr = Callable[[Any], tuple[Any, Any]]


def closed_loop_ode(
    tracker: SE3Tracker,
    reference: SymbolicReferenceSource,
    plant: RigidBody6DOF | None = None,
    disturbance: DisturbanceExpr | None = None,
) -> ca.Function:
    """``closed_loop(x, u, p) -> xdot`` with ``x = [x_plant, t]`` (module docstring).

    Args:
        tracker: the controller (its ``law_function`` is embedded).
        reference: the reference as expressions of symbolic time (``sample_symbolic``).
        plant: the simulated body (default ``tracker.model``); it may differ from the
            controller's model (e.g. other gravity, other mass) but must be controlled and
            have the same state layout.
        disturbance: optional ``t -> (phi_d, tau_d)`` [N, N m], body frame, added to ``p``
            (needs ``plant.disturbance``).
    """
    if not hasattr(reference, "sample_symbolic"):
        raise ModelParameterError(
            "closed_loop_ode: reference must provide sample_symbolic(t) -> ReferenceSample "
            f"(SymbolicReferenceSource), got {type(reference).__name__}"
        )
    plant = tracker.model if plant is None else plant
    if not isinstance(plant, RigidBody6DOF) or not plant.controlled:
        raise ModelParameterError("closed_loop_ode: plant must be a controlled RigidBody6DOF")
    if plant.attitude is not tracker.model.attitude:
        raise DimensionError(
            f"closed_loop_ode: plant attitude {plant.attitude.value!r} differs from the "
            f"tracker model's {tracker.model.attitude.value!r}; use the same state layout"
        )
    if disturbance is not None and not plant.disturbance:
        raise ModelParameterError(
            "closed_loop_ode: a disturbance needs a plant with disturbance=True"
        )
    X = ca.SX.sym("x", plant.nx + 1)
    xp, t = X[: plant.nx], X[plant.nx]
    s = reference.sample_symbolic(t)
    u = tracker.law_function(xp, s.R_r, s.b_r, s.Om_r, s.nu_r, s.Om_r_dot, s.nu_r_dot)
    p = ca.SX.sym("p", plant.np)
    p_tot = p
    if disturbance is not None:
        phi_d, tau_d = disturbance(t)
        p_tot = p + ca.vertcat(phi_d, tau_d)
    xdot = ca.vertcat(plant.xdot(xp, u, p_tot), 1.0)
    u0 = ca.SX.sym("u", 0)
    return ca.Function("closed_loop", [X, u0, p], [xdot], ["x", "u", "p"], ["xdot"])


def simulate_closed_loop(
    ode: ca.Function,
    x0: ArrayLike,
    t_grid: ArrayLike,
    p: ArrayLike | None = None,
    abstol: float = 1e-10,
    reltol: float = 1e-10,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Integrate a :func:`closed_loop_ode` with CVODES on ``t_grid`` [s].

    Args:
        ode: from :func:`closed_loop_ode`.
        x0: initial *plant* state at ``t_grid[0]`` (``nx_plant``).
        t_grid: strictly increasing output times [s].
        p: constant disturbance (plant's ``p``), default zeros.
        abstol, reltol: CVODES tolerances.

    Returns:
        ``(t, X)`` with ``X`` the plant states ``(len(t), nx_plant)``, ``X[0] = x0``.
    """
    t = np.asarray(t_grid, dtype=float).reshape(-1)
    nx = int(ode.size1_in(0)) - 1
    npar = int(ode.size1_in(2))
    x0v = as_vector(x0, nx, "x0")
    pv = np.zeros(npar) if p is None else as_vector(p, npar, "p")
    F = cvodes_integrator("closed_loop_sim", ode, t, abstol, reltol, max_num_steps=100_000)
    try:
        xf = F(x0=np.concatenate([x0v, [t[0]]]), p=pv, u=np.zeros((0, t.size - 1)))["xf"]
    except RuntimeError as exc:
        raise SolverError(f"closed-loop CVODES integration failed: {exc}") from exc
    X = np.vstack([x0v, np.asarray(xf, dtype=float).T[:, :nx]])
    return t.copy(), X
