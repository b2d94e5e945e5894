"""Docking to a tumbling, uncontrolled target (6-DOF): builder, solve, CVODES verification.

:class:`DockingProblem` turns a :class:`~ocp.problems.docking.spec.DockingSpec` into ONE
parametric NLP, built once (plus, for objectives other than pure energy, one homotopy NLP:
minimum energy with the horizon pinned to a parameter). The full initial state, the
target's tumble included, is the NLP parameter ``x0`` and the phase switches are per-node
parameters, so a new chaser state or tumble re-solves without rebuilding (what NMPC needs).

The model (:mod:`ocp.problems.docking.model`): chaser translation in the target's LVLH
frame (exact nonlinear relative motion by default, CW optional), chaser and target attitude
quaternions relative to LVLH with inertial body rates (inertially correct Euler equations),
BODY-FIXED thrust (LVLH acceleration ``R_c F / m``), body torques, the target's tumble
propagated inside the OCP (torque-free, optional gravity gradient).

Constraints, all named groups of the NLP:

- the terminal set of :class:`~ocp.problems.docking.spec.TerminalConditions`, each group
  an equality or, with a capture tolerance, an inequality (ball: the norm; box: each
  target-body-axis component):
  ``port_position``, ``port_velocity``: ``P_c - P_t = 0`` and its LVLH rate 0 (every set);
  ``docking_axis`` (``port_axis``): the chaser port axis anti-parallel to the target's
  (two components across ``a_t`` zero and ``a_c . a_t <= 0`` in ``docking_axis_sense``, or
  ``-a_c . a_t >= cos(angle)`` with a tolerance);
  ``docking_attitude`` (``port_roll``, ``synchronised``): vector part of
  ``q*^-1 q_t^-1 q_c`` = 0, i.e. axes anti-parallel and roll references aligned (a
  tolerance bounds its norm by ``sin(angle / 2)``);
  ``rate_sync`` (``synchronised``): equal inertial angular velocities
  ``R_c Om_c = R_t Om_t``;
- ``keep_out`` (path, first phase): chaser CM outside the (inflated) keep-out ellipsoid;
- ``approach_cone`` (path, final phase): chaser port inside the (tightened) cone about the
  target port's rotating axis, apex at the target port;
- thrust and torque limits: control bounds (per-axis) or ``thrust_norm`` / ``torque_norm``;
- ``fuel_slack_pos`` / ``fuel_slack_neg`` with a per-axis fuel objective (``-s <= F <= s``),
  ``fuel_magnitude`` / ``fuel_direction_norm`` with a Euclidean one (``F = s d``,
  ``|d| = 1``; :mod:`ocp.problems.fuel`); the reported fuel is checked against the
  controls after every solve.

Phases: see :class:`~ocp.problems.docking.spec.PathConstraints` (fixed fraction of the
nodes; the switch time scales with a free horizon).

Every objective other than pure energy on a fixed horizon (minimum time, minimum fuel,
weighted sums) is solved by a homotopy: minimum energy at a fixed horizon ``T_h`` (the
fixed horizon, the free horizon's guess, or twice the bang-bang estimate of
:meth:`DockingProblem.estimate_horizon`; enlarged by 1.5 and retried if infeasible), then
the requested problem from that solution. The first guess comes from
:func:`ocp.problems.guesses.docking_guess`; no case-specific tuning is needed for the
tests' cases (minimum time, fuel, energy; eccentric orbit; ellipsoid keep-out).

:meth:`DockingProblem.verify` re-simulates the optimal piecewise-constant controls with
CVODES on a grid refined between the nodes and reports every constraint's margin there
(keep-out included) and the terminal port errors.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from dynamics.batched import quat_to_rot as batched_quat_to_rot
from dynamics.hints import Arr
from dynamics.quaternion import quat_to_rot
from ocp.errors import InfeasibleSpecError, OcpDefinitionError, OcpSolveError
from ocp.initial_guess import InitialGuess
from ocp.problem import OptimalControlProblem
from ocp.problems._common import LieAttitude, default_solver, resimulate
from ocp.problems.docking.model import CONTROL_NAMES, DockingModel
from ocp.problems.docking.precheck import check_docking_spec
from ocp.problems.docking.schedule import (
    Mask,
    node_masks,
    phase_offsets,
    sample_masks,
    sample_stations,
)
from ocp.problems.docking.spec import (
    ActuatorLimits,
    ApproachCone,
    ChaserInitialState,
    DockingSpec,
    KeepOutFrame,
    KeepOutZone,
    LimitKind,
    TargetInitialState,
    TerminalSet,
    ToleranceShape,
)
from ocp.problems.fuel import FuelNorm, FuelTerm, add_fuel_term, require_fuel_check
from ocp.problems.guesses import docking_guess
from ocp.result import OcpResult
from ocp.solvers import SolverConfig
from ocp.transcription import TranscribedOcp

#: Factor applied to the rest-to-rest bang-bang time estimate for the homotopy horizon.
HOMOTOPY_HORIZON_FACTOR = 2.0
#: Growth of the homotopy horizon after an infeasible attempt, and the number of attempts.
HOMOTOPY_GROWTH = 1.5
HOMOTOPY_ATTEMPTS = 4


def keep_out_level(ko: KeepOutZone, rho_l: ca.SX, rho_t: ca.SX, inflate: float) -> ca.SX:
    """``sum_i ((c_i - o_i) / (s_i (1 + inflate)))^2`` (>= 1 outside) for the zone's frame
    and centre ``o``.

    A sphere centred at the target's CM uses the LVLH position (same norm, and no
    dependence on the target's quaternion, whose norm is only preserved to the
    integration accuracy).
    """
    body = ko.frame is KeepOutFrame.TARGET_BODY and not (ko.is_sphere and ko.is_centred)
    c = (rho_t if body else rho_l) - ca.DM(ko.centre_m)
    s = ca.DM(ko.semi_axes_m * (1.0 + inflate))
    return ca.sumsqr(c / s)


def keep_out_margins(ko: KeepOutZone, rho_l: Arr, rho_t: Arr) -> Arr:
    """Radial margin [m] of points (rows) to the TRUE zone: ``(sqrt(sum ((c_i - o_i) /
    s_i)^2) - 1) min_i s_i`` (the exact distance for a sphere; > 0 outside)."""
    c = rho_t if ko.frame is KeepOutFrame.TARGET_BODY else rho_l
    lvl = np.sqrt(np.sum(((c - ko.centre_m) / ko.semi_axes_m) ** 2, axis=1))
    return np.asarray((lvl - 1.0) * float(np.min(ko.semi_axes_m)), dtype=float)


def cone_expression(cone: ApproachCone, a_t: ca.SX, d: ca.SX) -> ca.SX:
    """Smooth inner cone ``a.d - cos(th') sqrt(|d|^2 + eps^2)`` (>= 0 inside) [m].

    ``th' = half_angle - margin``. Since ``sqrt(|d|^2 + eps^2) >= |d|`` the feasible set is
    strictly inside the true cone (it excludes only a cap of length ``~eps / tan(th')`` at
    the apex, where the cone is not enforced anyway: node N is the docking point).
    """
    c = math.cos(cone.half_angle_rad - cone.margin_rad)
    eps = cone.smoothing_m
    return ca.dot(a_t, d) - c * ca.sqrt(ca.sumsqr(d) + eps**2)


#: Smoothing length [m] of the line-of-sight constraint, as ``ApproachCone.smoothing_m``:
#: ``a_c.(-d) - cos(th) sqrt(|d|^2 + eps^2) >= 0`` is strictly inside the sensor's cone.
LOS_EPS_M = 1e-3


def plume_expression(half_angle: float, range_m: float, rho: ca.SX, R_c: ca.SX, F: ca.SX,
                     F_scale: float) -> ca.SX:  # fmt: skip
    """Plume impingement, ``<= 0`` when the exhaust ``-R_c F`` points at least
    ``half_angle`` away from the target (direction ``-rho``):
    ``g(|rho|) ((R_c F).rho_hat - cos(half_angle) sqrt(|F|^2 + eps^2)) / F_scale`` with the
    smooth range gate ``g = (1 - tanh((|rho| - range) / (0.05 range))) / 2`` (1 inside the
    range, 0 beyond) and ``eps = 1e-3 F_scale`` (no thrust: satisfied)."""
    r = ca.sqrt(ca.sumsqr(rho) + 1e-12)
    along = ca.dot(ca.mtimes(R_c, F), rho) / r
    eps = 1e-3 * F_scale
    gate = 0.5 * (1.0 - ca.tanh((r - range_m) / (0.05 * range_m)))
    return gate * (along - math.cos(half_angle) * ca.sqrt(ca.sumsqr(F) + eps**2)) / F_scale


def cone_distance(half_angle: float, a: Arr, d: Arr) -> Arr:
    """Signed Euclidean distance [m] of points ``d`` (rows) to the cone surface (> 0 inside).

    ``|d| sin(theta - phi) = sin(theta) (a.d) - cos(theta) |d_perp|`` with ``phi`` the
    angle between ``a`` and ``d`` (exact for points with ``phi < theta + pi/2``).
    """
    ad = np.einsum("ki,ki->k", a, d)
    perp = np.linalg.norm(d - ad[:, None] * a, axis=1)
    return np.sin(half_angle) * ad - np.cos(half_angle) * perp


@dataclass(frozen=True, eq=False)
class DockingVerification:
    """Margins of a docking solution re-simulated with CVODES between the nodes.

    Margins are >= 0 when the constraint holds (negative: violated by that much).

    Attributes:
        t: refined time grid [s].
        X: CVODES states on ``t``, ``(len(t), nx)``.
        keep_out_margin_m: min over the keep-out phase ``[0, t_{k_s}]`` of the
            radial margin ``(sqrt(sum (c_i/s_i)^2) - 1) min_i s_i`` (exact distance for a
            sphere) to the TRUE (uninflated) zone [m]; ``inf`` without a keep-out.
        cone_margin_m: min over the final phase ``[t_{k_s}, T]`` of the signed distance
            of the chaser port to the TRUE cone surface [m]; ``inf`` without a cone.
        safety_margin_m: min over the whole horizon of ``max(keep-out, cone)`` margins:
            outside the keep-out OR inside the corridor (covers the phase switch); with
            one of them only, that one's margin over its phase (between the nodes); ``inf``
            with neither.
        keep_out_margin_t, cone_margin_t: the margins on ``t`` (``inf`` where inactive).
        thrust_margin_N, torque_margin_Nm: min of ``limit - |u|`` (per axis or norm).
        terminal_position_error_m: ``|P_c - P_t|`` at ``T``.
        terminal_velocity_error_m_s: ``|d'|`` at ``T`` (LVLH rate).
        terminal_axis_error_rad: angle between ``R_c a_c`` and ``-R_t a_t`` at ``T``.
        terminal_roll_error_rad: angle of ``R_c e_c`` from ``R_t e_t`` about the axis
            (``nan`` when a port has no roll reference).
        terminal_rate_error_rad_s: ``|R_c Om_c - R_t Om_t|`` at ``T``.
        node_position_deviation_m: max ``|rho_CVODES - rho_NLP|`` over the nodes.
        node_attitude_deviation_rad: max rotation angle between CVODES and NLP chaser
            attitudes over the nodes.
        quaternion_norm_error: max ``| |q| - 1 |`` of the NLP node states.
        max_body_rate_rad_s: max of ``|Om_c|`` (inertial) on ``t`` [rad/s].
        max_relative_rate_rad_s: max of ``|R_c Om_c - R_t Om_t|`` on ``t`` [rad/s].
        plume_margin_rad: min over the samples within the plume range (thrust on) of the
            angle between the exhaust ``-R_c F`` and the direction to the target, minus
            the plume half-angle [rad] (``inf`` without a plume constraint).
        line_of_sight_margin_rad: min over the final phase up to node ``N - 1`` of the
            half-angle minus the angle between the chaser port's axis and the direction to
            the target port [rad] (``inf`` without a line-of-sight constraint).
        keep_out_margins_m: the keep-out margin of each zone by name (``keep_out`` and the
            appendages) over the samples where the keep-out applies [m];
            :attr:`keep_out_margin_m` is their minimum.
        attitude_error_margin_rad: min over the samples where the limit applies of the
            limit minus the angle between ``R_c a_c`` and ``-R_t a_t`` [rad] (``inf``
            without an attitude-error limit).
        hold_position_error_m, hold_velocity_error_m_s: max over the hold phases' samples
            of ``|d_t - s|`` [m] and ``|d_t'|`` [m/s] (:class:`~ocp.problems.docking.spec.
            HoldStation`; ``nan`` without a hold).
    """

    t: Arr
    X: Arr
    keep_out_margin_m: float
    cone_margin_m: float
    safety_margin_m: float
    keep_out_margin_t: Arr
    cone_margin_t: Arr
    thrust_margin_N: float
    torque_margin_Nm: float
    terminal_position_error_m: float
    terminal_velocity_error_m_s: float
    terminal_axis_error_rad: float
    terminal_roll_error_rad: float
    terminal_rate_error_rad_s: float
    node_position_deviation_m: float
    node_attitude_deviation_rad: float
    quaternion_norm_error: float
    max_body_rate_rad_s: float = math.nan
    max_relative_rate_rad_s: float = math.nan
    line_of_sight_margin_rad: float = math.inf
    plume_margin_rad: float = math.inf
    keep_out_margins_m: dict[str, float] = field(default_factory=dict)
    attitude_error_margin_rad: float = math.inf
    hold_position_error_m: float = math.nan
    hold_velocity_error_m_s: float = math.nan

    def summary(self) -> str:
        """One line per figure."""
        return (
            f"keep-out margin {self.keep_out_margin_m:.4g} m, cone margin "
            f"{self.cone_margin_m:.4g} m, safety margin {self.safety_margin_m:.4g} m, "
            f"thrust margin {self.thrust_margin_N:.3g} N, torque margin "
            f"{self.torque_margin_Nm:.3g} N m; terminal: position "
            f"{self.terminal_position_error_m:.3g} m, velocity "
            f"{self.terminal_velocity_error_m_s:.3g} m/s, axis "
            f"{math.degrees(self.terminal_axis_error_rad):.3g} deg, roll "
            f"{math.degrees(self.terminal_roll_error_rad):.3g} deg, rate "
            f"{self.terminal_rate_error_rad_s:.3g} rad/s; CVODES vs NLP nodes: "
            f"{self.node_position_deviation_m:.3g} m, "
            f"{math.degrees(self.node_attitude_deviation_rad):.3g} deg"
        )


def _peak(v: Arr, mask: Mask) -> float:
    """``max(v[mask])`` (``nan`` on an empty mask)."""
    return float(np.max(v[mask])) if mask.any() else math.nan


def _angle(u: Arr, v: Arr) -> float:
    return math.atan2(float(np.linalg.norm(np.cross(u, v))), float(u @ v))


def docking_model(spec: DockingSpec) -> DockingModel:
    """The symbolic :class:`DockingModel` of a specification: its target orbit, both
    vehicles' mass properties, the ports, the relative-motion model and the gravity-gradient
    switches (what the one-shot OCP and any NMPC built on the spec share)."""
    return DockingModel(
        semi_major_axis_m=spec.orbit.semi_major_axis_m,
        eccentricity=spec.orbit.eccentricity,
        mu=spec.orbit.mu_m3_s2,
        chaser=spec.chaser,
        target=spec.target,
        chaser_port=spec.chaser_port.as_tuple(),
        target_port=spec.target_port.as_tuple(),
        translation=spec.model,  # type: ignore[arg-type]
        target_gravity_gradient=spec.target_gravity_gradient,
        chaser_gravity_gradient=spec.chaser_gravity_gradient,
        attitude_frame_rotation=spec.attitude_frame_rotation,
    )


class DockingProblem:
    """Docking to a tumbling target: the transcribed NLP(s), ``solve`` and ``verify``.

    Args:
        spec: the problem specification.
        solver: NLP solver (IPOPT with :data:`ocp.problems._common.DEFAULT_IPOPT` by
            default).

    Attributes:
        spec: the specification.
        model: the symbolic model.
        nlp: the transcribed NLP of the requested objective.
        homotopy_nlp: minimum energy with the horizon pinned to the parameter ``T_pin``
            (``None`` when the objective is pure energy on a fixed horizon).
        T_estimate: rest-to-rest bang-bang horizon estimate [s] (:meth:`estimate_horizon`).
        build_time: seconds spent building all NLPs.
        last_stages: the results of every NLP solved by the last :meth:`solve`.
    """

    def __init__(self, spec: DockingSpec, solver: SolverConfig | None = None) -> None:
        if not isinstance(spec, DockingSpec):
            raise OcpDefinitionError(f"DockingProblem needs a DockingSpec, got {type(spec)}")
        self.spec = spec
        self.solver = solver if solver is not None else default_solver()
        self.model = docking_model(spec)
        check_docking_spec(spec, self.model)  # refuses what no control can do, before building
        self._check_rate_limits()
        self.ode = self.model.ode()
        self.N = spec.discretisation.N
        self.k_switch = self._switch_node()
        self.T_estimate = self.estimate_horizon()
        t0 = time.perf_counter()
        obj = spec.objective
        self.fuel_term: FuelTerm | None = None
        self.nlp: TranscribedOcp = self._build(pinned=False)
        self.homotopy_nlp: TranscribedOcp | None = None
        if not (obj.is_pure_energy and not spec.horizon.is_free):
            self.homotopy_nlp = self._build(pinned=True)
        self.build_time = time.perf_counter() - t0
        self.last_stages: tuple[OcpResult, ...] = ()

    def _check_rate_limits(self) -> None:
        """Refuse, before any build, angular-speed limits that the initial state already
        exceeds, or (terminal set ``synchronised``: the docked chaser turns with the target)
        a body-rate limit below the target's tumble, with
        :class:`~ocp.errors.InfeasibleSpecError` naming the keys."""
        cons = self.spec.constraints
        if cons.body_rate_max_rad_s is None and cons.relative_rate_max_rad_s is None:
            return
        x0 = self.initial_state()
        sl = self.model.slices
        g = self.model.geometry_function(x=x0[: self.model.nx])
        figures = (
            ("body_rate_max_deg_s", cons.body_rate_max_rad_s,
             float(np.linalg.norm(x0[sl["Om_c"]])), "the chaser's initial angular speed",
             "[chaser] rate_deg_s"),
            ("relative_rate_max_deg_s", cons.relative_rate_max_rad_s,
             float(np.linalg.norm(np.asarray(g["rate_err"]))),
             "the initial angular speed of the chaser relative to the target",
             "[chaser] rate_deg_s, [target] rate_deg_s"),
        )  # fmt: skip
        for key, limit, start, what, given in figures:
            if limit is not None and start > limit * (1.0 + 1e-9):
                raise InfeasibleSpecError(
                    f"[rate_limits] {key} = {math.degrees(limit):.4g} deg/s is below "
                    f"{what} ({math.degrees(start):.4g} deg/s, from {given}): raise it above "
                    f"{math.degrees(start):.4g} deg/s or change the initial rates",
                    keys=(f"[rate_limits] {key}",),
                )  # fmt: skip
        tumble = float(np.linalg.norm(x0[sl["Om_t"]]))
        limit = cons.body_rate_max_rad_s
        if (limit is not None and TerminalSet(self.spec.terminal.set) is TerminalSet.SYNCHRONISED
                and tumble > limit * (1.0 + 1e-9)):  # fmt: skip
            raise InfeasibleSpecError(
                f"[rate_limits] body_rate_max_deg_s = {math.degrees(limit):.4g} deg/s is below "
                f"the target's tumble ({math.degrees(tumble):.4g} deg/s inertial), which the "
                "chaser must match when docked with [terminal] set = 'synchronised': raise "
                f"it above {math.degrees(tumble):.4g} deg/s or use another terminal set",
                keys=("[rate_limits] body_rate_max_deg_s", "[terminal] set"),
            )

    # ------------------------------------------------------------------ horizon
    def _switch_node(self) -> int:
        """The first node of the final phase: the node-fraction split, or with phases
        the first node of the last phase."""
        if self.spec.phases:
            return int(np.clip(self.N - self.spec.phases[-1].N, 1, max(self.N - 1, 1)))
        f = self.spec.constraints.final_phase_fraction
        return int(np.clip(round((1.0 - f) * self.N), 1, max(self.N - 1, 1)))

    def estimate_horizon(self, x0: Arr | None = None) -> float:
        """Rest-to-rest bang-bang time for the port distance and the attitude change [s].

        ``max(2 sqrt(D / a), 2 sqrt(pi / alpha))`` with ``D`` the initial port distance,
        ``a`` the smallest per-axis thrust acceleration and ``alpha`` the smallest angular
        acceleration; a lower estimate of the time the docking needs (keep-out detour,
        cone and tumble synchronisation come on top).
        """
        act: ActuatorLimits = self.spec.actuators
        x = self.initial_state() if x0 is None else x0
        g = self.model.geometry_function(x=np.asarray(x, dtype=float)[: self.model.nx])
        D = max(float(np.linalg.norm(np.asarray(g["d"]))), 1e-3)
        a = float(np.min(act.thrust_max_N)) / self.spec.chaser.mass_kg
        J = self.spec.chaser.inertia_kgm2
        alpha = float(np.min(act.torque_max_Nm)) / float(np.max(np.linalg.eigvalsh(J)))
        return max(2.0 * math.sqrt(D / a), 2.0 * math.sqrt(math.pi / alpha))

    def _homotopy_horizon(self) -> float:
        hz = self.spec.horizon
        if not hz.is_free:
            return float(hz.fixed_s)  # type: ignore[arg-type]
        if hz.guess_s is not None:
            return hz.guess_s
        T = HOMOTOPY_HORIZON_FACTOR * self.T_estimate
        return float(np.clip(T, hz.lower_s, hz.upper_s))

    # ------------------------------------------------------------------ building
    def _scales(self) -> tuple[Arr, Arr]:
        spec, sl = self.spec, self.model.slices
        sep = max(spec.initial_separation_m, 1.0)
        a = float(np.min(spec.actuators.thrust_max_N)) / spec.chaser.mass_kg
        v_nom = max(math.sqrt(a * sep) / 2.0, 0.01)
        w_nom = max(float(np.linalg.norm(spec.target_state.omega_body_rad_s)), 0.01)
        xs = np.ones(self.model.nx)
        xs[sl["rho"]] = sep / 2.0
        xs[sl["v"]] = v_nom
        xs[sl["Om_c"]] = w_nom
        xs[sl["Om_t"]] = w_nom
        us = np.concatenate([spec.actuators.thrust_max_N, spec.actuators.torque_max_Nm])
        return xs, us

    def _build(self, pinned: bool) -> TranscribedOcp:
        prob = self.declare(pinned, name="docking_homotopy" if pinned else "docking")
        return self.spec.discretisation.transcribe(prob, self.solver, self.lie_attitude(prob))

    def lie_attitude(self, prob: OptimalControlProblem) -> LieAttitude:
        """Where a declaration of this family keeps its attitudes, for ``[discretisation]
        integrator = "rkmk"``: the chaser's and the target's quaternions ``q_c``, ``q_t``
        (RKMK on the product group SO(3) x SO(3), Munthe-Kaas 1998: both stay unit along
        every interval to round-off). Their rates are read off the ODE
        (``2 vec(q* (x) q')``: the rate relative to LVLH that the kinematics integrate)."""
        sl = self.model.slices
        return LieAttitude(prob.ode, "quaternion", (sl["q_c"].start, sl["q_t"].start))

    def declare(self, pinned: bool = False, *, name: str = "docking",
                initial_state: bool = True, terminal: bool = True) -> OptimalControlProblem:
        """The docking OCP of the spec, declared (not transcribed): the module docstring's
        model, limits, path constraints, objective and scaling; the initial state (the
        parameter ``x0``) and the terminal set only when asked (a phase of a multi-phase
        problem takes one or the other: :mod:`ocp.problems.docking.phased`).

        ``pinned``: minimum energy with the horizon pinned to the parameter ``T_pin`` (the
        homotopy's first NLP). The per-node switches ``keep_out_active`` and
        ``cone_active`` default to the node-fraction split of this spec's ``N``.
        """
        spec, model = self.spec, self.model
        act, cons = spec.actuators, spec.constraints
        prob = self._declare_dynamics(name)
        x0 = prob.parameter("x0", prob.nx) if initial_state else None
        on = self._declare_masks(prob)
        ko_on, cone_on = on["keep_out"], on["cone"]
        if x0 is not None:
            prob.set_initial_state(x0)
        T_h = self._homotopy_horizon()
        if pinned:
            hz = spec.horizon
            lo = min(hz.lower_s or T_h, T_h) * 0.01
            hi = max(hz.upper_s or T_h, T_h) * HOMOTOPY_GROWTH**HOMOTOPY_ATTEMPTS * 2.0
            prob.set_free_horizon(lo, hi, T_h)
            T_pin = prob.parameter("T_pin", 1, default=T_h)
            prob.add_terminal_constraint("horizon_pin", prob.T / T_pin - 1.0, 0.0, 0.0)
        else:
            spec.horizon.apply(prob, T_h)
        Fm, Tm = act.thrust_max_N, act.torque_max_Nm
        # the limits enter the expressions as a parameter (numbers, not graph constants):
        # a scenario whose thrust or torque changes keeps its stage functions
        u_max = prob.parameter("actuator_max", 6, default=np.concatenate([Fm, Tm]))
        F_max, tau_max = u_max[0:3], u_max[3:6]
        F = prob.u[0:3]
        tau = self._declare_attitude_actuation(prob, tau_max, pinned)
        if act.thrust_limit is LimitKind.NORM:
            prob.add_path_constraint("thrust_norm", ca.sumsqr(F) / F_max[0] ** 2, ub=1.0)
        if act.torque_limit is LimitKind.NORM:
            prob.add_path_constraint("torque_norm", ca.sumsqr(tau) / tau_max[0] ** 2, ub=1.0)
        geo = model.geometry(prob.x)
        if terminal:
            self._terminal_set(prob, geo)
        for ko in cons.keep_out_zones:
            lvl = keep_out_level(ko, prob.x[model.slices["rho"]], geo["rho_t"], ko.margin_fraction)
            prob.add_path_constraint(ko.group, ko_on * (lvl - 1.0) + (1 - ko_on), lb=0.0)
        if cons.approach_cone is not None:
            cone = cons.approach_cone
            expr = cone_expression(cone, geo["a_t"], geo["d"])
            prob.add_path_constraint("approach_cone", cone_on * expr + (1 - cone_on), lb=0.0)
            if cons.cone_holds_cm:  # the chaser CM from the target port, in the same cone
                d_cm = prob.x[model.slices["rho"]] - geo["P_t"]
                expr_cm = cone_expression(cone, geo["a_t"], d_cm)
                prob.add_path_constraint("approach_cone_cm", cone_on * expr_cm + (1 - cone_on),
                                         lb=0.0)  # fmt: skip
        self._declare_rate_limits(prob, geo, on["rate_limits"])
        if cons.line_of_sight_half_angle_rad is not None:
            # the target port seen from the chaser port, within the half-angle of its axis
            cos_los = math.cos(cons.line_of_sight_half_angle_rad)
            los = ca.dot(geo["a_c"], -geo["d"]) - cos_los * ca.sqrt(
                ca.sumsqr(geo["d"]) + LOS_EPS_M**2)  # fmt: skip
            los_on = on["line_of_sight"]
            prob.add_path_constraint("line_of_sight", los_on * los + (1 - los_on), lb=0.0)
        if cons.attitude_error_max_rad is not None:
            # the chaser port's axis within the limit of the docked direction -a_t
            att = -ca.dot(geo["a_c"], geo["a_t"]) - math.cos(
                cons.attitude_error_max_rad - cons.attitude_error_margin_rad)
            att_on = on["attitude_error"]
            prob.add_path_constraint("attitude_error", att_on * att + (1 - att_on), lb=0.0)
        if cons.plume_half_angle_rad is not None and cons.plume_range_m is not None:
            prob.add_path_constraint("plume", on["plume"] * plume_expression(
                cons.plume_half_angle_rad, cons.plume_range_m, prob.x[model.slices["rho"]],
                quat_to_rot(prob.x[model.slices["q_c"]]), F, float(np.max(Fm))), ub=0.0)
        if "hold" in on:
            self._declare_hold(prob, geo, on)
        obj = spec.objective
        energy = ca.sumsqr(F / F_max) + ca.sumsqr(tau / tau_max)
        if pinned:
            prob.add_lagrange_term("energy", energy)
        else:
            if obj.time_weight > 0.0:
                prob.add_minimum_time("time", weight=obj.time_weight)
            if obj.fuel_weight > 0.0:
                norm = FuelNorm.of(obj.fuel_norm)
                per_axis = norm is FuelNorm.PER_AXIS
                c = Fm if per_axis else np.full(3, float(np.max(Fm)))
                c_expr = F_max if per_axis else ca.mmax(F_max) * ca.DM.ones(3)
                self.fuel_term = add_fuel_term(prob, F, norm, u_scale=1.0, per_axis_scale=c,
                                               weight=obj.fuel_weight, scale_expr=c_expr,
                                               control_slice=slice(0, 3))  # fmt: skip
            if obj.energy_weight > 0.0:
                prob.add_lagrange_term("energy", energy, weight=obj.energy_weight)
        xs, us = self._scales()
        aux_scale = None if pinned or self.fuel_term is None else self.fuel_term.aux_scale
        prob.set_scaling(states=xs, controls=us, aux=aux_scale,
                         time=T_h, cost=T_h)  # fmt: skip
        return prob

    def _declare_rate_limits(self, prob: OptimalControlProblem, geo: dict[str, ca.SX],
                             on: ca.SX | float = 1.0) -> None:  # fmt: skip
        """The angular-speed limits of the spec at every node (of the phases that apply
        them: the mask ``on``): ``|Om_c| <= body_rate_max_rad_s`` (inertial) and
        ``|R_c Om_c - R_t Om_t| <= relative_rate_max_rad_s`` (relative to the target), as
        squared norms over the squared bound (smooth everywhere, 1 on the bound)."""
        cons = self.spec.constraints
        Om_c = prob.x[self.model.slices["Om_c"]]
        for name, expr, limit in (
            ("body_rate", Om_c, cons.body_rate_max_rad_s),
            ("relative_rate", geo["rate_err"], cons.relative_rate_max_rad_s),
        ):  # fmt: skip
            if limit is not None:
                prob.add_path_constraint(name, on * ca.sumsqr(expr) / limit**2, ub=1.0)

    def hold_rate(self, x: ca.SX, geo: dict[str, ca.SX]) -> ca.SX:
        """``d_t' = R_t^T d' - w_t x d_t`` [m/s]: the rate of the port offset ``d_t``
        seen in the rotating target body frame (:class:`~ocp.problems.docking.spec.
        HoldStation`), ``w_t = Om_t - R_t^T w_L`` the target's rate relative to LVLH."""
        s = self.model.split(x)
        Rt = quat_to_rot(s["q_t"])
        w_t = s["Om_t"] - ca.mtimes(Rt.T, self.model._frame_rate(s))
        return ca.mtimes(Rt.T, geo["d_dot"]) - ca.cross(w_t, geo["d_t"])

    def _declare_hold(self, prob: OptimalControlProblem, geo: dict[str, ca.SX],
                      on: dict[str, ca.SX]) -> None:  # fmt: skip
        """``hold_position``: ``|d_t - s|^2 / tol_p^2 <= 1``, ``hold_velocity``:
        ``|d_t'|^2 / tol_v^2 <= 1`` at the hold's nodes (HoldStation)."""
        m, st, tol = on["hold"], on["hold_station"], on["hold_tolerance"]
        prob.add_path_constraint("hold_position",
                                 m * ca.sumsqr(geo["d_t"] - st) / tol[0] ** 2, ub=1.0)
        prob.add_path_constraint("hold_velocity",
                                 m * ca.sumsqr(self.hold_rate(prob.x, geo)) / tol[1] ** 2,
                                 ub=1.0)  # fmt: skip

    def _declare_masks(self, prob: OptimalControlProblem) -> dict[str, Any]:
        """The per-node masks (:mod:`ocp.problems.docking.schedule`). Without phases: the
        node-fraction split's ``keep_out_active`` and ``cone_active`` (the line of sight
        and the attitude-error limit on the cone's nodes, the rate limits and the plume at
        every node); with phases, one mask per group and the hold's station."""
        ko, cone = self.default_switches()
        out: dict[str, Any] = {
            "keep_out": prob.parameter("keep_out_active", 1, per_node=True, default=ko),
            "cone": prob.parameter("cone_active", 1, per_node=True, default=cone),
        }
        if not self.spec.phases:
            out.update(line_of_sight=out["cone"], attitude_error=out["cone"],
                       rate_limits=1.0, plume=1.0)  # fmt: skip
            return out
        masks = node_masks(self.spec.phases)
        for g in ("line_of_sight", "attitude_error", "rate_limits", "plume"):
            out[g] = prob.parameter(f"{g}_active", 1, per_node=True,
                                    default=masks[f"{g}_active"])  # fmt: skip
        if any(p.hold is not None for p in self.spec.phases):
            out["hold"] = prob.parameter("hold_active", 1, per_node=True,
                                         default=masks["hold_active"])  # fmt: skip
            out["hold_station"] = prob.parameter("hold_station", 3, per_node=True,
                                                 default=masks["hold_station"])  # fmt: skip
            out["hold_tolerance"] = prob.parameter("hold_tolerance", 2, per_node=True,
                                                   default=masks["hold_tolerance"])  # fmt: skip
        return out

    def mask_parameters(self, masks: dict[str, Arr]) -> dict[str, Arr]:
        """The entries of a :func:`~ocp.problems.docking.schedule.node_masks` dict that
        this problem's NLPs declare (no hold parameters without a hold)."""
        keep = {"keep_out_active", "cone_active", "line_of_sight_active",
                "attitude_error_active", "rate_limits_active", "plume_active"}  # fmt: skip
        if any(p.hold is not None for p in self.spec.phases):
            keep |= {"hold_active", "hold_station", "hold_tolerance"}
        return {k: v for k, v in masks.items() if k in keep}

    def _declare_dynamics(self, name: str) -> OptimalControlProblem:
        """The OCP with the model's ODE, state and control names (no bounds yet). The
        rigid-body numbers are a parameter, not graph constants: a scenario whose mass or
        inertia values change keeps its stage functions."""
        model = self.model
        prob = OptimalControlProblem(
            model.parametric_ode(), state_names=model.state_names,
            control_names=CONTROL_NAMES, name=name,
        )  # fmt: skip
        bodies = model.body_parameters()
        prob.set_ode_parameter(prob.parameter("rigid_bodies", bodies.size, default=bodies))
        return prob

    def _declare_attitude_actuation(self, prob: OptimalControlProblem, tau_max: ca.SX,
                                    pinned: bool) -> ca.SX:  # fmt: skip
        """The control bounds, and the body torque [N m] (chaser body axes) as an
        expression of the OCP's state and controls: here the ideal torque, controls 3-5,
        bounded per axis. ``tau_max`` is the torque-limit parameter; ``pinned`` marks the
        homotopy NLP."""
        del tau_max, pinned
        act = self.spec.actuators
        u_max = np.concatenate([act.thrust_max_N, act.torque_max_Nm])
        prob.set_control_bounds(-u_max, u_max)
        return prob.u[3:6]

    def _terminal_set(self, prob: OptimalControlProblem, geo: dict[str, ca.SX]) -> None:
        """The terminal groups of the spec's terminal set and envelope (module docstring)."""
        term = self.spec.terminal
        tol, ts = term.tolerances, TerminalSet(term.set)
        box = tol.shape is ToleranceShape.BOX
        Rt = quat_to_rot(prob.x[self.model.slices["q_t"]])

        def envelope(name: str, v: ca.SX, limit: float, scale: float) -> None:
            if limit == 0.0:
                prob.add_terminal_constraint(name, v, 0.0, 0.0, scale=scale)
            elif box:
                prob.add_terminal_constraint(name, ca.mtimes(Rt.T, v) / limit, -1.0, 1.0)
            else:
                prob.add_terminal_constraint(name, ca.sumsqr(v) / limit**2, ub=1.0)

        envelope("port_position", geo["d"], tol.position_m, 0.1)
        envelope("port_velocity", geo["d_dot"], tol.velocity_m_s, 0.01)
        a_c, a_t = geo["a_c"], geo["a_t"]
        if ts is TerminalSet.PORT_AXIS:
            if tol.angle_rad == 0.0:
                e_t = geo["e_t"]
                across = ca.vertcat(ca.dot(a_c, e_t), ca.dot(a_c, ca.cross(a_t, e_t)))
                prob.add_terminal_constraint("docking_axis", across, 0.0, 0.0, scale=0.01)
                prob.add_terminal_constraint("docking_axis_sense", ca.dot(a_c, a_t), ub=0.0)
            else:
                prob.add_terminal_constraint("docking_axis", -ca.dot(a_c, a_t),
                                             lb=math.cos(tol.angle_rad))  # fmt: skip
        elif ts.rank >= TerminalSet.PORT_ROLL.rank:
            s_half = math.sin(tol.angle_rad / 2.0)
            if tol.angle_rad == 0.0:
                prob.add_terminal_constraint("docking_attitude", geo["att_err"], 0.0, 0.0,
                                             scale=0.01)  # fmt: skip
            elif box:
                prob.add_terminal_constraint("docking_attitude", geo["att_err"] / s_half,
                                             -1.0, 1.0)  # fmt: skip
            else:
                prob.add_terminal_constraint("docking_attitude",
                                             ca.sumsqr(geo["att_err"]) / s_half**2, ub=1.0)
        if ts is TerminalSet.SYNCHRONISED:
            envelope("rate_sync", geo["rate_err"], tol.rate_rad_s, 0.01)

    # ------------------------------------------------------------------ parameters
    def default_switches(self) -> tuple[Arr, Arr]:
        """Per-node ``(keep_out_active, cone_active)`` of shape ``(N + 1, 1)`` (0/1): the
        node-fraction split, or the phases' masks."""
        if self.spec.phases:
            m = node_masks(self.spec.phases)
            return m["keep_out_active"], m["cone_active"]
        return self._switches(self.N, self.k_switch)

    def mesh_switch_node(self, fractions: Arr) -> int:
        """The node of a mesh (node fractions of the horizon) nearest the phase switch at
        ``1 - final_phase_fraction`` of the horizon (on a uniform mesh: :attr:`k_switch`)."""
        tau = np.asarray(fractions, dtype=float).reshape(-1)
        N = tau.size - 1
        k = int(np.argmin(np.abs(tau - (1.0 - self.spec.constraints.final_phase_fraction))))
        return int(np.clip(k, 1, max(N - 1, 1)))

    def mesh_phase_intervals(self, fractions: Arr) -> tuple[int, ...]:
        """Each phase's intervals on a mesh (node fractions, ``(N+1,)``) of the single grid
        refined from its uniform one: a phase boundary is the node nearest its uniform
        fraction ``k_i / N`` (a refined mesh keeps every node it splits, so the boundary
        stays a node).

        Raises:
            OcpDefinitionError: a spec without phases, or a mesh on which two boundaries
                fall on one node.
        """
        if not self.spec.phases:
            raise OcpDefinitionError("mesh_phase_intervals: the spec has no phases")
        tau = np.asarray(fractions, dtype=float).reshape(-1)
        off = phase_offsets(self.spec.phases) / self.N
        nodes = [0] + [int(np.argmin(np.abs(tau - f))) for f in off[1:-1]] + [tau.size - 1]
        sizes = tuple(int(b - a) for a, b in zip(nodes[:-1], nodes[1:], strict=True))
        if min(sizes) < 1:
            raise OcpDefinitionError(
                f"mesh_phase_intervals: the mesh of {tau.size - 1} intervals puts two phase "
                f"boundaries on one node (intervals {list(sizes)}); give each phase at least "
                "one interval of the mesh"
            )
        return sizes

    def mesh_parameters(self, x0: Arr, fractions: Arr) -> dict[str, Any]:
        """The parameter dict of a solve from ``x0`` on a mesh (node fractions, ``(N+1,)``):
        the phase switch at :meth:`mesh_switch_node`, or with phases their masks on the
        mesh's phase intervals (:meth:`mesh_phase_intervals`)."""
        if self.spec.phases:
            masks = node_masks(self.spec.phases, self.mesh_phase_intervals(fractions))
            return {"x0": x0, **self.mask_parameters(masks)}
        N = np.asarray(fractions).size - 1
        ko, cone = self._switches(N, self.mesh_switch_node(fractions))
        return {"x0": x0, "keep_out_active": ko, "cone_active": cone}

    @staticmethod
    def _switches(N: int, ks: int) -> tuple[Arr, Arr]:
        k = np.arange(N + 1)
        ko = ((k >= 1) & (k <= ks)).astype(float)
        cone = ((k >= ks) & (k < N)).astype(float)
        return ko.reshape(-1, 1), cone.reshape(-1, 1)

    def initial_state(
        self,
        chaser_state: ChaserInitialState | None = None,
        target_state: TargetInitialState | None = None,
        true_anomaly_rad: float | None = None,
    ) -> Arr:
        """The NLP state vector at ``t = 0`` (spec values where not given)."""
        cs = chaser_state if chaser_state is not None else self.spec.chaser_state
        ts = target_state if target_state is not None else self.spec.target_state
        nu = self.spec.orbit.true_anomaly_rad if true_anomaly_rad is None else true_anomaly_rad
        # rates given relative to LVLH or inertial space, as the state's own (model)
        w_c = self.model.state_rate(cs.q_lvlh_wxyz, cs.omega_body_rad_s, cs.rates_frame, nu)
        w_t = self.model.state_rate(ts.q_lvlh_wxyz, ts.omega_body_rad_s, ts.rates_frame, nu)
        parts = [cs.position_lvlh_m, cs.velocity_lvlh_m_s, cs.q_lvlh_wxyz, w_c,
                 ts.q_lvlh_wxyz, w_t]  # fmt: skip
        if self.model.eccentric:
            parts.append(np.array([nu]))
        return np.concatenate([np.asarray(p, dtype=float).reshape(-1) for p in parts])

    def parameters(self, x0: Arr, T_pin: float | None = None) -> dict[str, Any]:
        """The parameter dict of a solve from ``x0``."""
        ko, cone = self.default_switches()
        out: dict[str, Any] = {"x0": x0, "keep_out_active": ko, "cone_active": cone}
        if T_pin is not None:
            out["T_pin"] = np.array([T_pin])
        return out

    def guess(self, x0: Arr, T: float, roll_rad: float = 0.0) -> InitialGuess:
        """The docking guess of :func:`ocp.problems.guesses.docking_guess` for ``T`` [s]
        (the docked attitude turned by ``roll_rad`` about the target port's axis)."""
        zones = self.spec.constraints.keep_out_zones
        radius = max((z.bounding_radius_m for z in zones), default=None)
        return docking_guess(
            self.model, x0, T, keep_out_radius=radius,
            final_phase_fraction=self.spec.constraints.final_phase_fraction,
            thrust_max=self.spec.actuators.thrust_max_N,
            torque_max=self.spec.actuators.torque_max_Nm, roll_rad=roll_rad,
        )  # fmt: skip

    def _with_fuel_slacks(self, g: InitialGuess) -> InitialGuess:
        """``g`` with fuel slacks consistent with its thrust (a zero Euclidean direction
        is a stationary point of ``F = s d``: :meth:`FuelTerm.aux_guess`)."""
        if self.fuel_term is None or g.controls is None:
            return g
        return InitialGuess(g.t, g.states, g.controls, self.fuel_term.aux_guess(g.controls))

    def _checked(self, res: OcpResult, allow_failure: bool) -> OcpResult:
        if self.fuel_term is not None and res.success and not allow_failure:
            require_fuel_check(self.fuel_term, res)
        return res

    # ------------------------------------------------------------------ solving
    def solve(
        self,
        chaser_state: ChaserInitialState | None = None,
        target_state: TargetInitialState | None = None,
        *,
        x0: Arr | None = None,
        guess: InitialGuess | OcpResult | None = None,
        warm_start: OcpResult | None = None,
        allow_failure: bool = False,
    ) -> OcpResult:
        """Solve from the spec's (or the given) initial states; returns the OcpResult.

        Without ``guess``/``warm_start``: the homotopy of the module docstring (minimum
        energy at a fixed horizon, enlarged on infeasibility, then the requested
        objective). With ``warm_start`` (a previous result of :attr:`nlp`): one warm
        solve of :attr:`nlp` (the NMPC path). All NLPs solved are in :attr:`last_stages`.

        Raises:
            OcpSolveError: if the final solve fails, or its reported fuel differs from the
                fuel of its controls (:func:`ocp.problems.fuel.fuel_check`), and
                ``allow_failure`` is false.
        """
        x = self.initial_state(chaser_state, target_state) if x0 is None else np.asarray(
            x0, dtype=float
        ).reshape(-1)
        nx = self.nlp.problem.nx
        if x.size != nx:
            raise OcpDefinitionError(f"x0: expected {nx} values, got {x.size}")
        if warm_start is not None:
            res = self.nlp.solve(self.parameters(x), warm_start=warm_start,
                                 allow_failure=allow_failure)  # fmt: skip
            self.last_stages = (res,)
            return self._checked(res, allow_failure)
        if guess is not None or self.homotopy_nlp is None:
            g = guess if guess is not None else self._with_fuel_slacks(
                self.guess(x, self._homotopy_horizon()))  # fmt: skip
            res = self.nlp.solve(self.parameters(x), guess=g, allow_failure=allow_failure)
            self.last_stages = (res,)
            return self._checked(res, allow_failure)
        stages: list[OcpResult] = []
        T_h = self._homotopy_horizon()
        stage1: OcpResult | None = None
        for _ in range(HOMOTOPY_ATTEMPTS):
            r = self.homotopy_nlp.solve(self.parameters(x, T_h), guess=self.guess(x, T_h),
                                        allow_failure=True)  # fmt: skip
            stages.append(r)
            if r.success:
                stage1 = r
                break
            T_h *= HOMOTOPY_GROWTH
        if stage1 is None:
            self.last_stages = tuple(stages)
            return stages[-1] if allow_failure else stages[-1].raise_if_failed()
        hz = self.spec.horizon
        if hz.lower_s is not None and hz.upper_s is not None:
            if not hz.lower_s <= stage1.T <= hz.upper_s:
                self.last_stages = tuple(stages)
                raise OcpSolveError(
                    f"the homotopy needed a horizon of {stage1.T:.6g} s, outside the free "
                    f"horizon bounds [{hz.lower_s:g}, {hz.upper_s:g}] s: raise "
                    "Horizon.upper_s or the actuator limits",
                    status="homotopy_horizon", iterations=stage1.iterations,
                    worst_group="horizon_bounds", worst_violation=stage1.T - hz.upper_s,
                )  # fmt: skip
        g1 = self._with_fuel_slacks(stage1.as_guess())
        res = self.nlp.solve(self.parameters(x), guess=g1, allow_failure=allow_failure)
        stages.append(res)
        self.last_stages = tuple(stages)
        return self._checked(res, allow_failure)

    # ------------------------------------------------------------------ verification
    def verify_phases(self, result: OcpResult, phase_intervals: Sequence[int],
                      per_interval: int = 20, *, t_nodes: Arr | None = None
                      ) -> DockingVerification:  # fmt: skip
        """:meth:`verify` of a result whose phases lie on its mesh with
        ``phase_intervals`` intervals each (the phases refined on their own meshes, end to
        end): each phase's constraints checked on the samples of its own intervals."""
        return self._verify(result, per_interval, t_nodes, None, phase_intervals)

    def verify(self, result: OcpResult, per_interval: int = 20, *,
               t_nodes: Arr | None = None, switch_node: int | None = None
               ) -> DockingVerification:  # fmt: skip
        """Re-simulate ``result``'s controls with CVODES and measure every margin.

        The controls (piecewise constant on the NLP's intervals) drive the same ODE from
        the same initial state (``result.X[0]``), output on ``per_interval`` points per
        interval; margins are measured against the TRUE (uninflated / untightened)
        keep-out and cone (see :class:`DockingVerification`). ``t_nodes``: the node times
        [s] of a refined (non-uniform) mesh (:mod:`ocp.problems.docking.refined`);
        ``None``: the uniform grid of ``result``. ``switch_node``: the node where the final
        phase starts when it is not the spec's fraction (a free switch,
        :meth:`ocp.problems.docking.phased.PhasedDocking.single_grid`).
        With phases, each phase's intervals on the mesh of ``t_nodes`` are the spec's ``N``
        when the mesh has their sum, else :meth:`mesh_phase_intervals` (a single grid
        refined; phases refined on their own meshes: :meth:`verify_phases`).
        """
        return self._verify(result, per_interval, t_nodes, switch_node, None)

    def _verify(self, result: OcpResult, per_interval: int, t_nodes: Arr | None,
                switch_node: int | None, phase_intervals: Sequence[int] | None
                ) -> DockingVerification:  # fmt: skip
        spec, model, sl = self.spec, self.model, self.model.slices
        T, N = result.T, result.nlp.N
        t, X, tau_t = self._resimulate(result, per_interval, t_nodes)
        G = model.geometry_function
        geo = [G(x=xk[: model.nx]) for xk in X]

        def col(name: str) -> Arr:
            return np.array([np.asarray(g[name], dtype=float).reshape(-1) for g in geo])

        if t_nodes is None:
            t_nodes, ks = np.linspace(0.0, T, N + 1), self.k_switch
        else:
            ks = self.mesh_switch_node(np.asarray(t_nodes) / T)
        if switch_node is not None:
            ks = int(switch_node)
        sizes = self._phase_intervals(N, t_nodes, T, phase_intervals)
        masks = self._sample_masks(t, np.asarray(t_nodes, dtype=float), ks, sizes)
        in_ko, in_cone = masks["keep_out"], masks["cone"]
        ko_t = np.full(t.size, np.inf)
        cone_t = np.full(t.size, np.inf)
        cons = spec.constraints
        zone_m: dict[str, float] = {}
        for ko in cons.keep_out_zones:
            zt = keep_out_margins(ko, X[:, sl["rho"]], col("rho_t"))
            zone_m[ko.name] = float(np.min(zt[in_ko])) if in_ko.any() else math.inf
            ko_t = np.minimum(ko_t, zt)
        if cons.approach_cone is not None:
            cone_t = cone_distance(cons.approach_cone.half_angle_rad, col("a_t"), col("d"))
        ko_m = min(zone_m.values(), default=math.inf)
        cone_m = (float(np.min(cone_t[in_cone])) if cons.approach_cone is not None
                  and in_cone.any() else math.inf)  # fmt: skip
        if cons.approach_cone is None:
            safety = ko_m  # the keep-out over its phase, between the nodes
        elif not cons.has_keep_out:
            safety = cone_m
        else:
            safety = float(np.min(np.maximum(ko_t, cone_t)))
        act = spec.actuators
        thr = self._limit_margin(result.U[:, 0:3], act.thrust_max_N, LimitKind(act.thrust_limit))
        tq = self._limit_margin(tau_t, act.torque_max_Nm, LimitKind(act.torque_limit))
        gT = geo[-1]
        a_c, a_t = (np.asarray(gT[k], dtype=float).reshape(3) for k in ("a_c", "a_t"))
        e_c, e_t = (np.asarray(gT[k], dtype=float).reshape(3) for k in ("e_c", "e_t"))
        e_cp = e_c - (e_c @ a_t) * a_t
        roll = abs(math.atan2(float(np.cross(e_t, e_cp) @ a_t), float(e_t @ e_cp)))
        if not (spec.chaser_port.has_roll_reference and spec.target_port.has_roll_reference):
            roll = math.nan
        idx = np.arange(N + 1) * per_interval
        dpos = np.max(np.linalg.norm(X[idx, sl["rho"]] - result.X[:, sl["rho"]], axis=1))
        q_sim, q_nlp = X[idx, sl["q_c"]], result.X[:, sl["q_c"]]
        dots = np.abs(np.sum(q_sim * q_nlp, axis=1)) / (
            np.linalg.norm(q_sim, axis=1) * np.linalg.norm(q_nlp, axis=1)
        )
        datt = float(np.max(2.0 * np.arccos(np.clip(dots, -1.0, 1.0))))
        qn = max(float(np.max(np.abs(np.linalg.norm(result.X[:, sl[k]], axis=1) - 1.0)))
                 for k in ("q_c", "q_t"))  # fmt: skip
        return DockingVerification(
            t=t,
            X=X,
            keep_out_margin_m=ko_m,
            cone_margin_m=cone_m,
            safety_margin_m=safety,
            keep_out_margin_t=np.where(in_ko, ko_t, np.inf),
            cone_margin_t=np.where(in_cone, cone_t, np.inf),
            thrust_margin_N=thr,
            torque_margin_Nm=tq,
            terminal_position_error_m=float(np.linalg.norm(np.asarray(gT["d"]))),
            terminal_velocity_error_m_s=float(np.linalg.norm(np.asarray(gT["d_dot"]))),
            terminal_axis_error_rad=_angle(a_c, -a_t),
            terminal_roll_error_rad=roll,
            terminal_rate_error_rad_s=float(np.linalg.norm(np.asarray(gT["rate_err"]))),
            node_position_deviation_m=float(dpos),
            node_attitude_deviation_rad=datt,
            quaternion_norm_error=qn,
            max_body_rate_rad_s=_peak(np.linalg.norm(X[:, sl["Om_c"]], axis=1),
                                      masks["rate_limits"]),
            max_relative_rate_rad_s=_peak(np.linalg.norm(col("rate_err"), axis=1),
                                          masks["rate_limits"]),
            line_of_sight_margin_rad=self._line_of_sight_margin(masks["line_of_sight"], col),
            plume_margin_rad=self._plume_margin(t, X, t_nodes, result.U, masks["plume"]),
            keep_out_margins_m=zone_m,
            attitude_error_margin_rad=self._attitude_error_margin(masks["attitude_error"], col),
            **self._hold_errors(t, np.asarray(t_nodes, dtype=float), X, masks["hold"], col,
                                sizes),
        )

    def _phase_intervals(self, N: int, t_nodes: Arr, T: float,
                         given: Sequence[int] | None) -> tuple[int, ...] | None:  # fmt: skip
        """Each phase's intervals on the mesh of ``t_nodes`` (``None`` without phases)."""
        if not self.spec.phases:
            return None
        if given is not None:
            sizes = tuple(int(n) for n in given)
            if sum(sizes) != N or len(sizes) != len(self.spec.phases):
                raise OcpDefinitionError(
                    f"verify: phase_intervals {list(sizes)} must give each of the "
                    f"{len(self.spec.phases)} phases its intervals, {N} in all (the result's)"
                )
            return sizes
        if N == self.N:
            return tuple(p.N for p in self.spec.phases)
        return self.mesh_phase_intervals(np.asarray(t_nodes, dtype=float) / T)

    def _sample_masks(self, t: Arr, t_nodes: Arr, ks: int,
                      sizes: Sequence[int] | None = None) -> dict[str, Mask]:  # fmt: skip
        """Where each constraint is checked between the nodes: the phases' samples
        (:func:`~ocp.problems.docking.schedule.sample_masks`), or the node-fraction split
        (keep-out up to node ``ks``, cone from it, line of sight and attitude error from
        it up to node ``N - 1``, rates and plume everywhere)."""
        if self.spec.phases:
            return sample_masks(self.spec.phases, t, t_nodes, sizes)
        eps = 1e-9 * float(t_nodes[-1])
        cone = t >= t_nodes[ks] - eps
        late = cone & (t <= t_nodes[-2] + eps)
        every = np.ones(t.size, dtype=bool)
        return {"keep_out": t <= t_nodes[ks] + eps, "cone": cone, "line_of_sight": late,
                "attitude_error": late, "rate_limits": every, "plume": every,
                "hold": np.zeros(t.size, dtype=bool)}  # fmt: skip

    def _attitude_error_margin(self, mask: Mask, col: Any) -> float:
        """``min(limit - angle(a_c, -a_t))`` [rad] over the samples ``mask``."""
        limit = self.spec.constraints.attitude_error_max_rad
        if limit is None or not mask.any():
            return math.inf
        dots = -np.einsum("ki,ki->k", col("a_c"), col("a_t"))
        return float(np.min(limit - np.arccos(np.clip(dots[mask], -1.0, 1.0))))

    def _hold_errors(self, t: Arr, t_nodes: Arr, X: Arr, mask: Mask, col: Any,
                     sizes: Sequence[int] | None = None) -> dict[str, float]:  # fmt: skip
        """The largest hold position and velocity errors on the hold samples ``mask``."""
        if not mask.any():
            return {}
        x = ca.SX.sym("x", self.model.nx)
        geo = self.model.geometry(x)
        rate = ca.Function("hold_rate", [x], [self.hold_rate(x, geo)])
        off = sample_stations(self.spec.phases, t, t_nodes, sizes)[mask]
        d_t = col("d_t")[mask]
        v = np.array([np.asarray(rate(xk[: self.model.nx])).ravel() for xk in X[mask]])
        return {"hold_position_error_m": float(np.max(np.linalg.norm(d_t - off, axis=1))),
                "hold_velocity_error_m_s": float(np.max(np.linalg.norm(v, axis=1)))}

    def _plume_margin(self, t: Arr, X: Arr, t_nodes: Arr, U: Arr, mask: Mask) -> float:
        """``min(angle(-R_c F, -rho) - half_angle)`` [rad] on the samples ``mask`` within
        the plume range with the thrust on (the interval's held ``F``)."""
        cons, sl = self.spec.constraints, self.model.slices
        half, rng = cons.plume_half_angle_rad, cons.plume_range_m
        if half is None or rng is None:
            return math.inf
        k = np.clip(np.searchsorted(t_nodes, t, side="right") - 1, 0, U.shape[0] - 1)
        F = U[k, 0:3]
        rho = X[:, sl["rho"]]
        q = X[:, sl["q_c"]]
        R = batched_quat_to_rot(q / np.linalg.norm(q, axis=1)[:, None])
        e = -np.einsum("kij,kj->ki", R, F)
        r, f = np.linalg.norm(rho, axis=1), np.linalg.norm(e, axis=1)
        on = mask & (r <= rng) & (f > 1e-9 * float(np.max(self.spec.actuators.thrust_max_N)))
        if not on.any():
            return math.inf
        cosang = -np.einsum("ki,ki->k", e[on], rho[on]) / (f[on] * r[on])
        return float(np.min(np.arccos(np.clip(cosang, -1.0, 1.0)) - half))

    def _line_of_sight_margin(self, mask: Mask, col: Any) -> float:
        """``min(half_angle - angle(a_c, -d))`` [rad] over the samples ``mask`` (the final
        phase up to node ``N - 1``, the last node the constraint holds at; at ``T`` the
        ports meet)."""
        half = self.spec.constraints.line_of_sight_half_angle_rad
        if half is None:
            return math.inf
        d, a_c = col("d"), col("a_c")
        norm = np.maximum(np.linalg.norm(d, axis=1), 1e-300)
        angle = np.arccos(np.clip(-np.einsum("ki,ki->k", a_c, d) / norm, -1.0, 1.0))
        return float(np.min(half - angle[mask])) if mask.any() else math.inf

    def _resimulate(self, result: OcpResult, per_interval: int, t_nodes: Arr | None = None
                    ) -> tuple[Arr, Arr, Arr]:  # fmt: skip
        """``(t, X, tau)``: the CVODES re-simulation of ``result``'s controls on the refined
        grid (nodes at ``t_nodes`` [s] of a non-uniform mesh, or uniform) and the body
        torque [N m] it applies there (rows of ``tau``: the held ideal torque)."""
        t, X, Uf = resimulate(self.ode, result.X[0], result.T, result.U,
                              per_interval=per_interval, t_nodes=t_nodes)  # fmt: skip
        return t, X, Uf[:, 3:6]

    def body_torque(self, X: Arr, U: Arr) -> Arr:
        """The body torque [N m] (chaser body axes) at states ``X (n, nx)`` with controls
        ``U (n, nu)``: the ideal torque, controls 3-5 (what a reference's moment is)."""
        del X
        return np.asarray(U, dtype=float)[:, 3:6]

    @staticmethod
    def _limit_margin(U: Arr, limit: Arr, kind: LimitKind) -> float:
        if kind is LimitKind.NORM:
            return float(limit[0] - np.max(np.linalg.norm(U, axis=1)))
        return float(np.min(limit - np.abs(U)))


__all__ = [
    "DockingProblem",
    "DockingVerification",
    "cone_distance",
    "cone_expression",
    "docking_model",
    "keep_out_level",
]
