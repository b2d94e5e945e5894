"""Docking to a tumbling target with a VSCMG chaser: :class:`VscmgDockingProblem`.

The docking OCP of :class:`~ocp.problems.docking.problem.DockingProblem` (same terminal
set, keep-out, approach cone, objectives, minimum-energy homotopy, parameters) on the model
of :mod:`ocp.problems.docking.vscmg_model`: the chaser's attitude is actuated by ``n``
VSCMG units whose gimbal angles, gimbal rates and wheel speeds are states and whose servo
accelerations ``[alpha'', Omega']`` are the controls (why: that module's docstring).

Constraints added to the docking OCP's (all named groups):

- ``gimbal_rate`` / ``wheel_speed``: state bounds ``|alpha'_i| <= alpha'_max``,
  ``Omega_min <= Omega_i <= Omega_max`` (exact between the nodes: piecewise linear);
- ``motor_torques`` / ``_mid`` / ``_end``: ``|tau_gimbal| <= (1 - b) tau_g,max``,
  ``|tau_rotor| <= (1 - b) tau_r,max`` at each interval's start, midpoint and end (the
  state there predicted by the exact polynomial motion of the gimbals and wheels and one
  Euler step of the rest), ``b`` the back-off fraction;
- ``singularity`` / ``singularity_mid``: ``m(alpha) = det(C C^T) >= (1 + b) m_floor``,
  ``C = [g_i x beta_i(alpha_i)]`` (unit columns; ``det(C_h C_h^T) / h^6`` for equal wheel
  momenta ``h``), at the nodes and at the exact midpoint gimbal angles;
- ``stored_momentum``: ``|h|^2 <= h_max^2``, ``h`` the units' momentum relative to the
  hub (body axes);
- ``body_torque`` / ``_mid`` / ``_end``: ``|L_j| <= (1 - b_L) tau_max,j`` per axis at the
  same three points (or ``|L| <= tau_max`` at the nodes with a norm limit), ``L`` the
  equivalent ideal body torque: the ideal-torque docking with the same limit is a
  relaxation, so its minimum time is a lower bound of this one.

:meth:`VscmgDockingProblem.verify` re-simulates the optimal controls with CVODES through
the generic Euler-Poincare model of ``truth_spacecraft`` (rotor offset, gimbal positions,
bearing friction) and reports, besides every docking margin
(:class:`~ocp.problems.docking.problem.DockingVerification`), the VSCMG margins against
the TRUE limits (:class:`VscmgDockingMargins`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from dynamics.hints import Arr, frozen_array
from dynamics.validation import as_vector
from dynamics.vscmg import VscmgSpacecraft
from ocp.errors import OcpDefinitionError
from ocp.initial_guess import InitialGuess
from ocp.problem import OptimalControlProblem
from ocp.problems._common import check_speed_range, resimulate
from ocp.problems.docking.problem import DockingProblem, DockingVerification
from ocp.problems.docking.spec import DockingSpec, LimitKind
from ocp.problems.docking.vscmg_model import (
    VscmgDockingFunctions,
    vscmg_docking_functions,
    wheel_momentum_capacity,
)
from ocp.problems.slew.vscmg_model import (
    check_compact,
    vscmg_servo_model,
    vscmg_servo_model_full,
    vscmg_singularity_measure,
)
from ocp.result import OcpResult
from ocp.solvers import SolverConfig

__all__ = ["VscmgDockingMargins", "VscmgDockingProblem", "VscmgDockingSpec"]

#: Weight of the servo-acceleration effort in the homotopy's minimum-energy NLP (the
#: accelerations enter no other term there; without it their Hessian block is singular).
SERVO_EFFORT_WEIGHT = 1e-2


@dataclass(frozen=True, eq=False)
class VscmgDockingSpec:
    """A docking problem with a VSCMG chaser (module docstring); SI units.

    Attributes:
        docking: the rigid docking specification: orbit, both vehicles (``chaser``: the
            WHOLE vehicle's mass and inertia, units included, at the initial gimbal
            angles), states, ports, thrust and body-torque limits, constraints, objective,
            horizon, discretisation.
        spacecraft: hub and units of the NLP (VSCMG mode, quaternion attitude, no mounting
            offsets, diagonal gimbal inertias: the compact model).
        gimbal0_rad: initial gimbal angles (n) [rad].
        wheel_speed0_rad_s: initial wheel speeds (n) [rad/s].
        gimbal_rate_max_rad_s: ``|alpha'_i| <=`` this [rad/s].
        wheel_speed_bounds_rad_s: ``(min, max)`` wheel speed [rad/s].
        gimbal_torque_max_Nm, wheel_torque_max_Nm: motor torque limits [N m].
        gimbal_accel_max_rad_s2, wheel_accel_max_rad_s2: servo limits [rad/s^2].
        singularity_floor: lower bound of ``m(alpha)`` (dimensionless, >= 0).
        stored_momentum_max_Nms: bound of ``|h|`` [N m s], or ``None``: the wheels' summed
            capacity ``sum_i I_s,i max|Omega|`` (then it cannot bind).
        limit_backoff: NLP tightening fraction ``b`` in ``[0, 0.5)`` of the motor-torque
            limits and the singularity floor.
        truth_spacecraft: the model :meth:`VscmgDockingProblem.verify` re-simulates (same
            units with offsets and friction); ``None``: ``spacecraft``.
        torque_backoff: fraction in ``[0, 0.5)`` by which the NLP tightens the body-torque
            bound (``(1 - b_L) tau_max``), so that ``L``, which it sees at three points per
            interval, keeps the TRUE bound between them (measured without it: 2 % over the
            bound at h = 5.8 s).
    """

    docking: DockingSpec
    spacecraft: VscmgSpacecraft
    gimbal0_rad: Any
    wheel_speed0_rad_s: Any
    gimbal_rate_max_rad_s: float
    wheel_speed_bounds_rad_s: tuple[float, float]
    gimbal_torque_max_Nm: float
    wheel_torque_max_Nm: float
    gimbal_accel_max_rad_s2: float = 10.0
    wheel_accel_max_rad_s2: float = 100.0
    singularity_floor: float = 0.0
    stored_momentum_max_Nms: float | None = None
    limit_backoff: float = 0.1
    truth_spacecraft: VscmgSpacecraft | None = None
    torque_backoff: float = 0.03

    def __post_init__(self) -> None:
        if not isinstance(self.docking, DockingSpec):
            raise OcpDefinitionError(
                f"VscmgDockingSpec.docking must be a DockingSpec, got {type(self.docking)}"
            )
        if not isinstance(self.spacecraft, VscmgSpacecraft):
            raise OcpDefinitionError("VscmgDockingSpec.spacecraft must be a VscmgSpacecraft")
        check_compact(self.spacecraft)
        n = self.spacecraft.n
        truth = self.truth_spacecraft
        if truth is not None and not (
            isinstance(truth, VscmgSpacecraft) and truth.n == n
            and truth.mode is self.spacecraft.mode and truth.attitude is self.spacecraft.attitude
            and not truth.include_rotor_angles
        ):  # fmt: skip
            raise OcpDefinitionError(
                "VscmgDockingSpec.truth_spacecraft must be a VscmgSpacecraft with the same "
                f"number of units ({n}), VSCMG mode, quaternion attitude and no rotor angles; "
                "give None to verify with the NLP's model"
            )
        for name in ("gimbal0_rad", "wheel_speed0_rad_s"):
            v = np.broadcast_to(np.asarray(getattr(self, name), dtype=float), (n,))
            vec = as_vector(v, n, f"VscmgDockingSpec.{name}")
            object.__setattr__(self, name, frozen_array(vec))
        for name in ("gimbal_rate_max_rad_s", "gimbal_torque_max_Nm", "wheel_torque_max_Nm",
                     "gimbal_accel_max_rad_s2", "wheel_accel_max_rad_s2"):  # fmt: skip
            val = float(getattr(self, name))
            if not (math.isfinite(val) and val > 0.0):
                raise OcpDefinitionError(
                    f"VscmgDockingSpec.{name} = {getattr(self, name)!r} must be a finite "
                    "number > 0"
                )
            object.__setattr__(self, name, val)
        speeds = check_speed_range(self.wheel_speed_bounds_rad_s, self.wheel_speed0_rad_s,
                                   "VscmgDockingSpec", "wheel_speed_bounds_rad_s",
                                   "wheel_speed0_rad_s")  # fmt: skip
        object.__setattr__(self, "wheel_speed_bounds_rad_s", speeds)
        f = float(self.singularity_floor)
        if not (math.isfinite(f) and f >= 0.0):
            raise OcpDefinitionError(
                f"VscmgDockingSpec.singularity_floor = {self.singularity_floor!r} must be >= 0"
            )
        object.__setattr__(self, "singularity_floor", f)
        m0 = float(vscmg_singularity_measure(self.spacecraft)(self.gimbal0_rad))
        if m0 < f:
            raise OcpDefinitionError(
                f"VscmgDockingSpec.gimbal0_rad: m = det(C C^T) = {m0:.4g} at the initial "
                f"gimbal angles is below singularity_floor = {f:g}; start elsewhere or lower "
                "the floor"
            )
        h_max = self.stored_momentum_max_Nms
        if h_max is not None:
            h_max = float(h_max)
            if not (math.isfinite(h_max) and h_max > 0.0):
                raise OcpDefinitionError(
                    f"VscmgDockingSpec.stored_momentum_max_Nms = {h_max!r} must be > 0 [N m s]"
                )
            object.__setattr__(self, "stored_momentum_max_Nms", h_max)
        for name in ("limit_backoff", "torque_backoff"):
            b = float(getattr(self, name))
            if not (math.isfinite(b) and 0.0 <= b < 0.5):
                raise OcpDefinitionError(
                    f"VscmgDockingSpec.{name} = {getattr(self, name)!r} is invalid: give a "
                    "fraction in [0, 0.5)"
                )
            object.__setattr__(self, name, b)

    @property
    def momentum_capacity_Nms(self) -> float:
        """The bound of ``|h|`` the NLP enforces [N m s] (``stored_momentum_max_Nms`` or
        the wheels' summed capacity)."""
        if self.stored_momentum_max_Nms is not None:
            return self.stored_momentum_max_Nms
        return wheel_momentum_capacity(self.spacecraft, self.wheel_speed_bounds_rad_s)


@dataclass(frozen=True, eq=False)
class VscmgDockingMargins:
    """The VSCMG figures of a re-simulation (>= 0: the TRUE limit holds; SI).

    Attributes:
        gimbal_rate_margin_rad_s: ``min(alpha'_max - |alpha'|)``.
        wheel_speed_margin_rad_s: ``min`` distance of every wheel speed inside its bounds.
        gimbal_torque_margin_Nm, wheel_torque_margin_Nm: ``min(limit - |tau|)`` of the
            motor torques of the full model.
        singularity_min: ``min m(alpha)`` on the refined grid.
        singularity_margin: ``singularity_min - floor``.
        stored_momentum_margin_Nms: ``h_max - max |h|``.
        singularity_t, stored_momentum_t: ``m`` and ``|h|`` on the refined grid.
        motor_torques_t: ``(len(t), 2n)`` motor torques of the full model [N m].
    """

    gimbal_rate_margin_rad_s: float
    wheel_speed_margin_rad_s: float
    gimbal_torque_margin_Nm: float
    wheel_torque_margin_Nm: float
    singularity_min: float
    singularity_margin: float
    stored_momentum_margin_Nms: float
    singularity_t: Arr
    stored_momentum_t: Arr
    motor_torques_t: Arr

    def summary(self) -> str:
        """One line."""
        return (
            f"gimbal rate margin {self.gimbal_rate_margin_rad_s:.3g} rad/s, wheel speed "
            f"margin {self.wheel_speed_margin_rad_s:.3g} rad/s, motor torque margins "
            f"{self.gimbal_torque_margin_Nm:.3g} / {self.wheel_torque_margin_Nm:.3g} N m, "
            f"singularity min {self.singularity_min:.4g} (margin "
            f"{self.singularity_margin:.3g}), stored momentum margin "
            f"{self.stored_momentum_margin_Nms:.3g} N m s"
        )


class VscmgDockingProblem(DockingProblem):
    """Docking with a VSCMG chaser: NLPs built once, ``solve`` (the docking homotopy) and
    ``verify`` (module docstring).

    Args:
        spec: the VSCMG docking specification.
        solver: NLP solver (IPOPT by default).

    Attributes (besides :class:`DockingProblem`'s): ``vspec`` the VSCMG specification,
    ``n`` the number of units, ``functions`` the NLP model's Functions, ``measure`` the
    singularity measure ``alpha -> m``, ``nx``, ``nu`` the state and control sizes.
    """

    def __init__(self, spec: VscmgDockingSpec, solver: SolverConfig | None = None) -> None:
        if not isinstance(spec, VscmgDockingSpec):
            raise OcpDefinitionError(
                f"VscmgDockingProblem needs a VscmgDockingSpec, got {type(spec)}"
            )
        self.vspec = spec
        sc = spec.spacecraft
        self.n = sc.n
        self.measure = vscmg_singularity_measure(sc)
        self._servo = vscmg_servo_model(sc)
        self.functions: VscmgDockingFunctions | None = None
        super().__init__(spec.docking, solver)
        self.ode = self._model_functions().ode

    def _model_functions(self) -> VscmgDockingFunctions:
        if self.functions is None:
            self.functions = vscmg_docking_functions(self.model, self.vspec.spacecraft,
                                                     self._servo)  # fmt: skip
        return self.functions

    @property
    def nx(self) -> int:
        """State size (docking state + 3 n)."""
        return self.model.nx + 3 * self.n

    @property
    def nu(self) -> int:
        """Control size (3 + 2 n)."""
        return 3 + 2 * self.n

    # ------------------------------------------------------------------ declaration
    def _declare_dynamics(self, name: str) -> OptimalControlProblem:
        f = self._model_functions()
        n = self.n
        names = (*self.model.state_names, *(f"alpha{i}" for i in range(n)),
                 *(f"alpha_dot{i}" for i in range(n)), *(f"Omega{i}" for i in range(n)))
        controls = ("Fx", "Fy", "Fz", *(f"alpha_ddot{i}" for i in range(n)),
                    *(f"Omega_dot{i}" for i in range(n)))  # fmt: skip
        return OptimalControlProblem(f.ode, state_names=names, control_names=controls,
                                     name=f"vscmg_{name}")  # fmt: skip

    def _declare_attitude_actuation(self, prob: OptimalControlProblem, tau_max: ca.SX,
                                    pinned: bool) -> ca.SX:  # fmt: skip
        s, n, nxd = self.vspec, self.n, self.model.nx
        f = self._model_functions()
        Fm = self.spec.actuators.thrust_max_N
        amax = np.concatenate([np.full(n, s.gimbal_accel_max_rad_s2),
                               np.full(n, s.wheel_accel_max_rad_s2)])  # fmt: skip
        prob.set_control_bounds(np.concatenate([-Fm, -amax]), np.concatenate([Fm, amax]))
        lo, hi = s.wheel_speed_bounds_rad_s
        gr = s.gimbal_rate_max_rad_s
        lb = np.concatenate([np.full(nxd + n, -np.inf), np.full(n, -gr), np.full(n, lo)])
        ub = np.concatenate([np.full(nxd + n, np.inf), np.full(n, gr), np.full(n, hi)])
        prob.set_state_bounds(lb, ub)
        x, u = prob.x, prob.u
        tau_motor, L, h = f.outputs(x, u)
        kb = 1.0 - s.limit_backoff
        t_max = ca.DM(np.concatenate([np.full(n, s.gimbal_torque_max_Nm),
                                      np.full(n, s.wheel_torque_max_Nm)]))  # fmt: skip
        prob.add_path_constraint("motor_torques", tau_motor / t_max, -kb, kb)
        # the torques depend on the state, which moves inside an interval: bound them at its
        # midpoint and end too, the gimbals and wheels there exactly (held accelerations),
        # the rest of the state by one Euler step
        hk = prob.T / self.N
        al, ald, Og = x[nxd : nxd + n], x[nxd + n : nxd + 2 * n], x[nxd + 2 * n :]
        add, Ogd = u[3 : 3 + n], u[3 + n :]
        xdot = f.ode(x, u, ca.SX.zeros(0))

        def ahead(dt: ca.SX) -> ca.SX:
            return ca.vertcat(x[:nxd] + dt * xdot[:nxd], al + dt * ald + dt**2 / 2.0 * add,
                              ald + dt * add, Og + dt * Ogd)  # fmt: skip

        tau_mid, L_mid, _ = f.outputs(ahead(hk / 2.0), u)
        tau_end, L_end, _ = f.outputs(ahead(hk), u)
        prob.add_path_constraint("motor_torques_mid", tau_mid / t_max, -kb, kb)
        prob.add_path_constraint("motor_torques_end", tau_end / t_max, -kb, kb)
        if s.singularity_floor > 0.0:
            floor = (1.0 + s.limit_backoff) * s.singularity_floor
            prob.add_path_constraint("singularity", self.measure(al), lb=floor)
            al_mid = al + hk / 2.0 * ald + hk**2 / 8.0 * add
            prob.add_path_constraint("singularity_mid", self.measure(al_mid), lb=floor)
        h_cap = s.momentum_capacity_Nms
        prob.add_path_constraint("stored_momentum", ca.sumsqr(h) / h_cap**2, ub=1.0)
        if self.spec.actuators.torque_limit is not LimitKind.NORM:
            kL = 1.0 - s.torque_backoff
            prob.add_path_constraint("body_torque", L / tau_max, -kL, kL)
            prob.add_path_constraint("body_torque_mid", L_mid / tau_max, -kL, kL)
            prob.add_path_constraint("body_torque_end", L_end / tau_max, -kL, kL)
        if pinned:
            prob.add_lagrange_term("servo_effort", ca.sumsqr(u[3:] / ca.DM(amax)),
                                   weight=SERVO_EFFORT_WEIGHT)  # fmt: skip
        return L

    def _scales(self) -> tuple[Arr, Arr]:
        xs, us = super()._scales()
        s, n = self.vspec, self.n
        w = max(abs(v) for v in s.wheel_speed_bounds_rad_s)
        xs = np.concatenate([xs, np.ones(n), np.full(n, s.gimbal_rate_max_rad_s),
                             np.full(n, w)])  # fmt: skip
        us = np.concatenate([us[0:3], np.full(n, s.gimbal_accel_max_rad_s2 / 10.0),
                             np.full(n, s.wheel_accel_max_rad_s2 / 10.0)])  # fmt: skip
        return xs, us

    # ------------------------------------------------------------------ states, guesses
    def unit_state0(self) -> Arr:
        """``[alpha_0, 0, Omega_0]`` (3 n)."""
        s = self.vspec
        return np.concatenate([s.gimbal0_rad, np.zeros(self.n), s.wheel_speed0_rad_s])

    def initial_state(self, chaser_state: Any = None, target_state: Any = None,
                      true_anomaly_rad: float | None = None) -> Arr:  # fmt: skip
        """The NLP state at ``t = 0``: the docking state, then :meth:`unit_state0`."""
        xd = super().initial_state(chaser_state, target_state, true_anomaly_rad)
        return np.concatenate([xd, self.unit_state0()])

    def estimate_horizon(self, x0: Arr | None = None) -> float:
        """The rigid docking's estimate (:meth:`DockingProblem.estimate_horizon`)."""
        x = self.initial_state() if x0 is None else np.asarray(x0, dtype=float)
        return super().estimate_horizon(x[: self.model.nx])

    def guess(self, x0: Arr, T: float, roll_rad: float = 0.0) -> InitialGuess:
        """The rigid docking guess (docked attitude turned by ``roll_rad`` about the port
        axis) with the gimbal angles and wheel speeds held and the servo accelerations
        zero."""
        x0 = np.asarray(x0, dtype=float)
        g = super().guess(x0[: self.model.nx], T, roll_rad)
        m = g.t.size
        units = np.repeat(x0[None, self.model.nx :], m, axis=0)
        U = np.zeros((m, self.nu))
        if g.controls is not None:
            U[:, 0:3] = g.controls[:, 0:3]
        return InitialGuess(g.t, np.hstack([g.states, units]), U)

    # ------------------------------------------------------------------ verification
    def truth_functions(self) -> VscmgDockingFunctions:
        """The composed model of ``truth_spacecraft`` through the generic Euler-Poincare
        equations (:func:`~ocp.problems.slew.vscmg_model.vscmg_servo_model_full`)."""
        s = self.vspec
        sc = s.truth_spacecraft if s.truth_spacecraft is not None else s.spacecraft
        return vscmg_docking_functions(self.model, sc, vscmg_servo_model_full(sc))

    def _resimulate(self, result: OcpResult, per_interval: int, t_nodes: Arr | None = None
                    ) -> tuple[Arr, Arr, Arr]:  # fmt: skip
        f = self.truth_functions()
        t, X, Uf = resimulate(f.ode, result.X[0], result.T, result.U,
                              per_interval=per_interval, t_nodes=t_nodes)  # fmt: skip
        U = np.vstack([Uf, Uf[-1:]])
        L = np.asarray(f.outputs.map(X.shape[0])(X.T, U.T)[1], dtype=float).T
        return t, X, L

    def body_torque(self, X: Arr, U: Arr) -> Arr:
        """The equivalent ideal body torque ``L`` [N m] (:mod:`.vscmg_model`) of the NLP
        model at states ``X (n, nx)`` and controls ``U (n, nu)``."""
        f = self._model_functions()
        X, U = np.asarray(X, dtype=float), np.asarray(U, dtype=float)
        return np.asarray(f.outputs.map(X.shape[0])(X.T, U.T)[1], dtype=float).T

    def verify(self, result: OcpResult, per_interval: int = 20, *,
               t_nodes: Arr | None = None, switch_node: int | None = None
               ) -> DockingVerification:  # fmt: skip
        """The docking margins (:meth:`DockingProblem.verify`) of the CVODES
        re-simulation through the FULL model of ``truth_spacecraft``; the body-torque
        margin is that of ``L``. The VSCMG margins: :meth:`unit_margins`."""
        return super().verify(result, per_interval, t_nodes=t_nodes, switch_node=switch_node)

    def unit_margins(self, v: DockingVerification, result: OcpResult) -> VscmgDockingMargins:
        """The VSCMG figures of ``v``'s re-simulation (of ``result``) against the TRUE
        limits (:class:`VscmgDockingMargins`)."""
        s, n, nxd = self.vspec, self.n, self.model.nx
        f = self.truth_functions()
        per = (v.t.size - 1) // result.U.shape[0]
        U = np.repeat(result.U, per, axis=0)
        U = np.vstack([U, U[-1:]])
        tau, _, h = (np.asarray(o, dtype=float).T for o in f.outputs.map(v.X.shape[0])(v.X.T, U.T))
        X = v.X
        ald, Og = X[:, nxd + n : nxd + 2 * n], X[:, nxd + 2 * n :]
        lo, hi = s.wheel_speed_bounds_rad_s
        m = np.asarray(self.measure.map(X.shape[0])(X[:, nxd : nxd + n].T), dtype=float).ravel()
        hn = np.linalg.norm(h, axis=1)
        return VscmgDockingMargins(
            gimbal_rate_margin_rad_s=float(s.gimbal_rate_max_rad_s - np.max(np.abs(ald))),
            wheel_speed_margin_rad_s=float(min(np.min(Og - lo), np.min(hi - Og))),
            gimbal_torque_margin_Nm=float(s.gimbal_torque_max_Nm - np.max(np.abs(tau[:, :n]))),
            wheel_torque_margin_Nm=float(s.wheel_torque_max_Nm - np.max(np.abs(tau[:, n:]))),
            singularity_min=float(np.min(m)),
            singularity_margin=float(np.min(m) - s.singularity_floor),
            stored_momentum_margin_Nms=float(s.momentum_capacity_Nms - np.max(hn)),
            singularity_t=m, stored_momentum_t=hn, motor_torques_t=tau,
        )  # fmt: skip
