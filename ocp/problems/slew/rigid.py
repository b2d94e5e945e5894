"""Rigid-body slew with per-axis torques (:class:`RigidBodySlew`).

State ``[q (4), Om (3)]`` (``q`` body -> inertial, scalar first; ``Om`` body rate [rad/s]),
control ``tau`` (3) [N m] per-axis bounded:

    q' = 1/2 q (x) (0, Om),        J Om' = (J Om) x Om + tau          (equations.md §2)

Terminal attitude ``vec(q_f^-1 (x) q(T)) = 0`` (``q = +-q_f``) and terminal rates (rest to
rest by default, or free). Objectives: minimum time (free ``T``), minimum energy
``int sum_i (tau_i / tau_max_i)^2 dt`` [s], or a weighted sum. The rest-to-rest minimum-time
solve starts from the eigenaxis bang-bang manoeuvre (:func:`ocp.problems.guesses.eigenaxis_slew`),
a feasible point; for an inertially symmetric body the time-optimal manoeuvre is strictly
faster than it (Bilimoria & Wie, "Time-optimal three-axis reorientation of a rigid
spacecraft", JGCD 16(3), 1993).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from dynamics.hints import Arr, frozen_array
from dynamics.quaternion import quat_kinematics
from dynamics.validation import as_vector, check_inertia, check_unit_quaternion
from ocp.errors import OcpDefinitionError
from ocp.initial_guess import InitialGuess
from ocp.problem import OptimalControlProblem
from ocp.problems._common import Discretisation, Horizon, LieAttitude
from ocp.problems.guesses import EigenaxisSlew, attitude_slerp_guess, eigenaxis_slew
from ocp.problems.slew.common import (
    SlewObjective,
    SlewProblem,
    SlewVerification,
    attitude_error,
    check_slew_horizon,
    per_axis_bound,
)
from ocp.result import OcpResult
from ocp.solvers import SolverConfig

__all__ = ["RigidBodySlew", "RigidSlewSpec", "rigid_attitude_ode"]


@dataclass(frozen=True, eq=False)
class RigidSlewSpec:
    """A rigid-body slew (module docstring). SI units; attitudes body -> inertial.

    Attributes:
        inertia_kgm2: inertia about the CM, body axes (3x3 or 3 principal moments).
        q0_wxyz, qf_wxyz: initial and final attitude (unit quaternions).
        torque_max_Nm: per-axis torque bound (one number or 3) [N m].
        horizon: fixed or free.
        omega0_rad_s: initial body rate [rad/s].
        omegaf_rad_s: final body rate [rad/s], or ``None`` (free).
        objective: time / energy weights.
        discretisation: N, method.
    """

    inertia_kgm2: Any
    q0_wxyz: Any
    qf_wxyz: Any
    torque_max_Nm: Any
    horizon: Horizon
    omega0_rad_s: Any = field(default_factory=lambda: np.zeros(3))
    omegaf_rad_s: Any = field(default_factory=lambda: np.zeros(3))
    objective: SlewObjective = field(default_factory=SlewObjective.minimum_time)
    discretisation: Discretisation = field(default_factory=Discretisation)

    def __post_init__(self) -> None:
        checked = {
            "inertia_kgm2": check_inertia(self.inertia_kgm2, "RigidSlewSpec.inertia_kgm2"),
            "q0_wxyz": check_unit_quaternion(self.q0_wxyz, "RigidSlewSpec.q0_wxyz"),
            "qf_wxyz": check_unit_quaternion(self.qf_wxyz, "RigidSlewSpec.qf_wxyz"),
            "torque_max_Nm": per_axis_bound(self.torque_max_Nm, "RigidSlewSpec.torque_max_Nm",
                                            "N m"),  # fmt: skip
            "omega0_rad_s": as_vector(self.omega0_rad_s, 3, "RigidSlewSpec.omega0_rad_s"),
        }
        if self.omegaf_rad_s is not None:
            checked["omegaf_rad_s"] = as_vector(self.omegaf_rad_s, 3,
                                                "RigidSlewSpec.omegaf_rad_s")  # fmt: skip
        for name, value in checked.items():
            object.__setattr__(self, name, frozen_array(value))
        if not isinstance(self.horizon, Horizon):
            raise OcpDefinitionError("RigidSlewSpec.horizon must be a Horizon")
        if not isinstance(self.discretisation, Discretisation):
            raise OcpDefinitionError("RigidSlewSpec.discretisation must be a Discretisation")
        self.objective.check_horizon(self.horizon, "RigidSlewSpec")

    @property
    def rest_to_rest(self) -> bool:
        """Zero initial and final rates."""
        return bool(
            np.all(self.omega0_rad_s == 0.0)
            and self.omegaf_rad_s is not None
            and np.all(self.omegaf_rad_s == 0.0)
        )


def rigid_attitude_ode(inertia: Any) -> ca.Function:
    """``ode(x, u, p) -> xdot`` of ``x = [q, Om]``, ``u = tau`` (module docstring)."""
    J = check_inertia(inertia, "inertia")
    x = ca.SX.sym("x", 7)
    u = ca.SX.sym("u", 3)
    p = ca.SX.sym("p", 0)
    q, Om = x[0:4], x[4:7]
    Jd = ca.DM(J)
    dOm = ca.mtimes(ca.DM(np.linalg.inv(J)), ca.cross(ca.mtimes(Jd, Om), Om) + u)
    xdot = ca.vertcat(quat_kinematics(q, Om), dOm)
    return ca.Function("rigid_attitude_ode", [x, u, p], [xdot], ["x", "u", "p"], ["xdot"])


class RigidBodySlew(SlewProblem):
    """Rigid-body slew: the NLP (built once; ``q0``, ``omega0``, ``qf`` and, with a final
    rate, ``omegaf`` are parameters that :meth:`solve` may override by name).

    Attributes:
        spec, ode, nlp, build_time; ``eigenaxis`` (rest-to-rest only) the eigenaxis
        bang-bang manoeuvre used as the minimum-time guess.
    """

    def __init__(self, spec: RigidSlewSpec, solver: SolverConfig | None = None) -> None:
        if not isinstance(spec, RigidSlewSpec):
            raise OcpDefinitionError(f"RigidBodySlew needs a RigidSlewSpec, got {type(spec)}")
        self.spec = spec
        check_slew_horizon(spec.q0_wxyz, spec.qf_wxyz, spec.inertia_kgm2, spec.torque_max_Nm,
                           spec.horizon, spec.omega0_rad_s, spec.omegaf_rad_s)  # fmt: skip
        self.ode = rigid_attitude_ode(spec.inertia_kgm2)
        self.eigenaxis: EigenaxisSlew | None = None
        if spec.rest_to_rest:
            self.eigenaxis = eigenaxis_slew(spec.q0_wxyz, spec.qf_wxyz, spec.inertia_kgm2,
                                            spec.torque_max_Nm)  # fmt: skip
        self.T_guess = self._horizon_guess()
        prob = OptimalControlProblem(
            self.ode, state_names=("qw", "qx", "qy", "qz", "Om_x", "Om_y", "Om_z"),
            control_names=("tau_x", "tau_y", "tau_z"), name="rigid_slew",
        )  # fmt: skip
        q0 = prob.parameter("q0", 4, default=spec.q0_wxyz)
        w0 = prob.parameter("omega0", 3, default=spec.omega0_rad_s)
        qf = prob.parameter("qf", 4, default=spec.qf_wxyz)
        prob.set_initial_state(ca.vertcat(q0, w0))
        spec.horizon.apply(prob, self.T_guess)
        tm = spec.torque_max_Nm
        prob.set_control_bounds(-tm, tm)
        prob.add_terminal_constraint("attitude", attitude_error(qf, prob.x[0:4]), 0.0, 0.0,
                                     scale=1e-2)  # fmt: skip
        if spec.omegaf_rad_s is not None:
            wf = prob.parameter("omegaf", 3, default=spec.omegaf_rad_s)
            prob.add_terminal_constraint("final_rate", prob.x[4:7] - wf, 0.0, 0.0, scale=1e-2)
        obj = spec.objective
        if obj.time_weight > 0.0:
            prob.add_minimum_time("time", weight=obj.time_weight)
        if obj.energy_weight > 0.0:
            prob.add_lagrange_term("energy", ca.sumsqr(prob.u / ca.DM(tm)),
                                   weight=obj.energy_weight)  # fmt: skip
        w_nom = self._rate_scale()
        prob.set_scaling(states=[1, 1, 1, 1, w_nom, w_nom, w_nom], controls=tm,
                         time=self.T_guess, cost=self.T_guess)  # fmt: skip
        # x = [q_wxyz, Om]: integrator = 'rkmk' keeps q unit along every interval
        self._transcribe(prob, spec.discretisation, solver,
                         LieAttitude(prob.ode, "quaternion", 0, rate_at=4))  # fmt: skip

    def _horizon_guess(self) -> float:
        given = self._horizon_guess_of(self.spec.horizon)
        if given is not None:
            return given
        if self.eigenaxis is not None:
            return self.eigenaxis.T
        return eigenaxis_slew(self.spec.q0_wxyz, self.spec.qf_wxyz, self.spec.inertia_kgm2,
                              self.spec.torque_max_Nm).T  # fmt: skip

    def _rate_scale(self) -> float:
        ax = self.eigenaxis
        if ax is not None:
            return max(ax.alpha * ax.T / 2.0, 1e-3)
        return max(float(np.linalg.norm(self.spec.omega0_rad_s)), 0.05)

    def guess(self, symmetry_breaking: float = 0.05) -> InitialGuess:
        """Eigenaxis bang-bang (rest-to-rest) or a SLERP at the horizon guess.

        The eigenaxis manoeuvre of a symmetric body about a symmetry axis is a stationary
        point of the minimum-time NLP (every off-axis perturbation has a mirror image), so
        IPOPT started exactly there stays there. The rest-to-rest guess therefore adds an
        off-axis torque ``symmetry_breaking * tau_max * sin(2 pi k t / T)`` (``k = 1, 2``
        on the two axes least aligned with the eigenaxis), clipped to the bounds.
        """
        if self.eigenaxis is None:
            return attitude_slerp_guess(self.spec.q0_wxyz, self.spec.qf_wxyz, self.T_guess)
        g = self.eigenaxis.guess
        if symmetry_breaking == 0.0 or g.controls is None:
            return g
        tm = self.spec.torque_max_Nm
        U = g.controls.copy()
        T = g.horizon
        off = np.argsort(np.abs(self.eigenaxis.axis))[:2]
        for k, i in enumerate(off):
            U[:, i] += symmetry_breaking * tm[i] * np.sin(2.0 * np.pi * (k + 1) * g.t / T)
        U = np.clip(U, -tm, tm)
        return InitialGuess(g.t, g.states, U)

    def verify(self, result: OcpResult, per_interval: int = 10, *,
               t_nodes: Arr | None = None) -> SlewVerification:  # fmt: skip
        """Re-simulate with CVODES; terminal attitude/rate errors and torque margin.
        ``t_nodes``: the node times [s] of a refined mesh (``None``: uniform)."""
        sim = self.resimulate(self.ode, result, per_interval, t_nodes=t_nodes)
        rate_err = 0.0
        if "omegaf" in sim.parameters:
            rate_err = float(np.linalg.norm(sim.X[-1, 4:7] - sim.parameters["omegaf"]))
        tm = self.spec.torque_max_Nm
        return SlewVerification(
            t=sim.t, X=sim.X,
            attitude_error_rad=sim.attitude_error_rad(),
            rate_error_rad_s=rate_err,
            torque_margin=float(np.min(tm - np.abs(result.U))),
            node_deviation=sim.node_deviation,
            extra={},
        )  # fmt: skip
