"""Mode ``track``: solve the docking OCP, then follow its reference with the SE(3) tracker.

1. **Reference.** The scenario's docking OCP (``ocp.problems.DockingProblem``, the
   scenario's objective, constraints and solver) is solved with the actuator limits scaled
   by ``[closed_loop.track] ocp_limit_fraction`` (0.8 by default): a minimum-time plan
   saturates its thrusters, and a tracker flying it on the true limits would have no
   authority left for feedback. The solution becomes a ``TARGET_LVLH``
   :class:`~guidance.reference.Reference` (:func:`guidance.apps.solve.reference_from_result`),
   sampled in the inertial frame at the controller's sample instants through
   :class:`~guidance.reference.adapter.ReferenceAdapter` (exact transport-theorem map with the
   reference's Keplerian :class:`~guidance.reference.TargetOrbit`). With VSCMG units
   (``[actuators] type = "vscmg"``, ``[closed_loop.track] reference_ocp = "actuators"``,
   the default) the OCP is the VSCMG docking OCP
   (:class:`~ocp.problems.docking.vscmg.VscmgDockingProblem`), the units' gimbal-rate and
   motor-torque limits scaled by the same fraction, its plan re-simulated through the full
   Euler-Poincare model (the units' margins in the run's notes); the reference's moment is
   the units' equivalent body torque ``L``, which the truth plant's on-board steering law
   and gimbal servo realise (:mod:`guidance.apps.missions.vscmg`). ``reference_ocp =
   "ideal_torque"`` plans with the ideal body torque instead (faster: campaigns).
2. **State reconstruction.** The SE(3) tracker works on the chaser's INERTIAL state
   ``(b, R, nu, Om)`` (thesis eqs. 1-4), but a real chaser only has its relative navigation
   (the noisy :class:`~guidance.plant.RelativeState` in the target's LVLH frame) and the
   target's known orbit. :class:`ReferenceTrackingController` therefore never reads the
   plant's state; it rebuilds the chaser's inertial state from the measurement and the SAME
   Keplerian target orbit the reference was converted with (``r_t, v_t, C, w`` at ``t``):

       b  = r_t + C rho                   v = v_t + C (rho' + w x rho)
       R  = C R_cl                        nu = R^T v,   Om = Om_c (measured, body)

   The true target follows two-body + J2 gravity, so its inertial position drifts from the
   Keplerian one (tens of metres over a minute) -- but the reconstructed state and the
   reference are placed with the same orbit, so the RELATIVE geometry the tracker acts on is
   the measured one; the tracker's gravity cancellation (point mass + gravity-gradient moment
   at the reconstructed position) then misses only the differential J2 between the two
   vehicles (~1e-8 m/s^2 per metre of separation).
3. **After the reference.** Past its last knot (the OCP's docking time) the reference is
   the docked pose rigidly attached to the MEASURED target: with ``(r_h, R_ct)`` the mated
   pose in the target body frame (:func:`~guidance.control.pd.docking_hold_pose`),
   ``R_t = C R_tl`` and the torque-free tumble ``Om_t' = J_t^-1 (J_t Om_t) x Om_t`` (the
   controller's target inertia):

       R_r = R_t R_ct,   b_r = r_t + R_t r_h,   Om_r = R_ct^T Om_t,   Om_r' = R_ct^T Om_t'
       b_r' = v_t + R_t (Om_t x r_h)
       b_r'' = a_t + R_t (Om_t' x r_h + Om_t x (Om_t x r_h))
       nu_r = R_r^T b_r',   nu_r' = R_r^T b_r'' - Om_r x nu_r

   so the chaser keeps its port on the tumbling target's until the success criteria have
   held for the dwell time.

4. **Fallback chain** (the tracker's counterpart of the NMPC's shifted plan and safe hold):
   when a sample has no usable measurement (NaN/inf, a sensor dropout) or its decision is
   lost (an injected solver failure or deadline miss, :mod:`guidance.sim.faults`), the
   controller flies the reference OPEN LOOP for at most ``max_open_loop_steps`` samples:
   the tracker law evaluated ON the reference state, i.e. the feed-forward that keeps the
   model on it (``ControlStatus.FALLBACK_SHIFTED_PLAN``; past the reference's end the last
   command is held instead). After that, the SAFE hold (``ControlStatus.FALLBACK_SAFE``):
   the PD regulator towards the hold point ``safe_standoff_m`` out on the target port axis
   on the measured state, or zero command (free drift) without a usable measurement. The
   first good sample hands control back to the tracker.

The tracker's command is not saturated by the tracker: the truth plant's actuator model
clips it (the log's ``saturated`` flags show where), so the commanded and applied forces
differ exactly where the feedback asked for more than the thrusters have.
"""

from __future__ import annotations

import math
import sys
import time
import warnings
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from dynamics.batched import quat_to_rot
from dynamics.errors import ModelParameterError, SolverError
from dynamics.gravity import GravityModel
from dynamics.hints import Arr
from dynamics.rigid_body import RigidBody6DOF, RigidBodyParams
from guidance.apps.missions.margins import plan_keep_out_margin
from guidance.apps.missions.optimal import minimum_fuel_spec, solve_minimum_fuel
from guidance.apps.solve.solver_log import SolverLog, capture_solver_output
from guidance.control.base import (
    MEASUREMENT_SIZE,
    SETUP_WARNING,
    ControlDecision,
    ControlStatus,
    measurement_is_finite,
)
from guidance.control.impulse import ImpulseQuantiser, ImpulseRule
from guidance.control.nmpc import FallbackPolicy
from guidance.control.pd import PDRegulator, docking_hold_pose
from guidance.control.se3_tracker import SE3Tracker
from guidance.plant import DockingPort, RelativeState, TruthPlant
from guidance.reference.adapter import ReferenceAdapter
from guidance.reference.protocol import ReferenceSample
from guidance.reference.trajectory import Reference, TargetOrbit
from guidance.scenario import Scenario
from guidance.scenario.closed_loop import ClosedLoopConfig
from ocp.problems import DockingSpec
from ocp.problems.docking.problem import DockingProblem
from ocp.problems.docking.vscmg import VscmgDockingProblem
from ocp.result import OcpResult

__all__ = [
    "ReferenceTrackingController",
    "dead_band_force",
    "plan_keep_out_margin",
    "reconstruct_inertial_state",
    "solve_docking_reference",
    "target_hold_sample",
    "tracking_controller",
]



def solve_docking_reference(
    scenario: Scenario, limit_fraction: float = 1.0, progress: bool = False,
    minimum_fuel_time_s: float | None = None, config: ClosedLoopConfig | None = None,
    *, unit_plan: bool = False,
) -> tuple[Reference, dict[str, Any]]:  # fmt: skip
    """Solve the scenario's docking OCP with ``limit_fraction`` of its ``[actuators]``
    limits and return its reference (``TARGET_LVLH``) and figures (``build_s``,
    ``solve_s``, ``T_s`` the docking time, ``iterations``, ``cost``, ``plan``).

    With ``unit_plan`` and VSCMG units (``[actuators] type = "vscmg"``) the OCP is the
    VSCMG docking OCP (:class:`~ocp.problems.docking.vscmg.VscmgDockingProblem`: the
    units' gimbal angles, rates and wheel speeds as states, their limits, the singularity
    floor, the equivalent body torque within ``limit_fraction`` of ``torque_max_Nm``), its
    gimbal-rate and motor-torque limits scaled by ``limit_fraction`` too, flown with the
    scenario's objective (``minimum_fuel_time_s`` is not used: the VSCMG docking NLP has no
    minimum-fuel form). The reference is its ``g_r``, ``xi_r`` and feed-forward (thrust and
    the units' equivalent body torque ``L``), and the plan is re-simulated with CVODES
    through the full Euler-Poincare model (rotor offset, friction):
    ``info['verification']`` (:class:`~ocp.problems.docking.problem.DockingVerification`)
    and ``info['unit_margins']``
    (:class:`~ocp.problems.docking.vscmg.VscmgDockingMargins`, against the plan's limits:
    the scaled gimbal rate and motor torques, the true wheel-speed bounds and floor).

    With ``minimum_fuel_time_s`` [s] the objective is replaced by the Euclidean minimum
    fuel on that fixed horizon (:func:`guidance.apps.missions.optimal.minimum_fuel_spec`),
    the scenario's ``[discretisation] N`` kept. The OCP's approach cone holds the chaser's
    PORT, not its centre of mass, and a fuel-optimal plan turns the chaser late, so its CM
    can leave the safety corridor of ``config`` inside the keep-out sphere (measured: 30.4
    deg off the port axis against a 30 deg corridor, 3.3 m from the target). With
    ``config`` every plan is checked on 20 points per interval
    (:func:`plan_keep_out_margin`); one that breaks the rule is replaced by the smoothing
    path's local optimum, then by the scenario's own objective (``info['plan']`` says
    which: ``minimum_fuel``, ``minimum_fuel_path``, ``objective``).

    Raises:
        SolverError: the OCP did not converge (the solver's report in the message).
    """
    from guidance.apps.solve.export_result import reference_from_result
    from guidance.apps.solve.pipeline import build_problem
    from guidance.apps.solve.vscmg_docking import plan_scenario

    sc = scenario
    spec = scenario.spec
    if not isinstance(spec, DockingSpec):
        raise ModelParameterError(
            f"{scenario.source or scenario.name}: arpo track solves a docking scenario, "
            f"got a {type(spec).__name__}"
        )
    units = scenario.actuators if unit_plan else None
    if limit_fraction != 1.0:  # the one place a plan's limits are scaled
        sc = plan_scenario(scenario, limit_fraction, thrust=True)
        if units is None:  # the ideal-torque plan: the units (realising it) keep theirs
            sc = replace(sc, actuators=scenario.actuators)
        if isinstance(sc.spec, DockingSpec):  # the scaled thrust and torque
            spec = sc.spec
    attempts: list[tuple[str, Scenario]] = [("objective", sc)]
    if minimum_fuel_time_s is not None and units is None:
        fuel = replace(sc, spec=minimum_fuel_spec(spec, minimum_fuel_time_s,
                                                  spec.discretisation.N))  # fmt: skip
        attempts = [("minimum_fuel", fuel), ("minimum_fuel_path", fuel), *attempts]
    build = solve = 0.0
    iters = 0
    for i, (plan, s_i) in enumerate(attempts):
        t0 = time.perf_counter()
        problem = build_problem(s_i, vscmg_docking=units is not None, plan_fraction=1.0)
        build += time.perf_counter() - t0
        if progress:
            print(f"[track] {'VSCMG ' if units is not None else ''}docking OCP "
                  f"({plan.replace('_', ' ')}) built; solving with "
                  f"{limit_fraction:.0%} of the actuator limits ...", file=sys.stderr,
                  flush=True)  # fmt: skip
        t0 = time.perf_counter()
        result, n_iter = _solve_plan(problem, plan, scenario)
        solve += time.perf_counter() - t0
        iters += n_iter
        margin = (plan_keep_out_margin(problem, result, config)
                  if config is not None and isinstance(problem, DockingProblem) else math.inf)
        if margin >= 0.0 or i == len(attempts) - 1:
            break
        if progress:
            print(f"[track] the {plan.replace('_', ' ')} plan enters the keep-out sphere "
                  f"outside the corridor ({margin:.2f} m): next plan", file=sys.stderr,
                  flush=True)  # fmt: skip
    ref = reference_from_result(problem, result, s_i)
    info: dict[str, Any] = {"build_s": build, "solve_s": solve, "T_s": float(result.T),
                            "iterations": float(iters), "cost": float(result.cost),
                            "plan": plan, "plan_keep_out_margin_m": margin,
                            "problem": problem, "result": result, "scenario": s_i}  # fmt: skip
    if isinstance(problem, VscmgDockingProblem):  # the plan through the full model
        t0 = time.perf_counter()
        v = problem.verify(result, scenario.verification.per_interval)
        info["verification"] = v
        info["unit_margins"] = problem.unit_margins(v, result)
        info["verify_s"] = time.perf_counter() - t0
    if progress:
        print(f"[track] OCP solved in {solve:.1f} s ({iters} iterations): docking time "
              f"T = {result.T:.4g} s, {len(ref)} reference knots", file=sys.stderr,
              flush=True)  # fmt: skip
    return ref, info


def _solve_plan(problem: Any, plan: str, scenario: Scenario) -> tuple[OcpResult, int]:
    """One plan's solve (:func:`solve_docking_reference`); raises ``SolverError``."""
    try:
        if plan != "objective" and isinstance(problem, DockingProblem):
            return solve_minimum_fuel(problem, smoothing_path=plan == "minimum_fuel_path")
        result = problem.solve(allow_failure=True)
    except Exception as exc:  # the OCP's own error, with its report
        raise SolverError(f"{scenario.source or scenario.name}: the docking OCP of arpo track "
                          f"failed: {exc}") from exc
    if not result.success:
        raise SolverError(
            f"{scenario.source or scenario.name}: the docking OCP of arpo track did not "
            f"converge ({getattr(result, 'status', '')}, {result.iterations} iterations); "
            "no reference to track"
        )
    return result, sum(r.iterations for r in getattr(problem, "last_stages", ()) or (result,))


def dead_band_force(force: Arr, feedforward: Arr, band_N: float) -> Arr:
    """``F_ff + shrink(F - F_ff)``: the feedback part of the force ``F`` [N] (body axes)
    soft-thresholded by ``band_N`` [N], ``shrink(e) = e max(0, 1 - band / |e|)``.

    Sensor noise enters the tracker's force through its gains (``m (k_x sigma_p + k_v
    sigma_v)`` per axis) and every such zero-mean correction spends propellant; a feedback
    below the band is not commanded and a larger one is reduced by the band, so the force
    stays continuous in the error and a real deviation is still corrected (its error grows
    until its feedback exceeds the band: ``band / (m k_x)`` in position at rest).
    """
    e = np.asarray(force, dtype=float) - np.asarray(feedforward, dtype=float)
    n = float(np.linalg.norm(e))
    scale = max(0.0, 1.0 - band_N / n) if n > 0.0 else 0.0
    return np.asarray(feedforward, dtype=float) + scale * e


def reconstruct_inertial_state(m: RelativeState, orbit: TargetOrbit) -> tuple[Arr, Arr]:
    """``(x, target)``: the chaser's inertial state ``x = [b, q_wxyz, nu, Om]`` (13, the
    quaternion layout of ``RigidBody6DOF``) rebuilt from the relative measurement ``m`` and
    the target's Keplerian ``orbit`` at ``m.t`` (module docstring, step 2), and the
    target's ``[r_t, v_t, a_t]`` (9) from the orbit."""
    r, v, a, C, w, _ = orbit.kinematics(float(m.t))
    r, v, a, C, w = r[0], v[0], a[0], C[0], w[0]
    rho = np.asarray(m.rho, dtype=float)
    rho_dot = np.asarray(m.rho_dot, dtype=float)
    b = r + C @ rho
    vel = v + C @ (rho_dot + np.cross(w, rho))
    q_cl = np.asarray(m.q_chaser_to_lvlh, dtype=float)
    q_cl = q_cl / np.linalg.norm(q_cl)
    q_l = _rot_to_quat(C)
    q = _quat_mul(q_l, q_cl)
    R = quat_to_rot(q)
    x = np.concatenate([b, q, R.T @ vel, np.asarray(m.Om_chaser, dtype=float)])
    return x, np.concatenate([r, v, a])


def _rot_to_quat(R: Arr) -> Arr:
    from dynamics.batched import rot_to_quat

    return np.asarray(rot_to_quat(R), dtype=float)


def _quat_mul(p: Arr, q: Arr) -> Arr:
    from dynamics.batched import quat_mul

    out = np.asarray(quat_mul(p, q), dtype=float)
    return out / np.linalg.norm(out)


def target_hold_sample(
    m: RelativeState, orbit: TargetOrbit, target: RigidBodyParams,
    port_chaser: DockingPort, port_target: DockingPort,
    standoff_m: float = 0.0, standoff_rate_m_s: float = 0.0,
) -> ReferenceSample:  # fmt: skip
    """The docked pose rigidly attached to the measured target, as an inertial
    :class:`~guidance.control.ReferenceSample` (module docstring, step 3); with
    ``standoff_m`` [m] the pose that far out on the target port axis ``a`` (target body,
    :func:`~guidance.control.pd.docking_hold_pose`), moving out along it at
    ``standoff_rate_m_s`` [m/s] (constant over the sample: ``r_h' = s' a``, adding
    ``R_t s' a`` to ``b_r'`` and ``2 R_t (Om_t x s' a)`` to ``b_r''``)."""
    r, v, a, C, _, _ = orbit.kinematics(float(m.t))
    r, v, a, C = r[0], v[0], a[0], C[0]
    R_t = C @ quat_to_rot(np.asarray(m.q_target_to_lvlh, dtype=float))
    Om_t = np.asarray(m.Om_target, dtype=float)
    J = np.asarray(target.inertia_kgm2, dtype=float)
    Om_t_dot = np.linalg.solve(J, np.cross(J @ Om_t, Om_t))
    hold = docking_hold_pose(port_chaser, port_target, standoff_m)
    r_h = np.asarray(hold.position_m)
    r_h_dot = float(standoff_rate_m_s) * np.asarray(port_target.axis, dtype=float)
    R_ct = quat_to_rot(np.asarray(hold.q_wxyz))
    R_r = R_t @ R_ct
    b_r = r + R_t @ r_h
    b_dot = v + R_t @ (np.cross(Om_t, r_h) + r_h_dot)
    b_ddot = a + R_t @ (np.cross(Om_t_dot, r_h) + np.cross(Om_t, np.cross(Om_t, r_h))
                        + 2.0 * np.cross(Om_t, r_h_dot))  # fmt: skip
    Om_r = R_ct.T @ Om_t
    nu_r = R_r.T @ b_dot
    return ReferenceSample(R_r, b_r, Om_r, nu_r, R_ct.T @ Om_t_dot,
                           R_r.T @ b_ddot - np.cross(Om_r, nu_r))  # fmt: skip


@dataclass
class ReferenceTrackingController:
    """The SE(3) tracker as a closed-loop :class:`~guidance.control.base.Controller`
    (module docstring): measured relative state -> reconstructed inertial state -> tracker
    law against the OCP reference, then against the docked pose on the measured target.

    Attributes:
        tracker: the SE(3) tracker (its model: the controller's chaser mass properties).
        reference: the docking reference (``TARGET_LVLH`` with its ``target_orbit``).
        target: the controller's target mass properties (tumble prediction of the hold).
        ports: ``(chaser port, target port)``.
        sample_time: the design sample period [s].
        dead_band_N: soft dead band of the translational feedback [N]
            (:func:`dead_band_force`; 0: none).
        replanner: the low-rate re-planner whose newest plan is followed
            (:class:`guidance.apps.missions.replan.MinimumFuelReplanner`; ``None``: one plan).
        quantiser: the controller-side minimum impulse bit and quantum of the command
            (:class:`guidance.control.impulse.ImpulseQuantiser`; ``None``: none).
        nav_hold: the covariance-driven hold of the approach
            (:class:`guidance.apps.missions.track_hold.TrackerHold`; ``None``: none): while
            it is raised the reference is left before it enters the keep-out zone.
    """

    tracker: SE3Tracker
    reference: Reference
    target: RigidBodyParams
    ports: tuple[DockingPort, DockingPort]
    sample_time: float
    safe: PDRegulator | None = None
    max_open_loop_steps: int = 10
    dead_band_N: float = 0.0
    replanner: Any = None
    quantiser: ImpulseQuantiser | None = None
    nav_hold: Any = None

    measurement_size = MEASUREMENT_SIZE

    def __post_init__(self) -> None:
        orbit = self.reference.target_orbit
        if orbit is None:
            raise ModelParameterError(
                "ReferenceTrackingController: the reference has no target_orbit (needed to "
                "place the measured relative state in inertial space)"
            )
        self.orbit: TargetOrbit = orbit
        self.adapter = ReferenceAdapter(self.reference)
        self.t_end = float(self.reference.t_span[1])
        self._cache: dict[int, ReferenceSample] = {}
        self._t0 = 0.0
        self._holding = False
        self._failures = 0
        self._last_u = np.zeros(6)
        self._pending: list[str] = []
        if isinstance(self.max_open_loop_steps, bool) or not isinstance(
                self.max_open_loop_steps, int) or self.max_open_loop_steps < 0:
            raise ModelParameterError(
                f"ReferenceTrackingController.max_open_loop_steps = "
                f"{self.max_open_loop_steps!r} must be an int >= 0"
            )

    def reset(self, t0: float, measurement: RelativeState) -> None:
        """Sample the reference in the inertial frame at every sample instant within its
        span at once (the per-step lookup is then free)."""
        self._t0 = float(t0)
        self._holding = False
        self._failures = 0
        self._last_u = np.zeros(6)
        if self.replanner is not None:
            self.replanner.reset(t0)
        if self.quantiser is not None:
            self.quantiser.reset()
        if self.nav_hold is not None:
            self.nav_hold.reset()
        self._sample_cache(float(t0))

    def follow(self, reference: Reference, t: float) -> None:
        """Follow ``reference`` (a newer plan, same ``target_orbit``) from the sample ``t``
        [s] on: its adapter and its samples at the remaining sample instants replace the
        current plan's."""
        self.reference = reference
        self.adapter = ReferenceAdapter(reference)
        self.t_end = float(reference.t_span[1])
        self._sample_cache(float(t))

    def _sample_cache(self, t_from: float) -> None:
        """The reference's inertial samples at the sample instants from ``t_from`` on."""
        t0 = self._t0
        t_lo, t_hi = self.reference.t_span
        k0 = int(round((t_from - t0) / self.sample_time))
        k = np.arange(k0, int(np.floor((t_hi - t0) / self.sample_time + 1e-9)) + 1)
        ts = t0 + k * self.sample_time
        ts = ts[(ts >= t_lo - 1e-9) & (ts <= t_hi)]
        self._cache = {}
        if ts.size:
            from guidance.reference.adapter import to_tracker_samples

            for tk, s in zip(ts, to_tracker_samples(self.adapter.sample_inertial(ts)),
                             strict=True):  # fmt: skip
                self._cache[self._key(float(tk))] = s

    def _key(self, t: float) -> int:
        return int(round((t - self._t0) / self.sample_time * 1e6))

    def reference_sample(self, t: float, m: RelativeState) -> tuple[ReferenceSample, bool]:
        """``(sample, holding)``: the reference at ``t`` (inertial), and whether it is the
        docked hold on the measured target (past the reference's end)."""
        if t <= self.t_end + 1e-9:
            s = self._cache.get(self._key(t))
            if s is None:
                s = self.adapter.sample_at(min(max(t, self.reference.t_span[0]), self.t_end))
            return s, False
        return target_hold_sample(m, self.orbit, self.target, *self.ports), True

    def step(self, t: float, measurement: RelativeState) -> ControlDecision:
        """The tracker's command for ``[t, t + h)``."""
        t0 = time.perf_counter()
        if not measurement_is_finite(measurement):
            return self._fallback(t, None, "measurement has NaN/inf", t0)
        events, self._pending = self._pending, []
        replan_s = 0.0
        if self.replanner is not None:  # beside the loop: its time is not the sample's
            plan, notes = self.replanner.update(float(t), measurement)
            events += notes
            if plan is not None:
                self.follow(plan, float(t))
            replan_s = time.perf_counter() - t0
            t0 += replan_s
        x, _ = reconstruct_inertial_state(measurement, self.orbit)
        sample, holding = self.reference_sample(float(t), measurement)
        departed = False
        if self.nav_hold is not None:  # may leave the reference for the hold point
            sample, notes = self.nav_hold.reference(float(t), measurement, sample, self.orbit)
            events += notes
            departed = self.nav_hold.departed
        if self._failures:
            events.append(f"tracker in control again after {self._failures} fallback "
                          "samples")  # fmt: skip
            self._failures = 0
        if holding and not self._holding and not departed:
            events.append(f"reference ended at t = {self.t_end:g} s: holding the docked pose "
                          "on the measured target")  # fmt: skip
        self._holding = holding
        u = self.tracker.control(x, sample)
        if self.dead_band_N > 0.0:
            # the feed-forward force of the reference, seen in the current body axes
            R = quat_to_rot(x[3:7])
            F_ff = R.T @ (sample.R_r @ self.tracker.feedforward(sample)[0:3])
            u = np.concatenate([dead_band_force(u[0:3], F_ff, self.dead_band_N), u[3:6]])
        if self.quantiser is not None:
            u = self.quantiser.apply(u, self.sample_time)
        err = self.tracker.errors(x, sample)
        stats = {
            "solve_time_s": time.perf_counter() - t0,
            "phase": 1.0 if holding or departed else 0.0,
            "tracking_position_error_m": float(np.linalg.norm(err["x_err"])),
            "tracking_velocity_error_m_s": float(np.linalg.norm(err["upsilon"])),
            "tracking_attitude_error_rad": float(
                np.arcsin(min(1.0, float(np.linalg.norm(err["e_R"]))))),
        }  # fmt: skip
        if self.replanner is not None:
            stats["replan_time_s"] = replan_s
        if self.nav_hold is not None:  # 1 while the reference is left for the hold point
            stats["navigation_hold"] = 1.0 if departed else 0.0
        self._last_u = np.asarray(u, dtype=float)
        return ControlDecision(u, ControlStatus.OK, stats, events)

    def run_notes(self) -> tuple[str, ...]:
        """Notes on the run just flown: the re-planner's and the quantiser's figures."""
        out: list[str] = []
        if self.replanner is not None:
            out.append(self.replanner.stats.summary())
        if self.nav_hold is not None and self.nav_hold.departed:
            out.append(f"navigation hold: the reference was left {self.nav_hold.departures} "
                       "time(s) for the hold point, then flew the glide slope along the port axis")
        if self.quantiser is not None and self.quantiser.active:
            asked, sent = self.quantiser.totals
            out.append(f"impulse rule {self.quantiser.rule.value}: the law asked for "
                       f"{asked[0:3].sum():.2f} N s of thrust impulse, {sent[0:3].sum():.2f} N s "
                       f"sent (carried at the end {np.abs(self.quantiser.carry[0:3]).sum():.3f} "
                       "N s)")  # fmt: skip
        return tuple(out)

    def queue_events(self, notes: list[str]) -> None:
        """Return ``notes`` (strings) as events of the next decision (e.g. set-up
        warnings, prefixed ``SETUP_WARNING``)."""
        self._pending += [str(n) for n in notes]

    def inject_failure(self, t: float, measurement: RelativeState, cause: str) -> ControlDecision:
        """The decision for ``[t, t + h)`` when this sample's decision is lost (module
        docstring, step 4), ``cause`` logged."""
        m = measurement if measurement_is_finite(measurement) else None
        return self._fallback(t, m, cause, time.perf_counter())

    def _fallback(self, t: float, m: RelativeState | None, cause: str,
                  t0: float) -> ControlDecision:  # fmt: skip
        """Open-loop reference, then the safe hold (module docstring, step 4)."""
        events, self._pending = self._pending, []
        self._failures += 1
        n = self._failures
        departed = self.nav_hold is not None and self.nav_hold.departed
        if n <= self.max_open_loop_steps:
            if t <= self.t_end + 1e-9 and not departed:
                s = self.reference_sample(float(t), m)[0] if m is not None else (
                    self._cache.get(self._key(t)) or self.adapter.sample_at(
                        min(max(t, self.reference.t_span[0]), self.t_end)))
                x_ref = np.concatenate([np.asarray(s.b_r, dtype=float).reshape(3),
                                        _rot_to_quat(np.asarray(s.R_r, dtype=float)),
                                        np.asarray(s.nu_r, dtype=float).reshape(3),
                                        np.asarray(s.Om_r, dtype=float).reshape(3)])
                u = np.asarray(self.tracker.control(x_ref, s), dtype=float)
                how = "flying the reference open loop (its feed-forward)"
            else:
                u = self._last_u.copy()
                how = "holding the last command"
            events.append(f"{cause}; {how}, sample {n} of {self.max_open_loop_steps}")
            return ControlDecision(u, ControlStatus.FALLBACK_SHIFTED_PLAN,
                                   {"solve_time_s": time.perf_counter() - t0,
                                    "consecutive_failures": float(n)}, events)  # fmt: skip
        if m is not None and self.safe is not None:
            d = self.safe.step(t, m)
            u = np.asarray(d.u_body, dtype=float)
            how = (f"SAFE FALLBACK (PD hold at "
                   f"{np.round(self.safe.hold.position_m, 2).tolist()} m, target body)")
        else:
            u = np.zeros(6)
            how = "SAFE FALLBACK: zero command (free drift)"
        if not np.all(np.isfinite(u)):
            u, how = np.zeros(6), "safe command not finite: zero command (free drift)"
        if n == self.max_open_loop_steps + 1 or m is None:
            events.append(f"{cause}; {how}")
        return ControlDecision(u, ControlStatus.FALLBACK_SAFE,
                               {"solve_time_s": time.perf_counter() - t0,
                                "consecutive_failures": float(n)}, events)  # fmt: skip


def _replanner(ts: Any, info: dict[str, Any], config: ClosedLoopConfig) -> Any:
    """The re-planner of ``[closed_loop.track] replan_period_s`` (``None`` without it, or
    when the flown plan is not a minimum-fuel one)."""
    if ts.replan_period_s is None or info["plan"] == "objective":
        return None
    from guidance.apps.missions.replan import MinimumFuelReplanner, ReplanSettings

    return MinimumFuelReplanner(info["scenario"], info["problem"], info["result"], config,
                                ReplanSettings(ts.replan_period_s, ts.replan_latency_s,
                                               ts.replan_stop_s))  # fmt: skip


def _quantiser(ts: Any, config: ClosedLoopConfig) -> ImpulseQuantiser | None:
    """The controller-side impulse rule of ``[closed_loop.track] impulse_rule`` with the
    plant's minimum bits (``[closed_loop.actuators]``) and the quantum on the force axes."""
    rule = ImpulseRule.parse(ts.impulse_rule)
    if rule is ImpulseRule.NONE:
        return None
    act = config.actuators
    q = ts.impulse_quantum_Ns
    return ImpulseQuantiser(rule, (act.min_impulse_bit_Ns,) * 3 + (act.min_angular_impulse_bit_Nms,)
                            * 3, (q, q, q, None, None, None))


def tracking_controller(
    scenario: Scenario, config: ClosedLoopConfig, plant: TruthPlant, progress: bool = False,
    solver_log: SolverLog | None = None,
) -> tuple[ReferenceTrackingController, tuple[str, ...]]:
    """The ``track`` mode's controller for ``scenario`` (module docstring) and setup notes.

    The solver's standard error while the reference is built and solved is captured into
    ``solver_log`` (``guidance.apps.solve.solver_log``, as ``arpo solve`` does: warnings
    counted, other lines passed on). The set-up warnings (Python warnings raised meanwhile,
    and the count of captured solver warnings) become events of the controller's first
    step, marked ``SETUP_WARNING``: the closed loop logs them and prints each as one line,
    as it does for the NMPC's."""
    ts = config.track
    log = solver_log if solver_log is not None else SolverLog(None)
    with warnings.catch_warnings(record=True) as caught, capture_solver_output(log, "reference"):
        warnings.simplefilter("always")
        ref, info = solve_docking_reference(
            scenario, ts.ocp_limit_fraction, progress, ts.minimum_fuel_time_s, config,
            unit_plan=scenario.actuators is not None and ts.reference_ocp == "actuators")
    pending = [f"{SETUP_WARNING}{w.category.__name__}: {str(w.message).splitlines()[0]}"
               for w in caught]  # fmt: skip
    summary = log.summary()
    if summary is not None:
        pending.append(f"{SETUP_WARNING}reference solve: {summary}")
    params = plant.config.controller_params()
    model = RigidBody6DOF(params.chaser, gravity=GravityModel.FULL_BODY,
                          central_body=plant.config.central_body)  # fmt: skip
    tracker = SE3Tracker(model, ts.gains, compensate_gravity=True,
                         translation_frame=ts.translation_frame)  # fmt: skip
    orbit = ref.target_orbit
    n = (math.sqrt(orbit.mu / orbit.elements.a ** 3) if orbit is not None else 0.0)
    safe = PDRegulator(params.chaser, docking_hold_pose(*config.ports,
                                                        config.nmpc.plan.hold_standoff_m),
                       FallbackPolicy().safe_gains, n)  # fmt: skip
    ctrl = ReferenceTrackingController(tracker, ref, params.target, config.ports,
                                       config.sample_time_s, safe=safe,
                                       dead_band_N=ts.dead_band_N,
                                       replanner=_replanner(ts, info, config),
                                       quantiser=_quantiser(ts, config))  # fmt: skip
    ctrl.queue_events(pending)
    rates = tracker.rates()
    kind = {"minimum_fuel": "minimum-fuel OCP", "minimum_fuel_path": "minimum-fuel OCP "
            "(smoothing path: the direct optimum left the corridor)"}.get(
        info["plan"], "OCP" if ts.minimum_fuel_time_s is None else
        "OCP (scenario objective: the minimum-fuel optima left the corridor)")
    vscmg_plan = "unit_margins" in info
    if vscmg_plan:
        kind = "VSCMG docking OCP" + (" (scenario objective: the VSCMG NLP has no minimum-fuel"
                                      " form)" if ts.minimum_fuel_time_s is not None else "")
    notes: tuple[str, ...] = (
        f"{kind} ({ts.ocp_limit_fraction:.0%} of the limits) solved in {info['solve_s']:.1f} s "
        f"(build {info['build_s']:.1f} s, {int(info['iterations'])} iterations): docking "
        f"time T = {info['T_s']:.4g} s",
        f"SE(3) tracker ({ts.translation_frame.value}): rates {rates.translational:.3g} / "
        f"{rates.attitude_local:.3g} 1/s (translation / attitude)",
    )
    if vscmg_plan:
        notes = (*notes, _unit_plan_note(info))
    return ctrl, notes


def _unit_plan_note(info: dict[str, Any]) -> str:
    """One line: the VSCMG plan re-simulated through the full model (its port error at
    ``T`` and the units' margins against the plan's limits)."""
    v, mg = info["verification"], info["unit_margins"]
    return (f"VSCMG plan re-simulated (CVODES, full model, {info['verify_s']:.1f} s): port "
            f"error at T {v.terminal_position_error_m * 1e3:.2f} mm, singularity measure min "
            f"{mg.singularity_min:.3g} (margin {mg.singularity_margin:.3g}), gimbal-rate "
            f"margin {mg.gimbal_rate_margin_rad_s:.3g} rad/s, wheel-speed margin "
            f"{mg.wheel_speed_margin_rad_s:.3g} rad/s, stored-momentum margin "
            f"{mg.stored_momentum_margin_Nms:.3g} N m s")

