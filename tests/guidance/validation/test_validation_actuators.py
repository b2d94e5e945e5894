"""Reaction-wheel and VSCMG spacecraft against Basilisk (guidance.validation.cases_actuators).

The mapping is tested first on its own, with numpy only: Basilisk's VSCMG frame
``[BG] = [gs0 gt0 gg] M3(gamma)^T`` (Basilisk VSCMGStateEffector documentation,
``updateEffectorMassProps``) must reproduce our gimbal frame ``[g, β, g × β]`` (thesis eqs.
27-28, equations.md §7) column-permuted; the inertia of a unit in Basilisk's frame must equal
ours; the lumped hub inertia of the reaction-wheel mapping must equal the hub block ``M_ΩΩ``
of the Hessian of the kinetic energy (thesis eq. 87). Then the Basilisk cases in their
shortened ("quick") durations with the report's tolerances, and their sensitivity: the
physical effect under test is orders of magnitude above the tolerance and Basilisk's own
RK4 error (step halving) below it.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from dynamics.errors import DimensionError, ModelParameterError
from dynamics.vscmg import Friction, VscmgMode, VscmgSpacecraft
from dynamics.vscmg_geometry import orthogonal_wheels, pyramid_array
from guidance.validation.basilisk_sim import BasiliskRun, module_available
from guidance.validation.cases_actuators import (
    ACTUATOR_UNIT,
    TorqueSchedule,
    case_actuator_conventions,
    case_reaction_wheels,
    case_vscmg_torque_free,
    case_vscmg_torqued,
    propagate_schedule,
    reaction_wheel_mapping,
    vscmg_mapping,
)
from guidance.validation.cases_wheels import rw_setup
from guidance.validation.conventions import CONVERSIONS
from guidance.validation.registry import CaseResult, Comparison, Status, get_case
from guidance.validation.setups import TUMBLE_INERTIA

BSK_REASON = "Basilisk (PyPI bsk) not installed: pip install 'arpo-toolkit[validation]'"


def _m3(theta: float) -> np.ndarray:
    """Basilisk's ``eigenM3``: the DCM of a frame rotated by ``theta`` about axis 3."""
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])


def _pyramid(radius: float = 0.3) -> VscmgSpacecraft:
    return VscmgSpacecraft(
        100.0, TUMBLE_INERTIA, pyramid_array(ACTUATOR_UNIT, mount_radius_m=radius)
    )


def _wheels() -> VscmgSpacecraft:
    return VscmgSpacecraft(
        100.0, TUMBLE_INERTIA, orthogonal_wheels(ACTUATOR_UNIT), mode=VscmgMode.REACTION_WHEEL
    )


# --------------------------------------------------------------------------- mapping


def test_vscmg_frame_mapping_reproduces_the_gimbal_frame() -> None:
    """[gs gt gg](gamma) = [gs0 gt0 gg] M3(gamma)^T equals [β, g × β, g](alpha) at
    gamma = alpha for every unit and angle (gs0 = β0, gt0 = g × β0, gg = g)."""
    sc = _pyramid()
    _, units = vscmg_mapping(sc)
    for unit, b in zip(sc.units, units, strict=True):
        BG0 = np.column_stack([b.gsHat0_B, b.gtHat0_B, b.ggHat_B])
        np.testing.assert_allclose(BG0.T @ BG0, np.eye(3), atol=1e-15)
        assert np.linalg.det(BG0) == pytest.approx(1.0, abs=1e-15)  # right-handed
        for a in np.linspace(-3.0, 3.0, 7):
            BG = BG0 @ _m3(a).T
            ours = np.asarray(unit.gimbal_frame(a), dtype=float)  # [g, β, g × β]
            np.testing.assert_allclose(BG, ours[:, [1, 2, 0]], atol=1e-15)


def test_vscmg_inertia_mapping_is_the_same_tensor() -> None:
    """[BG] diag(IG1, IG2, IG3) [BG]^T = R_gim J_g^G R_gim^T and the wheel tensor
    IW1 gs gs^T + IW2 gt gt^T + IW3 gg gg^T = I_t 1 + (I_s - I_t) β β^T (equations.md §7)."""
    sc = _pyramid()
    _, units = vscmg_mapping(sc)
    for unit, b in zip(sc.units, units, strict=True):
        for a in (0.0, 0.7, -2.1):
            BG = np.column_stack([b.gsHat0_B, b.gtHat0_B, b.ggHat_B]) @ _m3(a).T
            Rg = np.asarray(unit.gimbal_frame(a), dtype=float)
            np.testing.assert_allclose(
                BG @ np.diag([b.IG1, b.IG2, b.IG3]) @ BG.T,
                Rg @ unit.gimbal_inertia @ Rg.T,
                atol=1e-17,
            )
            beta = Rg[:, 1]
            Jr = unit.rotor_transverse_inertia * np.eye(3) + (
                unit.rotor_spin_inertia - unit.rotor_transverse_inertia
            ) * np.outer(beta, beta)
            np.testing.assert_allclose(BG @ np.diag([b.IW1, b.IW2, b.IW3]) @ BG.T, Jr, atol=1e-17)
        assert (b.massG, b.massW) == (unit.gimbal_mass, unit.rotor_mass)
        np.testing.assert_array_equal(b.rGB_B, unit.gimbal_position)


def test_reaction_wheel_hub_is_the_hessian_of_the_kinetic_energy() -> None:
    """Basilisk's balanced wheels carry no mass properties, so its hub inertia is the
    total one: the Om-Om block of M = Hessian of T (thesis eq. 87) at locked gimbals.
    Checked with the wheels mounted off-centre (the parallel-axis terms) in a symmetric
    six-wheel layout (system centre of mass at the hub's)."""
    base = orthogonal_wheels(ACTUATOR_UNIT, mount_radius_m=0.4)
    mirrored = tuple(replace(u, gimbal_position=-u.gimbal_position) for u in base)
    sc = VscmgSpacecraft(100.0, TUMBLE_INERTIA, base + mirrored, mode=VscmgMode.REACTION_WHEEL)
    hub, wheels = reaction_wheel_mapping(sc)
    full = VscmgSpacecraft(100.0, TUMBLE_INERTIA, sc.units, mode=VscmgMode.VSCMG)
    M = np.asarray(full.mass_matrix(np.zeros(sc.n)), dtype=float)
    np.testing.assert_allclose(hub, M[:3, :3], rtol=1e-14)
    for unit, w in zip(sc.units, wheels, strict=True):
        np.testing.assert_array_equal(w.gsHat_B, unit.spin_axis0)
        assert (w.Js, w.Jt, w.Jg) == (
            unit.rotor_spin_inertia,
            unit.rotor_transverse_inertia,
            unit.rotor_transverse_inertia,
        )
        assert abs(w.gsHat_B @ w.w2Hat0_B) < 1e-15
        np.testing.assert_allclose(np.cross(w.gsHat_B, w.w2Hat0_B), w.w3Hat0_B, atol=1e-15)


def test_mapping_refuses_what_basilisk_cannot_represent() -> None:
    """Offset system centre of mass, rotor offset, friction, products of inertia, mode."""
    with pytest.raises(ModelParameterError, match="centre of mass"):
        reaction_wheel_mapping(
            VscmgSpacecraft(
                1.0,
                np.eye(3),
                orthogonal_wheels(ACTUATOR_UNIT, mount_radius_m=0.2),
                mode=VscmgMode.REACTION_WHEEL,
            )
        )
    offset = pyramid_array(replace(ACTUATOR_UNIT, rotor_offset=0.01))
    with pytest.raises(ModelParameterError, match="rotor_offset"):
        vscmg_mapping(VscmgSpacecraft(1.0, np.eye(3), offset))
    with pytest.raises(ModelParameterError, match="friction"):
        vscmg_mapping(replace(_pyramid(), friction=Friction(rotor_viscous=1e-4)))
    skew = np.array([[0.010, 0.001, 0.0], [0.001, 0.006, 0.0], [0.0, 0.0, 0.008]])
    with pytest.raises(ModelParameterError, match="products of inertia"):
        vscmg_mapping(
            VscmgSpacecraft(
                1.0, np.eye(3), pyramid_array(replace(ACTUATOR_UNIT, gimbal_inertia=skew))
            )
        )
    with pytest.raises(ModelParameterError, match="REACTION_WHEEL"):
        reaction_wheel_mapping(_pyramid())
    with pytest.raises(ModelParameterError, match="VSCMG"):
        vscmg_mapping(_wheels())


def test_conventions_table_lists_the_actuator_conversions() -> None:
    """Every new conversion is in the report's table (conventions.CONVERSIONS)."""
    text = " ".join(c.basilisk + c.ours + c.mapping for c in CONVERSIONS)
    for needle in (
        "gsHat0_B = beta0",
        "gtHat0_B = g x beta0",
        "IG1 = J_bb",
        "IW1 = I_s",
        "Js = I_s",
        "motorTorque",
        "gimbalTorque",
        "totRotEnergy",
        "IHubPntBc_B = J_b + sum_i",
    ):
        assert needle in text, needle


# --------------------------------------------------------------------------- schedule


def test_torque_schedule_values_and_checks() -> None:
    """Piecewise-constant lookup (left-closed segments) and input validation."""
    s = TorqueSchedule(np.array([0.0, 2.0, 5.0]), np.array([[1.0], [2.0], [3.0]]))
    assert [s.at(t)[0] for t in (0.0, 1.99, 2.0, 4.9, 5.0, 99.0)] == [1, 1, 2, 2, 3, 3]
    s.check_grid(0.5)
    with pytest.raises(ModelParameterError, match="whole multiples"):
        TorqueSchedule(np.array([0.0, 0.25]), np.zeros((2, 1))).check_grid(0.1)
    with pytest.raises(ModelParameterError, match="start at 0"):
        TorqueSchedule(np.array([1.0]), np.zeros((1, 1)))
    with pytest.raises(DimensionError, match="one row per segment"):
        TorqueSchedule(np.array([0.0, 1.0]), np.zeros((3, 1)))


def test_propagate_schedule_equals_one_run_per_segment() -> None:
    """A rotor torque applied over [0, T] and removed afterwards changes the wheel's axial
    momentum p_γ = I_s (β·Om + γ') by exactly τ T (thesis eq. 68, p_γ' = τ_r), and the
    inertial angular momentum R Π is conserved (internal torque)."""
    sc = _wheels()
    sched = TorqueSchedule(np.array([0.0, 4.0]), np.array([[0.01, 0.0, -0.02], [0.0, 0.0, 0.0]]))
    x0 = sc.state(omega=[0.02, -0.01, 0.03], gamma_dot=[10.0, -5.0, 2.0])
    t = np.arange(0.0, 10.0 + 1e-9, 1.0)
    X = propagate_schedule(sc, x0, t, sched)
    p = sc.parameters()
    pg = np.array([np.asarray(sc.momenta(x, p)[3], dtype=float).reshape(3) for x in X])
    np.testing.assert_allclose(pg[-1] - pg[0], 4.0 * np.array([0.01, 0.0, -0.02]), atol=1e-12)
    H = np.array([np.asarray(sc.momenta(x, p)[1], dtype=float).reshape(3) for x in X])
    np.testing.assert_allclose(H, np.tile(H[0], (len(t), 1)), atol=1e-12)


# --------------------------------------------------------------------------- Basilisk

needs_bsk = pytest.mark.skipif(not module_available("Basilisk"), reason=BSK_REASON)


def _ok(res: CaseResult) -> None:
    assert res.status is Status.PASS, [(c.quantity, c.worst, c.tolerance) for c in res.comparisons]


def _comp(res: CaseResult, word: str) -> Comparison:
    return next(c for c in res.comparisons if word in c.quantity)


def test_cases_are_registered() -> None:
    """`arpo validate` runs them (registry, Basilisk family)."""
    for name in ("actuator_conventions", "reaction_wheels", "vscmg_torque_free", "vscmg_torqued"):
        case = get_case(name)
        assert case.requires == ("Basilisk",) and case.group == "basilisk"


@needs_bsk
def test_commands_are_held_over_the_following_step() -> None:
    """Zero-order hold without delay: a torque switched at t = 1 s acts on [1, 2] s in
    Basilisk exactly as in the project's segment-wise run (a one-step shift would change the
    wheel speed by u h / Js = 0.5 rad/s)."""
    base = rw_setup()
    setup = replace(
        base,
        schedule=TorqueSchedule(
            np.array([0.0, 1.0]), np.array([[0.0, 0.0, 0.0], [0.02, 0.0, 0.0]])
        ),
    )
    traj = setup.basilisk(BasiliskRun(duration_s=3.0, step_s=0.5, sample_s=0.5))
    X = setup.ours(traj.t)
    ws = X[:, setup.sc.state_slices["gamma_dot"]]
    # RK4 at h = 0.5 s on this slow motion is accurate to ~1e-9.
    np.testing.assert_allclose(traj.extras["wheel_speeds"], ws, atol=1e-8)
    assert abs(ws[-1, 0] - ws[0, 0]) > 1.0


@needs_bsk
def test_case_actuator_conventions() -> None:
    """Basilisk's frames, energy and angular momentum equal ours at random states."""
    res = case_actuator_conventions(quick=True)
    _ok(res)
    assert _comp(res, "energy").worst < 1e-14
    assert _comp(res, "angular momentum").worst < 1e-14


@needs_bsk
def test_case_reaction_wheels_is_sensitive_to_the_motor_torques() -> None:
    """Three wheels under motor torques: project vs Basilisk agree to ~1e-12 rad; without
    the torques the attitude would differ by > 1e8 tolerances."""
    res = case_reaction_wheels(quick=True)
    _ok(res)
    att = _comp(res, "attitude")
    assert att.effect is not None and att.effect > 1e8 * att.tolerance
    assert att.estimate is not None and att.estimate < att.tolerance
    assert _comp(res, "wheel speed").worst < 1e-10


@needs_bsk
def test_case_vscmg_torque_free_matches_and_gimbals_matter() -> None:
    """Free-gimbal pyramid: the difference is Basilisk's RK4 error (equal to the
    step-halving estimate within 20 %), and locking the gimbals would change the attitude
    by > 1e7 tolerances."""
    res = case_vscmg_torque_free(quick=True)
    _ok(res)
    att = _comp(res, "attitude")
    assert att.effect is not None and att.effect > 1e7 * att.tolerance
    for c in res.comparisons:
        assert c.estimate is not None and 0.8 < c.worst / c.estimate < 1.25, c.quantity


@needs_bsk
def test_case_vscmg_torqued() -> None:
    """Pyramid under gimbal and wheel torque schedules: passes with the report's tolerances."""
    res = case_vscmg_torqued(quick=True)
    _ok(res)
    assert _comp(res, "gimbal angle").worst < 0.1 * _comp(res, "gimbal angle").tolerance
