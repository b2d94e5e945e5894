"""Spacecraft with reaction wheels and with VSCMGs against Basilisk (needs ``bsk``).

The project's ``dynamics.vscmg.VscmgSpacecraft`` (Euler-Poincare equations built by AD from
the Lagrangian, thesis eqs. 37-69, equations.md §7) is cross-checked against Basilisk's
``reactionWheelStateEffector`` and ``vscmgStateEffector`` in their *balanced* models
(no static or dynamic imbalance), built identically. This module registers the four cases:

- ``actuator_conventions`` (here): the mapping on its own, no propagation: gimbal frames,
  and the total rotational energy and angular momentum that Basilisk's spacecraft reports at
  random states against the project's ``kinetic_energy`` and ``momenta`` (round-off);
- ``reaction_wheels`` (:mod:`~guidance.validation.cases_wheels`);
- ``vscmg_torque_free`` and ``vscmg_torqued`` (:mod:`~guidance.validation.cases_vscmg`).

The pieces: the Basilisk <-> project mapping (``actuator_mapping``), torque schedules and
Basilisk effectors (``actuator_basilisk``), one case's setup and comparisons
(``actuator_setup``).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from dynamics.hints import Arr
from dynamics.quaternion import quat_to_rot
from guidance.validation.actuator_basilisk import (
    ReactionWheelAttachment,
    TorqueSchedule,
    VscmgAttachment,
    column3,
    propagate_schedule,
)
from guidance.validation.actuator_mapping import (
    ACTUATOR_UNIT,
    BasiliskVscmgUnit,
    BasiliskWheel,
    reaction_wheel_mapping,
    vscmg_mapping,
)
from guidance.validation.actuator_setup import ActuatorSetup
from guidance.validation.cases_vscmg import case_vscmg_torque_free, case_vscmg_torqued, vscmg_setup
from guidance.validation.cases_wheels import case_reaction_wheels, rw_setup
from guidance.validation.conventions import quat_from_sigma_bn, sigma_bn_from_quat
from guidance.validation.registry import Case, CaseResult, Comparison, register

__all__ = [
    "ACTUATOR_UNIT",
    "BasiliskVscmgUnit",
    "BasiliskWheel",
    "ReactionWheelAttachment",
    "TorqueSchedule",
    "VscmgAttachment",
    "basilisk_energy_momentum",
    "case_actuator_conventions",
    "case_reaction_wheels",
    "case_vscmg_torque_free",
    "case_vscmg_torqued",
    "propagate_schedule",
    "reaction_wheel_mapping",
    "vscmg_mapping",
]


def basilisk_energy_momentum(setup: ActuatorSetup) -> tuple[float, Arr, list[tuple[Arr, Arr]]]:
    """Basilisk's ``totRotEnergy`` [J] and ``totRotAngMomPntC_N`` [N m s] at ``setup``'s state.

    One 1 ns run without internal torque (both quantities are then conserved, so the value
    at 1 ns is the initial one to ~1e-18 relative). Also returns, for a VSCMG spacecraft,
    each unit's ``(gsHat_B, gtHat_B)`` as Basilisk's ``Reset`` computes them from the
    initial gimbal angle (empty for reaction wheels).
    """
    from Basilisk.simulation import spacecraft as bsk_spacecraft
    from Basilisk.utilities import SimulationBaseClass

    quiet = replace(setup, schedule=TorqueSchedule.constant(np.zeros(setup.sc.nu)))
    mass, hub, att = quiet.hub_and_attachment(1)
    sim = SimulationBaseClass.SimBaseClass()
    proc = sim.CreateNewProcess("energy_process")
    proc.addTask(sim.CreateNewTask("energy_task", 1))
    sc = bsk_spacecraft.Spacecraft()
    sc.hub.mHub = mass
    sc.hub.r_BcB_B = column3((0.0, 0.0, 0.0))
    sc.hub.IHubPntBc_B = hub.tolist()
    sc.hub.sigma_BNInit = column3(setup.sigma_BN)
    sc.hub.omega_BN_BInit = column3(setup.omega_BN_B)
    sim.AddModelToTask("energy_task", sc)
    att.attach(sim, sc, "energy_task")
    sim.InitializeSimulation()
    frames = []
    if isinstance(att, VscmgAttachment):
        frames = [
            (
                np.asarray(d.gsHat_B, dtype=float).reshape(3),
                np.asarray(d.gtHat_B, dtype=float).reshape(3),
            )
            for d in att.effector.VSCMGData
        ]
    sim.ConfigureStopTime(1)
    sim.ExecuteSimulation()
    energy = float(sc.totRotEnergy)
    return energy, np.asarray(sc.totRotAngMomPntC_N, dtype=float).reshape(3), frames


def _random_setups(rng: np.random.Generator, n: int) -> list[ActuatorSetup]:
    out = []
    vs = vscmg_setup(None)
    rw = rw_setup()
    for k in range(n):
        base = vs if k % 2 == 0 else rw
        m = base.sc.n
        sig = rng.normal(size=3)
        sig *= rng.uniform(0.05, 0.95) / np.linalg.norm(sig)
        out.append(
            replace(
                base,
                sigma_BN=sig,
                omega_BN_B=rng.normal(size=3) * 0.1,
                gimbal_angles=rng.uniform(-math.pi, math.pi, m),
                gimbal_rates=rng.normal(size=m) * 0.2,
                wheel_speeds=rng.normal(size=m) * 100.0,
            )
        )
    return out


def case_actuator_conventions(quick: bool = False) -> CaseResult:
    """The RW/VSCMG mapping on its own: gimbal frames, energy and angular momentum."""
    rng = np.random.default_rng(20240614)
    setups = _random_setups(rng, 6 if quick else 20)
    e_err = h_err = frame_err = 0.0
    for s in setups:
        energy, h_n, frames = basilisk_energy_momentum(s)
        x0 = s.x0()
        p0 = s.sc.parameters()
        T = float(np.asarray(s.sc.kinetic_energy(x0, p0)).item())
        H = np.asarray(s.sc.momenta(x0, p0)[1], dtype=float).reshape(3)
        e_err = max(e_err, abs(energy - T) / T)
        h_err = max(h_err, float(np.linalg.norm(h_n - H) / np.linalg.norm(H)))
        for u, a, (gs, gt) in zip(s.sc.units, s.gimbal_angles, frames, strict=False):
            beta = np.asarray(u.spin_axis(a), dtype=float).reshape(3)
            frame_err = max(
                frame_err,
                float(np.max(np.abs(gs - beta))),
                float(np.max(np.abs(gt - np.cross(u.gimbal_axis, beta)))),
            )
    # The MRP round trip of the initial attitude (used to start both sides identically).
    rnd = "exact identity; tolerance = round-off (a few hundred ulps)"
    q_err = max(
        float(
            np.max(
                np.abs(
                    np.asarray(quat_to_rot(quat_from_sigma_bn(sigma_bn_from_quat(s.q0))))
                    - np.asarray(quat_to_rot(s.q0))
                )
            )
        )
        for s in setups
    )
    comps = [
        Comparison(
            "VSCMG frame: max |gsHat_B(gamma) - β(α)|, |gtHat_B(gamma) - g × β(α)| (Basilisk "
            "Reset) at gamma = α",
            "-",
            frame_err,
            1e-14,
            rnd,
        ),
        Comparison(
            "rotational energy |totRotEnergy - T| / T (hub + units, random states)",
            "-",
            e_err,
            1e-13,
            "the same kinetic energy summed in two orders (Basilisk: hub + per-device "
            "energies; ours: T of thesis eq. 41 by CasADi); energies ~1e3 J built from "
            "terms up to 1e3 J: round-off ~1e-15 relative; tolerance 1e-13",
        ),
        Comparison(
            "angular momentum |totRotAngMomPntC_N - R Π| / |R Π| (random states)",
            "-",
            h_err,
            1e-13,
            "Basilisk sums I ω + m r × v per body about the system centre of mass (= hub's); "
            "ours Π = ∂T/∂Om rotated by R: round-off, tolerance 1e-13",
        ),
        Comparison("MRP round trip of the initial attitude, max |ΔR|", "-", q_err, 1e-14, rnd),
    ]
    return CaseResult(
        name="actuator_conventions",
        title="Reaction-wheel and VSCMG mapping (frames, energy, angular momentum)",
        setup=[
            f"{len(setups)} random states (alternately the VSCMG pyramid and the reaction-wheel "
            "spacecraft of the dynamics cases): |sigma| in 0.05..0.95, |omega| ~ 0.1 rad/s, "
            "gimbal angles in (-pi, pi), gimbal rates ~ 0.2 rad/s, wheel speeds ~ 100 rad/s",
            "Basilisk: one 1 ns run of `Spacecraft` + effector; `totRotEnergy`, "
            "`totRotAngMomPntC_N`, and `VSCMGData[i].gsHat_B`, `gtHat_B` after Reset",
            "project: `VscmgSpacecraft.kinetic_energy` and `momenta` (Pi_inertial)",
        ],
        comparisons=comps,
    ).finalize()


_BSK = ("Basilisk",)
#: Same family as cases_basilisk: the runner and the report treat "basilisk" cases as needing
#: bsk (skipped, not failed, without it).
_GROUP = "basilisk"
register(Case("actuator_conventions", "RW/VSCMG mapping", case_actuator_conventions, _BSK, _GROUP))
register(Case("reaction_wheels", "Reaction wheels", case_reaction_wheels, _BSK, _GROUP))
register(
    Case("vscmg_torque_free", "VSCMG pyramid, torque-free", case_vscmg_torque_free, _BSK, _GROUP)
)
register(Case("vscmg_torqued", "VSCMG pyramid, torqued", case_vscmg_torqued, _BSK, _GROUP))
