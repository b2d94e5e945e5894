"""Stage functions of the docking NMPC: one interval of the receding-horizon OCP.

The docking NMPC (:mod:`ocp.problems.docking.nmpc`) is built from the pieces of one stage ``k`` of a
multiple-shooting transcription (Bock & Plitt 1984) on a uniform grid of ``N`` intervals of
length ``h`` (the controller's sample period):

* the chaser state ``x_k`` (13) = ``[rho, v, q_c, Om_c]`` of
  :class:`~ocp.problems.docking.model.DockingModel` (LVLH of the target; quaternion chaser
  body -> LVLH; inertial body rates);
* the stage control ``u_k = [F (3) N, tau (3) N m, s (n_s)]``: body-fixed thrust and torque
  held over the interval, and one slack per soft constraint (keep-out, approach cone);
* per-node parameters ``p_k`` (:data:`PER_NODE_LAYOUT`): the target's predicted attitude and
  rate, the goal standoff ``s_goal`` [m] of the chaser port along the target port axis and
  its rate [m/s], and the 0/1 switches of the keep-out and of the cone at that node.

The target is uncontrolled and its tumble does not depend on the chaser, so it is not a
decision variable: :attr:`StageFunctions.target_prediction` propagates the measured target
state over the horizon once per sample (RK4, ``target_substeps`` steps per interval) and the
result enters the NLP as per-node parameters. The QP of a real-time iteration then has
13 states per stage instead of 20 (the Riccati recursion costs ``(nx + nu)^3`` per stage).

Stage ``k`` returns

* ``x_next = F(x_k, F_k, tau_k)``: RK4 (``n_substeps`` steps) of the chaser part of
  :meth:`DockingModel.ode` (the dynamics of the chaser do not depend on the target);
* ``c_k`` (>= 0): the soft constraints at node ``k + 1``, evaluated on ``x_next`` so that
  every node ``1 .. N`` is constrained with the slack of the interval that leads to it
  (stage structure kept: ``c_k`` depends on ``x_k, u_k`` only)::

      keep-out:  on * (level(rho) - 1) + (1 - on) + s_ko    >= 0
      cone:      on * cone(a_t, d + delta a_t) / 1 m + (1 - on) + s_cone >= 0

  with ``level`` = :func:`ocp.problems.docking.keep_out_level` (>= 1 outside the inflated
  ellipsoid) and ``cone`` = :func:`ocp.problems.docking.cone_expression` evaluated with its
  apex moved ``delta`` = ``cone_apex_offset_m`` behind the target port (so that the docking
  point ``d = 0`` itself is strictly inside and can be regulated to); plus ``|F|^2 / F_max^2
  <= 1`` for a norm thrust limit (hard: it involves the control only);
* the least-squares residual ``r_k`` (cost ``1/2 |r_k|^2``)::

      r_k = [sqrt(w_p) h(e_p) e_p, sqrt(w_v) e_v, sqrt(w_a) att_err, sqrt(w_w) rate_err,
             sqrt(w_F) F / F_max, sqrt(w_tau) tau / tau_max, sqrt(w_s2) s]

  with the port error in the TARGET BODY frame ``e_p = R_t^T d - s_goal a_t`` [m] (``d =
  P_c - P_t``, ``a_t`` the target port axis in target axes), its rate seen from the target
  ``e_v = R_t^T d' - w_t x (R_t^T d) - s_goal' a_t`` [m/s] (``w_t`` the target's rate w.r.t.
  LVLH), the docking attitude error (vector part of ``q*^-1 q_t^-1 q_c``) and the rate error
  ``R_c Om_c - R_t Om_t`` [rad/s] (:meth:`DockingModel.geometry`);
* the exact L1 penalty ``l_k = rho_ko s_ko + rho_cone s_cone`` (linear in the slacks).

The terminal residual ``r_N`` has the first four blocks with the terminal weights.

None of this is a hand-written NLP: :func:`declare_problem` poses the controller as an
:class:`~ocp.problem.OptimalControlProblem` (least-squares tracking and terminal terms, the
keep-out and the cone as soft path constraints, the norm limits as path rows) and the
engine derives the stage above from it (:func:`ocp.rhc.declared.receding_horizon_stages`:
rectangle rule, ``h`` = 1 s makes the weights per sample; state rows at the interval's end
node).
All weights are one global NLP parameter vector (:class:`NmpcWeights`), so they can be
re-tuned between solves without rebuilding.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import casadi as ca
import numpy as np

from dynamics.hints import Arr
from dynamics.integrators import rk_integrator
from dynamics.layout import Layout, layout_slices
from dynamics.quaternion import quat_to_rot
from ocp.errors import OcpDefinitionError
from ocp.problem import OptimalControlProblem
from ocp.problems.docking.model import STATE_LAYOUT, DockingModel
from ocp.problems.docking.problem import cone_expression, keep_out_level
from ocp.problems.docking.spec import ActuatorLimits, LimitKind, PathConstraints
from ocp.rhc.declared import RecedingHorizonStages, receding_horizon_stages


def _span(slices: dict[str, slice], first: str, last: str) -> slice:
    """The slice from block ``first`` to block ``last`` (inclusive) of a layout."""
    return slice(slices[first].start, slices[last].stop)


#: Slices of the blocks of the :class:`DockingModel` state (circular orbit).
MODEL_STATE = layout_slices(STATE_LAYOUT)
#: The chaser state ``x_k`` of the NLP: the blocks ``rho, v, q_c, Om_c`` of the model state.
CHASER_LAYOUT: Layout = tuple(b for b in STATE_LAYOUT if b[0] in ("rho", "v", "q_c", "Om_c"))
#: The target state ``[q_t, Om_t]``, predicted outside the NLP.
TARGET_LAYOUT: Layout = tuple(b for b in STATE_LAYOUT if b[0] in ("q_t", "Om_t"))
#: Slices of the chaser blocks in ``x_k``; of the target blocks in ``[q_t, Om_t]``.
CHASER_STATE = layout_slices(CHASER_LAYOUT)
TARGET_STATE = layout_slices(TARGET_LAYOUT)
#: The chaser and the target parts of the DockingModel state.
CHASER_SLICE = _span(MODEL_STATE, "rho", "Om_c")
TARGET_SLICE = _span(MODEL_STATE, "q_t", "Om_t")
#: Number of chaser states (``rho, v, q_c, Om_c``).
NX = sum(n for _, n in CHASER_LAYOUT)
#: Number of target states (``q_t, Om_t``).
NXT = sum(n for _, n in TARGET_LAYOUT)
#: Size of the full DockingModel state.
NX_MODEL = sum(n for _, n in STATE_LAYOUT)

#: (name, size) of the physical stage control (body axes); the slacks follow it in ``u_k``.
CONTROL_LAYOUT: Layout = (("F", 3), ("tau", 3))
CONTROL = layout_slices(CONTROL_LAYOUT)
#: Number of physical controls (``F, tau``).
NU_PHYS = sum(n for _, n in CONTROL_LAYOUT)

#: (name, size) of the per-node parameter column ``p_k``.
PER_NODE_LAYOUT: Layout = (
    ("q_t", 4), ("Om_t", 3), ("standoff", 1), ("standoff_rate", 1),
    ("keep_out_active", 1), ("cone_active", 1),
)  # fmt: skip
NODE = layout_slices(PER_NODE_LAYOUT)
#: The target prediction ``[q_t, Om_t]`` inside ``p_k``; the goal rows after it.
NODE_TARGET = _span(NODE, "q_t", "Om_t")
NODE_GOAL = _span(NODE, "standoff", "cone_active")
#: Length of ``p_k``.
N_PER_NODE = sum(n for _, n in PER_NODE_LAYOUT)


def model_state(xc: ca.SX, xt: ca.SX) -> ca.SX:
    """The DockingModel state (circular orbit) from its chaser and target parts."""
    x = ca.SX.zeros(NX_MODEL)
    x[CHASER_SLICE] = xc
    x[TARGET_SLICE] = xt
    return x


class WeightVector:
    """A frozen dataclass of non-negative weights fed to an NLP as one parameter vector:
    each field is checked finite and >= 0 (one-line error naming it) and stored as float."""

    def __post_init__(self) -> None:
        for f in fields(self):  # type: ignore[arg-type]
            v = float(getattr(self, f.name))
            if not math.isfinite(v) or v < 0.0:
                raise OcpDefinitionError(
                    f"{type(self).__name__}.{f.name} = {getattr(self, f.name)!r} is invalid: "
                    "it must be finite and >= 0"
                )
            object.__setattr__(self, f.name, v)

    def vector(self) -> Arr:
        """The weights in field order (the NLP parameter)."""
        values = [float(getattr(self, f.name)) for f in fields(self)]  # type: ignore[arg-type]
        return np.array(values, dtype=float)

    @classmethod
    def size(cls) -> int:
        """Number of weights."""
        return len(fields(cls))  # type: ignore[arg-type]


@dataclass(frozen=True)
class NmpcWeights(WeightVector):
    """Weights of the NMPC's least-squares cost (module docstring); all >= 0.

    Units: ``position`` per m^2 of port error, ``velocity`` per (m/s)^2, ``attitude`` per
    unit of the quaternion vector part squared (``~ (angle / 2)^2``), ``rate`` per
    (rad/s)^2; ``position_huber_m`` = ``L`` makes the stage position cost pseudo-Huber,
    ``w_p |e|^2 L / sqrt(L^2 + |e|^2)`` (quadratic within ``L``, linear beyond: far from the
    goal the plan cruises at a bounded speed instead of saturating the thrusters; 0 turns
    it off), ``thrust`` / ``torque`` per unit of the normalised control squared. The
    ``terminal_*`` weights act on node ``N``. ``keep_out_l1`` / ``cone_l1`` are the exact
    penalties on the slacks (they must exceed the constraint multipliers for the soft
    constraint to hold exactly when it can), ``*_l2`` small quadratic terms that keep the
    QP's Hessian positive definite in the slacks. ``thrust_feedforward`` = ``b`` makes the
    thrust term penalise ``F - b F_sync`` instead of ``F``: ``F_sync`` is the body-fixed
    thrust that keeps the chaser's centre of mass fixed in the target's body frame where it
    is (:func:`synchronised_thrust`), so holding or closing in on a tumbling port is not
    pulled off its goal by the effort term (1: the full feed-forward; 0: off).
    ``propellant`` prices the per-axis propellant ``int sum_i |F_i| / F_max,i dt`` (an
    exact L1 term, only in an NMPC built with ``NmpcConfig.propellant_l1``): with body-fixed
    thrusters on each axis the propellant mass flow is ``sum_i |F_i| / (I_sp g_0)``.
    """

    position: float = 1.0
    position_huber_m: float = 5.0
    velocity: float = 20.0
    attitude: float = 20.0
    rate: float = 200.0
    thrust: float = 0.5
    torque: float = 0.5
    terminal_position: float = 20.0
    terminal_velocity: float = 200.0
    terminal_attitude: float = 200.0
    terminal_rate: float = 2000.0
    keep_out_l1: float = 1.0e3
    keep_out_l2: float = 1.0e2
    cone_l1: float = 1.0e3
    cone_l2: float = 1.0e2
    thrust_feedforward: float = 0.0
    propellant: float = 0.0


_W = {f.name: i for i, f in enumerate(fields(NmpcWeights))}


@dataclass(frozen=True, eq=False)
class StageFunctions(RecedingHorizonStages):
    """The stage functions of the docking NMPC: the engine's
    :class:`~ocp.rhc.declared.RecedingHorizonStages` of its declared problem
    (:func:`declare_problem`), with what the docking controller adds around the NLP.

    Attributes:
        chaser_step: ``chaser_step(x, u) -> x_next`` (the RK map alone, for shifting; the
            chaser dynamics take no parameter).
        target_prediction: ``target_prediction(xt0) -> XT (7, N + 1)`` of the target state
            ``[q_t, Om_t]`` on the nodes.
        margins: ``margins(x, p) -> (keep_out_m, cone_m)`` at a node: radial distance of the
            chaser CM outside the TRUE keep-out zone [m] and signed distance of the chaser
            port inside the TRUE approach cone [m] (``+inf`` without the constraint).
        scaled_target_prediction: ``(xt0, inertia_scale) -> XT (7, N + 1)``: the same
            prediction with the target's inertia ``D J_t D``, ``D = diag(sqrt(s))`` (``s``
            (3) > 0 scales the principal moments of the model's ``J_t``, e.g. to an
            estimate of its ratios; :func:`_scaled_target_ode`). ``target_prediction`` is
            it at ``s = (1, 1, 1)``.
    """

    chaser_step: ca.Function
    target_prediction: ca.Function
    margins: ca.Function
    scaled_target_prediction: ca.Function


def _chaser_ode(model: DockingModel) -> ca.Function:
    """The chaser part of ``model.ode()`` (checked independent of the target state)."""
    ode = model.ode()
    xc = ca.SX.sym("x", NX)
    xt = ca.SX.sym("xt", NXT)
    u = ca.SX.sym("u", NU_PHYS)
    xdot = ode(model_state(xc, xt), u, ca.SX(0, 1))
    xd = xdot[CHASER_SLICE]
    if ca.depends_on(xd, xt):
        raise OcpDefinitionError(
            "the chaser dynamics of this DockingModel depend on the target state; the NMPC "
            "predicts the target outside the NLP and needs them decoupled"
        )
    return ca.Function("chaser_ode", [xc, u, ca.SX(0, 1)], [xd], ["x", "u", "p"], ["xdot"])


def _target_ode(model: DockingModel) -> ca.Function:
    ode = model.ode()
    xc = ca.SX.sym("x", NX)
    xt = ca.SX.sym("x", NXT)
    xdot = ode(model_state(xc, xt), ca.SX.zeros(NU_PHYS), ca.SX(0, 1))[TARGET_SLICE]
    xdot = ca.substitute(xdot, xc, ca.SX.zeros(NX))
    return ca.Function("target_ode", [xt, ca.SX(0, 1), ca.SX(0, 1)], [xdot],
                       ["x", "u", "p"], ["xdot"])  # fmt: skip


def _scaled_target_ode(model: DockingModel) -> ca.Function:
    """``target_ode(x, u, p) -> xdot`` of ``[q_t, Om_t]`` with ``p = s`` (3): the model's
    target dynamics (torque-free Euler equations, thesis eq. 6, plus its gravity-gradient
    moment when the model has it) for the inertia ``J = D J_t D``, ``J^-1 = D^-1 J_t^-1
    D^-1``, ``D = diag(sqrt(s))``, through :meth:`DockingModel.parametric_ode` (whose ``p``
    holds the nonzeros of ``J_t`` and ``J_t^-1`` after the chaser's numbers). A torque-free
    motion depends on the ratios of the principal moments only; ``s = 1`` is the model's."""
    ode = model.parametric_ode()
    p_num = model.body_parameters()
    s = ca.SX.sym("inertia_scale", 3)
    d = ca.sqrt(s)

    def nonzeros(M: Arr) -> list[tuple[int, int]]:  # column-major, as p holds them
        cols, rows = np.nonzero(np.asarray(M, dtype=float).T != 0.0)
        return [(int(i), int(j)) for i, j in zip(rows, cols, strict=True)]

    off = 1 + len(nonzeros(model.chaser.inertia_kgm2)) + len(
        nonzeros(model.chaser.inertia_inv))
    p = ca.SX(ca.DM(p_num))
    for M, power in ((model.target.inertia_kgm2, 1), (model.target.inertia_inv, -1)):
        for i, j in nonzeros(M):  # entry (i, j) of D J D is d_i d_j J_ij
            p[off] = p_num[off] * (d[i] * d[j]) ** power
            off += 1
    xc = ca.SX.sym("x", NX)
    xt = ca.SX.sym("x", NXT)
    xdot = ode(model_state(xc, xt), ca.SX.zeros(NU_PHYS), p)[TARGET_SLICE]
    xdot = ca.substitute(xdot, xc, ca.SX.zeros(NX))
    return ca.Function("target_ode_scaled", [xt, ca.SX(0, 1), s], [xdot],
                       ["x", "u", "p"], ["xdot"])  # fmt: skip


def declare_problem(
    model: DockingModel,
    actuators: ActuatorLimits,
    constraints: PathConstraints,
    cone_apex_offset_m: float,
    propellant_l1: bool = False,
    corridor_half_angle_rad: float | None = None,
) -> OptimalControlProblem:
    """The docking NMPC as an :class:`~ocp.problem.OptimalControlProblem` (module docstring):
    chaser state and ``[F, tau]`` controls, the weights as one global parameter, the
    per-node parameters of :data:`PER_NODE_LAYOUT`, the least-squares tracking and terminal
    terms, the keep-out and the cone as soft constraints and the norm limits as hard rows.
    ``propellant_l1`` adds the per-axis propellant term (:class:`NmpcWeights`): auxiliary
    controls ``p_i >= |F_i| / F_max,i`` (the rows ``+-F_i / F_max,i - p_i <= 0``) priced
    linearly, after the soft-constraint slacks in ``u``. ``corridor_half_angle_rad`` adds
    the chaser CM's corridor as a soft constraint at the cone's nodes (with the cone's
    penalties): ``sin(th) (a_t . r) - cos(th) |r - (a_t . r) a_t| >= 0`` [m] with ``r``
    the CM from the target port in target axes (the side distance smoothed by 1 cm,
    so the row is differentiable on the axis).

    Raises:
        OcpDefinitionError: an eccentric orbit, or chaser dynamics that depend on the target.
    """
    if model.eccentric:
        raise OcpDefinitionError(
            f"the docking NMPC supports circular target orbits only (eccentricity "
            f"{model.eccentricity:g}); use a circular DockingModel"
        )
    ko, cone = constraints.keep_out, constraints.approach_cone
    Fm = np.asarray(actuators.thrust_max_N, dtype=float)
    Tm = np.asarray(actuators.torque_max_Nm, dtype=float)
    prob = OptimalControlProblem(
        _chaser_ode(model), name="nmpc",
        state_names=tuple(f"{b}{i}" for b, n in CHASER_LAYOUT for i in range(n)),
        control_names=("Fx", "Fy", "Fz", "tau_x", "tau_y", "tau_z"),
    )  # fmt: skip
    prob.set_control_bounds(np.concatenate([-Fm, -Tm]), np.concatenate([Fm, Tm]))
    w = prob.parameter("weights", NmpcWeights.size())
    pk = ca.vertcat(*[prob.parameter(nm, n, per_node=True) for nm, n in PER_NODE_LAYOUT])
    x, F, tau = prob.x, prob.u[CONTROL["F"]], prob.u[CONTROL["tau"]]
    geo = model.geometry(model_state(x, pk[NODE_TARGET]))
    a_t_body = ca.DM(model.target_port[1])
    Rt = quat_to_rot(pk[NODE["q_t"]])
    w_t = pk[NODE["Om_t"]] - ca.mtimes(Rt.T, ca.vertcat(0, 0, model.mean_motion))
    d_t = geo["d_t"]
    e_p = d_t - pk[NODE["standoff"]] * a_t_body
    e_v = (ca.mtimes(Rt.T, geo["d_dot"]) - ca.cross(w_t, d_t)
           - pk[NODE["standoff_rate"]] * a_t_body)  # fmt: skip
    e_a, e_w = geo["att_err"], geo["rate_err"]

    def sq(name: str) -> ca.SX:
        return ca.sqrt(w[_W[name]])

    F_ref = w[_W["thrust_feedforward"]] * synchronised_thrust(model, x, pk[NODE_TARGET])
    L = w[_W["position_huber_m"]]
    huber = ca.if_else(L > 0, ca.sqrt(L) / (L**2 + ca.sumsqr(e_p)) ** 0.25, 1.0)
    prob.add_least_squares_term("tracking", ca.vertcat(
        sq("position") * huber * e_p, sq("velocity") * e_v, sq("attitude") * e_a,
        sq("rate") * e_w, sq("thrust") * (F - F_ref) / ca.DM(Fm), sq("torque") * tau / ca.DM(Tm)))
    if ko is not None:
        lvl = keep_out_level(ko, x[CHASER_STATE["rho"]], geo["rho_t"], ko.margin_fraction)
        on = pk[NODE["keep_out_active"]]
        prob.add_soft_path_constraint("keep_out", on * (lvl - 1.0) + (1.0 - on), lb=0.0,
                                      l1=w[_W["keep_out_l1"]], l2=w[_W["keep_out_l2"]])
    if cone is not None:
        on = pk[NODE["cone_active"]]
        d_shift = geo["d"] + cone_apex_offset_m * geo["a_t"]
        prob.add_soft_path_constraint(
            "approach_cone", on * cone_expression(cone, geo["a_t"], d_shift) + (1.0 - on),
            lb=0.0, l1=w[_W["cone_l1"]], l2=w[_W["cone_l2"]])  # fmt: skip
    if corridor_half_angle_rad is not None:
        th = float(corridor_half_angle_rad)
        on = pk[NODE["cone_active"]]
        r = geo["rho_t"] - ca.DM(model.target_port[0])
        along = ca.dot(a_t_body, r)
        side = ca.sqrt(ca.sumsqr(r - along * a_t_body) + 1e-4)
        prob.add_soft_path_constraint(
            "corridor", on * (math.sin(th) * along - math.cos(th) * side) + (1.0 - on),
            lb=0.0, l1=w[_W["cone_l1"]], l2=w[_W["cone_l2"]])  # fmt: skip
    if propellant_l1:
        pf = prob.auxiliary_control("propellant_rate", 3, lb=0.0, ub=1.0)
        prob.add_path_constraint("propellant_pos", F / ca.DM(Fm) - pf, ub=0.0)
        prob.add_path_constraint("propellant_neg", -F / ca.DM(Fm) - pf, ub=0.0)
        prob.add_lagrange_term("propellant", w[_W["propellant"]] * ca.sum1(pf))
    if actuators.thrust_limit is LimitKind.NORM:
        prob.add_path_constraint("thrust_norm", ca.sumsqr(F) / Fm[0] ** 2, ub=1.0)
    if actuators.torque_limit is LimitKind.NORM:
        prob.add_path_constraint("torque_norm", ca.sumsqr(tau) / Tm[0] ** 2, ub=1.0)
    prob.add_least_squares_terminal_term("terminal", ca.vertcat(
        sq("terminal_position") * e_p, sq("terminal_velocity") * e_v,
        sq("terminal_attitude") * e_a, sq("terminal_rate") * e_w))
    return prob


def synchronised_thrust(model: DockingModel, x: ca.SX, xt: ca.SX) -> ca.SX:
    """The body-fixed thrust [N] that keeps the chaser's centre of mass at a fixed point of
    the target's body frame: at ``c = R_t^T rho`` (where it is now), moving with the target.

    With ``w`` the target's rate relative to LVLH (target axes) the point ``r = R_t c``
    moves at ``r' = R_t (w x c)`` and accelerates at ``r'' = R_t (w' x c + w x (w x c))``
    as seen in LVLH; ``w' = Om_t' + w x (R_t^T w_L)`` with ``Om_t'`` from the target's
    torque-free Euler equations. The thrust supplies what the free relative motion at
    ``(r, r')`` does not: ``F = m R_c^T (r'' - a_free(r, r'))`` (chaser mass ``m``,
    ``a_free`` the model's translational dynamics without thrust).

    Args:
        x: chaser state ``[rho, v, q_c, Om_c]``; xt: target state ``[q_t, Om_t]``.
    """
    mass = model.chaser.mass_kg
    if mass is None:
        raise OcpDefinitionError("the synchronised thrust needs the chaser's mass_kg")
    Rt = quat_to_rot(xt[TARGET_STATE["q_t"]])
    w_L = ca.vertcat(0, 0, model.mean_motion)
    w_t = xt[TARGET_STATE["Om_t"]] - ca.mtimes(Rt.T, w_L)
    Om_dot = _target_ode(model)(xt, ca.SX(0, 1), ca.SX(0, 1))[TARGET_STATE["Om_t"]]
    w_dot = Om_dot + ca.cross(w_t, ca.mtimes(Rt.T, w_L))
    c = ca.mtimes(Rt.T, x[CHASER_STATE["rho"]])
    v_sync = ca.mtimes(Rt, ca.cross(w_t, c))
    a_sync = ca.mtimes(Rt, ca.cross(w_dot, c) + ca.cross(w_t, ca.cross(w_t, c)))
    x_sync = ca.vertcat(x[CHASER_STATE["rho"]], v_sync, x[CHASER_STATE["q_c"]],
                        x[CHASER_STATE["Om_c"]])  # fmt: skip
    a_free = _chaser_ode(model)(x_sync, ca.SX.zeros(NU_PHYS), ca.SX(0, 1))[CHASER_STATE["v"]]
    Rc = quat_to_rot(x[CHASER_STATE["q_c"]])
    return float(mass) * ca.mtimes(Rc.T, a_sync - a_free)


def build_stage_functions(
    model: DockingModel,
    actuators: ActuatorLimits,
    constraints: PathConstraints,
    N: int,
    dt: float,
    n_substeps: int,
    target_substeps: int,
    cone_apex_offset_m: float,
    propellant_l1: bool = False,
    corridor_half_angle_rad: float | None = None,
) -> StageFunctions:
    """The engine's stages of :func:`declare_problem` (:mod:`ocp.rhc.declared`), with the
    shift, target-prediction and margin functions.

    Raises:
        OcpDefinitionError: see :func:`declare_problem`.
    """
    prob = declare_problem(model, actuators, constraints, cone_apex_offset_m, propellant_l1,
                           corridor_half_angle_rad)  # fmt: skip
    stages = receding_horizon_stages(prob, int(N), float(dt), int(n_substeps))
    x = ca.SX.sym("x", NX)
    uu = ca.SX.sym("uphys", NU_PHYS)
    chaser_step = ca.Function("nmpc_shift", [x, uu],
                              [stages.step(x, uu, ca.DM.zeros(stages.n_node),
                                           ca.DM.zeros(stages.n_global))],
                              ["x", "u"], ["x_next"])  # fmt: skip

    # target prediction: RK4 with target_substeps per interval, accumulated over N, for a
    # target inertia scale s (the model's inertia at s = 1)
    tstep = rk_integrator("target_rk4", _scaled_target_ode(model), float(dt),
                          int(target_substeps))  # fmt: skip
    xt = ca.SX.sym("xt", NXT)
    s = ca.SX.sym("inertia_scale", 3)
    xt_next = tstep(x0=xt, u=ca.SX(0, 1), p=s)["xf"]
    q_next = xt_next[TARGET_STATE["q_t"]]
    xt_next[TARGET_STATE["q_t"]] = q_next / ca.norm_2(q_next)
    tstep_fn = ca.Function("target_step", [xt, s], [xt_next])
    acc = tstep_fn.mapaccum("target_accum", int(N))
    xt0 = ca.MX.sym("xt0", NXT)
    s0 = ca.MX.sym("inertia_scale", 3)
    scaled = ca.Function("scaled_target_prediction", [xt0, s0],
                         [ca.horzcat(xt0, acc(xt0, ca.repmat(s0, 1, int(N))))],
                         ["xt0", "inertia_scale"], ["XT"])  # fmt: skip
    target_prediction = ca.Function("target_prediction", [xt0], [scaled(xt0, ca.DM.ones(3))],
                                    ["xt0"], ["XT"])  # fmt: skip
    fields_ = {f.name: getattr(stages, f.name) for f in fields(RecedingHorizonStages)}
    return StageFunctions(**fields_, chaser_step=chaser_step,
                          target_prediction=target_prediction,
                          margins=_margins(model, constraints),
                          scaled_target_prediction=scaled)  # fmt: skip


def _margins(model: DockingModel, constraints: PathConstraints) -> ca.Function:
    """Margins to the TRUE (uninflated, untightened) zone and cone, for the statistics."""
    ko, cone = constraints.keep_out, constraints.approach_cone
    x = ca.SX.sym("x", NX)
    p = ca.SX.sym("p", N_PER_NODE)
    geo = model.geometry(model_state(x, p[NODE_TARGET]))
    inf = ca.SX(ca.DM(math.inf))
    ko_m: ca.SX
    cone_m: ca.SX
    if ko is not None:
        lvl_true = keep_out_level(ko, x[CHASER_STATE["rho"]], geo["rho_t"], 0.0)
        ko_m = (ca.sqrt(lvl_true) - 1.0) * float(np.min(ko.semi_axes_m))
    else:
        ko_m = inf
    if cone is not None:
        a_t, d = geo["a_t"], geo["d"]
        ad = ca.dot(a_t, d)
        perp = ca.norm_2(d - ad * a_t)
        th = cone.half_angle_rad
        cone_m = math.sin(th) * ad - math.cos(th) * perp
    else:
        cone_m = inf
    return ca.Function("nmpc_margins", [x, p], [ko_m, cone_m], ["x", "p"],
                       ["keep_out_m", "cone_m"])  # fmt: skip


__all__ = [
    "CHASER_STATE",
    "WeightVector",
    "CHASER_LAYOUT",
    "CHASER_SLICE",
    "CONTROL",
    "CONTROL_LAYOUT",
    "MODEL_STATE",
    "NODE",
    "NODE_GOAL",
    "NODE_TARGET",
    "N_PER_NODE",
    "NX",
    "NXT",
    "NX_MODEL",
    "NU_PHYS",
    "PER_NODE_LAYOUT",
    "TARGET_STATE",
    "TARGET_LAYOUT",
    "TARGET_SLICE",
    "model_state",
    "NmpcWeights",
    "StageFunctions",
    "build_stage_functions",
    "declare_problem",
    "synchronised_thrust",
]
