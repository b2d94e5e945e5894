"""The Basilisk <-> project convention mapping (guidance.validation.conventions).

Basilisk's ``sigma_BN`` are the MRPs of the DCM ``[BN]`` (N -> B components); the project's
``R(q)`` maps body -> inertial (equations.md §0), so ``R = [BN]^T`` and, because MRPs and
quaternions describe the same rotation (``sigma = e tan(theta/4)``, ``q = (cos(theta/2),
e sin(theta/2))``; Schaub & Junkins, *Analytical Mechanics of Space Systems*, ch. 3),
``q = mrp_to_quat(sigma_BN)`` with no transpose. The first tests check this with
independent formulas (numpy only); the last ones against Basilisk's own
``RigidBodyKinematics`` when it is installed.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from dynamics.errors import DimensionError
from dynamics.quaternion import quat_from_axis_angle, quat_kinematics, quat_to_rot, rot_to_quat
from guidance.validation.conventions import (
    CONVERSIONS,
    attitude_error_angle,
    basilisk_to_ours,
    ours_to_basilisk,
    quat_from_sigma_bn,
    sigma_bn_from_quat,
)

BSK_REASON = "Basilisk (PyPI bsk) not installed: pip install 'arpo-toolkit[validation]'"

finite3 = arrays(np.float64, 3, elements=st.floats(-1.5, 1.5, allow_nan=False))


def _dcm_bn_from_axis_angle(e: np.ndarray, theta: float) -> np.ndarray:
    """``[BN]`` of a body rotated by ``theta`` about ``e`` (principal rotation, S&J ch. 3)."""
    ex = np.array([[0, -e[2], e[1]], [e[2], 0, -e[0]], [-e[1], e[0], 0]])
    return np.cos(theta) * np.eye(3) + (1 - np.cos(theta)) * np.outer(e, e) - np.sin(theta) * ex


@given(finite3, st.floats(0.01, 3.1))
@settings(max_examples=40, deadline=None)
def test_mrp_of_axis_angle_maps_to_r_equal_bn_transposed(axis: np.ndarray, theta: float) -> None:
    """sigma = e tan(theta/4) gives R(q) = [BN]^T with [BN] = c I + (1 - c) e e^T - s e^."""
    if np.linalg.norm(axis) < 1e-3:
        return
    e = axis / np.linalg.norm(axis)
    sigma = e * np.tan(theta / 4.0)
    R = np.asarray(quat_to_rot(quat_from_sigma_bn(sigma)), dtype=float)
    np.testing.assert_allclose(R, _dcm_bn_from_axis_angle(e, theta).T, atol=1e-14)
    # The Euler parameters of the same rotation are the project's quaternion.
    q = np.asarray(quat_from_axis_angle(e, theta), dtype=float).reshape(4)
    np.testing.assert_allclose(quat_from_sigma_bn(sigma), q, atol=1e-14)


def test_shadow_set_and_round_trip() -> None:
    """|sigma| > 1 and its shadow set -sigma/|sigma|^2 are the same rotation (S&J ch. 3);
    sigma_bn_from_quat returns the short set (|sigma| <= 1), as Basilisk's switching does."""
    rng = np.random.default_rng(3)
    for _ in range(20):
        s = rng.normal(size=3)
        s *= 1.7 / np.linalg.norm(s)
        shadow = -s / (s @ s)
        a, b = quat_from_sigma_bn(s), quat_from_sigma_bn(shadow)
        assert attitude_error_angle(a, b) < 1e-14
        np.testing.assert_allclose(sigma_bn_from_quat(a), shadow, atol=1e-14)
        assert np.linalg.norm(sigma_bn_from_quat(a)) <= 1.0


def test_state_round_trip_and_body_velocity() -> None:
    """basilisk_to_ours: nu = [BN] v_BN_N (body components of the inertial velocity);
    ours_to_basilisk inverts it; a rotation of 90 deg about N_z sends N_x to -B_y."""
    sigma = np.array([0.0, 0.0, np.tan(np.pi / 8)])  # 90 deg about z
    X = basilisk_to_ours(sigma, [0.1, 0.2, 0.3], [7e6, 1.0, 2.0], [1.0, 0.0, 0.0])
    np.testing.assert_allclose(X[0:3], [7e6, 1.0, 2.0])
    np.testing.assert_allclose(X[3:7], [np.cos(np.pi / 4), 0, 0, np.sin(np.pi / 4)], atol=1e-15)
    np.testing.assert_allclose(X[7:10], [0.0, -1.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(X[10:13], [0.1, 0.2, 0.3])
    back = ours_to_basilisk(X)
    for got, want in zip(back, (sigma, [0.1, 0.2, 0.3], [7e6, 1.0, 2.0], [1.0, 0, 0]), strict=True):
        np.testing.assert_allclose(got, want, atol=1e-12)
    rows = basilisk_to_ours(np.tile(sigma, (3, 1)), np.ones((3, 3)), np.ones((3, 3)), np.eye(3))
    assert rows.shape == (3, 13)
    with pytest.raises(DimensionError, match="row counts differ"):
        basilisk_to_ours(np.zeros((2, 3)), np.zeros((3, 3)), np.zeros((3, 3)), np.zeros((3, 3)))


def test_attitude_error_angle_is_the_rotation_angle() -> None:
    """angle(R_a^T R_b) for R_b = R_a exp(theta e^) is theta, for either quaternion sign."""
    qa = np.asarray(quat_from_axis_angle([0.0, 0.6, 0.8], 1.0), dtype=float).reshape(4)
    for theta in (1e-9, 1e-3, 0.5, 3.0):
        dq = np.asarray(quat_from_axis_angle([1.0, 0.0, 0.0], theta), dtype=float).reshape(4)
        w, v = qa[0], qa[1:]
        qb = np.concatenate(
            [[w * dq[0] - v @ dq[1:]], w * dq[1:] + dq[0] * v + np.cross(v, dq[1:])]
        )
        assert attitude_error_angle(qa, qb) == pytest.approx(theta, rel=1e-9, abs=1e-15)
        assert attitude_error_angle(qa, -qb) == pytest.approx(theta, rel=1e-9, abs=1e-15)


def test_conversion_table_names_every_state() -> None:
    """The report's table covers attitude, rate, position, velocity, mass properties, J2."""
    text = " ".join(c.basilisk for c in CONVERSIONS)
    for name in ("sigma_BN", "omega_BN_B", "r_BN_N", "v_BN_N", "IHubPntBc_B", "cBar", "[BN]"):
        assert name in text


# --------------------------------------------------------------------------- Basilisk


def test_mapping_against_basilisk_rigid_body_kinematics() -> None:
    """R(mrp_to_quat(sigma)) = MRP2C(sigma)^T, MRP2EP = +-q, C2MRP(R^T) = quat_to_mrp(q),
    and the MRP rate of q' = q (x) (0, Om)/2 equals Basilisk's dMRP (B(sigma) Om / 4)."""
    pytest.importorskip("Basilisk", reason=BSK_REASON)
    from Basilisk.utilities import RigidBodyKinematics as rbk

    rng = np.random.default_rng(11)
    for _ in range(50):
        s = rng.normal(size=3) * rng.uniform(0.1, 1.5)
        q = quat_from_sigma_bn(s)
        R = np.asarray(quat_to_rot(q), dtype=float)
        np.testing.assert_allclose(R, np.asarray(rbk.MRP2C(s)).T, atol=1e-14)
        beta = np.asarray(rbk.MRP2EP(s), dtype=float)
        assert min(np.abs(beta - q).max(), np.abs(beta + q).max()) < 1e-14
        np.testing.assert_allclose(sigma_bn_from_quat(q), np.asarray(rbk.C2MRP(R.T)), atol=1e-14)
        # MRP rate by a central difference of the quaternion kinematics.
        w = rng.normal(size=3) * 0.2
        h = 1e-6
        qd = np.asarray(quat_kinematics(q, w), dtype=float).reshape(4)
        s0 = sigma_bn_from_quat(q)
        sdot = (sigma_bn_from_quat(q + h * qd) - sigma_bn_from_quat(q - h * qd)) / (2 * h)
        if np.linalg.norm(s0) < 0.95:  # away from the shadow-set switch
            np.testing.assert_allclose(sdot, np.asarray(rbk.dMRP(s0, w)), atol=1e-9)


def test_transposed_mapping_would_be_caught() -> None:
    """Negative control: reading sigma_BN as the MRPs of R = [NB] (i.e. forgetting the
    transpose) gives an attitude error of the order of the rotation itself."""
    pytest.importorskip("Basilisk", reason=BSK_REASON)
    from Basilisk.utilities import RigidBodyKinematics as rbk

    s = np.array([0.1, 0.2, -0.3])
    # The quaternion whose R is [BN] itself (body -> inertial read as inertial -> body).
    wrong = np.asarray(rot_to_quat(np.asarray(rbk.MRP2C(s))), dtype=float).reshape(4)
    theta = 4.0 * np.arctan(np.linalg.norm(s))
    assert attitude_error_angle(quat_from_sigma_bn(s), wrong) == pytest.approx(2 * theta)
