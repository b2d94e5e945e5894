"""Translational transfers in the target's LVLH frame: CW or exact nonlinear relative motion.

:class:`TransferProblem` builds ONE parametric NLP (initial and final LVLH states are
parameters) for a point-mass chaser with an acceleration control ``u`` [m/s^2] (LVLH):

- model ``'cw'``: Clohessy-Wiltshire (:mod:`dynamics.cw`, circular orbit);
- model ``'nonlinear'``: exact two-body relative motion (:mod:`dynamics.relative_nonlinear`),
  circular (state ``[rho, v]``) or eccentric (state ``[rho, v, nu]``, the true anomaly
  carried along, its initial value the parameter ``nu0``).

Objectives (weighted sum; each term in its own units, so choose weights accordingly):
``time_weight T`` [s], ``energy_weight int |u|^2 dt`` [m^2/s^3] (the cost of
``ClohessyWiltshire.min_energy_transfer``), ``fuel_weight int |u| dt`` [m/s] with the
Euclidean norm (``fuel_norm='euclidean'``, the delta-v) or the per-axis sum
(``'per_axis'``, thruster pairs along the LVLH axes); the slack formulation that no solver
option can make leak, the minimum-energy -> fuel homotopy that :meth:`TransferProblem.solve`
runs for a fuel objective, and the check of the reported fuel against the controls are in
:mod:`ocp.problems.fuel`. Thrust bound per axis or on the norm. Typical uses: fixed-time
minimum energy, bounded-thrust minimum fuel, free-time minimum time.

The initial guess is the analytic CW minimum-energy transfer (:func:`ocp.problems.guesses.
cw_min_energy_guess`) for the horizon guess (for minimum time, twice the bang-bang
double-integrator time ``2 sqrt(|dr|_inf / a_max)``); :meth:`TransferProblem.verify`
re-simulates the controls with CVODES.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from dynamics.cw import ClohessyWiltshire
from dynamics.hints import Arr
from dynamics.relative_nonlinear import CircularRelativeMotion, EllipticRelativeMotion
from dynamics.validation import as_vector
from dynamics.yamanaka_ankersen import YamanakaAnkersen
from ocp.errors import InfeasibleSpecError, OcpDefinitionError
from ocp.initial_guess import InitialGuess
from ocp.problem import OptimalControlProblem
from ocp.problems._common import (
    Discretisation,
    Horizon,
    LimitKind,
    TargetOrbit,
    default_solver,
    resimulate,
)
from ocp.problems.bounds import (
    CwReach,
    first_feasible_horizon_above,
    horizon_window,
    shortest_feasible_horizon,
)
from ocp.problems.fuel import (
    DEFAULT_SCHEDULE,
    FuelCheck,
    FuelHomotopy,
    FuelNorm,
    FuelTerm,
    add_fuel_term,
    fuel_check,
    require_fuel_check,
    solve_fuel_homotopy,
)
from ocp.problems.guesses import cw_min_energy_guess
from ocp.result import OcpResult
from ocp.solvers import SolverConfig
from ocp.transcription import TranscribedOcp

#: Nominal scales of the LVLH state [m, m/s] used unless the spec's states are larger.
MIN_POSITION_SCALE = 10.0
MIN_VELOCITY_SCALE = 0.01


@dataclass(frozen=True)
class TransferObjective:
    """``J = time_weight T + energy_weight int |u|^2 dt + fuel_weight int |u|_norm dt``.

    Attributes:
        time_weight: weight of ``T`` [s].
        energy_weight: weight of ``int |u|_2^2 dt`` [m^2/s^3].
        fuel_weight: weight of ``int |u| dt`` [m/s].
        fuel_norm: ``'euclidean'`` (``|u|_2``, the delta-v) or ``'per_axis'``
            (``sum_i |u_i|``); the former names ``'l2'`` / ``'l1'`` are refused with a
            message naming these.
    """

    time_weight: float = 0.0
    energy_weight: float = 1.0
    fuel_weight: float = 0.0
    fuel_norm: FuelNorm | str = FuelNorm.EUCLIDEAN

    def __post_init__(self) -> None:
        for name in ("time_weight", "energy_weight", "fuel_weight"):
            v = float(getattr(self, name))
            if not math.isfinite(v) or v < 0.0:
                raise OcpDefinitionError(
                    f"objective.{name} = {getattr(self, name)!r} must be finite and >= 0"
                )
            object.__setattr__(self, name, v)
        if self.time_weight == self.energy_weight == self.fuel_weight == 0.0:
            raise OcpDefinitionError("objective: all weights are 0")
        object.__setattr__(self, "fuel_norm", FuelNorm.of(self.fuel_norm, "objective.fuel_norm"))

    @classmethod
    def minimum_energy(cls) -> TransferObjective:
        """``int |u|^2 dt``."""
        return cls(energy_weight=1.0)

    @classmethod
    def minimum_fuel(cls, norm: FuelNorm | str = FuelNorm.EUCLIDEAN) -> TransferObjective:
        """``int |u| dt`` [m/s]: ``'euclidean'`` (delta-v, default) or ``'per_axis'``."""
        return cls(energy_weight=0.0, fuel_weight=1.0, fuel_norm=norm)

    @classmethod
    def minimum_time(cls) -> TransferObjective:
        """``T``."""
        return cls(time_weight=1.0, energy_weight=0.0)


@dataclass(frozen=True, eq=False)
class TransferSpec:
    """A relative-motion transfer ``x0 -> xf`` (module docstring). SI units, LVLH.

    Attributes:
        orbit: the target's orbit (CW needs ``eccentricity == 0``).
        x0, xf: initial / final LVLH state ``[x, y, z, vx, vy, vz]`` [m, m/s].
        horizon: fixed or free.
        objective: weighted objective.
        accel_max_m_s2: thrust acceleration bound (one number or 3 per-axis values), or
            ``None`` (unbounded; not allowed with a time objective).
        accel_limit: ``'per_axis'`` or ``'norm'``.
        model: ``'cw'`` or ``'nonlinear'``.
        discretisation: N, method.
    """

    orbit: TargetOrbit
    x0: Any
    xf: Any
    horizon: Horizon
    objective: TransferObjective = field(default_factory=TransferObjective.minimum_energy)
    accel_max_m_s2: Any = None
    accel_limit: LimitKind | str = LimitKind.PER_AXIS
    model: str = "nonlinear"
    discretisation: Discretisation = field(default_factory=Discretisation)

    def __post_init__(self) -> None:
        if not isinstance(self.orbit, TargetOrbit):
            raise OcpDefinitionError("TransferSpec.orbit must be a TargetOrbit")
        if not isinstance(self.horizon, Horizon):
            raise OcpDefinitionError("TransferSpec.horizon must be a Horizon")
        if not isinstance(self.discretisation, Discretisation):
            raise OcpDefinitionError("TransferSpec.discretisation must be a Discretisation")
        x0 = np.array(as_vector(self.x0, 6, "TransferSpec.x0"))
        xf = np.array(as_vector(self.xf, 6, "TransferSpec.xf"))
        x0.setflags(write=False)
        xf.setflags(write=False)
        object.__setattr__(self, "x0", x0)
        object.__setattr__(self, "xf", xf)
        model = str(self.model).strip().lower()
        if model not in ("cw", "nonlinear"):
            raise OcpDefinitionError(
                f"TransferSpec.model = {self.model!r} is invalid: use 'cw' or 'nonlinear'"
            )
        if model == "cw" and self.orbit.eccentricity > 0.0:
            raise OcpDefinitionError(
                "TransferSpec.model = 'cw' needs a circular orbit (orbit.eccentricity = 0)"
            )
        object.__setattr__(self, "model", model)
        kind = LimitKind.parse(self.accel_limit, "TransferSpec.accel_limit")
        object.__setattr__(self, "accel_limit", kind)
        if self.accel_max_m_s2 is not None:
            arr = np.asarray(self.accel_max_m_s2, dtype=float).reshape(-1)
            if kind is LimitKind.NORM and arr.size != 1:
                raise OcpDefinitionError("TransferSpec.accel_max_m_s2: a norm bound is 1 number")
            if arr.size == 1:
                arr = np.full(3, float(arr[0]))
            if arr.size != 3 or np.any(~np.isfinite(arr)) or np.any(arr <= 0.0):
                raise OcpDefinitionError(
                    f"TransferSpec.accel_max_m_s2 = {self.accel_max_m_s2!r} is invalid: one "
                    "number or 3 values, each finite and > 0 [m/s^2]"
                )
            arr.setflags(write=False)
            object.__setattr__(self, "accel_max_m_s2", arr)
        if self.objective.time_weight > 0.0:
            if not self.horizon.is_free:
                raise OcpDefinitionError(
                    "TransferSpec.objective has a time term but the horizon is fixed: use "
                    "Horizon.free(lower_s, upper_s)"
                )
            if self.accel_max_m_s2 is None:
                raise OcpDefinitionError(
                    "TransferSpec.accel_max_m_s2 is required with a time objective (without a "
                    "thrust bound the minimum time is 0)"
                )

    @property
    def eccentric(self) -> bool:
        """Nonlinear model about an eccentric orbit (state carries the true anomaly)."""
        return self.model == "nonlinear" and self.orbit.eccentricity > 0.0


def check_transfer_reach(spec: TransferSpec) -> None:
    """Refuse, before any build, a transfer that no acceleration within ``accel_max_m_s2``
    completes in the horizon (Clohessy-Wiltshire reachability of ``xf`` from ``x0``,
    :mod:`ocp.problems.bounds`; the largest acceleration of a per-axis box is its corner)
    with :class:`~ocp.errors.InfeasibleSpecError`. Unbounded transfers always pass."""
    if spec.accel_max_m_s2 is None:
        return
    acc = np.asarray(spec.accel_max_m_s2, dtype=float)
    a = float(acc[0]) if spec.accel_limit is LimitKind.NORM else float(np.linalg.norm(acc))
    reach = CwReach(spec.orbit.mean_motion, np.asarray(spec.x0), np.asarray(spec.xf), a)
    lower, upper = horizon_window(spec.horizon)
    if shortest_feasible_horizon(reach, lower, upper) is not None:
        return
    d = float(np.linalg.norm(np.asarray(spec.xf)[:3] - np.asarray(spec.x0)[:3]))
    t_ok = first_feasible_horizon_above(reach, upper)
    key = "[horizon] fixed_s" if spec.horizon.fixed_s is not None else "[horizon] upper_s"
    fix = (f"raise {key} above {t_ok:.4g} s" if math.isfinite(t_ok)
           else f"no horizon up to {1e4 * upper:.3g} s completes it")  # fmt: skip
    raise InfeasibleSpecError(
        f"{key} = {upper:g} s is shorter than the minimum transfer time: [final] "
        f"position_lvlh_m is {d:.4g} m from [chaser] position_lvlh_m and [actuators] "
        f"thrust_max_N / [chaser] mass_kg give at most {a:.3g} m/s^2 (rest-to-rest "
        f"bang-bang 2 sqrt(d/a) = {2.0 * math.sqrt(d / a):.4g} s; the CW reachability bound "
        f"with the orbital drift needs {t_ok:.4g} s); {fix} or raise thrust_max_N",
        keys=(key, "[chaser] position_lvlh_m", "[final] position_lvlh_m",
              "[actuators] thrust_max_N"),
    )  # fmt: skip


def transfer_ode(spec: TransferSpec) -> ca.Function:
    """The ODE of the spec's model (``x`` LVLH state [+ nu], ``u`` acceleration)."""
    o = spec.orbit
    if spec.model == "cw":
        return ClohessyWiltshire(o.mean_motion).ode()
    if spec.eccentric:
        return EllipticRelativeMotion(o.semi_major_axis_m, o.eccentricity, o.mu_m3_s2).ode()
    return CircularRelativeMotion(o.semi_major_axis_m, o.mu_m3_s2).ode()


@dataclass(frozen=True, eq=False)
class TransferVerification:
    """A transfer re-simulated with CVODES (sample-and-hold controls).

    Attributes:
        t, X: refined grid ``(M+1,)`` [s] and CVODES states ``(M+1, nx)``.
        terminal_position_error_m, terminal_velocity_error_m_s: ``|x(T) - xf|`` parts.
        thrust_margin_m_s2: min of ``limit - |u|`` (``inf`` without a bound).
        node_deviation_m: max ``|rho_CVODES - rho_NLP|`` over the nodes.
        delta_v_l2_m_s, delta_v_l1_m_s: ``int |u|_2 dt`` and ``int |u|_1 dt`` [m/s].
    """

    t: Arr
    X: Arr
    terminal_position_error_m: float
    terminal_velocity_error_m_s: float
    thrust_margin_m_s2: float
    node_deviation_m: float
    delta_v_l2_m_s: float
    delta_v_l1_m_s: float


class TransferProblem:
    """Transfer NLP (built once; ``x0``, ``xf`` [, ``nu0``] are parameters), solve, verify."""

    def __init__(self, spec: TransferSpec, solver: SolverConfig | None = None) -> None:
        if not isinstance(spec, TransferSpec):
            raise OcpDefinitionError(f"TransferProblem needs a TransferSpec, got {type(spec)}")
        self.spec = spec
        check_transfer_reach(spec)  # refuses what no control can do, before building
        self.ode = transfer_ode(spec)
        self.cw = ClohessyWiltshire(spec.orbit.mean_motion)
        self.T_guess = self._horizon_guess()
        nx = 7 if spec.eccentric else 6
        names = ("x", "y", "z", "vx", "vy", "vz") + (("nu",) if spec.eccentric else ())
        prob = OptimalControlProblem(self.ode, state_names=names,
                                     control_names=("ux", "uy", "uz"), name="transfer")  # fmt: skip
        x0 = prob.parameter("x0", 6, default=spec.x0)
        xf = prob.parameter("xf", 6, default=spec.xf)
        if spec.eccentric:
            nu0 = prob.parameter("nu0", 1, default=[spec.orbit.true_anomaly_rad])
            prob.set_initial_state(ca.vertcat(x0, nu0))
        else:
            prob.set_initial_state(x0)
        spec.horizon.apply(prob, self.T_guess)
        pos_s, vel_s = self._scales()
        sc_vec = np.array([pos_s] * 3 + [vel_s] * 3)
        prob.add_terminal_constraint("rendezvous", prob.x[0:6] - xf, 0.0, 0.0, scale=sc_vec)
        u = prob.u
        amax = spec.accel_max_m_s2
        if amax is not None:
            prob.set_control_bounds(-amax, amax)
            if spec.accel_limit is LimitKind.NORM:
                prob.add_path_constraint("thrust_norm", ca.sumsqr(u) / amax[0] ** 2, ub=1.0)
        u_nom = float(amax[0]) if amax is not None else self._accel_scale()
        obj = spec.objective
        if obj.time_weight > 0.0:
            prob.add_minimum_time("time", weight=obj.time_weight)
        if obj.energy_weight > 0.0:
            prob.add_lagrange_term("energy", ca.sumsqr(u), weight=obj.energy_weight)
        self.fuel_term: FuelTerm | None = None
        if obj.fuel_weight > 0.0:
            self.fuel_term = add_fuel_term(prob, u, FuelNorm.of(obj.fuel_norm),
                                           u_scale=u_nom, weight=obj.fuel_weight)  # fmt: skip
        states = list(sc_vec) + ([1.0] if spec.eccentric else [])
        cost = self._cost_scale(u_nom)
        aux_scale = None if self.fuel_term is None else self.fuel_term.aux_scale
        prob.set_scaling(states=states, controls=u_nom, aux=aux_scale, time=self.T_guess,
                         cost=cost)  # fmt: skip
        self.problem = prob
        self.nx = nx
        self.nlp: TranscribedOcp = spec.discretisation.transcribe(
            prob, solver if solver is not None else default_solver()
        )
        self.build_time = self.nlp.build_time

    # ------------------------------------------------------------------ scales, guesses
    def _scales(self) -> tuple[float, float]:
        s = self.spec
        pos = max(MIN_POSITION_SCALE, float(np.max(np.abs(np.concatenate([s.x0[:3], s.xf[:3]])))))
        vel = max(MIN_VELOCITY_SCALE, float(np.max(np.abs(np.concatenate([s.x0[3:], s.xf[3:]])))),
                  pos / self.T_guess)  # fmt: skip
        return pos, vel

    def _accel_scale(self) -> float:
        pos, _ = self._scales()
        return max(4.0 * pos / self.T_guess**2, 1e-6)

    def _cost_scale(self, u_nom: float) -> float:
        obj, T = self.spec.objective, self.T_guess
        terms = [obj.time_weight * T, obj.energy_weight * u_nom**2 * T,
                 obj.fuel_weight * u_nom * T]  # fmt: skip
        return max(max(terms), 1e-12)

    def bang_bang_time(self) -> float:
        """``2 sqrt(|dr|_inf / a_min)``: rest-to-rest double-integrator time per axis [s]."""
        s = self.spec
        if s.accel_max_m_s2 is None:
            raise OcpDefinitionError("bang_bang_time needs accel_max_m_s2")
        dr = np.abs(s.xf[:3] - s.x0[:3])
        return float(np.max(2.0 * np.sqrt(dr / s.accel_max_m_s2)))

    def _horizon_guess(self) -> float:
        hz = self.spec.horizon
        if hz.fixed_s is not None:
            return hz.fixed_s
        if hz.guess_s is not None:
            return hz.guess_s
        if self.spec.accel_max_m_s2 is not None:
            T = 2.0 * self.bang_bang_time()
        else:
            T = 0.5 * (float(hz.lower_s) + float(hz.upper_s))  # type: ignore[arg-type]
        return float(np.clip(T, hz.lower_s, hz.upper_s))

    def guess(self, x0: Any = None, xf: Any = None, T: float | None = None) -> InitialGuess:
        """CW minimum-energy transfer (controls clipped to the bound; nu propagated)."""
        a = self.spec.x0 if x0 is None else as_vector(x0, 6, "x0")
        b = self.spec.xf if xf is None else as_vector(xf, 6, "xf")
        T = self.T_guess if T is None else float(T)
        g = cw_min_energy_guess(self.cw, a, b, T)
        U = g.controls
        if self.spec.accel_max_m_s2 is not None and U is not None:
            amax = self.spec.accel_max_m_s2
            U = np.clip(U, -amax, amax)
        X = g.states
        if self.spec.eccentric:
            o = self.spec.orbit
            ya = YamanakaAnkersen(o.semi_major_axis_m, o.eccentricity, o.mu_m3_s2)
            nu = np.array([ya.true_anomaly_after(o.true_anomaly_rad, ti) for ti in g.t])
            X = np.hstack([X, nu[:, None]])
        A = None if self.fuel_term is None or U is None else self.fuel_term.aux_guess(U)
        return InitialGuess(g.t, X, U, A)

    # ------------------------------------------------------------------ solve / verify
    def parameters(
        self, x0: Any = None, xf: Any = None, nu0: float | None = None
    ) -> dict[str, Any]:
        """Parameter dict (spec values where not given)."""
        out: dict[str, Any] = {
            "x0": self.spec.x0 if x0 is None else as_vector(x0, 6, "x0"),
            "xf": self.spec.xf if xf is None else as_vector(xf, 6, "xf"),
        }
        if self.spec.eccentric:
            out["nu0"] = [self.spec.orbit.true_anomaly_rad if nu0 is None else float(nu0)]
        return out

    def solve(
        self,
        x0: Any = None,
        xf: Any = None,
        *,
        guess: InitialGuess | OcpResult | None = None,
        warm_start: OcpResult | None = None,
        allow_failure: bool = False,
    ) -> OcpResult:
        """Solve for ``x0 -> xf`` (spec values by default) from the CW guess or a warm start.

        With a fuel term and no ``warm_start`` this runs the homotopy of
        :meth:`solve_fuel_homotopy` (minimum energy to minimum fuel, one NLP). Every solve
        with a fuel term is checked: the reported fuel must equal the fuel of the returned
        controls (:func:`ocp.problems.fuel.fuel_check`).

        Raises:
            OcpSolveError: the solve did not converge, or its fuel check failed (unless
                ``allow_failure``).
        """
        if self.fuel_term is not None and warm_start is None:
            return self.solve_fuel_homotopy(x0, xf, guess=guess,
                                            allow_failure=allow_failure).result  # fmt: skip
        pars = self.parameters(x0, xf)
        if warm_start is not None:
            res = self.nlp.solve(pars, warm_start=warm_start, allow_failure=allow_failure)
        else:
            g = guess if guess is not None else self.guess(pars["x0"], pars["xf"])
            res = self.nlp.solve(pars, guess=g, allow_failure=allow_failure)
        if self.fuel_term is not None and not allow_failure:
            require_fuel_check(self.fuel_term, res)
        return res

    def solve_fuel_homotopy(
        self,
        x0: Any = None,
        xf: Any = None,
        *,
        guess: InitialGuess | OcpResult | None = None,
        schedule: Sequence[float] = DEFAULT_SCHEDULE,
        allow_failure: bool = False,
    ) -> FuelHomotopy:
        """Minimum energy -> minimum fuel along ``schedule`` (:mod:`ocp.problems.fuel`).

        Needs a fuel term. Starts from the CW minimum-energy guess (or ``guess``), re-solves
        the same NLP with the homotopy parameter lowered step by step (warm starts, no
        rebuild) and checks the final fuel against the controls.
        """
        if self.fuel_term is None:
            raise OcpDefinitionError(
                "solve_fuel_homotopy needs a fuel term: set objective.fuel_weight > 0 "
                "(TransferObjective.minimum_fuel())"
            )
        pars = self.parameters(x0, xf)
        g = guess if guess is not None else self.guess(pars["x0"], pars["xf"])
        out = solve_fuel_homotopy(self.nlp, pars, g, schedule=schedule,
                                  allow_failure=allow_failure)  # fmt: skip
        if not allow_failure:
            require_fuel_check(self.fuel_term, out.result)
        return out

    def fuel_check(self, result: OcpResult, t_nodes: Arr | None = None) -> FuelCheck:
        """Reported fuel [m/s] against ``sum_k h_k |u_k|`` of ``result.U`` (needs a fuel
        term; ``t_nodes``: the node times [s] of a refined mesh)."""
        if self.fuel_term is None:
            raise OcpDefinitionError("fuel_check needs a fuel term (objective.fuel_weight > 0)")
        return fuel_check(self.fuel_term, result, t_nodes)

    def verify(self, result: OcpResult, per_interval: int = 10, *,
               t_nodes: Arr | None = None) -> TransferVerification:  # fmt: skip
        """Re-simulate with CVODES; terminal errors, thrust margin, delta-v.
        ``t_nodes``: the node times [s] of a refined (non-uniform) mesh, ``None``: uniform
        (the delta-v then sums ``|u_k| h_k`` with the mesh's own widths)."""
        t, X, Uf = resimulate(self.ode, result.X[0], result.T, result.U,
                              per_interval=per_interval, t_nodes=t_nodes)  # fmt: skip
        Pv = result.nlp._node_params(result.parameters, 0)
        xf = Pv[6:12]
        amax = self.spec.accel_max_m_s2
        if amax is None:
            margin = math.inf
        elif self.spec.accel_limit is LimitKind.NORM:
            margin = float(amax[0] - np.max(np.linalg.norm(result.U, axis=1)))
        else:
            margin = float(np.min(amax - np.abs(result.U)))
        N = result.nlp.N
        h = np.diff(t_nodes) if t_nodes is not None else np.full(N, result.T / N)
        idx = np.arange(N + 1) * per_interval
        return TransferVerification(
            t=t,
            X=X,
            terminal_position_error_m=float(np.linalg.norm(X[-1, 0:3] - xf[0:3])),
            terminal_velocity_error_m_s=float(np.linalg.norm(X[-1, 3:6] - xf[3:6])),
            thrust_margin_m_s2=margin,
            node_deviation_m=float(np.max(np.linalg.norm(X[idx, 0:3] - result.X[:, 0:3], axis=1))),
            delta_v_l2_m_s=float(np.sum(np.linalg.norm(result.U, axis=1) * h)),
            delta_v_l1_m_s=float(np.sum(np.abs(result.U).sum(axis=1) * h)),
        )


__all__ = [
    "TransferObjective",
    "TransferProblem",
    "TransferSpec",
    "TransferVerification",
    "check_transfer_reach",
    "transfer_ode",
]
