"""The vectorised numpy kernels equal the symbolic-first modules they accelerate.

dynamics.batched restates formulas of dynamics.so3 / dynamics.quaternion (equations.md
§1) for arrays of samples; each kernel is checked against its symbolic counterpart on
random inputs, on batches and on single samples, including the series branches near zero
angle and rotations near pi.
"""

from __future__ import annotations

import numpy as np
import pytest

from dynamics import batched as B
from dynamics import quaternion as Q
from dynamics import so3

RNG = np.random.default_rng(7)


def _rotvecs(n: int) -> np.ndarray:
    w = RNG.normal(size=(n, 3))
    w[: n // 4] *= 1e-5  # series branch
    w[n // 4 : n // 2] *= (np.pi - 1e-7) / np.linalg.norm(w[n // 4 : n // 2], axis=1)[:, None]
    return w


@pytest.mark.parametrize(
    ("fast", "ref"),
    [
        (B.exp_so3, so3.exp_so3),
        (B.right_jacobian_so3, so3.right_jacobian_so3),
        (B.right_jacobian_inv_so3, so3.right_jacobian_inv_so3),
        (B.hat, so3.hat),
        (B.quat_exp, Q.quat_exp),
    ],
)
def test_rotation_vector_kernels(fast, ref) -> None:  # type: ignore[no-untyped-def]
    w = _rotvecs(40)
    got = fast(w)
    for k in range(w.shape[0]):
        np.testing.assert_allclose(got[k], np.asarray(ref(w[k])), rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(fast(w[k]), got[k], rtol=0, atol=0)


def test_quaternion_kernels() -> None:
    q = B.quat_exp(_rotvecs(40))
    p = B.quat_exp(RNG.normal(size=(40, 3)))
    R = B.quat_to_rot(q)
    pq = B.quat_mul(p, q)
    for k in range(q.shape[0]):
        np.testing.assert_allclose(R[k], np.asarray(Q.quat_to_rot(q[k])), atol=1e-15)
        np.testing.assert_allclose(pq[k], np.asarray(Q.quat_mul(p[k], q[k])), atol=1e-15)
        np.testing.assert_allclose(B.quat_conj(q[k]), np.asarray(Q.quat_conj(q[k])), atol=0)
        np.testing.assert_allclose(B.rot_to_quat(R[k]), np.asarray(Q.rot_to_quat(R[k])),
                                   atol=1e-14)
        np.testing.assert_allclose(B.quat_log(q[k]), np.asarray(Q.quat_log(q[k])), atol=1e-9)
        np.testing.assert_allclose(B.log_so3(R[k]), np.asarray(so3.log_so3(R[k])), atol=1e-9)
    np.testing.assert_allclose(B.quat_positive(-q), B.quat_positive(q))


def test_sign_continuity_and_round_trips() -> None:
    w = np.linspace(0, 6 * np.pi, 200)[:, None] * np.array([[0.0, 0.0, 1.0]])
    q = B.quat_exp(w)
    flipped = q * np.where(np.arange(200) % 3 == 0, -1.0, 1.0)[:, None]
    fixed = B.quat_sign_continuous(flipped)
    assert np.all(np.einsum("ij,ij->i", fixed[1:], fixed[:-1]) > 0)
    np.testing.assert_allclose(np.abs(fixed), np.abs(q), atol=1e-15)
    v = _rotvecs(30)
    v = v[np.linalg.norm(v, axis=1) < np.pi - 1e-8]  # log is the principal branch
    np.testing.assert_allclose(B.log_so3(B.exp_so3(v)), v, atol=1e-9)


def test_rotating_vectors_per_sample() -> None:
    """``mat_vec`` / ``mat_t_vec`` equal ``R_k v_k`` / ``R_k^T v_k`` sample by sample, and
    undo each other on rotations."""
    R = B.exp_so3(_rotvecs(20))
    v = RNG.normal(size=(20, 3))
    pairs = list(zip(R, v, strict=True))
    np.testing.assert_allclose(B.mat_vec(R, v), [Rk @ vk for Rk, vk in pairs], atol=1e-15)
    np.testing.assert_allclose(B.mat_t_vec(R, v), [Rk.T @ vk for Rk, vk in pairs], atol=1e-15)
    np.testing.assert_allclose(B.mat_t_vec(R, B.mat_vec(R, v)), v, atol=1e-14)
    np.testing.assert_allclose(B.mat_vec(R[0], v[0]), R[0] @ v[0], atol=1e-15)
