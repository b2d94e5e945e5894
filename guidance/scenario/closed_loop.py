"""The ``[closed_loop]`` table of a docking scenario: truth plant, sensors, controller, criteria.

``arpo nmpc`` and ``arpo track`` fly a docking scenario in closed loop on the truth plant
(:mod:`guidance.plant`). Everything the scenario's OCP tables do not say lives in an
optional ``[closed_loop]`` table and its sub-tables (every key has a default, so a docking
scenario without the table runs too):

* ``[closed_loop]``: sample time, simulated duration, the truth plant's gravity;
* ``[closed_loop.sensors]``: relative-navigation noise and bias, seed
  (:class:`~guidance.plant.SensorModel`);
* ``[closed_loop.actuators]``: minimum impulse bits and thrust misalignment on top of the
  ``[actuators]`` limits (:class:`~guidance.plant.ActuatorModel`);
* ``[closed_loop.mismatch]``: the controllers' mass-property errors
  (:class:`~guidance.plant.ModelMismatch`);
* ``[closed_loop.success]``: the docking mechanism's capture envelope, checked on the TRUE
  port errors (:class:`~guidance.sim.DockingSuccessCriteria`);
* ``[closed_loop.safety]``: the truth safety monitor (keep-out sphere of ``[keep_out]`` with
  an approach corridor, range limit; :class:`~guidance.sim.SafetyMonitor`);
* ``[closed_loop.nmpc]``: the NMPC
  (:class:`~ocp.problems.docking.nmpc.NmpcConfig`) and its approach plan
  (:class:`~guidance.control.phases.ApproachPlan`);
* ``[closed_loop.track]``: the OCP-reference tracker (:class:`~guidance.control.SE3Tracker`);
* ``[closed_loop.faults]``: injected faults (:mod:`guidance.scenario.faults`,
  :class:`~guidance.sim.faults.FaultPlan`).

:func:`closed_loop_config` reads and validates it into a :class:`ClosedLoopConfig` (SI);
every error is one :class:`~dynamics.errors.ScenarioError` naming the file and the key
(``file.toml: [closed_loop.sensors] position_sigma_m[0] = -1 is out of range ...``),
including the cross-checks the loader cannot do (a hold point inside the keep-out zone, a
sample time shorter than one impulse bit, a range limit inside the starting distance).
The same :class:`~guidance.scenario.schema.Section` objects generate the
``[closed_loop]`` part of ``docs/scenario-schema.md``.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from dynamics.errors import ArpoError, ScenarioError
from dynamics.gravity import GravityModel
from dynamics.rigid_body import RigidBodyParams
from guidance.control.nmpc import nmpc_corridor
from guidance.control.pd import docking_hold_pose
from guidance.control.phases import ApproachPlan
from guidance.control.se3_tracker import SE3TrackerGains, TranslationErrorFrame
from guidance.navigation.config import NavigationConfig
from guidance.plant import (
    ActuatorModel,
    DockingPort,
    InitialConditions,
    ModelMismatch,
    SensorModel,
)
from guidance.scenario import Scenario, ScenarioKind
from guidance.scenario.faults import read_faults
from guidance.scenario.navigation import navigation_config
from guidance.scenario.schema import Key, KeyType, Section, read_section
from guidance.sim.faults import FaultPlan
from guidance.sim.safety import ApproachCone as SafetyCone
from guidance.sim.safety import SafetyMonitor
from guidance.sim.success import DockingSuccessCriteria
from ocp.problems import DockingSpec
from ocp.problems.docking.nmpc import NmpcConfig, NmpcMode, RtiFeedback
from ocp.problems.docking.problem import docking_model

__all__ = [
    "CLOSED_LOOP_DOC",
    "CLOSED_LOOP_SECTIONS",
    "ClosedLoopConfig",
    "NmpcSettings",
    "TrackSettings",
    "closed_loop_config",
    "hold_standoff_for",
    "with_closed_loop_values",
]

DEG = math.pi / 180.0
F, I, C, V = KeyType.FLOAT, KeyType.INT, KeyType.CHOICE, KeyType.VECTOR

#: Clearance factor of the automatic NMPC hold point: its chaser CM sits at this multiple
#: of the (inflated) keep-out level, i.e. ~10 % outside the NLP's keep-out surface.
AUTO_HOLD_CLEARANCE = 1.1

CLOSED_LOOP = Section(
    "closed_loop",
    (
        Key("sample_time_s", F, "controller sample period (zero-order hold on the plant)",
            "s", default=1.0, minimum=0.0, maximum=3600.0, exclusive_minimum=True),
        Key("duration_s", F, "simulated time limit: the run times out if not docked by then",
            "s", default=600.0, minimum=0.0, maximum=1e7, exclusive_minimum=True),
        Key("truth_gravity", C, "gravity of the truth plant on both bodies (equations.md §3)",
            default="full_body_j2", choices=tuple(g.value for g in GravityModel)),
        Key("compare_optimal", KeyType.BOOL, "after a docked run, solve the open-loop "
            "minimum-fuel docking from the same start in the achieved docking time and report "
            "the delta-v ratio (`--compare-optimal`)", default=False),
        Key("optimal_N", I, "control intervals of that minimum-fuel OCP", default=40,
            minimum=2, maximum=2000),
    ),
    "Closed-loop runs of the docking (`arpo nmpc`, `arpo track`, `arpo campaign`) on the "
    "truth plant (two rigid bodies in inertial space, CVODES). Optional: every key of every "
    "`[closed_loop.*]` table has a default.",
    required=False,
)

CL_SENSORS = Section(
    "closed_loop.sensors",
    (
        Key("position_sigma_m", V, "relative position noise (1 sigma), LVLH, one value or "
            "x, y, z", "m", default=0.0, sizes=(1, 3), minimum=0.0, maximum=100.0),
        Key("position_bias_m", V, "relative position bias, LVLH", "m", default=0.0,
            sizes=(1, 3), minimum=-100.0, maximum=100.0),
        Key("velocity_sigma_m_s", V, "relative velocity noise (1 sigma), LVLH", "m/s",
            default=0.0, sizes=(1, 3), minimum=0.0, maximum=10.0),
        Key("velocity_bias_m_s", V, "relative velocity bias, LVLH", "m/s", default=0.0,
            sizes=(1, 3), minimum=-10.0, maximum=10.0),
        Key("attitude_sigma_deg", V, "attitude noise (1 sigma, rotation vector in the body "
            "frame) of the chaser and the target", "deg", DEG, default=0.0,
            sizes=(1, 3), minimum=0.0, maximum=90.0),
        Key("attitude_bias_deg", V, "attitude bias (rotation vector, body frame)", "deg", DEG,
            default=0.0, sizes=(1, 3), minimum=-90.0, maximum=90.0),
        Key("rate_sigma_deg_s", V, "body-rate noise (1 sigma) of the chaser and the target",
            "deg/s", DEG, default=0.0, sizes=(1, 3), minimum=0.0, maximum=10.0),
        Key("rate_bias_deg_s", V, "body-rate bias", "deg/s", DEG, default=0.0, sizes=(1, 3),
            minimum=-10.0, maximum=10.0),
        Key("seed", I, "seed of the noise generator (`--seed` and campaigns override it)",
            default=0, minimum=0, maximum=2**63 - 1),
    ),
    "Relative-navigation sensor (`guidance.plant.SensorModel`): Gaussian noise plus a "
    "constant bias on every measured quantity; the default is a perfect sensor.",
    required=False,
)

CL_ACTUATORS = Section(
    "closed_loop.actuators",
    (
        Key("min_impulse_bit_Ns", F, "thruster minimum impulse bit, per body axis (none: "
            "any impulse)", "N s", default=None,
            minimum=0.0, maximum=1000.0, exclusive_minimum=True),
        Key("min_angular_impulse_bit_Nms", F, "minimum angular impulse, per body axis",
            "N m s", default=None, minimum=0.0, maximum=1000.0, exclusive_minimum=True),
        Key("min_impulse_rule", C, "a sub-bit impulse is dropped, or rounded to 0 or one bit",
            default="drop", choices=("drop", "round")),
        Key("force_misalignment_deg", V, "rotation vector from the commanded to the produced "
            "force, body frame", "deg", DEG, default=[0.0, 0.0, 0.0], sizes=(3,),
            minimum=-90.0, maximum=90.0),
        Key("thrust_lever_arm_m", V, "offset of the thrust line from the centre of mass, body "
            "frame (parasitic moment)", "m", default=[0.0, 0.0, 0.0], sizes=(3,),
            minimum=-10.0, maximum=10.0),
    ),
    "Truth actuator effects on top of the `[actuators]` saturation limits "
    "(`guidance.plant.ActuatorModel`).",
    required=False,
)

CL_MISMATCH = Section(
    "closed_loop.mismatch",
    (
        Key("chaser_mass_factor", F, "controller's chaser mass / true mass", default=1.0,
            minimum=0.1, maximum=10.0),
        Key("chaser_inertia_factor", V, "controller's chaser inertia factor(s): one, or per "
            "body axis", default=1.0, sizes=(1, 3), minimum=0.1, maximum=10.0),
        Key("target_mass_factor", F, "controller's target mass / true mass", default=1.0,
            minimum=0.1, maximum=10.0),
        Key("target_inertia_factor", V, "controller's target inertia factor(s) (the tumble "
            "prediction uses them)", default=1.0,
            sizes=(1, 3), minimum=0.1, maximum=10.0),
    ),
    "Model mismatch (`guidance.plant.ModelMismatch`): the plant integrates the true mass "
    "properties of `[chaser]`/`[target]`, the controllers see these factors applied "
    "(`J_ctrl = S J S`, `S = diag(sqrt(f))`).",
    required=False,
)

CL_SUCCESS = Section(
    "closed_loop.success",
    (
        Key("max_position_error_m", F, "port-to-port distance", "m", default=0.05,
            minimum=0.0, maximum=10.0, exclusive_minimum=True),
        Key("max_relative_speed_m_s", F, "port closing speed seen from the target", "m/s",
            default=0.03, minimum=0.0, maximum=10.0, exclusive_minimum=True),
        Key("max_axis_misalignment_deg", F, "angle between the chaser port axis and the "
            "reversed target port axis", "deg", DEG, default=3.0, minimum=0.0, maximum=180.0,
            exclusive_minimum=True),
        Key("max_roll_error_deg", F, "roll about the target port axis", "deg", DEG,
            default=3.0, minimum=0.0, maximum=180.0, exclusive_minimum=True),
        Key("max_angular_rate_deg_s", F, "chaser rate relative to the target", "deg/s", DEG,
            default=1.0, minimum=0.0, maximum=180.0, exclusive_minimum=True),
        Key("dwell_time_s", F, "how long every criterion must hold", "s", default=3.0,
            minimum=0.0, maximum=3600.0),
    ),
    "Docking success (`guidance.sim.DockingSuccessCriteria`), evaluated on the TRUE "
    "port-to-port errors at every sample: docked once every limit held for the dwell time.",
    required=False,
)

CL_SAFETY = Section(
    "closed_loop.safety",
    (
        Key("keep_out", KeyType.BOOL, "abort when the chaser's CM enters the `[keep_out]` "
            "sphere outside the corridor (an ellipsoid counts as its largest semi-axis)",
            default=True),
        Key("corridor_half_angle_deg", F, "half-angle of the approach corridor (apex at the "
            "target port, about its axis) inside which the keep-out sphere may be entered "
            "(`arpo nmpc` keeps the chaser's centre of mass 5 deg inside it, a soft constraint)",
            "deg", DEG, default=30.0, minimum=0.0, maximum=90.0, exclusive_minimum=True),
        Key("max_range_m", F, "abort beyond this distance between the centres of mass (none: "
            "unlimited)", "m", default=500.0, minimum=0.0, maximum=1e7, exclusive_minimum=True),
    ),
    "Truth safety monitor (`guidance.sim.SafetyMonitor`): a violation ends the run "
    "(`safety_abort`).",
    required=False,
)

CL_NMPC = Section(
    "closed_loop.nmpc",
    (
        Key("N", I, "horizon intervals (of `[closed_loop] sample_time_s` each)", default=40,
            minimum=2, maximum=1000),
        Key("mode", C, "per-sample solve: real-time iteration, SQP to convergence, "
            "warm-started IPOPT or fatrop", default="rti",
            choices=tuple(m.value for m in NmpcMode)),
        Key("rti_feedback", C, "RTI feedback: the QP at the measured state, or the "
            "Riccati sensitivity of the QP prepared for the predicted state", default="qp",
            choices=tuple(f.value for f in RtiFeedback)),
        Key("n_substeps", I, "RK4 steps per interval of the prediction model", default=1,
            minimum=1, maximum=4),
        Key("hold_standoff_m", F, "hold point: chaser port this far out on the target port "
            "axis (none: just outside the keep-out zone)", "m", default=None,
            minimum=0.0, maximum=1e5, exclusive_minimum=True),
        Key("approach_speed_m_s", F, "glide-slope closing speed from the hold point (a direct "
            "approach, on a tumble too fast to hold, glides at least at 0.1 m/s)", "m/s",
            default=0.05, minimum=0.0, maximum=100.0, exclusive_minimum=True),
        Key("deadline_s", F, "solve-time budget per sample (none: the sample time)", "s",
            default=None, minimum=0.0, maximum=3600.0, exclusive_minimum=True),
        Key("model", C, "the NMPC's chaser model: `ideal_torque` plans a body torque (with "
            "`[actuators] type = \"vscmg\"` realised by the steering law and the gimbal "
            "servo); `vscmg` plans the units themselves (gimbal angles, rates and wheel "
            "speeds as states, thrust and servo accelerations as controls, the singularity "
            "floor, motor-torque, gimbal-rate, wheel-speed and stored-momentum limits; "
            "`ocp.problems.docking.vscmg_nmpc`): needs `[actuators] type = \"vscmg\"` "
            "without desaturation and without thruster faults", default="ideal_torque",
            choices=("ideal_torque", "vscmg")),
    ),
    "The NMPC of `arpo nmpc` (`guidance.control.nmpc.NmpcDockingController`, "
    "`ocp.problems.docking.nmpc.NmpcConfig`, `guidance.control.phases.ApproachPlan`): "
    "hold point outside the keep-out "
    "zone, then a glide slope inside the approach cone; built on the mismatched mass "
    "properties.",
    required=False,
)

CL_TRACK = Section(
    "closed_loop.track",
    (
        Key("ocp_limit_fraction", F, "the OCP of `arpo track` is solved with this fraction of "
            "the `[actuators]` limits (the rest is the feedback's margin)", default=0.8,
            minimum=0.0, maximum=1.0, exclusive_minimum=True),
        Key("position_frequency_rad_s", F, "translational natural frequency of the tracker",
            "rad/s", default=0.3, minimum=0.0, maximum=100.0, exclusive_minimum=True),
        Key("position_damping", F, "translational damping ratio", default=1.0,
            minimum=0.0, maximum=100.0, exclusive_minimum=True),
        Key("attitude_frequency_rad_s", F, "rotational natural frequency", "rad/s",
            default=0.5, minimum=0.0, maximum=100.0, exclusive_minimum=True),
        Key("attitude_damping", F, "rotational damping ratio", default=1.0,
            minimum=0.0, maximum=100.0, exclusive_minimum=True),
        Key("translation_frame", C, "frame in which the position error obeys the linear law",
            default="reference_body", choices=tuple(f.value for f in TranslationErrorFrame)),
        Key("minimum_fuel_time_s", F, "plan the Euclidean minimum-fuel docking in this fixed "
            "time instead of the `[objective]` (none: the scenario's objective)", "s",
            default=None, minimum=0.0, maximum=1e6, exclusive_minimum=True),
        Key("dead_band_N", F, "soft dead band of the tracker's translational feedback force "
            "(no propellant on sensor noise; 0: none)", "N", default=0.0, minimum=0.0,
            maximum=1e3),
        Key("replan_period_s", F, "re-plan the minimum-fuel approach (same arrival time) from "
            "the current estimate every this many seconds and follow the newest plan (needs "
            "`minimum_fuel_time_s`; none: one plan)", "s", default=None, minimum=0.0,
            maximum=1e6, exclusive_minimum=True),
        Key("replan_latency_s", F, "a re-plan solved at t is flown from t + this latency (the "
            "solve runs beside the loop; longer solves are counted as overruns)", "s",
            default=1.0, minimum=0.0, maximum=1e4),
        Key("replan_stop_s", F, "no re-plan starts when fewer seconds than this remain to the "
            "arrival", "s", default=60.0, minimum=0.0, maximum=1e6),
        Key("impulse_rule", C, "the controller's treatment of a command below the "
            "`[closed_loop.actuators]` minimum impulse bit: none (the plant's rule acts), drop "
            "it, or accumulate it to the next sample (error feedback)", default="none",
            choices=("none", "drop", "accumulate")),
        Key("impulse_quantum_Ns", F, "thruster impulse resolution above the bit, per body "
            "axis (the controller rounds each force axis's impulse to it; none: continuous)",
            "N s", default=None, minimum=0.0, maximum=1e3, exclusive_minimum=True),
        Key("reference_ocp", C, "the OCP whose reference is tracked: `actuators` (the "
            "scenario's attitude actuation: with `[actuators] type = \"vscmg\"` the VSCMG "
            "docking OCP, its gimbal-rate and motor-torque limits scaled by "
            "ocp_limit_fraction too, the scenario's objective, re-simulated through the full "
            "model) or `ideal_torque` (the ideal body-torque docking OCP, whose torque the "
            "units realise on board: a faster plan)", default="actuators",
            choices=("actuators", "ideal_torque")),
    ),
    "The tracker of `arpo track` (`guidance.control.SE3Tracker`): it follows the solved "
    "docking reference, then holds the docked pose on the measured target.",
    required=False,
)

#: Every section of the ``[closed_loop]`` table, in documentation order.
CLOSED_LOOP_SECTIONS: tuple[Section, ...] = (
    CLOSED_LOOP, CL_SENSORS, CL_ACTUATORS, CL_MISMATCH, CL_SUCCESS, CL_SAFETY, CL_NMPC,
    CL_TRACK,
)  # fmt: skip

#: Introduction of the ``[closed_loop]`` part of ``docs/scenario-schema.md``.
CLOSED_LOOP_DOC = (
    "Docking scenarios may carry a `[closed_loop]` table for the closed-loop commands "
    "`arpo nmpc SCENARIO --out DIR` (the NMPC on the truth plant) and `arpo track SCENARIO "
    "--out DIR` (solve the OCP, then track its reference with the SE(3) tracker). `arpo solve` "
    "ignores it. The initial states, ports, actuator limits, keep-out zone and approach cone "
    "come from the tables above. A run folder holds the closed-loop log (`steps.csv`, "
    "`events.jsonl`, `snapshot.npz`, `manifest.json`), `summary.json` (the metrics) and PNG "
    "plots; `arpo animate DIR` animates it."
)

_SUBS = {s.name.split(".", 1)[1]: s for s in CLOSED_LOOP_SECTIONS if "." in s.name}


# ------------------------------------------------------------------------------ config
@dataclass(frozen=True)
class NmpcSettings:
    """``[closed_loop.nmpc]`` as objects.

    Attributes:
        config: the NMPC configuration (sample time = ``[closed_loop] sample_time_s``).
        plan: the approach plan (hold standoff resolved).
        model: the NMPC's chaser model, ``"ideal_torque"`` or ``"vscmg"`` (the units'
            states and servo accelerations: :mod:`ocp.problems.docking.vscmg_nmpc`).
    """

    config: NmpcConfig
    plan: ApproachPlan
    model: str = "ideal_torque"


@dataclass(frozen=True)
class TrackSettings:
    """``[closed_loop.track]`` as objects.

    Attributes:
        ocp_limit_fraction: the OCP's actuator limits as a fraction of the true ones.
        gains: SE(3) tracker gains (natural frequencies and damping).
        translation_frame: the tracker's translational error frame.
        minimum_fuel_time_s: fixed docking time [s] of a minimum-fuel plan (``None``: the
            scenario's objective).
        dead_band_N: soft dead band of the translational feedback [N].
        replan_period_s: re-plan period [s] (``None``: one plan;
            :mod:`guidance.apps.missions.replan`).
        replan_latency_s: a re-plan solved at ``t`` is flown from ``t + latency`` [s].
        replan_stop_s: no re-plan in the last this many seconds before the arrival [s].
        impulse_rule: ``"none"``, ``"drop"`` or ``"accumulate"``
            (:class:`guidance.control.impulse.ImpulseRule`).
        impulse_quantum_Ns: thruster impulse resolution per force axis [N s] (``None``).
        reference_ocp: ``"actuators"`` (the VSCMG docking OCP with VSCMG units) or
            ``"ideal_torque"`` (:mod:`guidance.apps.missions.track`).
    """

    ocp_limit_fraction: float
    gains: SE3TrackerGains
    translation_frame: TranslationErrorFrame
    minimum_fuel_time_s: float | None = None
    dead_band_N: float = 0.0
    replan_period_s: float | None = None
    replan_latency_s: float = 1.0
    replan_stop_s: float = 60.0
    impulse_rule: str = "none"
    impulse_quantum_Ns: float | None = None
    reference_ocp: str = "actuators"


@dataclass(frozen=True, eq=False)
class ClosedLoopConfig:
    """A docking scenario's closed loop, validated (SI; module docstring).

    Attributes:
        sample_time_s: controller sample period [s].
        duration_s: simulated time limit [s].
        gravity: the truth plant's gravity model.
        sensors: the sensor model (its seed from the file).
        actuators: the truth actuator model (limits of ``[actuators]`` + effects).
        mismatch: the controllers' mass-property factors.
        success: docking success criteria.
        safety: the truth safety monitor (``None``: no check).
        nmpc: NMPC settings.
        track: tracker settings.
        ports: ``(chaser port, target port)`` in their body frames.
        initial: the plant's initial conditions (``[orbit]``, ``[chaser]``, ``[target]``).
        table: the ``[closed_loop]`` table as given (for the manifest).
        navigation: the ``[navigation]`` table (:mod:`guidance.scenario.navigation`; mode
            ``ideal`` without it).
        faults: the injected faults (``[closed_loop.faults]``, random ones drawn with the
            sensor seed); the actuator faults are also in ``actuators.faults``.
        compare_optimal: report the optimality gap after a docked run
            (:mod:`guidance.apps.missions.optimal`).
        optimal_N: control intervals of the minimum-fuel reference OCP.
    """

    sample_time_s: float
    duration_s: float
    gravity: GravityModel
    sensors: SensorModel
    actuators: ActuatorModel
    mismatch: ModelMismatch
    success: DockingSuccessCriteria
    safety: SafetyMonitor | None
    nmpc: NmpcSettings
    track: TrackSettings
    ports: tuple[DockingPort, DockingPort]
    initial: InitialConditions
    table: Mapping[str, Any]
    navigation: NavigationConfig = NavigationConfig()
    faults: FaultPlan = FaultPlan()
    compare_optimal: bool = False
    optimal_N: int = 40

    def with_seed(self, seed: int | None) -> ClosedLoopConfig:
        """The same configuration with the sensor seed replaced (``None``: unchanged); the
        random faults are drawn again with it."""
        if seed is None:
            return self
        from dataclasses import replace

        try:
            sensors = replace(self.sensors, seed=seed)
        except ArpoError as exc:
            raise ScenarioError(f"seed = {seed!r}: {exc}") from exc
        faults = read_faults(self.table.get("faults"), "", seed=int(seed),
                             duration_s=self.duration_s,
                             thrust_axis_limits_N=_axis_limits(self.actuators))  # fmt: skip
        return replace(self, sensors=sensors, faults=faults,
                       actuators=replace(self.actuators, faults=faults.actuators))


def _axis_limits(act: ActuatorModel) -> tuple[float, float, float]:
    """The nominal thrust limit of each body axis [N] (a norm limit on every axis)."""
    if act.force_max_N is not None:
        return tuple(float(v) for v in act.force_max_N)  # type: ignore[return-value]
    v = float(act.force_norm_max_N) if act.force_norm_max_N is not None else float("inf")
    return (v, v, v)


def _loc(source: str, where: str) -> str:
    return f"{source}: {where}" if source else where


def _ports(spec: DockingSpec) -> tuple[DockingPort, DockingPort]:
    pc, pt = spec.chaser_port, spec.target_port
    return (DockingPort(pc.position_m, pc.axis, pc.roll_reference, "chaser port"),
            DockingPort(pt.position_m, pt.axis, pt.roll_reference, "target port"))  # fmt: skip


def _keep_out_level(spec: DockingSpec, standoff_m: float) -> float:
    """Keep-out level ``sqrt(sum (c_i / s_i)^2)`` of the NMPC hold point's chaser CM ``c``
    (target body frame; the docked attitude), ``inf`` without a keep-out zone."""
    ko = spec.constraints.keep_out
    if ko is None:
        return math.inf
    pc, pt = _ports(spec)
    c = np.asarray(docking_hold_pose(pc, pt, standoff_m).position_m)
    return float(np.sqrt(np.sum((c / np.asarray(ko.semi_axes_m)) ** 2)))


def hold_standoff_for(spec: DockingSpec) -> float:
    """The automatic NMPC hold standoff [m]: the smallest multiple of 0.1 m (>= 1 m) that puts
    the hold point's chaser CM at :data:`AUTO_HOLD_CLEARANCE` times the NLP's inflated
    keep-out surface (1 m without a keep-out zone)."""
    ko = spec.constraints.keep_out
    if ko is None:
        return 1.0
    need = (1.0 + ko.margin_fraction) * AUTO_HOLD_CLEARANCE
    s = 1.0
    for _ in range(10_000):
        if _keep_out_level(spec, s) >= need:
            return round(s, 1)
        s += 0.1
    raise ScenarioError(  # pragma: no cover - a keep-out zone of kilometres
        "[closed_loop.nmpc] hold_standoff_m: no hold point within 1 km clears the keep-out "
        "zone; give hold_standoff_m"
    )


def _check_subtables(table: Mapping[str, Any], source: str) -> None:
    for key, value in table.items():
        if isinstance(value, Mapping) and key not in _SUBS and key != "faults":
            hint = difflib.get_close_matches(key, list(_SUBS), n=1, cutoff=0.5)
            extra = f"; did you mean [closed_loop.{hint[0]}]?" if hint else ""
            raise ScenarioError(
                f"{_loc(source, '[closed_loop]')}: unknown table {key!r}{extra} (valid: "
                f"{', '.join(f'[closed_loop.{s}]' for s in _SUBS)})"
            )


def closed_loop_config(scenario: Scenario) -> ClosedLoopConfig:
    """Read and validate the ``[closed_loop]`` table of a docking ``scenario`` (module
    docstring).

    Raises:
        ScenarioError: not a docking scenario, or a bad value (one line naming the file and
            the ``[closed_loop.*] key``).
    """
    source = scenario.source
    if scenario.kind is not ScenarioKind.DOCKING or not isinstance(scenario.spec, DockingSpec):
        raise ScenarioError(
            f"{_loc(source, '[scenario] kind')} = {scenario.kind.value!r}: closed-loop runs "
            "need a docking scenario (kind = \"docking\")"
        )
    spec = scenario.spec
    if not spec.attitude_frame_rotation:
        raise ScenarioError(
            f"{_loc(source, '[model] attitude_frame_rotation')} = false propagates the "
            "attitudes as if LVLH were inertial, which the truth plant does not: closed-loop "
            "runs need true (the default); use it with arpo solve only"
        )
    table = scenario.raw.get("closed_loop")
    if table is None:
        table = {}
    if not isinstance(table, Mapping):
        raise ScenarioError(f"{_loc(source, '[closed_loop]')} must be a table")
    _check_subtables(table, source)
    top = read_section({k: v for k, v in table.items() if k != "faults"}, CLOSED_LOOP, source)
    sub = {name: read_section(table.get(name), s, source) for name, s in _SUBS.items()}
    dt, duration = top["sample_time_s"], top["duration_s"]
    if dt > duration:
        raise ScenarioError(
            f"{_loc(source, '[closed_loop] sample_time_s')} = {dt:g} s is longer than "
            f"duration_s = {duration:g} s"
        )

    def at(where: str) -> Any:
        return _Reraise(source, where)

    se = sub["sensors"]
    with at("[closed_loop.sensors]"):
        sensors = SensorModel(
            se["position_sigma_m"], se["position_bias_m"], se["velocity_sigma_m_s"],
            se["velocity_bias_m_s"], se["attitude_sigma_deg"], se["attitude_bias_deg"],
            se["rate_sigma_deg_s"], se["rate_bias_deg_s"], se["seed"],
        )  # fmt: skip
    ac = sub["actuators"]
    lim = spec.actuators
    per_axis_f = str(getattr(lim.thrust_limit, "value", lim.thrust_limit)) == "per_axis"
    per_axis_t = str(getattr(lim.torque_limit, "value", lim.torque_limit)) == "per_axis"
    thrust = np.asarray(lim.thrust_max_N, dtype=float)
    torque = np.asarray(lim.torque_max_Nm, dtype=float)
    with at("[closed_loop.actuators]"):
        actuators = ActuatorModel(
            force_max_N=thrust if per_axis_f else None,
            torque_max_Nm=torque if per_axis_t else None,
            force_norm_max_N=None if per_axis_f else float(thrust.reshape(-1)[0]),
            torque_norm_max_Nm=None if per_axis_t else float(torque.reshape(-1)[0]),
            min_impulse_bit_Ns=ac["min_impulse_bit_Ns"],
            min_angular_impulse_bit_Nms=ac["min_angular_impulse_bit_Nms"],
            min_impulse_rule=ac["min_impulse_rule"],
            force_misalignment_rad=ac["force_misalignment_deg"],
            thrust_lever_arm_m=ac["thrust_lever_arm_m"],
        )  # fmt: skip
    for key in ("min_impulse_bit_Ns", "min_angular_impulse_bit_Nms"):
        if ac[key] is not None:
            with at(f"[closed_loop.actuators] {key}"):
                actuators.apply(np.zeros(6), dt)  # one bit must fit in a sample at the limit
    if not isinstance(spec.target, RigidBodyParams):
        raise ScenarioError(
            f"{_loc(source, '[target] mass_kg')} is missing: the closed loop's truth plant "
            "propagates the target as a rigid body and needs its mass; give [target] mass_kg"
        )
    for port, key in ((spec.chaser_port, "ports.chaser"), (spec.target_port, "ports.target")):
        if not port.has_roll_reference:
            raise ScenarioError(
                f"{_loc(source, f'[{key}] roll_reference')} is missing: the closed loop docks "
                "synchronised, roll included (its success criteria measure the roll); give a "
                "unit vector on the port face"
            )
    faults = read_faults(table.get("faults"), source, seed=int(se["seed"]), duration_s=duration,
                         thrust_axis_limits_N=_axis_limits(actuators))  # fmt: skip
    if faults.actuators:
        from dataclasses import replace

        with at("[closed_loop.faults]"):
            actuators = replace(actuators, faults=faults.actuators)
            actuators.apply(np.zeros(6), dt, 1e300)  # every derating on: one bit still fits
    mi = sub["mismatch"]
    with at("[closed_loop.mismatch]"):
        mismatch = ModelMismatch(mi["chaser_mass_factor"], mi["chaser_inertia_factor"],
                                 mi["target_mass_factor"], mi["target_inertia_factor"])
        mismatch.controller_params(spec.chaser, spec.target)  # inertia triangle inequality
    su = sub["success"]
    success = DockingSuccessCriteria(
        su["max_position_error_m"], su["max_relative_speed_m_s"],
        su["max_axis_misalignment_deg"], su["max_roll_error_deg"],
        su["max_angular_rate_deg_s"], su["dwell_time_s"],
    )  # fmt: skip
    ports = _ports(spec)
    sa = sub["safety"]
    ko = spec.constraints.keep_out
    radius = float(np.max(ko.semi_axes_m)) if (ko is not None and sa["keep_out"]) else None
    rng = sa["max_range_m"]
    sep = float(np.linalg.norm(spec.chaser_state.position_lvlh_m))
    if rng is not None and rng <= sep:
        raise ScenarioError(
            f"{_loc(source, '[closed_loop.safety] max_range_m')} = {rng:g} m is not beyond the "
            f"initial separation {sep:.6g} m ([chaser] position_lvlh_m)"
        )
    if radius is not None and rng is not None and rng <= radius:
        raise ScenarioError(
            f"{_loc(source, '[closed_loop.safety] max_range_m')} = {rng:g} m must exceed the "
            f"keep-out radius {radius:g} m"
        )
    safety = None
    if radius is not None or rng is not None:
        cone = SafetyCone.from_port(ports[1], sa["corridor_half_angle_deg"])
        safety = SafetyMonitor(radius, cone if radius is not None else None, rng)
    nm = sub["nmpc"]
    standoff = nm["hold_standoff_m"] if nm["hold_standoff_m"] is not None else (
        hold_standoff_for(spec))
    if ko is not None:
        level = _keep_out_level(spec, standoff)
        if level <= 1.0 + ko.margin_fraction:
            raise ScenarioError(
                f"{_loc(source, '[closed_loop.nmpc] hold_standoff_m')} = {standoff:g} m puts "
                f"the hold point inside the keep-out zone (level {level:.3g} <= "
                f"{1.0 + ko.margin_fraction:g} of [keep_out], inflated by margin_fraction); "
                f"use at least {hold_standoff_for(spec):g} m or omit it (automatic)"
            )
    with at("[closed_loop.nmpc]"):
        nmpc = NmpcSettings(
            NmpcConfig(N=nm["N"], sample_time_s=dt, n_substeps=nm["n_substeps"],
                       mode=NmpcMode(nm["mode"]), rti_feedback=RtiFeedback(nm["rti_feedback"]),
                       deadline_s=nm["deadline_s"],
                       corridor_half_angle_rad=nmpc_corridor(
                           sa["corridor_half_angle_deg"] if radius is not None else None)),
            ApproachPlan(hold_standoff_m=standoff, approach_speed_m_s=nm["approach_speed_m_s"]),
            nm["model"],
        )  # fmt: skip
    if nmpc.model == "vscmg":
        units = scenario.actuators
        if units is None or units.type.value != "vscmg":
            raise ScenarioError(
                f"{_loc(source, '[closed_loop.nmpc] model')} = \"vscmg\" plans the VSCMG "
                "units: it needs [actuators] type = \"vscmg\" (this scenario has "
                f"{'ideal torque' if units is None else units.type.value}); use model = "
                "\"ideal_torque\""
            )
        if units.desaturation is not None:
            raise ScenarioError(
                f"{_loc(source, '[closed_loop.nmpc] model')} = \"vscmg\" keeps the stored "
                "momentum within its bound in the plan and has no thruster desaturation: set "
                "[actuators] desaturation = false, or model = \"ideal_torque\""
            )
        if faults.actuators:
            raise ScenarioError(
                f"{_loc(source, '[closed_loop.nmpc] model')} = \"vscmg\" has no thruster "
                "fault handling (the fault-tolerant hold commands a body torque): remove the "
                "thruster faults of [closed_loop.faults], or use model = \"ideal_torque\""
            )
    tr = sub["track"]
    track = TrackSettings(
        tr["ocp_limit_fraction"],
        SE3TrackerGains.from_natural_frequencies(
            tr["position_frequency_rad_s"], tr["position_damping"],
            tr["attitude_frequency_rad_s"], tr["attitude_damping"]),
        TranslationErrorFrame(tr["translation_frame"]),
        tr["minimum_fuel_time_s"], tr["dead_band_N"], tr["replan_period_s"],
        tr["replan_latency_s"], tr["replan_stop_s"], tr["impulse_rule"],
        tr["impulse_quantum_Ns"], tr["reference_ocp"],
    )  # fmt: skip
    if track.replan_period_s is not None and track.minimum_fuel_time_s is None:
        raise ScenarioError(
            f"{_loc(source, '[closed_loop.track] replan_period_s')} = "
            f"{track.replan_period_s:g} s re-plans the minimum-fuel approach: give "
            "[closed_loop.track] minimum_fuel_time_s too, or omit replan_period_s"
        )
    if track.impulse_rule != "none" and ac["min_impulse_bit_Ns"] is None and (
            track.impulse_quantum_Ns is None):
        raise ScenarioError(
            f"{_loc(source, '[closed_loop.track] impulse_rule')} = {track.impulse_rule!r} "
            "needs [closed_loop.actuators] min_impulse_bit_Ns or [closed_loop.track] "
            "impulse_quantum_Ns (nothing to quantise); set one, or impulse_rule = \"none\""
        )
    if scenario.orbit_elements is None:  # pragma: no cover - docking scenarios have an orbit
        raise ScenarioError(f"{_loc(source, '[orbit]')} is missing")
    cs, ts = spec.chaser_state, spec.target_state
    # the truth plant takes inertial rates: rates given relative to LVLH are converted
    model, nu = docking_model(spec), spec.orbit.true_anomaly_rad
    initial = InitialConditions(
        scenario.orbit_elements, cs.position_lvlh_m, cs.velocity_lvlh_m_s, cs.q_lvlh_wxyz,
        model.state_rate(cs.q_lvlh_wxyz, cs.omega_body_rad_s, cs.rates_frame, nu),
        ts.q_lvlh_wxyz, model.state_rate(ts.q_lvlh_wxyz, ts.omega_body_rad_s, ts.rates_frame, nu),
    )  # fmt: skip
    return ClosedLoopConfig(
        sample_time_s=dt, duration_s=duration, gravity=GravityModel(top["truth_gravity"]),
        sensors=sensors, actuators=actuators, mismatch=mismatch, success=success,
        safety=safety, nmpc=nmpc, track=track, ports=ports, initial=initial,
        table=dict(table), navigation=navigation_config(scenario.raw, source, dt),
        faults=faults, compare_optimal=bool(top["compare_optimal"]),
        optimal_N=int(top["optimal_N"]),
    )  # fmt: skip


def with_closed_loop_values(scenario: Scenario, values: Mapping[str, Any]) -> Scenario:
    """``scenario`` with ``[closed_loop]`` entries replaced: keys are dotted paths below the
    table (``"nmpc.mode"``, ``"duration_s"``), values in the file's units. Validated again
    (the loader, then :func:`closed_loop_config`: errors name the key)."""
    import copy

    from guidance.scenario import scenario_from_dict

    raw = copy.deepcopy(scenario.raw)
    table = raw.setdefault("closed_loop", {})
    for key, value in values.items():
        *parents, last = key.split(".")
        node = table
        for part in parents:
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise ScenarioError(f"[closed_loop] {key}: {part!r} is not a table")
        node[last] = value
    out = scenario_from_dict(raw, scenario.source)
    closed_loop_config(out)
    return out


class _Reraise:
    """Context manager: a constructor's ``ArpoError``/``ValueError`` becomes a
    ``ScenarioError`` naming the TOML table or key."""

    def __init__(self, source: str, where: str) -> None:
        self.source, self.where = source, where

    def __enter__(self) -> None:
        return None

    def __exit__(self, tp: Any, exc: BaseException | None, tb: Any) -> None:
        if exc is None or isinstance(exc, ScenarioError):
            return
        if isinstance(exc, ArpoError | ValueError):
            raise ScenarioError(f"{_loc(self.source, self.where)}: {exc}") from exc
