"""Phases of a docking approach for the NMPC: hold point, glide slope, docking point.

The receding-horizon NMPC (:mod:`ocp.problems.docking.nmpc`) tracks a time-varying goal: the
chaser port at ``s_goal(t)`` along the rotating target port axis
(:class:`~ocp.problems.docking.nmpc_types.NmpcGoal`). This module
turns a simple two-phase approach into that goal:

1. ``APPROACH``: go to the hold point ``s_goal = hold_standoff_m`` (outside the keep-out
   zone, on the port axis), keep-out enforced at every node, cone off;
2. ``FINAL``: once the chaser is settled at the hold point (port error, its rate and the
   docking-attitude error within the switch tolerances), close along the port axis on a
   glide slope ``s_goal(t) = max(0, s_hold - v_app (t - t_switch))`` with the approach
   cone enforced at every node and the keep-out off (the cone keeps the chaser on the
   corridor), then hold the docking point ``s_goal = 0``.

The approach scales with the tumble (:func:`plan_for_tumble`, at the controller's reset):
the hold is kept where holding the hold point rigidly on the tumbling target needs at most
:data:`HOLD_THRUST_FRACTION` of the per-axis thrust acceleration, shortened where a
standoff outside the keep-out zone still allows it, and skipped otherwise (a *direct*
approach: ``FINAL`` starts as soon as the chaser port is inside the cone and within
``direct_switch_m`` of the entry point or no farther out along the port axis than it plus
``direct_switch_m``; the glide slope then starts at the chaser port's own distance along
the axis: a chaser that cannot hold the entry point settles short of it, riding the
keep-out boundary, and waiting for it to come within ``direct_switch_m`` stalled runs 6 m
out until they timed out). The glide slope brakes to rest at the port over
``brake_time_s`` (:func:`glide_slope`) and the cone is released for the last
``cone_off_m`` of it. A direct approach glides at least at
:data:`DIRECT_APPROACH_SPEED_M_S`, and what the goal releases follows the chaser port, not
the goal: the cone stays enforced while the port is more than ``cone_off_m`` out, and the
docking weights wait for the port to come within ``docking_within_m`` (the chaser cannot
stay synchronised far out and lags the time-scheduled goal; released by the goal, the cone
went metres out and the chaser's centre of mass left the truth corridor).

In ``FINAL`` the controller (:class:`guidance.control.nmpc.NmpcDockingController`) lets the
NMPC continue a real-time iteration by SQP iterations in the same sample when its plan is
left with shooting gaps above ``NmpcConfig.rti_gap_tol`` (``DockingNmpc.refine_gaps``). A
direct approach near the limit crosses a band inside the keep-out sphere where the chaser
cannot stay synchronised (``w^2 r`` above the thrust-box diagonal's acceleration, CM from
8 m to about 4.9 m for 5.2 deg/s with the port axis perpendicular to the spin); there the
plan turns over within a few samples (the chaser swings tens of degrees off its docking
attitude to put the thrust diagonals on the centripetal demand). With one Gauss-Newton
step per sample the plan's gaps grew from below 5e-4 to 0.01-0.2, it promised an approach
the chaser could not fly (port 3.3 m out after 40 s where the converged plan says 5.0 m),
and the chaser lagged the rotating cone until its centre of mass left the 30 deg truth
corridor (envelope campaign run 82, safety abort 4.2 m out); refined, it docks. In
``APPROACH`` the pure RTI stays: refined there, a 5.2 deg/s run stalled on the keep-out
boundary and timed out, as the RTI did not.

If, during ``FINAL``, the chaser port leaves the (true) cone by more than
``abort_cone_margin_m`` the scheduler falls back to ``APPROACH`` (back to the hold point)
when the chaser's centre of mass is outside the keep-out zone, and to ``RETREAT`` when it
is inside.

``RETREAT`` (the corridor guard). The truth safety rule (:mod:`guidance.sim.safety`) allows
the chaser's CM inside the keep-out zone only inside the corridor, ``angle(r - c, k) <=
alpha`` (``r`` the CM in the target body frame, ``c`` the target port, ``k`` its axis). Back
in ``APPROACH`` inside the sphere the NMPC's keep-out constraint pushes the CM out along the
zone's normal, across the rotating corridor's edge: an envelope run at 5.0 deg/s about the
target's minor axis (0.84 of that axis' limit) was thrown out of the cone twice, rode the
keep-out boundary for 300 s, and its CM left the corridor inside the sphere (a truth
keep-out violation). The guard is predictive. With ``r'`` the CM's velocity relative to
the target's rotating frame and ``tau = guard_lookahead_s`` (5 s), while the CM is inside
the keep-out zone inflated by its ``margin_fraction`` and in ``FINAL``:

* *give up the glide slope* when ``max(angle(r - c, k), angle(r + tau r' - c, k))``
  exceeds the guard angle ``alpha - guard_margin_rad`` (30 - 2.5 = 27.5 deg for the
  shipped corridor; ``alpha`` is the scheduler's ``corridor_half_angle_rad``, the truth
  corridor, i.e. the NMPC's corridor plus ``CORRIDOR_MARGIN_RAD`` of
  :mod:`guidance.control.nmpc`), or when the port leaves the cone by
  ``abort_cone_margin_m``: ``RETREAT``, the goal back at the hold / entry point on the port
  axis (outside the zone, checked at construction), the glide slope stopped;
* in ``RETREAT`` a CM at most ``radial_exit_m`` (0.5 m) deep inside the inflated zone
  leaves it *radially* (keep-out enforced, cone off): 0.5 m at the 0.024 m/s^2 of the
  shipped thrust takes about 6.5 s from rest, less than the corridor sweeps in the time
  the guard leaves, and going out along the port axis there needs more than ``w^2 r`` (the
  chaser cannot stay synchronised at 8 m beyond about 4 deg/s); a deeper CM backs out
  *along the corridor* (approach cone and CM corridor enforced, keep-out off), and once its
  corridor angle (now and ahead) is back below ``alpha - 2 guard_margin_rad`` (25 deg) it
  closes again on the glide slope from where it is (a deep CM is where the synchronised
  state is affordable: ``w^2 r`` falls with ``r``);
* outside the inflated zone ``RETREAT`` returns to ``APPROACH`` and the entry is retried;
  after ``max_retreats`` retreats (5) the chaser holds outside for good (``gave_up``; the
  run's ``not_docked_cause`` says so): a run that cannot dock safely ends outside the
  sphere instead of violating it.

Measured on the envelope campaign's draws and seeds: run 141 (5.00 deg/s about the minor
axis), a truth keep-out violation without the guard, docks at 553 s (23.0 m/s); run 82 and
the ten fastest runs dock as before (time to dock and delta-v unchanged but for run 125:
209 -> 210 s, 8.53 -> 8.58 m/s). A guard at the NMPC's 25 deg corridor itself (10 s
ahead) fired on every fast direct approach (the NMPC holds the CM at its soft 25 deg
bound for tens of seconds), and none of those ten docked.

All quantities are evaluated with the controller's model (:meth:`DockingModel.geometry`).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, replace

import numpy as np

from dynamics.hints import Arr
from dynamics.quaternion import quat_to_rot
from dynamics.validation import check_fields
from ocp.errors import OcpDefinitionError
from ocp.problems.docking.model import DockingModel
from ocp.problems.docking.nmpc_reachability import hold_point_demand
from ocp.problems.docking.nmpc_stage import NmpcWeights
from ocp.problems.docking.nmpc_types import NmpcGoal
from ocp.problems.docking.spec import KeepOutZone

#: The event that starts the permanent hold outside the keep-out zone (``ApproachScheduler
#: .gave_up``); :func:`guidance.apps.missions.verdict.not_docked_cause` quotes it.
GAVE_UP = "approach given up"

#: Fraction of the per-axis thrust acceleration a hold point may need (the rest is the
#: NMPC's margin for the mismatch, noise and the attitude coupling).
HOLD_THRUST_FRACTION = 0.7

#: The least glide-slope speed [m/s] of a direct approach (:func:`plan_for_tumble`). The
#: chaser cannot stay synchronised outside a few metres of the target there, so every
#: second of the glide spent farther out lets it fall behind the rotating port axis (at the
#: 0.05 m/s of a hold's glide slope a 5.0 deg/s tumble about the target's minor axis took
#: 391 s to dock). With 0.1 m/s and the releases that follow the chaser port, the
#: direct approaches of the envelope campaign docked 23-29 % sooner with 16-18 % less
#: delta-v (medians, run by run, docs/user-guide.md).
DIRECT_APPROACH_SPEED_M_S = 0.1


class DockingPhase(enum.Enum):
    """Phase of the approach (module docstring)."""

    APPROACH = "approach"
    FINAL = "final"
    RETREAT = "retreat"


@dataclass(frozen=True)
class ApproachPlan:
    """Parameters of the two-phase approach (SI).

    Attributes:
        hold_standoff_m: hold point: chaser port this far out on the target port axis [m].
        approach_speed_m_s: closing speed of the glide slope [m/s].
        switch_position_m: port error to the hold point below which FINAL may start [m].
        switch_speed_m_s: port-error rate below which FINAL may start [m/s].
        switch_attitude_rad: docking-attitude error below which FINAL may start [rad].
        abort_cone_margin_m: leaving the true cone by more than this in FINAL goes back to
            APPROACH [m] (> 0).
        direct: no settling at the hold point (it cannot be held: :func:`plan_for_tumble`):
            FINAL starts as soon as the chaser port is inside the true cone and either
            within ``direct_switch_m`` of the hold point or less than ``hold_standoff_m +
            direct_switch_m`` out along the port axis, whatever its rate and attitude; the
            glide slope starts at its distance along the axis (at most the standoff).
        direct_switch_m: that distance [m] (> 0).
        settle_timeout_s: a chaser port that stays within ``direct_switch_m`` of the hold
            point, inside the cone, this long without meeting the switch tolerances starts
            the glide slope anyway [s] (> 0): a hold it cannot settle at (noise, mismatch,
            the thrust margin) never stalls the mission.
        brake_time_s: the glide slope ends braking at ``approach_speed_m_s / brake_time_s``
            to rest at the docking point over this time [s] (>= 0; 0: the goal's rate
            jumps to zero there) (:func:`glide_slope`).
        cone_off_m: the cone is not enforced at the nodes whose goal standoff is below this
            [m] (>= 0): near its apex the soft cone's exact penalty switching on and off
            destabilised the real-time iteration on fast tumbles (4.5 deg/s: the plan left
            the cone by 37 m in one step 2 m from the port); the chaser's CM is then within
            the truth corridor anyway.
        docking_within_m: in FINAL, once the goal standoff is below this [m] (> 0), the
            NMPC flies with :func:`docking_weights` (the thrust weight lowered for fast
            tumbles).
        docking_bias_m: the offset of the docked equilibrium that the least-squares thrust
            term may cause, as :func:`docking_weights` estimates it [m] (> 0; the capture
            limit is 5 cm in the shipped scenarios).
        guard_lookahead_s: the corridor guard extrapolates the CM's corridor angle this far
            ahead [s] (> 0; module docstring, ``RETREAT``).
        guard_margin_rad: the guard angle is the truth corridor's half-angle less this
            [rad] (> 0).
        radial_exit_m: in RETREAT, a CM at most this deep inside the inflated keep-out
            zone leaves it radially (keep-out enforced), a deeper one along the corridor
            (cone and corridor enforced) [m] (> 0).
        max_retreats: after this many retreats out of the keep-out zone the chaser holds
            outside it for good (>= 0).
    """

    hold_standoff_m: float = 6.0
    approach_speed_m_s: float = 0.05
    switch_position_m: float = 0.5
    switch_speed_m_s: float = 0.05
    switch_attitude_rad: float = math.radians(5.0)
    abort_cone_margin_m: float = 0.3
    direct: bool = False
    direct_switch_m: float = 1.5
    brake_time_s: float = 10.0
    settle_timeout_s: float = 60.0
    cone_off_m: float = 1.0
    docking_within_m: float = 1.0
    docking_bias_m: float = 0.005
    guard_lookahead_s: float = 5.0
    guard_margin_rad: float = math.radians(2.5)
    radial_exit_m: float = 0.5
    max_retreats: int = 5

    def __post_init__(self) -> None:
        if not isinstance(self.direct, bool):
            raise OcpDefinitionError(f"ApproachPlan.direct = {self.direct!r} must be a bool")
        if isinstance(self.max_retreats, bool) or not isinstance(self.max_retreats, int) or (
                self.max_retreats < 0):
            raise OcpDefinitionError(
                f"ApproachPlan.max_retreats = {self.max_retreats!r} must be an integer >= 0 "
                "(the retreats out of the keep-out zone before the chaser holds outside it)")
        check_fields(self, positive=_POSITIVE, nonnegative={"brake_time_s": "s",
                                                            "cone_off_m": "m"})  # fmt: skip


#: The fields of :class:`ApproachPlan` that must be finite and > 0, with their units.
_POSITIVE = {
    "hold_standoff_m": "m", "approach_speed_m_s": "m/s", "switch_position_m": "m",
    "switch_speed_m_s": "m/s", "switch_attitude_rad": "rad", "abort_cone_margin_m": "m",
    "direct_switch_m": "m", "settle_timeout_s": "s", "docking_within_m": "m",
    "docking_bias_m": "m", "guard_lookahead_s": "s", "guard_margin_rad": "rad",
    "radial_exit_m": "m",
}  # fmt: skip


def docking_weights(
    weights: NmpcWeights,
    N: int,
    model: DockingModel,
    acceleration_m_s2: float,
    q_t: Arr,
    Om_t: Arr,
    bias_m: float,
) -> tuple[NmpcWeights, float]:
    """``(weights, predicted offset [m])``: the NMPC weights for the last metre of the
    glide slope, with the thrust weight lowered so that the least-squares thrust term
    moves the docked equilibrium by at most ``bias_m`` [m].

    Holding the synchronised docked point needs the thrust ``F_ss = m |a|``
    (:func:`~ocp.problems.docking.nmpc_reachability.hold_point_demand` at standoff 0, the
    target at ``q_t``, ``Om_t`` [rad/s, body]); displacing the held point by ``e`` towards
    the tumble axis saves ``m w^2 e`` of it. Per node the cost ``w_p e^2 / 2 + w_F
    (F / F_max)^2 / 2`` (with the terminal position weight on the last node) is then least
    at the offset ``e = r (F_ss / F_max) (m w^2 / F_max)``, ``r = N w_F / (N w_p +
    w_pN)``: the plan docks short of the port, towards the target (measured 9 cm at 4.5
    deg/s, where this first-order estimate gives 4.6 cm: beyond the 5 cm capture limit, and
    the run timed out 9 cm from the port). ``w_F`` is scaled by ``min(1, bias_m / e)``;
    ``acceleration_m_s2`` is the per-axis thrust acceleration ``F_max / m``. The weights
    are returned unchanged where the offset is already within ``bias_m``."""
    a = hold_point_demand(model, q_t, Om_t, 0.0)[0]
    w2 = float(np.sum(np.asarray(Om_t, dtype=float) ** 2))
    r = N * weights.thrust / max(N * weights.position + weights.terminal_position, 1e-12)
    b = weights.thrust_feedforward
    e = (1.0 - b) ** 2 * r * (a / acceleration_m_s2) * (w2 / acceleration_m_s2)
    if e <= bias_m:
        return weights, e
    return replace(weights, thrust=weights.thrust * bias_m / e), e


def hold_point(model: DockingModel, standoff_m: float) -> Arr:
    """The chaser CM [m, target body axes] with its port ``standoff_m`` [m] out on the target
    port axis at the docked attitude."""
    r_t, a_t, _ = model.target_port
    return np.asarray(r_t - model.docked_rotation @ model.chaser_port[0]
                      + float(standoff_m) * a_t, dtype=float)  # fmt: skip


def _keep_out_clear(model: DockingModel, keep_out: KeepOutZone | None, s: float) -> bool:
    if keep_out is None:
        return True
    lvl = float(np.sqrt(np.sum((hold_point(model, s) / keep_out.semi_axes_m) ** 2)))
    return lvl > 1.0 + keep_out.margin_fraction


def plan_for_tumble(
    plan: ApproachPlan,
    model: DockingModel,
    acceleration_m_s2: float,
    q_t: Arr,
    Om_t: Arr,
    keep_out: KeepOutZone | None = None,
    fraction: float = HOLD_THRUST_FRACTION,
) -> tuple[ApproachPlan, str]:
    """The approach scaled to the tumble: ``(plan, why)`` (docs/user-guide.md, approach
    phases).

    Holding the hold point rigidly attached to the target at ``q_t`` (body -> LVLH),
    ``Om_t`` [rad/s, body] needs the acceleration of
    :func:`~ocp.problems.docking.nmpc_reachability.hold_point_demand`, which grows
    linearly with the distance from the target's centre of mass. With the per-axis thrust
    acceleration ``acceleration_m_s2`` [m/s^2]:

    1. the plan's standoff needs at most ``fraction`` of it: the plan as given (hold);
    2. else the largest standoff (down to the keep-out zone's inflated surface) that does:
       a shorter hold standoff (bisection; the demand is convex in the standoff);
    3. else no standoff outside the keep-out zone can be held: a direct approach
       (``direct = True``: the glide slope starts from the plan's standoff as soon as the
       chaser port passes near it inside the cone, without settling), at the plan's
       standoff, gliding at least at :data:`DIRECT_APPROACH_SPEED_M_S`.
    """
    limit = float(fraction) * float(acceleration_m_s2)

    def need(s: float) -> float:
        return hold_point_demand(model, q_t, Om_t, s)[0]

    s0 = plan.hold_standoff_m
    a0 = need(s0)
    if a0 <= limit:
        return plan, (f"hold {s0:g} m out on the port axis ({a0:.3g} m/s^2 of "
                      f"{acceleration_m_s2:.3g} m/s^2 per axis)")  # fmt: skip
    lo, hi = 0.0, s0  # the smallest standoff clear of the keep-out zone
    if not _keep_out_clear(model, keep_out, lo):
        for _ in range(50):
            mid = 0.5 * (lo + hi)
            lo, hi = (lo, mid) if _keep_out_clear(model, keep_out, mid) else (mid, hi)
        lo = hi
    s_min = lo
    if need(s_min) <= limit:
        lo, hi = s_min, s0
        for _ in range(50):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if need(mid) <= limit else (lo, mid)
        s = math.floor(lo * 10.0) / 10.0 if math.floor(lo * 10.0) / 10.0 >= s_min else lo
        return replace(plan, hold_standoff_m=s), (
            f"hold {s:.3g} m out (shortened from {s0:g} m: holding there needs {a0:.3g} "
            f"m/s^2 of {acceleration_m_s2:.3g} m/s^2 per axis)")  # fmt: skip
    rate = float(np.linalg.norm(Om_t))
    w_hold = rate * math.sqrt(limit / need(s_min))  # the demand is quadratic in the rate
    v = max(plan.approach_speed_m_s, DIRECT_APPROACH_SPEED_M_S)
    return replace(plan, direct=True, approach_speed_m_s=v), (
        f"direct approach from {s0:g} m out at {v:g} m/s, no hold: holding any point outside "
        f"the keep-out zone needs at least {need(s_min):.3g} m/s^2, more than {fraction:g} of the "
        f"{acceleration_m_s2:.3g} m/s^2 per axis (a hold is affordable up to "
        f"{math.degrees(w_hold):.2g} deg/s about this axis; the chaser must cross the "
        "keep-out zone to the docked point without staying synchronised)")  # fmt: skip


class ApproachScheduler:
    """The phase machine and the goal it gives the NMPC (module docstring).

    Args:
        plan: the approach parameters.
        model: the controller's model (ports, geometry).
        N, sample_time_s: the NMPC's horizon and period.
        keep_out: the keep-out zone (checked: the hold point must lie outside it).
        cone_half_angle_rad: the true approach cone, for the abort test (``None``: no test).
        corridor_half_angle_rad: the truth safety corridor's half-angle on the chaser's CM
            [rad], from which the guard angle is taken (module docstring, ``RETREAT``;
            ``None``: no guard).
    """

    def __init__(
        self,
        plan: ApproachPlan,
        model: DockingModel,
        N: int,
        sample_time_s: float,
        keep_out: KeepOutZone | None = None,
        cone_half_angle_rad: float | None = None,
        corridor_half_angle_rad: float | None = None,
    ) -> None:
        self.plan, self.model, self.N, self.h = plan, model, int(N), float(sample_time_s)
        self.cone_half_angle = cone_half_angle_rad
        self.corridor_half_angle = corridor_half_angle_rad
        self.keep_out = keep_out
        r_t, a_t, _ = model.target_port
        c = r_t - model.docked_rotation @ model.chaser_port[0] + plan.hold_standoff_m * a_t
        if keep_out is not None:
            lvl = float(np.sqrt(np.sum((c / keep_out.semi_axes_m) ** 2)))
            if lvl <= 1.0 + keep_out.margin_fraction:
                raise OcpDefinitionError(
                    f"ApproachPlan.hold_standoff_m = {plan.hold_standoff_m:g} m puts the hold "
                    f"point (chaser CM {np.linalg.norm(c):.3g} m from the target) inside the "
                    f"keep-out zone {keep_out.semi_axes_m.tolist()} m (inflated by "
                    f"{keep_out.margin_fraction:g}); use a larger standoff"
                )
        self.phase = DockingPhase.APPROACH
        self.t_switch: float | None = None
        self.t_near: float | None = None
        #: Why the approach must hold (``None``: it may proceed): set by a supervisor such
        #: as the covariance-driven hold (:mod:`guidance.control.nav_hold`); while set,
        #: :meth:`update` keeps APPROACH (the hold point, outside the keep-out zone) and
        #: leaves FINAL for it.
        self.hold_reason: str | None = None
        self.s_start = plan.hold_standoff_m
        #: The chaser port's distance along the target port axis at the last update [m].
        self.port_distance_m = math.inf
        #: Retreats out of the keep-out zone so far; ``gave_up``: ``max_retreats`` used up,
        #: the chaser holds outside the zone for good.
        self.retreats = 0
        self.gave_up = False
        #: The CM's depth inside the inflated keep-out zone at the last update [m].
        self.keep_out_depth_m = -math.inf

    def reset(self) -> None:
        """Back to APPROACH."""
        self.phase = DockingPhase.APPROACH
        self.t_switch = None
        self.t_near = None
        self.s_start = self.plan.hold_standoff_m
        self.port_distance_m = math.inf
        self.retreats = 0
        self.gave_up = False

    def corridor_state(self, x: Arr) -> tuple[float, float, float]:
        """``(depth of the CM inside the inflated keep-out zone [m] (<= 0: outside), CM
        corridor angle [rad], the angle extrapolated guard_lookahead_s ahead [rad])`` at the
        model state ``x`` (module
        docstring, ``RETREAT``; the angle is measured at the target port from its axis,
        the CM's velocity taken relative to the target's rotating frame)."""
        xv = np.asarray(x, dtype=float)
        sl = self.model.slices
        Rt = np.asarray(quat_to_rot(xv[sl["q_t"]]), dtype=float)
        w_t = xv[sl["Om_t"]] - Rt.T @ np.array([0.0, 0.0, self.model.mean_motion])
        r = Rt.T @ xv[sl["rho"]]
        r_dot = Rt.T @ xv[sl["v"]] - np.cross(w_t, r)
        depth = -math.inf
        if self.keep_out is not None:
            k = self.keep_out
            rel = r - np.asarray(k.centre_m, dtype=float)
            lvl = float(np.sqrt(np.sum((rel / k.semi_axes_m) ** 2)))
            # along the ray from the zone's centre, to its inflated surface
            depth = float(np.linalg.norm(rel)) * ((1.0 + k.margin_fraction) / max(lvl, 1e-9)
                                                  - 1.0)  # fmt: skip
        c, a_t, _ = self.model.target_port

        def angle(v: Arr) -> float:
            rel = v - c
            return math.atan2(float(np.linalg.norm(np.cross(a_t, rel))), float(a_t @ rel))

        return depth, angle(r), angle(r + self.plan.guard_lookahead_s * r_dot)

    def _retreat(self, t: float, why: str) -> list[str]:
        self.phase = DockingPhase.RETREAT
        self.t_switch = None
        self.t_near = None
        self.retreats += 1
        return [f"phase retreat {self.retreats} of {self.plan.max_retreats} at t = {t:g} s: "
                f"{why}; backing out along the port axis to "
                f"{self.plan.hold_standoff_m:g} m"]  # fmt: skip

    def _start_final(self, t: float, s_start: float) -> None:
        self.phase = DockingPhase.FINAL
        self.t_switch = float(t)
        self.s_start = float(s_start)

    def errors(self, x: Arr) -> tuple[float, float, float, float]:
        """``(|e_p| to the hold point [m], |e_v| its rate seen from the target [m/s],
        docking-attitude error [rad], true cone margin of the chaser port [m])`` at the model
        state ``x`` (20)."""
        return self._measures(x)[:4]

    def _measures(self, x: Arr) -> tuple[float, float, float, float, float]:
        """:meth:`errors` and the chaser port's distance along the target port axis [m]."""
        g = self.model.geometry_function(x=np.asarray(x, dtype=float))
        a_t = np.asarray(g["a_t"], dtype=float).reshape(3)
        d = np.asarray(g["d"], dtype=float).reshape(3)
        d_dot = np.asarray(g["d_dot"], dtype=float).reshape(3)
        q_err = np.asarray(g["q_err"], dtype=float).reshape(4)
        xv = np.asarray(x, dtype=float)
        sl = self.model.slices
        Rt = np.asarray(quat_to_rot(xv[sl["q_t"]]), dtype=float)
        w_t = xv[sl["Om_t"]] - Rt.T @ np.array([0.0, 0.0, self.model.mean_motion])
        d_t = Rt.T @ d
        ev = float(np.linalg.norm(Rt.T @ d_dot - np.cross(w_t, d_t)))
        ep = float(np.linalg.norm(d - self.plan.hold_standoff_m * a_t))
        att = 2.0 * math.atan2(float(np.linalg.norm(q_err[1:])), abs(float(q_err[0])))
        ad = float(a_t @ d)
        perp = float(np.linalg.norm(d - ad * a_t))
        th = self.cone_half_angle if self.cone_half_angle is not None else math.pi / 2
        cone = math.sin(th) * ad - math.cos(th) * perp
        return ep, ev, att, cone, ad

    def update(self, t: float, x: Arr) -> list[str]:
        """Advance the phase machine with the state ``x`` at ``t`` [s]; returns events."""
        p = self.plan
        if self.hold_reason is not None:
            self.t_near = None
            if self.phase is DockingPhase.FINAL:
                self.phase = DockingPhase.APPROACH
                self.t_switch = None
                return [f"phase approach: hold ({self.hold_reason}) at t = {t:g} s; back to "
                        "the hold point"]
            return []
        ep, ev, att, cone, ad = self._measures(x)
        self.port_distance_m = ad
        depth, ang, ang_ahead = self.corridor_state(x)
        inside = depth >= 0.0
        self.keep_out_depth_m = depth
        if self.phase is DockingPhase.RETREAT:
            guard_in = (math.inf if self.corridor_half_angle is None
                        else self.corridor_half_angle - 2.0 * p.guard_margin_rad)
            if (inside and depth > p.radial_exit_m and max(ang, ang_ahead) < guard_in
                    and self.retreats < p.max_retreats):  # fmt: skip
                self._start_final(t, min(ad, p.hold_standoff_m))
                return [f"phase final: the CM's corridor angle back to {math.degrees(ang):.3g}"
                        f" deg ({math.degrees(ang_ahead):.3g} deg in {p.guard_lookahead_s:g} "
                        f"s) inside the keep-out zone at t = {t:g} s; closing again from "
                        f"{ad:.3g} m out"]  # fmt: skip
            if inside:
                return []
            self.phase = DockingPhase.APPROACH
            if self.retreats >= p.max_retreats:
                self.gave_up = True
                return [f"{GAVE_UP}: {self.retreats} retreats out of the keep-out zone used "
                        f"up; holding outside it at t = {t:g} s"]  # fmt: skip
            return [f"phase approach: out of the keep-out zone at t = {t:g} s; retrying the "
                    "entry"]  # fmt: skip
        guard = (None if self.corridor_half_angle is None
                 else self.corridor_half_angle - p.guard_margin_rad)
        if (inside and guard is not None and self.phase is DockingPhase.FINAL
                and max(ang, ang_ahead) > guard and p.max_retreats > 0
                and ad > p.cone_off_m):  # fmt: skip
            return self._retreat(t, f"the CM's corridor angle {math.degrees(ang):.3g} deg, "
                                 f"{math.degrees(ang_ahead):.3g} deg in "
                                 f"{p.guard_lookahead_s:g} s, beyond the guard "
                                 f"{math.degrees(guard):.3g} deg inside the keep-out zone")
        if self.gave_up:
            return []
        if self.phase is DockingPhase.APPROACH:
            if p.direct and cone > 0.0 and (ep < p.direct_switch_m
                                            or ad < p.hold_standoff_m + p.direct_switch_m):
                # inside the cone no farther out than the entry point: the glide slope
                # starts where the chaser port is (the entry point cannot be held, and the
                # chaser settles short of it, riding the keep-out boundary)
                self._start_final(t, min(ad, p.hold_standoff_m))
                return [f"phase final (direct approach): chaser port {ep:.3g} m from the "
                        f"entry point, {ad:.3g} m out on the port axis inside the approach "
                        f"cone, at t = {t:g} s"]  # fmt: skip
            if ep < p.switch_position_m and ev < p.switch_speed_m_s and (
                att < p.switch_attitude_rad
            ):
                self._start_final(t, p.hold_standoff_m)
                return [f"phase final: settled at the hold point (port error {ep:.3g} m, "
                        f"attitude {math.degrees(att):.3g} deg) at t = {t:g} s"]  # fmt: skip
            near = ep < p.direct_switch_m and cone > 0.0
            if not near:
                self.t_near = None
            elif self.t_near is None:
                self.t_near = float(t)
            elif t - self.t_near >= p.settle_timeout_s:
                self._start_final(t, p.hold_standoff_m)
                return [f"phase final: not settled within {p.settle_timeout_s:g} s near the "
                        f"hold point (port error {ep:.3g} m, its rate {ev:.3g} m/s, attitude "
                        f"{math.degrees(att):.3g} deg; the switch needs "
                        f"{p.switch_position_m:g} m, {p.switch_speed_m_s:g} m/s, "
                        f"{math.degrees(p.switch_attitude_rad):.3g} deg): glide slope from "
                        f"here at t = {t:g} s"]  # fmt: skip
        elif self.cone_half_angle is not None and cone < -p.abort_cone_margin_m:
            if inside and p.max_retreats > 0:
                return self._retreat(t, f"chaser port {-cone:.3g} m outside the approach "
                                     "cone inside the keep-out zone")
            self.phase = DockingPhase.APPROACH
            self.t_switch = None
            self.t_near = None
            return [f"phase approach: chaser port {-cone:.3g} m outside the approach cone at "
                    f"t = {t:g} s; back to the hold point"]  # fmt: skip
        return []

    def goal(self, t: float) -> NmpcGoal:
        """The goal on the nodes ``t + k h``, ``k = 0 .. N``."""
        N, p = self.N, self.plan
        tk = t + self.h * np.arange(N + 1)
        first = np.arange(N + 1) >= 1
        if self.phase is DockingPhase.APPROACH:
            s = np.full(N + 1, p.hold_standoff_m)
            return NmpcGoal(s, np.zeros(N + 1), first.astype(float), np.zeros(N + 1))
        if self.phase is DockingPhase.RETREAT:
            s = np.full(N + 1, p.hold_standoff_m)
            ko = first.astype(float)
            if self.keep_out_depth_m <= p.radial_exit_m:  # out radially, the keep-out held
                return NmpcGoal(s, np.zeros(N + 1), ko, np.zeros(N + 1))
            return NmpcGoal(s, np.zeros(N + 1), np.zeros(N + 1), ko)  # along the corridor
        ts = self.t_switch if self.t_switch is not None else t
        s, rate = glide_slope(self.s_start, p.approach_speed_m_s, p.brake_time_s, tk - ts)
        cone = first & (s >= p.cone_off_m)
        if p.direct and self.port_distance_m >= p.cone_off_m:
            cone = first  # the chaser port is still out: the cone stays, whatever the goal
        return NmpcGoal(s, rate, np.zeros(N + 1), cone.astype(float))


def glide_slope(s0: float, v: float, t_brake: float, tau: Arr) -> tuple[Arr, Arr]:
    """``(s [m], s' [m/s])`` of the glide slope ``tau`` [s] after it started at ``s0`` [m]:
    closing at ``v`` [m/s], then braking at the constant ``v / t_brake`` to rest at
    ``s = 0`` (``t_brake`` [s]; 0: no braking, the rate jumps to 0 at the docking point)."""
    tau = np.asarray(tau, dtype=float)
    tb = min(float(t_brake), 2.0 * s0 / v)
    t_end = s0 / v + 0.5 * tb
    left = np.clip(t_end - tau, 0.0, None)
    if tb <= 0.0:
        return np.maximum(0.0, s0 - v * tau), np.where(left > 0.0, -v, 0.0)
    braking = left < tb
    s = np.where(braking, 0.5 * v * left**2 / tb, s0 - v * np.maximum(tau, 0.0))
    rate = np.where(braking, -v * left / tb, -v)
    return np.maximum(s, 0.0), np.where(left > 0.0, rate, 0.0)


__all__ = [
    "DIRECT_APPROACH_SPEED_M_S",
    "GAVE_UP",
    "HOLD_THRUST_FRACTION",
    "ApproachPlan",
    "ApproachScheduler",
    "DockingPhase",
    "docking_weights",
    "glide_slope",
    "hold_point",
    "plan_for_tumble",
]
