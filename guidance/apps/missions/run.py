"""Fly a docking scenario in closed loop on the truth plant: ``arpo nmpc`` / ``arpo track``.

:func:`run_closed_loop_scenario` builds, from a docking :class:`~guidance.scenario.Scenario`
and its ``[closed_loop]`` table (:mod:`guidance.scenario.closed_loop`):

1. the truth plant (:class:`~guidance.plant.TruthPlant`): TRUE mass properties of
   ``[chaser]``/``[target]``, the initial states of the scenario, the ``[actuators]`` limits
   plus the closed-loop actuator effects, the sensor model (seed overridable), the
   mass-property mismatch the controllers see;
2. the controller of the mode:

   * ``"nmpc"``: :class:`~guidance.control.nmpc.NmpcDockingController` (RTI by default)
     on the mismatched model, with the scenario's keep-out zone and approach cone;
   * ``"track"``: the scenario's docking OCP solved with a fraction of the actuator limits,
     its reference followed by the SE(3) tracker (:mod:`guidance.apps.missions.track`);

3. :func:`~guidance.sim.run_closed_loop` with the success criteria, the safety
   monitor, the injected faults of ``[closed_loop.faults]`` (:mod:`guidance.sim.faults`)
   and the same fallback chain as the API: measurements with NaN/inf are forwarded to the
   controller, whose own chain handles them (NMPC: shifted plan, then the safe PD hold;
   tracker: the reference open loop, then the safe hold), and the loop's guard falls back
   on that safe PD hold (then zero) if the controller itself fails (and, with
   ``[navigation] mode = "ekf"``, the navigation estimator of :mod:`guidance.navigation` as
   ``PlantInputs.navigation``: the controller is fed its estimate, ``navigation.csv`` and a
   ``navigation`` block in ``summary.json`` record it); logging into ``out_dir``
   (``steps.csv``, ``events.jsonl``, ``snapshot.npz``, ``manifest.json``) or in memory
   (``out_dir=None``), then ``summary.json`` (the metrics of
   :meth:`MissionOutcome.metrics` and the faults and fallbacks) next to the log, and in
   track mode the tracked reference (``tracked_reference.npz``,
   ``guidance.io.export.write_npz`` format) and ``solver.log`` (its reference solve's
   solver output, when there was any); with VSCMG units (``[actuators] type = "vscmg"``)
   ``vscmg.csv``, the units' gimbal angles and rates, wheel speeds, stored momentum and
   singularity measure per sample (:mod:`guidance.plant.vscmg_record`), and the units'
   metrics (:data:`guidance.apps.missions.vscmg.VSCMG_METRIC_KEYS`).

The plots are written by :func:`guidance.apps.missions.plots.plot_mission` (the CLI does it
unless ``--no-plots``).
"""

from __future__ import annotations

import json
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from dynamics.batched import quat_conj, quat_log, quat_mul
from dynamics.errors import ScenarioError, SolverError
from guidance.apps.missions.margins import keep_out_margins
from guidance.apps.missions.optimal import (
    MinimumFuelReference,
    minimum_fuel_reference,
    optimality_ratio,
)
from guidance.apps.missions.verdict import not_docked_cause
from guidance.control.base import Controller, ControlStatus
from guidance.control.fault_hold import FaultHold, FaultHoldConfig
from guidance.control.nav_hold import CovarianceHold
from guidance.control.pd import docking_hold_pose
from guidance.io.atomic import atomic_open
from guidance.io.export.manifest import to_jsonable
from guidance.io.folders import prepare_output_folder
from guidance.navigation.estimator import NavigationEstimator
from guidance.plant import TruthPlant, TruthPlantConfig
from guidance.plant.thruster_health import ThrusterFdir
from guidance.plant.vscmg_truth import VscmgTruthPlant
from guidance.reference.trajectory import Reference
from guidance.scenario import Scenario
from guidance.scenario.closed_loop import ClosedLoopConfig, closed_loop_config
from guidance.sim.faults import fault_counts
from guidance.sim.health import HealthAwareController
from guidance.sim.loop import ClosedLoopResult, DockingChecks, PlantInputs, run_closed_loop
from guidance.sim.options import GuardOptions, RecordOptions
from guidance.sim.status import TerminationStatus
from ocp.problems.docking.envelope import DockingEnvelope, docking_envelope
from ocp.problems.docking.precheck import check_closed_loop
from ocp.problems.docking.problem import docking_model
from ocp.problems.docking.spec import DockingSpec

__all__ = [
    "COUNT_METRICS",
    "METRIC_KEYS",
    "MODES",
    "MissionOutcome",
    "build_plant",
    "keep_out_margins",
    "run_closed_loop_scenario",
    "summary_text",
]

#: Closed-loop modes.
MODES = ("nmpc", "track")

#: Keys of :meth:`MissionOutcome.metrics` (all floats; NaN where undefined).
#: The metrics that are counts: integers (``docked`` is 0 or 1), so JSON writes ``3``, not
#: ``3.0``; every other metric is a float (NaN where undefined).
COUNT_METRICS = ("docked", "steps", "fallback_count", "guard_count", "fault_count",
                 "nonfinite_commands", "keep_out_violations")  # fmt: skip

METRIC_KEYS = (
    "docked", "time_to_dock_s", "t_end_s", "steps", "delta_v_m_s",
    "terminal_position_error_m", "terminal_velocity_error_m_s",
    "terminal_attitude_error_deg", "terminal_axis_misalignment_deg",
    "terminal_roll_error_deg", "terminal_rate_error_deg_s",
    "solve_time_mean_s", "solve_time_median_s", "solve_time_p95_s", "solve_time_max_s",
    "fallback_count", "guard_count", "min_keep_out_margin_m", "setup_time_s", "wall_time_s",
    "fault_count", "nonfinite_commands", "keep_out_violations",
    "tumble_rate_deg_s", "max_tumble_rate_deg_s", "max_tumble_rate_worst_axis_deg_s",
    "optimal_delta_v_m_s", "delta_v_ratio_to_optimal",
)  # fmt: skip

_FALLBACK_STATUSES = (ControlStatus.FALLBACK_SHIFTED_PLAN.value, ControlStatus.FALLBACK_SAFE.value)


def build_plant(config: ClosedLoopConfig, scenario: Scenario, *,
                units_commanded: bool = False) -> TruthPlant:  # fmt: skip
    """The truth plant of a scenario's closed loop (module docstring, step 1); with
    ``[actuators] type = "vscmg"`` the VSCMG chaser's (:mod:`guidance.apps.missions.vscmg`),
    commanded at its units with ``units_commanded`` (the NMPC on the VSCMG model,
    :mod:`guidance.apps.missions.vscmg_nmpc`)."""
    spec: Any = scenario.spec
    if scenario.actuators is not None and units_commanded:
        from guidance.apps.missions.vscmg_nmpc import build_unit_plant

        return build_unit_plant(config, scenario, scenario.actuators)
    if scenario.actuators is not None:
        from guidance.apps.missions.vscmg import build_vscmg_plant

        return build_vscmg_plant(config, scenario, scenario.actuators)
    cfg = TruthPlantConfig(spec.chaser, spec.target, gravity=config.gravity,
                           actuators=config.actuators, sensors=config.sensors,
                           mismatch=config.mismatch)  # fmt: skip
    return TruthPlant(cfg, config.initial)


def _attitude_error_rad(result: ClosedLoopResult, config: ClosedLoopConfig) -> float:
    """Rotation angle [rad] between the chaser's final attitude and the docked one (mated
    ports on the TRUE target: ``R_t R_ct``, :func:`~guidance.control.pd.docking_hold_pose`)."""
    st = result.final_state
    q_ct = docking_hold_pose(*config.ports).q_wxyz
    q_ref = quat_mul(st.target.q_wxyz, q_ct)
    q_e = quat_mul(quat_conj(q_ref), st.chaser.q_wxyz)
    return float(np.linalg.norm(quat_log(q_e / np.linalg.norm(q_e))))


@dataclass(frozen=True, eq=False)
class MissionOutcome:
    """What :func:`run_closed_loop_scenario` did.

    Attributes:
        result: the closed loop's result (status, final errors, timing, the log).
        out_dir: the run folder (``None``: logged in memory only).
        mode: ``"nmpc"`` or ``"track"``.
        scenario: the scenario flown.
        config: its validated ``[closed_loop]`` (with the seed used).
        setup_time_s: building the controller (NMPC build and cold start, or the OCP
            solve of the track mode) [s].
        wall_time_s: the whole call [s].
        files: written files by role (``'summary'``, ``'manifest'``, ``'steps'``, ...).
        notes: setup facts for the summary (e.g. the OCP's horizon).
        reference: track mode: the OCP reference that was tracked (``TARGET_LVLH``);
            ``None`` for the NMPC.
        plant: the truth plant at the end of the run (with ``[actuators] type = "vscmg"``
            a :class:`~guidance.plant.vscmg_truth.VscmgTruthPlant`: its gimbal angles,
            wheel speeds and smallest singularity measure).
        navigation: the navigation estimator when ``[navigation] mode = "ekf"`` (its log
            and :meth:`~guidance.navigation.NavigationEstimator.summary`), else ``None``.
        envelope: the docking envelope of the scenario (the largest dockable tumbles,
            :mod:`ocp.problems.docking.envelope`).
        optimal: the open-loop minimum-fuel docking in the achieved docking time
            (``compare_optimal``; ``None`` when not asked for, not docked, or not solved:
            the reason is in ``notes``).
        navigation_hold: the covariance-driven hold (``[navigation.hold]`` with a
            threshold, the NMPC or the tracker on the estimate), else ``None``.
    """

    result: ClosedLoopResult
    out_dir: Path | None
    mode: str
    scenario: Scenario
    config: ClosedLoopConfig
    setup_time_s: float
    wall_time_s: float
    files: dict[str, Path] = field(default_factory=dict)
    notes: tuple[str, ...] = ()
    reference: Reference | None = None
    plant: TruthPlant | None = None
    navigation: NavigationEstimator | None = None
    envelope: DockingEnvelope | None = None
    optimal: MinimumFuelReference | None = None
    navigation_hold: CovarianceHold | None = None

    @property
    def docked(self) -> bool:
        """True when the run ended docked."""
        return self.result.status is TerminationStatus.DOCKED

    @property
    def exit_code(self) -> int:
        """0 docked, 1 otherwise (``arpo nmpc`` / ``arpo track`` exit status)."""
        return 0 if self.docked else 1

    def metrics(self) -> dict[str, float]:
        """Scalar figures of the run (:data:`METRIC_KEYS`), SI except ``_deg`` keys; the
        counts (``docked`` 0/1, ``steps``, ``fallback_count``, ``guard_count``) are ints.

        ``delta_v_m_s`` is the loop's ``sum |phi_applied| dt / m_true``; ``time_to_dock_s``
        the docking time after the start (NaN if not docked); ``terminal_*`` the TRUE port
        errors at the last sample (attitude: the rotation angle to the docked attitude);
        ``solve_time_*`` the wall time of the controller calls (one per step: NMPC
        feedback + preparation, or the tracker law); ``fallback_count`` the commanded steps
        whose command was not the controller's nominal one (shifted plan, safe fallback,
        or replaced by the loop's guard); ``min_keep_out_margin_m`` the smallest
        ``|rho| - R_keep_out`` on the TRUE trajectory where the keep-out rule applies
        (:func:`keep_out_margins`; negative = violation; NaN without a keep-out check);
        ``fault_count`` the injected faults that started (``fault`` events);
        ``nonfinite_commands`` the commanded steps whose command sent to the plant had
        NaN/inf (the guard makes it 0); ``keep_out_violations`` the logged TRUE states
        inside the keep-out sphere outside the corridor (margin < 0).
        ``optimal_delta_v_m_s`` the open-loop minimum-fuel delta-v from the same start in
        the achieved docking time and ``delta_v_ratio_to_optimal`` the run's delta-v over it
        (the optimality gap, :mod:`guidance.apps.missions.optimal`; NaN without it).
        """
        r = self.result
        e = r.final_errors
        ctl = r.timing.get("controller", {})
        statuses = r.fallbacks.get("controller_status", {})
        guards = int(sum(r.fallbacks.get("guard", {}).values()))
        margins = keep_out_margins(r.log["rel_truth"], self.config)
        finite = margins[np.isfinite(margins)]
        has_ko = self.config.safety is not None and self.config.safety.keep_out_radius_m
        nan = math.nan
        out: dict[str, float] = {
            "docked": 1 if self.docked else 0,  # counts are integers in the JSON
            "time_to_dock_s": (r.t_end - r.t_start) if self.docked else nan,
            "t_end_s": float(r.t_end),
            "steps": int(r.steps),
            "delta_v_m_s": float(r.delta_v_m_s),
            "terminal_position_error_m": e.position_error_m if e else nan,
            "terminal_velocity_error_m_s": e.relative_speed_m_s if e else nan,
            "terminal_attitude_error_deg": math.degrees(_attitude_error_rad(r, self.config)),
            "terminal_axis_misalignment_deg": math.degrees(e.axis_misalignment_rad) if e
            else nan,
            "terminal_roll_error_deg": math.degrees(abs(e.roll_error_rad)) if e else nan,
            "terminal_rate_error_deg_s": math.degrees(e.angular_rate_rad_s) if e else nan,
            "solve_time_mean_s": float(ctl.get("mean", nan)),
            "solve_time_median_s": float(ctl.get("median", nan)),
            "solve_time_p95_s": float(ctl.get("p95", nan)),
            "solve_time_max_s": float(ctl.get("max", nan)),
            "fallback_count": int(sum(int(statuses.get(s, 0)) for s in _FALLBACK_STATUSES)
                                  + guards),
            "guard_count": int(guards),
            "min_keep_out_margin_m": (float(np.min(finite)) if (has_ko and finite.size)
                                      else nan),
            "setup_time_s": float(self.setup_time_s),
            "wall_time_s": float(self.wall_time_s),
            "fault_count": int(sum(fault_counts(r.log.events).values())),
            "nonfinite_commands": nonfinite_commands(r),
            "keep_out_violations": int(np.sum(finite < 0.0)) if has_ko else 0,
            "optimal_delta_v_m_s": (self.optimal.delta_v_m_s if self.optimal is not None
                                    else nan),
            "delta_v_ratio_to_optimal": optimality_ratio(r.delta_v_m_s, self.optimal),
        }  # fmt: skip
        env = self.envelope
        out["tumble_rate_deg_s"] = math.degrees(env.rate_rad_s) if env else nan
        out["max_tumble_rate_deg_s"] = math.degrees(env.max_rate_rad_s) if env else nan
        out["max_tumble_rate_worst_axis_deg_s"] = (math.degrees(env.max_rate_worst_rad_s)
                                                   if env else nan)  # fmt: skip
        if isinstance(self.plant, VscmgTruthPlant) and self.scenario.actuators is not None:
            from guidance.apps.missions.vscmg import vscmg_metrics

            out.update(vscmg_metrics(self.plant, self.scenario.actuators))
        return out

    def fault_summary(self) -> dict[str, Any]:
        """The faults that started by kind, and the fallbacks used: samples by controller
        status (``fallback_shifted_plan``, ``fallback_safe``) and loop-guard substitutions
        by cause (``summary.json`` ``faults`` entry)."""
        r = self.result
        statuses = r.fallbacks.get("controller_status", {})
        return {
            "faults": fault_counts(r.log.events),
            "fallback_samples": {s: int(statuses.get(s, 0)) for s in _FALLBACK_STATUSES},
            "guard": {str(k): int(v) for k, v in r.fallbacks.get("guard", {}).items()},
        }

    def fault_line(self) -> str:
        """One console line: the faults seen and the fallbacks used."""
        f = self.fault_summary()
        seen = ", ".join(f"{k} {v}" for k, v in f["faults"].items()) or "none"
        fb = f["fallback_samples"]
        guard = sum(f["guard"].values())
        return (f"[faults] injected: {seen}; fallbacks: shifted plan "
                f"{fb[ControlStatus.FALLBACK_SHIFTED_PLAN.value]} samples, safe hold "
                f"{fb[ControlStatus.FALLBACK_SAFE.value]} samples, loop guard {guard}; "
                f"non-finite commands {self.metrics()['nonfinite_commands']}")
    @property
    def not_docked_cause(self) -> str | None:
        """Why the run did not dock, one sentence (``None`` when docked;
        :mod:`guidance.apps.missions.verdict`)."""
        return not_docked_cause(self.result, self.scenario.spec, self.config, self.mode)

    def summary_text(self) -> str:
        """The summary block printed by ``arpo nmpc`` / ``arpo track``."""
        return summary_text(self)


def nonfinite_commands(result: ClosedLoopResult) -> int:
    """Commanded rows of the log whose command sent to the plant has NaN/inf."""
    log = result.log
    u = np.asarray(log["u_command"], dtype=float)[log.commanded_rows]
    return int(np.sum(~np.all(np.isfinite(u), axis=1))) if u.size else 0


def _controller(mode: str, scenario: Scenario, config: ClosedLoopConfig, plant: TruthPlant,
                progress: bool, solver_log: Any = None,
                ) -> tuple[Controller, tuple[str, ...]]:  # fmt: skip
    spec: Any = scenario.spec
    if mode == "nmpc" and config.nmpc.model == "vscmg":
        from guidance.apps.missions.vscmg_nmpc import unit_nmpc_controller
        from guidance.plant.vscmg_unit_truth import VscmgUnitTruthPlant

        if not isinstance(plant, VscmgUnitTruthPlant):  # build_plant(units_commanded=True)
            raise ScenarioError("[closed_loop.nmpc] model = \"vscmg\" flies the VSCMG chaser "
                                "commanded at its units: [actuators] type = \"vscmg\"")
        return unit_nmpc_controller(scenario, config, plant)
    if mode == "nmpc":
        from guidance.control.nmpc import NmpcDockingController

        pc, pt = config.ports
        ctrl = NmpcDockingController.for_plant(plant, pc, pt, spec.actuators, spec.constraints,
                                               config.nmpc.config, config.nmpc.plan)
        cfg = config.nmpc.config
        note = (f"NMPC {cfg.mode.value} (N = {cfg.N} x {cfg.sample_time_s:g} s), hold point "
                f"{config.nmpc.plan.hold_standoff_m:g} m out on the port axis, built in "
                f"{ctrl.nmpc.build_time_s:.1f} s")  # fmt: skip
        return ctrl, (note,)
    from guidance.apps.missions.track import tracking_controller

    return tracking_controller(scenario, config, plant, progress, solver_log)


def _health_wiring(controller: Controller, safe: Any, config: ClosedLoopConfig,
                   scenario: Scenario, plant: TruthPlant) -> tuple[Controller, Any]:
    """The controller (and the guard's fallback) flown with the thruster FDIR's health
    report (:mod:`guidance.sim.health`), with the fault-tolerant hold unless
    ``[closed_loop.faults] fault_hold = false`` or there is no keep-out radius."""
    plan = config.faults
    fdir = ThrusterFdir(plant.config.actuators, plan.detection_latency_s)
    radius = _keep_out_radius(config, scenario)
    hold = None
    if plan.fault_hold and radius is not None:
        tg = plant.state.target
        n = math.sqrt(plant.config.central_body.mu / float(np.linalg.norm(tg.b)) ** 3)
        hold = FaultHold(plant.config.controller_params().chaser, config.ports[1],
                         FaultHoldConfig(radius), n, config.sample_time_s)
    wrapped = HealthAwareController(controller, fdir, hold)
    return wrapped, (None if safe is None else HealthAwareController(safe, fdir))
def _unit_adapter() -> Any:
    from guidance.sim.vscmg_unit_loop import UnitCommandAdapter

    return UnitCommandAdapter


def _vscmg_notes(plant: TruthPlant, scenario: Scenario) -> tuple[str, ...]:
    """With a VSCMG chaser: the smallest singularity measure against the floor, the peak
    wheel speed against its bound and the peak stored momentum of the run (truth)."""
    from guidance.plant.vscmg_truth import VscmgTruthPlant

    units = scenario.actuators
    if not isinstance(plant, VscmgTruthPlant) or units is None:
        return ()
    lo, hi = units.wheel_speed_bounds_rad_s
    return (f"VSCMG units: smallest singularity measure m = {plant.singularity_min:.4g} "
            f"(floor {units.singularity_floor:g}), peak wheel speed "
            f"{plant.wheel_speed_peak:.1f} rad/s (bounds {lo:.1f} .. {hi:.1f}), peak stored "
            f"momentum {plant.stored_momentum_max:.3g} N m s",)  # fmt: skip


def _refuse_appendages(spec: DockingSpec, mode: str) -> None:
    """A scenario with ``[[keep_out.ellipsoids]]`` is refused: the closed loop's NMPC, its
    safety monitor and the keep-out metric model the keep-out sphere only, so an appendage
    would be neither avoided nor checked (``arpo solve`` plans around it and verifies it)."""
    zones = spec.constraints.keep_out_ellipsoids
    if zones:
        names = ", ".join(z.name for z in zones)
        raise ScenarioError(
            f"[keep_out.ellipsoids] ({names}): the closed loop ({mode}) does not model "
            "appendage keep-out ellipsoids yet (its NMPC, safety monitor and keep-out margin "
            "see the [keep_out] sphere only): remove [[keep_out.ellipsoids]] to fly it in "
            "closed loop, or plan around them with arpo solve"
        )


def _keep_out_radius(config: ClosedLoopConfig, scenario: Scenario) -> float | None:
    """The larger of the safety monitor's keep-out radius and the scenario's keep-out
    zone's largest semi-axis [m]; ``None`` without either."""
    ko = getattr(getattr(scenario.spec, "constraints", None), "keep_out", None)
    radii = [float(r) for r in (getattr(config.safety, "keep_out_radius_m", None),
                                None if ko is None else float(np.max(ko.semi_axes_m)))
             if r is not None]  # fmt: skip
    return max(radii) if radii else None


def _attach_hold(controller: Controller, config: ClosedLoopConfig,
                 nav: NavigationEstimator | None,
                 scenario: Scenario | None = None) -> CovarianceHold | None:
    """The covariance-driven hold of ``[navigation.hold]`` on a controller that supports
    it, watching the estimator's covariance: the NMPC's ``hold``, or the tracker's
    ``nav_hold`` (:mod:`guidance.apps.missions.track_hold`, with the scenario's keep-out
    radius and the hold point and approach speed of ``[closed_loop.nmpc]``); ``None``
    otherwise."""
    settings = config.navigation.hold
    if nav is None or not settings.enabled:
        return None
    hold = CovarianceHold(settings, nav.uncertainty)
    if hasattr(controller, "hold"):
        controller.hold = hold  # NmpcDockingController.hold
        return hold
    if scenario is None:
        return None
    from guidance.apps.missions.track_hold import tracker_hold

    plan = config.nmpc.plan
    attached = tracker_hold(controller, hold, _keep_out_radius(config, scenario),
                            plan.hold_standoff_m, plan.approach_speed_m_s)  # fmt: skip
    return hold if attached is not None else None


def _attach_inertia(controller: Controller, nav: NavigationEstimator | None) -> bool:
    """With navigation on, the NMPC predicts the tumble with the estimator's target inertia
    (:meth:`NavigationEstimator.target_inertia_kgm2`: the nominal one, or the MHE's ratios
    once observable) instead of its model's; True when attached."""
    if nav is None or not hasattr(controller, "target_inertia"):
        return False
    controller.target_inertia = nav.target_inertia_kgm2  # NmpcDockingController
    return True


def _fmt(v: float, scale: float = 1.0, spec: str = ".3g") -> str:
    return "n/a" if not math.isfinite(v) else format(v * scale, spec)


def _gap_text(outcome: MissionOutcome) -> str:
    opt = outcome.optimal
    if opt is None:
        return ""
    ratio = optimality_ratio(outcome.result.delta_v_m_s, opt)
    return (f" ({ratio:.2f} x the open-loop minimum fuel {opt.delta_v_m_s:.3f} m/s in "
            f"{opt.docking_time_s:.1f} s, N = {opt.N})")


def summary_text(outcome: MissionOutcome) -> str:
    """Multi-line summary of a run: outcome, final errors against the criteria, delta-v,
    solve times, fallbacks, keep-out margin, files."""
    r, m, c = outcome.result, outcome.metrics(), outcome.config.success
    verdict = "DOCKED" if outcome.docked else f"NOT DOCKED ({r.status.value})"
    lines = [
        f"[summary] {outcome.scenario.name}, mode {outcome.mode}: {verdict}",
        f"  reason            {r.reason}",
        f"  time to dock      {_fmt(m['time_to_dock_s'], spec='.1f')} s "
        f"(run ended at t = {r.t_end:.1f} s, {r.steps} steps of {r.sample_time:g} s)",
        f"  port error        {_fmt(m['terminal_position_error_m'], 100.0)} cm "
        f"(limit {c.max_position_error_m * 100:.3g} cm)",
        f"  relative speed    {_fmt(m['terminal_velocity_error_m_s'], 1e3)} mm/s "
        f"(limit {c.max_relative_speed_m_s * 1e3:.3g} mm/s)",
        f"  axis misalignment {_fmt(m['terminal_axis_misalignment_deg'])} deg "
        f"(limit {math.degrees(c.max_axis_misalignment_rad):.3g} deg); roll "
        f"{_fmt(m['terminal_roll_error_deg'])} deg (limit "
        f"{math.degrees(c.max_roll_error_rad):.3g} deg); attitude "
        f"{_fmt(m['terminal_attitude_error_deg'])} deg",
        f"  relative rate     {_fmt(m['terminal_rate_error_deg_s'])} deg/s "
        f"(limit {math.degrees(c.max_angular_rate_rad_s):.3g} deg/s)",
        f"  delta-v           {m['delta_v_m_s']:.3f} m/s" + _gap_text(outcome),
        f"  solve time        median {_fmt(m['solve_time_median_s'], 1e3)} ms, p95 "
        f"{_fmt(m['solve_time_p95_s'], 1e3)} ms, max {_fmt(m['solve_time_max_s'], 1e3)} ms "
        f"(sample time {r.sample_time * 1e3:g} ms)",
        f"  fallbacks         {int(m['fallback_count'])} steps (loop guard "
        f"{int(m['guard_count'])})",
        f"  keep-out margin   {_fmt(m['min_keep_out_margin_m'], spec='.3f')} m (smallest "
        "|rho| - R outside the corridor, truth)",
        f"  wall time         {m['wall_time_s']:.1f} s (setup {m['setup_time_s']:.1f} s)",
    ]  # fmt: skip
    if outcome.navigation is not None:
        nv = outcome.navigation.summary()
        lines.append(
            f"  navigation        EKF: mean NEES {_fmt(nv.get('nees_mean', math.nan))} "
            f"({nv.get('nees_dof')} dof), mean NIS {_fmt(nv.get('nis_mean', math.nan))} "
            f"({nv.get('nis_dof')} dof), {nv.get('updates_rejected', 0)} samples gated out; "
            f"final errors {_fmt(nv.get('final_position_error_m', math.nan), 100.0)} cm, "
            f"target {_fmt(nv.get('final_target_attitude_error_deg', math.nan))} deg, "
            f"{_fmt(nv.get('final_target_rate_error_deg_s', math.nan))} deg/s")
        if "mhe" in nv:
            lines.append(f"  inertia MHE       {nv['mhe']['report']}")
    if outcome.navigation_hold is not None:
        hs = outcome.navigation_hold.summary(r.t_end)
        lines.append(f"  navigation hold   {hs['holds']} holds, {hs['held_s']:.0f} s held"
                     + (" (still holding at the end)" if hs["active_at_end"] else ""))
    if "min_singularity_measure" in m:
        from guidance.apps.missions.vscmg import vscmg_summary_line

        lines.append(vscmg_summary_line(m))
    if math.isfinite(m["max_tumble_rate_deg_s"]):
        lines.append(f"  envelope          tumble {m['tumble_rate_deg_s']:.3g} deg/s; dockable up "
                     f"to {m['max_tumble_rate_deg_s']:.3g} deg/s about this axis, "
                     f"{m['max_tumble_rate_worst_axis_deg_s']:.3g} deg/s about any")
    cause = outcome.not_docked_cause
    if cause is not None:
        lines.append(f"  why not docked    {cause}")
    lines += [f"  note              {n}" for n in outcome.notes]
    if outcome.out_dir is not None:
        lines.append(f"  run folder        {outcome.out_dir}")
    return "\n".join(lines)


#: Files of an earlier mission in the same folder, removed first (the closed-loop log
#: rewrites its own): a failed or shorter run never leaves an old summary or plot behind.
STALE_NAMES = ("summary.json", "tracked_reference.npz", "trajectory.png",
               "docking_errors.png", "commands.png", "solve_times.png", "navigation.csv",
               "navigation.png", "solver.log", "vscmg.csv")


def _clean(out: Path) -> None:
    for name in STALE_NAMES:
        path = out / name
        if path.is_file():
            path.unlink()


def _write_summary(path: Path, outcome: MissionOutcome) -> Path:
    r = outcome.result
    doc = {
        "kind": "closed_loop_mission",
        "scenario": outcome.scenario.name,
        "source": outcome.scenario.source,
        "mode": outcome.mode,
        "status": r.status.value,
        "reason": r.reason,
        "not_docked_cause": outcome.not_docked_cause,
        "seed": outcome.config.sensors.seed,
        "metrics": outcome.metrics(),
        "notes": list(outcome.notes),
        "final_criteria": r.final_evaluation.as_dict() if r.final_evaluation else None,
        "navigation": (outcome.navigation.summary() if outcome.navigation is not None
                       else {"mode": "ideal"}),
        "navigation_hold": (outcome.navigation_hold.summary(r.t_end)
                            if outcome.navigation_hold is not None else None),
        "faults": outcome.fault_summary(),
        "optimal_reference": outcome.optimal.as_dict() if outcome.optimal else None,
    }
    with atomic_open(path, "w") as fh:
        json.dump(to_jsonable(doc, "summary"), fh, indent=2)
        fh.write("\n")
    return path


def _optimal_reference(scenario: Scenario, result: ClosedLoopResult, N: int, progress: bool
                       ) -> tuple[MinimumFuelReference | None, str]:  # fmt: skip
    """The minimum-fuel reference in the achieved docking time, and a note on it."""
    if result.status is not TerminationStatus.DOCKED:
        return None, "optimality gap: not docked, no docking time to compare at"
    T = float(result.t_end - result.t_start)
    if progress:
        print(f"[optimal] solving the open-loop minimum-fuel docking in {T:.1f} s "
              f"(N = {N}) ...", file=sys.stderr, flush=True)  # fmt: skip
    try:
        ref = minimum_fuel_reference(scenario, T, N)
    except SolverError as exc:
        return None, f"optimality gap: the minimum-fuel reference failed: {exc}"
    return ref, (f"optimality gap: open-loop minimum fuel in {T:.1f} s solved in "
                 f"{ref.solve_time_s:.1f} s ({ref.iterations} iterations)")


def run_closed_loop_scenario(
    scenario: Scenario,
    out_dir: Path | None,
    mode: str = "nmpc",
    *,
    seed: int | None = None,
    progress: bool = True,
    t_final_s: float | None = None,
    compare_optimal: bool | None = None,
) -> MissionOutcome:
    """Fly ``scenario`` in closed loop on the truth plant (module docstring).

    Args:
        scenario: a docking scenario (its ``[closed_loop]`` table is read here).
        out_dir: run folder for the log and ``summary.json`` (created); ``None`` logs in
            memory only and writes nothing.
        mode: ``"nmpc"`` or ``"track"``.
        seed: replaces ``[closed_loop.sensors] seed`` (the sensor noise).
        progress: print the closed loop's progress lines (and the setup lines) to stderr.
        t_final_s: simulated time limit [s] (default ``[closed_loop] duration_s``).
        compare_optimal: after a docked run, solve the open-loop minimum-fuel docking in
            the achieved time (:mod:`guidance.apps.missions.optimal`) and report the gap
            (``None``: ``[closed_loop] compare_optimal``). A reference that does not
            converge is noted in the summary, not raised.

    Returns:
        The :class:`MissionOutcome`; a run that does not dock returns normally
        (``outcome.docked`` False, the reason in ``outcome.result.reason``).

    Raises:
        ScenarioError: not a docking scenario, a bad ``[closed_loop]`` value (the key is
            named), an unknown mode, a bad ``seed`` or ``t_final_s``.
        InfeasibleSpecError: the thrust (or torque) cannot follow the tumbling port
            (:func:`ocp.problems.docking.precheck.check_closed_loop`, before anything is
            built).
        InfeasibleConfigurationError: the NMPC's authority check failed (before any step).
        SolverError: track mode: the docking OCP did not converge.
        OutputFolderError: ``out_dir`` is a file, holds another kind of output or cannot
            be written (``guidance.io.folders``), checked before anything is built.
    """
    wall0 = time.perf_counter()
    if mode not in MODES:
        raise ScenarioError(f"mode = {mode!r} is not a closed-loop mode: use one of "
                            f"{', '.join(repr(m) for m in MODES)}")  # fmt: skip
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int | np.integer)
                             or seed < 0):  # fmt: skip
        raise ScenarioError(f"seed = {seed!r} must be an integer >= 0")
    config = closed_loop_config(scenario).with_seed(None if seed is None else int(seed))
    duration = config.duration_s
    if t_final_s is not None:
        if isinstance(t_final_s, bool) or not isinstance(t_final_s, int | float) or not (
                math.isfinite(t_final_s) and t_final_s > 0.0):
            raise ScenarioError(f"t_final_s = {t_final_s!r} must be a number > 0 (seconds)")
        duration = float(t_final_s)
    spec: Any = scenario.spec
    envelope = None
    if isinstance(spec, DockingSpec):  # refuse what can never dock, before anything is built
        _refuse_appendages(spec, mode)
        model = docking_model(spec)
        check_closed_loop(spec, model)
        ts = spec.target_state
        envelope = docking_envelope(model, spec.actuators, ts.q_lvlh_wxyz, ts.omega_body_rad_s,
                                    spec.chaser.mass_kg)  # fmt: skip
    out = None if out_dir is None else prepare_output_folder(out_dir, "closed_loop_run")
    if out is not None:
        _clean(out)
    units_commanded = mode == "nmpc" and config.nmpc.model == "vscmg"
    plant = build_plant(config, scenario, units_commanded=units_commanded)
    t0 = time.perf_counter()
    from guidance.apps.solve.solver_log import SOLVER_LOG_NAME, SolverLog

    solver_log = SolverLog(None if out is None else out / SOLVER_LOG_NAME)
    controller, notes = _controller(mode, scenario, config, plant, progress, solver_log)
    setup = time.perf_counter() - t0
    safe = getattr(controller, "safe", None)  # the controller's own safe hold, for the guard
    nav = None
    if config.navigation.enabled:
        nav_seed = (config.navigation.seed if config.navigation.seed is not None
                    else config.sensors.seed)
        nav = NavigationEstimator.for_plant(config.navigation, plant, config.sample_time_s,
                                            nav_seed)
    hold = _attach_hold(controller, config, nav, scenario)  # before any wrapping
    if _attach_inertia(controller, nav):
        notes = (*notes, "tumble prediction: the navigation estimate's target inertia")
    if plant.config.actuators.faults:  # the thruster FDIR reports them to the controllers
        controller, safe = _health_wiring(controller, safe, config, scenario, plant)
    guard = GuardOptions(fallback=safe, forward_nonfinite_measurements=True)
    metadata = {
        "scenario": scenario.name, "source": scenario.source, "mode": mode,
        "seed": config.sensors.seed, "closed_loop_table": dict(config.table),
        "notes": list(notes),
        "navigation": {"mode": config.navigation.mode.value,
                       "table": dict(scenario.raw.get("navigation", {})),
                       "covariance_hold": hold is not None},
    }  # fmt: skip
    if nav is None and config.navigation.hold.enabled:
        notes = (*notes, "navigation hold: off ([navigation] mode = \"ideal\" has no "
                 "covariance to watch)")
    elif hold is None and config.navigation.hold.enabled:
        notes = (*notes, f"navigation hold: not applied by mode {mode} (this controller, or "
                 "a scenario without a keep-out zone, has no hold on the covariance)")
    result = run_closed_loop(
        plant, controller, duration, config.sample_time_s,
        checks=DockingChecks(config.ports, config.success, config.safety),
        record=RecordOptions(out, progress=progress, metadata=metadata), guard=guard,
        inputs=PlantInputs(faults=config.faults, navigation=nav),
        adapter_type=_unit_adapter() if units_commanded else None,
    )  # fmt: skip
    notes = (*notes, *_vscmg_notes(plant, scenario))
    reference = getattr(controller, "reference", None)
    run_notes = getattr(controller, "run_notes", None)
    if callable(run_notes):  # the figures of the run itself (re-planning, impulse rule)
        notes = (*notes, *run_notes())
    want = config.compare_optimal if compare_optimal is None else bool(compare_optimal)
    optimal = None
    if want:
        optimal, note = _optimal_reference(scenario, result, config.optimal_N, progress)
        notes = (*notes, note)
    outcome = MissionOutcome(result, out, mode, scenario, config, setup,
                             time.perf_counter() - wall0, {}, notes,
                             reference if isinstance(reference, Reference) else None,
                             plant, nav, envelope, optimal, hold)
    if out is not None:
        files = {"summary": _write_summary(out / "summary.json", outcome)}
        if nav is not None:
            files["navigation"] = nav.write_csv(out / "navigation.csv")
        if isinstance(plant, VscmgTruthPlant):  # the units' states for plots and animation
            from guidance.plant.vscmg_record import UNIT_LOG_NAME, UnitLog, write_unit_log

            files["vscmg"] = write_unit_log(out / UNIT_LOG_NAME, UnitLog.from_history(
                plant.unit_history(), plant.units.n))
        written = solver_log.write()
        if written is not None:
            files["solver_log"] = written
        if outcome.reference is not None:
            from guidance.io.export import write_npz

            files["reference"] = write_npz(out / "tracked_reference.npz", outcome.reference)
        for key, name in (("manifest", "manifest.json"), ("steps", "steps.csv"),
                          ("events", "events.jsonl"), ("snapshot", "snapshot.npz")):
            if (out / name).is_file():
                files[key] = out / name
        outcome.files.update(files)
    return outcome
