"""The project's rigid-body models against Basilisk (guidance.validation.cases_basilisk).

Each case builds one spacecraft identically in ``RigidBody6DOF`` (thesis eqs. 1-6,
equations.md §2-3) and in Basilisk (``spacecraft.Spacecraft`` + ``GravityEffector`` +
``GravityGradientEffector``) and compares the states sample by sample; here in the
shortened ("quick") durations, with the report's tolerances. Besides passing, each test
checks that the comparison is *sensitive*: the physical effect under test (GG torque, J2)
is orders of magnitude above the tolerance, and Basilisk's own integration error (step
halving, RK4 global error O(h^4)) is below it.
"""

from __future__ import annotations

import numpy as np
import pytest

from dynamics.errors import ModelParameterError
from dynamics.gravity import EARTH, gravity_gradient_moment_closed_form
from dynamics.quaternion import quat_to_rot

BSK_REASON = "Basilisk (PyPI bsk) not installed: pip install 'arpo-toolkit[validation]'"
pytest.importorskip("Basilisk", reason=BSK_REASON)

from guidance.validation.basilisk_sim import (  # noqa: E402
    BasiliskGravity,
    BasiliskIntegrator,
    BasiliskRun,
    BasiliskSpacecraft,
    basilisk_gravity_gradient_torque,
    run_basilisk,
)
from guidance.validation.cases_basilisk import (  # noqa: E402
    case_conventions,
    case_gravity_gradient,
    case_j2_orbit,
    case_torque_free,
)
from guidance.validation.conventions import quat_from_sigma_bn  # noqa: E402
from guidance.validation.registry import CaseResult, Status  # noqa: E402


def _by_quantity(res: CaseResult, word: str) -> float:
    return next(c.worst for c in res.comparisons if word in c.quantity)


def test_recorder_starts_at_the_initial_state_and_free_drift_is_exact() -> None:
    """The first recorded sample is the initial state (mapped to the project's layout);
    with no force the centre of mass moves on a straight line (Newton's first law)."""
    craft = BasiliskSpacecraft(
        10.0,
        np.diag([1.0, 2.0, 3.0]),
        r_BN_N=(1.0, 2.0, 3.0),
        v_BN_N=(0.5, 0.0, -0.5),
        sigma_BN=(0.2, -0.1, 0.3),
        omega_BN_B=(0.01, 0.02, 0.03),
    )
    traj = run_basilisk(craft, BasiliskRun(duration_s=10.0, step_s=0.1, sample_s=1.0))
    np.testing.assert_allclose(traj.t, np.arange(11.0))
    X = traj.to_ours()
    np.testing.assert_allclose(X[0, 0:3], craft.r_BN_N)
    np.testing.assert_allclose(X[0, 3:7], quat_from_sigma_bn(craft.sigma_BN), atol=1e-15)
    np.testing.assert_allclose(X[0, 10:13], craft.omega_BN_B)
    expected = craft.r_BN_N + np.outer(traj.t, craft.v_BN_N)
    np.testing.assert_allclose(traj.r_BN_N, expected, atol=1e-12)


def test_adaptive_integrator_option_agrees_with_rk4() -> None:
    """RKF78 (adaptive) and RK4 (fixed step) give the same torque-free tumble to ~1e-10."""
    craft = BasiliskSpacecraft(
        10.0, np.diag([1.0, 2.0, 3.0]), sigma_BN=(0.2, -0.1, 0.3), omega_BN_B=(0.1, 0.2, 0.3)
    )
    a = run_basilisk(craft, BasiliskRun(20.0, 0.01, 1.0))
    b = run_basilisk(craft, BasiliskRun(20.0, 0.5, 1.0, integrator=BasiliskIntegrator.RKF78))
    np.testing.assert_allclose(a.omega_BN_B, b.omega_BN_B, atol=1e-10)


def test_gravity_gradient_torque_matches_closed_form() -> None:
    """GravityGradientEffector = (3 mu / r^3) e_b x (J e_b), e_b = R^T b / r (equations.md §3)."""
    J = np.array([[100.0, 5.0, 0.0], [5.0, 150.0, -2.0], [0.0, -2.0, 60.0]])
    craft = BasiliskSpacecraft(
        100.0,
        J,
        r_BN_N=(5e6, 3e6, 4e6),
        v_BN_N=(0.0, 7000.0, 0.0),
        sigma_BN=(0.1, 0.2, -0.3),
        gravity=BasiliskGravity.POINT_MASS,
        gravity_gradient=True,
    )
    tau = basilisk_gravity_gradient_torque(craft)
    R = np.asarray(quat_to_rot(quat_from_sigma_bn(craft.sigma_BN)), dtype=float)
    M = np.asarray(gravity_gradient_moment_closed_form(craft.r_BN_N, R, J, EARTH.mu)).reshape(3)
    np.testing.assert_allclose(tau, M, rtol=1e-12)


def test_builder_rejects_inconsistent_settings() -> None:
    """GG torque without a central body, and a sample interval off the step grid."""
    with pytest.raises(ModelParameterError, match="needs a central body"):
        BasiliskSpacecraft(1.0, np.eye(3), gravity_gradient=True)
    with pytest.raises(ModelParameterError, match="whole multiple"):
        BasiliskRun(duration_s=10.0, step_s=0.3, sample_s=1.0)


def test_case_conventions() -> None:
    """MRP/DCM/EP mapping, MRP kinematics, J2 normalisation (cBar20 = -J2/sqrt(5)) and the
    GG torque agree with Basilisk to round-off."""
    res = case_conventions(quick=True)
    assert res.status is Status.PASS, [(c.quantity, c.worst) for c in res.comparisons]
    assert _by_quantity(res, "MRP2C") < 1e-14
    assert _by_quantity(res, "J2 field") < 1e-10


def test_case_torque_free() -> None:
    """Euler's equations of an asymmetric body: project vs Basilisk RK4 (h = 0.01 s)."""
    res = case_torque_free(quick=True)
    assert res.status is Status.PASS, [(c.quantity, c.worst) for c in res.comparisons]
    assert _by_quantity(res, "attitude") < 1e-10
    assert _by_quantity(res, "rate") < 1e-10


def test_case_gravity_gradient_is_sensitive_to_the_torque() -> None:
    """GG case passes, and leaving the GG torque out would change the attitude by far more
    than the tolerance (effect / tolerance > 1e6)."""
    res = case_gravity_gradient(quick=True)
    assert res.status is Status.PASS, [(c.quantity, c.worst) for c in res.comparisons]
    att = next(c for c in res.comparisons if "attitude" in c.quantity)
    assert att.effect is not None and att.effect > 1e6 * att.tolerance
    assert att.estimate is not None and att.estimate < att.tolerance


def test_case_j2_orbit_is_sensitive_to_j2() -> None:
    """J2 orbit passes; leaving J2 out moves the chaser by kilometres (effect >> 1 cm)."""
    res = case_j2_orbit(quick=True)
    assert res.status is Status.PASS, [(c.quantity, c.worst) for c in res.comparisons]
    pos = next(c for c in res.comparisons if "position" in c.quantity)
    assert pos.effect is not None and pos.effect > 1e5 * pos.tolerance
