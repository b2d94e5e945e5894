"""What the rigid-body and VSCMG slews share: objective, attitude error, the verification
record, and the solve / re-simulation steps of a slew NLP (:class:`SlewProblem`).

Attitudes are unit quaternions ``q_wxyz`` (scalar first, Hamilton product), body ->
inertial; body rates ``Om`` [rad/s] in body axes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from dynamics.hints import Arr
from dynamics.quaternion import quat_conj, quat_mul
from ocp.errors import InfeasibleSpecError, OcpDefinitionError
from ocp.initial_guess import InitialGuess
from ocp.problem import OptimalControlProblem
from ocp.problems._common import Horizon, default_solver, resimulate
from ocp.problems.bounds import HORIZON_MARGIN, horizon_window, slew_minimum_time_s
from ocp.result import OcpResult
from ocp.solvers import SolverConfig
from ocp.transcription import TranscribedOcp

__all__ = [
    "SlewObjective",
    "SlewProblem",
    "SlewVerification",
    "attitude_error",
    "check_slew_horizon",
    "rotation_angle",
]


def per_axis_bound(value: Any, label: str, unit: str, size: int = 3) -> Arr:
    """``value`` as ``size`` positive finite bounds [``unit``] (one number is broadcast)."""
    arr = np.asarray(value, dtype=float).reshape(-1)
    if arr.size == 1:
        arr = np.full(size, float(arr[0]))
    if arr.size != size or np.any(~np.isfinite(arr)) or np.any(arr <= 0.0):
        raise OcpDefinitionError(
            f"{label} = {value!r} is invalid: give one number or {size} values, each finite "
            f"and > 0 [{unit}]"
        )
    return arr


def attitude_error(qf: Any, q: Any) -> Any:
    """Vector part of ``q_f^-1 (x) q`` (zero iff ``q = +-q_f``); SX or numeric."""
    return quat_mul(quat_conj(qf), q)[1:4]


def rotation_angle(qa: Arr, qb: Arr) -> float:
    """Angle [rad] of the rotation between two (not necessarily unit) quaternions."""
    c = abs(float(qa @ qb)) / (np.linalg.norm(qa) * np.linalg.norm(qb))
    return 2.0 * math.acos(min(1.0, c))


@dataclass(frozen=True)
class SlewObjective:
    """``J = time_weight T + energy_weight int sum_i (tau_i / tau_max_i)^2 dt`` (terms in s).

    Attributes:
        time_weight, energy_weight: >= 0, at least one > 0.
    """

    time_weight: float = 1.0
    energy_weight: float = 0.0

    def __post_init__(self) -> None:
        for name in ("time_weight", "energy_weight"):
            v = float(getattr(self, name))
            if not math.isfinite(v) or v < 0.0:
                raise OcpDefinitionError(f"objective.{name} = {v!r} must be finite and >= 0")
            object.__setattr__(self, name, v)
        if self.time_weight == 0.0 and self.energy_weight == 0.0:
            raise OcpDefinitionError("objective: all weights are 0")

    @classmethod
    def minimum_time(cls) -> SlewObjective:
        """Minimum time."""
        return cls(1.0, 0.0)

    @classmethod
    def minimum_energy(cls) -> SlewObjective:
        """Minimum normalised control energy."""
        return cls(0.0, 1.0)

    def check_horizon(self, horizon: Horizon, label: str) -> None:
        """A time term needs a free horizon (``OcpDefinitionError`` otherwise)."""
        if self.time_weight > 0.0 and not horizon.is_free:
            raise OcpDefinitionError(
                f"{label}.objective has a time term but the horizon is fixed: use Horizon.free"
            )


@dataclass(frozen=True, eq=False)
class SlewVerification:
    """A slew re-simulated with CVODES (sample-and-hold controls).

    Attributes:
        t, X: refined grid ``(M+1,)`` [s] and CVODES states ``(M+1, nx)``.
        attitude_error_rad: rotation angle between ``q(T)`` and ``q_f``.
        rate_error_rad_s: ``|Om(T) - Om_f|`` (0 when the final rate is free).
        torque_margin: min of ``limit - |u|`` over the control components with bounds.
        node_deviation: max ``|x_CVODES - x_NLP|`` over the nodes (all components).
        extra: problem-specific margins (VSCMG: gimbal rate, rotor speed, singularity).
    """

    t: Arr
    X: Arr
    attitude_error_rad: float
    rate_error_rad_s: float
    torque_margin: float
    node_deviation: float
    extra: dict[str, float]


@dataclass(frozen=True, eq=False)
class Resimulation:
    """An optimal slew re-simulated by :meth:`SlewProblem.resimulate`.

    Attributes:
        t, X, U: refined grid [s] ``(M+1,)``, CVODES states ``(M+1, nx)`` and the control
            held on each refined step ``(M, nu)``.
        parameters: the NLP parameters of the solve, by name.
        node_deviation: max ``|x_CVODES - x_NLP|`` over the nodes (all components).
    """

    t: Arr
    X: Arr
    U: Arr
    parameters: dict[str, Arr]
    node_deviation: float

    def attitude_error_rad(self) -> float:
        """Rotation angle [rad] between the final attitude and the parameter ``qf``."""
        return rotation_angle(self.X[-1, 0:4], self.parameters["qf"])


class SlewProblem:
    """One slew NLP, transcribed once: the steps every slew family shares.

    A subclass declares its :class:`~ocp.OptimalControlProblem` and hands it to
    :meth:`_transcribe`, and implements :meth:`guess` and ``verify``.

    Attributes:
        problem: the declared OCP; nlp: its transcription; build_time [s].
    """

    problem: OptimalControlProblem
    nlp: TranscribedOcp
    build_time: float

    def _transcribe(
        self, prob: OptimalControlProblem, discretisation: Any, solver: SolverConfig | None,
        attitude: Any = None,
    ) -> None:
        self.problem = prob
        self.nlp = discretisation.transcribe(
            prob, solver if solver is not None else default_solver(), attitude
        )
        self.build_time = self.nlp.build_time

    @staticmethod
    def _horizon_guess_of(horizon: Horizon) -> float | None:
        """The fixed horizon or the user's guess [s], else ``None``."""
        if horizon.fixed_s is not None:
            return horizon.fixed_s
        return horizon.guess_s

    def guess(self) -> InitialGuess:
        """The default initial guess of :meth:`solve`."""
        raise NotImplementedError

    def solve(
        self,
        *,
        guess: InitialGuess | OcpResult | None = None,
        warm_start: OcpResult | None = None,
        parameters: dict[str, Any] | None = None,
        allow_failure: bool = False,
    ) -> OcpResult:
        """Solve (``parameters`` may override the NLP parameters by name).

        ``warm_start`` (a previous result) takes precedence over ``guess``; without either
        the family's :meth:`guess` is used.
        """
        if warm_start is not None:
            return self.nlp.solve(parameters, warm_start=warm_start, allow_failure=allow_failure)
        return self.nlp.solve(parameters, guess=guess if guess is not None else self.guess(),
                              allow_failure=allow_failure)  # fmt: skip

    @staticmethod
    def resimulate(
        ode: ca.Function, result: OcpResult, per_interval: int, p: Any = None,
        t_nodes: Arr | None = None,
    ) -> Resimulation:
        """Re-simulate ``result``'s controls through ``ode`` with CVODES (sample and hold);
        ``t_nodes``: the node times [s] of a refined (non-uniform) mesh, ``None``: uniform."""
        t, X, U = resimulate(ode, result.X[0], result.T, result.U, p=p,
                             per_interval=per_interval, t_nodes=t_nodes)  # fmt: skip
        P = result.nlp._node_params(result.parameters, 0)
        pars: dict[str, Arr] = {}
        k = 0
        for par in result.nlp.problem.parameters:
            pars[par.name] = np.asarray(P[k : k + par.size], dtype=float).reshape(-1)
            k += par.size
        idx = np.arange(result.nlp.N + 1) * per_interval
        dev = float(np.max(np.abs(X[idx] - result.X)))
        return Resimulation(t=t, X=X, U=U, parameters=pars, node_deviation=dev)


def check_slew_horizon(
    q0_wxyz: Arr, qf_wxyz: Arr, inertia: Arr, torque_max_Nm: Arr, horizon: Horizon,
    omega0_rad_s: Arr, omegaf_rad_s: Arr | None,
) -> None:  # fmt: skip
    """Refuse, before any build, a slew whose horizon is shorter than the minimum-time bound
    of :func:`ocp.problems.bounds.slew_minimum_time_s` (largest torque ``|tau_max|`` of the
    per-axis box, softest principal axis) with :class:`~ocp.errors.InfeasibleSpecError`."""
    angle = rotation_angle(np.asarray(q0_wxyz, dtype=float), np.asarray(qf_wxyz, dtype=float))
    tau = float(np.linalg.norm(torque_max_Nm))
    t_min = slew_minimum_time_s(angle, inertia, tau, omega0_rad_s, omegaf_rad_s)
    _, upper = horizon_window(horizon)
    if upper * (1.0 + HORIZON_MARGIN) >= t_min:
        return
    key = "[horizon] fixed_s" if horizon.fixed_s is not None else "[horizon] upper_s"
    l_min = float(np.min(np.linalg.eigvalsh(np.asarray(inertia, dtype=float))))
    raise InfeasibleSpecError(
        f"{key} = {upper:g} s is shorter than the minimum slew time: [final] rotation "
        f"{math.degrees(angle):.4g} deg with [actuators] torque_max_Nm (at most {tau:.3g} N m) "
        f"about the softest axis of [spacecraft] inertia_kgm2 ({l_min:.4g} kg m^2; "
        f"{tau / l_min:.3g} rad/s^2) takes at least {t_min:.4g} s (eigenaxis bang-bang "
        f"2 sqrt(angle/alpha) at rest); raise {key} above {t_min:.4g} s or raise "
        "torque_max_Nm",
        keys=(key, "[final] rotation_deg", "[actuators] torque_max_Nm",
              "[spacecraft] inertia_kgm2"),
    )  # fmt: skip
