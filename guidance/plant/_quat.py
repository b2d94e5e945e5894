"""Plain-numpy unit-quaternion helpers for the plant's per-step post-processing.

Same conventions and formulas as :mod:`dynamics.quaternion` (scalar first, Hamilton
product, ``R(q)`` body -> inertial; equations.md §0-1), which is symbolic-first and costs
~30 us per numeric call through CasADi; these run in a few microseconds on float arrays and
are tested equal to it. Private to ``guidance.plant``.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

Arr = NDArray[np.float64]


def qmul(p: Arr, q: Arr) -> Arr:
    """Hamilton product ``p ⊗ q``."""
    pw, px, py, pz = p
    qw, qx, qy, qz = q
    return np.array(
        [
            pw * qw - px * qx - py * qy - pz * qz,
            pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx,
            pw * qz + px * qy - py * qx + pz * qw,
        ]
    )


def qconj(q: Arr) -> Arr:
    """Conjugate ``(w, -x, -y, -z)`` (the inverse of a unit quaternion)."""
    return np.array([q[0], -q[1], -q[2], -q[3]])


def qpos(q: Arr) -> Arr:
    """The same rotation with a non-negative scalar part."""
    return -q if q[0] < 0.0 else q


def q2rot(q: Arr) -> Arr:
    """Rotation matrix of a unit quaternion (body -> inertial for an attitude)."""
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def rot2q(R: Arr) -> Arr:
    """Unit quaternion (``w >= 0``) of a rotation matrix (Shepperd 1978 / Markley 2008)."""
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    cands = np.array(
        [
            [1 + tr, R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]],
            [R[2, 1] - R[1, 2], 1 + 2 * R[0, 0] - tr, R[0, 1] + R[1, 0], R[0, 2] + R[2, 0]],
            [R[0, 2] - R[2, 0], R[0, 1] + R[1, 0], 1 + 2 * R[1, 1] - tr, R[1, 2] + R[2, 1]],
            [R[1, 0] - R[0, 1], R[0, 2] + R[2, 0], R[1, 2] + R[2, 1], 1 + 2 * R[2, 2] - tr],
        ]
    )
    k = int(np.argmax([1 + tr, 1 + 2 * R[0, 0] - tr, 1 + 2 * R[1, 1] - tr, 1 + 2 * R[2, 2] - tr]))
    q = cands[k]
    return qpos(q / np.linalg.norm(q))


def qexp(w: Arr) -> Arr:
    """Unit quaternion of the rotation vector ``w`` [rad]."""
    t = math.sqrt(float(w @ w))
    if t < 1e-8:
        return np.array([1.0 - t * t / 8.0, *(0.5 * (1.0 - t * t / 24.0) * w)])
    return np.array([math.cos(t / 2), *(math.sin(t / 2) / t * w)])


def qlog(q: Arr) -> Arr:
    """Rotation vector [rad], ``|w| <= pi``, of a unit quaternion (shortest rotation)."""
    q = qpos(q)
    v = q[1:4]
    s = math.sqrt(float(v @ v))
    if s < 1e-12:
        return 2.0 * v / q[0]
    return 2.0 * math.atan2(s, q[0]) / s * v
