"""A VSCMG slew scenario against Basilisk (needs bsk): ``arpo validate --scenario slew_vscmg``.

The scenario's slew is solved (``ocp.problems.VscmgSlew``, the file's limits and N, at
most 10 intervals with ``--quick``) and its motor torques along the CVODES re-simulation are
sampled every ``SAMPLE_S`` into a piecewise-constant schedule of gimbal and wheel torques.
That schedule is then flown open loop by the project's full Euler-Poincare model and by Basilisk's
``vscmgStateEffector`` on the scenario's spacecraft: hub, pyramid geometry, unit inertias
and masses, initial gimbal angles and wheel speeds. Basilisk's balanced VSCMG has neither
bearing friction nor a rotor offset, so both are left out of this comparison (the mapping of
``guidance.validation.actuator_mapping``); everything else is the scenario's. The case
checks that the model whose re-simulation verifies ``arpo solve`` of this scenario is the
one an independent simulator integrates from the same torques.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from dynamics.vscmg import Friction, VscmgSpacecraft
from guidance.validation.actuator_basilisk import TorqueSchedule
from guidance.validation.actuator_setup import ActuatorSetup, compare_with_basilisk, setup_lines
from guidance.validation.basilisk_sim import BasiliskRun
from guidance.validation.conventions import sigma_bn_from_quat
from guidance.validation.registry import Case, CaseResult
from ocp.problems import VscmgSlew, VscmgSlewSpec
from ocp.problems.slew.vscmg_model import vscmg_servo_model_full
from ocp.solvers import SolverConfig

__all__ = ["SAMPLE_S", "slew_schedule_setup", "vscmg_slew_case"]

#: Torque sample-and-hold period of the schedule and recorder interval [s].
SAMPLE_S = 0.05
#: Basilisk RK4 step [s].
STEP_S = 0.0005


def _balanced(sc: VscmgSpacecraft) -> VscmgSpacecraft:
    """The spacecraft without friction and rotor offsets (Basilisk's balanced VSCMG)."""
    units = tuple(replace(u, rotor_offset=0.0) for u in sc.units)
    return VscmgSpacecraft(sc.hub_mass, sc.hub_inertia, units, Friction(), sc.mode)


def slew_schedule_setup(
    spec: VscmgSlewSpec, solver: SolverConfig | None = None, quick: bool = False
) -> tuple[ActuatorSetup, float]:
    """The spacecraft of ``spec`` and its optimal slew's motor torques as an
    :class:`ActuatorSetup`, and the schedule's duration [s] (module docstring)."""
    if quick:
        N = min(spec.discretisation.N, 10)
        spec = replace(spec, discretisation=replace(spec.discretisation, N=N))
    problem = VscmgSlew(spec, solver)
    result = problem.solve()
    v = problem.verify(result)
    truth = spec.truth_spacecraft if spec.truth_spacecraft is not None else spec.spacecraft
    full = vscmg_servo_model_full(truth)
    p = np.zeros(truth.np)
    n_seg = int(math.ceil(result.T / SAMPLE_S))
    times = np.asarray(SAMPLE_S * np.arange(n_seg), dtype=np.float64)
    k_node = np.minimum(np.searchsorted(result.t, times, side="right") - 1, result.U.shape[0] - 1)
    rows = np.searchsorted(v.t, times, side="left")
    values = np.array([np.asarray(full(v.X[r], result.U[k], p)[1], dtype=float).ravel()
                       for r, k in zip(rows, k_node, strict=True)])  # fmt: skip
    sc = _balanced(spec.spacecraft)
    n = sc.n
    setup = ActuatorSetup(
        sc=sc, sigma_BN=np.asarray(sigma_bn_from_quat(spec.q0_wxyz), dtype=float),
        omega_BN_B=np.zeros(3), gimbal_angles=np.asarray(spec.gimbal0_rad, dtype=float),
        gimbal_rates=np.zeros(n), wheel_speeds=np.asarray(spec.rotor_speed0_rad_s, dtype=float),
        schedule=TorqueSchedule(times, values),
    )  # fmt: skip
    return setup, float(n_seg * SAMPLE_S)


def _tolerances() -> dict[str, tuple[float, str]]:
    why = (
        f"Basilisk RK4 at h = {STEP_S:g} s against CVODES (Adams, reltol 1e-14); the fastest "
        "mode is the gimbal nutation (~13 rad/s, I_s Omega / sqrt(G_g J)); measured on the "
        "shipped scenario (quick, N = 10): attitude 1.1e-10 rad, rate 2.8e-9 rad/s, gimbal "
        "angle 3.5e-9 rad, gimbal rate 2.7e-8 rad/s, wheel speed 2.3e-9 rad/s, each about "
        "half Basilisk's step-halving estimate, i.e. its own RK4 error; tolerances 10x the "
        "measured differences"
    )
    return {"attitude": (1e-9, why), "rate": (3e-8, why), "gimbal_angle": (3e-8, why),
            "gimbal_rate": (3e-7, why), "wheel_speed": (3e-8, why)}  # fmt: skip


def _run(spec: VscmgSlewSpec, solver: SolverConfig | None, label: str, quick: bool) -> CaseResult:
    setup, duration = slew_schedule_setup(spec, solver, quick)
    run = BasiliskRun(duration_s=duration, step_s=STEP_S, sample_s=SAMPLE_S)
    comps, _ = compare_with_basilisk(setup, run, _tolerances())
    return CaseResult(
        name="vscmg_slew_scenario",
        title=f"{label}: the VSCMG slew's motor torques, ours vs Basilisk",
        setup=setup_lines(setup, run, "vscmgStateEffector") + [
            f"{label} solved with VscmgSlew; its motor torques along the "
            f"CVODES re-simulation held every {SAMPLE_S:g} s; friction and rotor offset "
            "left out (Basilisk's balanced VSCMG has neither)",
        ],
        comparisons=comps,
    ).finalize()


def vscmg_slew_case(spec: VscmgSlewSpec, solver: SolverConfig | None, label: str) -> Case:
    """The validation case of one VSCMG slew (``label`` names the scenario in the report);
    not registered: ``arpo validate --scenario`` adds it to the run."""
    return Case("vscmg_slew_scenario", f"VSCMG slew {label} vs Basilisk",
                lambda quick: _run(spec, solver, label, quick), ("Basilisk",), "basilisk")
