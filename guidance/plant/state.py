"""Numeric states of the truth plant: each vehicle, the pair, and the LVLH relative state.

Frames and conventions are those of equations.md §0: ``b`` inertial position of the centre
of mass [m], ``q_wxyz`` / ``R`` attitude body -> inertial, ``v`` inertial velocity [m/s],
``nu = R^T v`` body-frame velocity [m/s], ``Om`` body rate w.r.t. inertial in body axes
[rad/s]. The relative state is expressed in the target's LVLH frame (x radial outward,
y along-track, z orbit normal; :mod:`dynamics.frames`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from dynamics.batched import quat_conj, quat_mul, quat_to_rot, rot_to_quat
from dynamics.frames import lvlh_angular_velocity, lvlh_rotation
from dynamics.hints import Arr
from guidance.plant.actuators import ActuatorOutput

__all__ = ["BodyState", "PlantState", "RelativeState", "body_state", "relative_state"]



class BodyState(NamedTuple):
    """State of one rigid body (SI; frames in the module docstring)."""

    b: Arr
    """Centre-of-mass position [m], inertial."""
    q_wxyz: Arr
    """Attitude, unit quaternion body -> inertial (scalar first)."""
    R: Arr
    """Attitude, rotation matrix body -> inertial (3x3)."""
    v: Arr
    """Velocity [m/s], inertial."""
    nu: Arr
    """Velocity [m/s], body frame (``R^T v``)."""
    Om: Arr
    """Angular velocity w.r.t. inertial [rad/s], body frame."""

    def thesis_state(self) -> Arr:
        """``[b, q_wxyz, nu, Om]`` (13): the state layout of ``RigidBody6DOF`` with
        quaternion attitude (thesis eqs. 1-6), what a controller model expects."""
        return np.concatenate([self.b, self.q_wxyz, self.nu, self.Om])


def body_state(x13: Arr) -> BodyState:
    """``BodyState`` of the plant's per-body block ``[b, q_wxyz, v, Om]`` (13, inertial v)."""
    q = x13[3:7]
    R = quat_to_rot(q)
    v = x13[7:10].copy()
    return BodyState(x13[0:3].copy(), q.copy(), R, v, R.T @ v, x13[10:13].copy())


@dataclass(frozen=True, eq=False)
class PlantState:
    """Snapshot of the truth plant at time ``t``.

    Attributes:
        t: time since the plant's epoch [s].
        x: the plant's integrated state (26): ``[b, q_wxyz, v, Om]`` of the chaser then of
            the target, with *inertial* velocities (see ``guidance.plant.truth``).
        chaser, target: the same, unpacked per body.
        applied: the actuator output held over the step that ended here (``None`` for an
            initial state).
    """

    t: float
    x: Arr
    chaser: BodyState
    target: BodyState
    applied: ActuatorOutput | None = None

    @classmethod
    def from_vector(
        cls, t: float, x: Arr, applied: ActuatorOutput | None = None
    ) -> PlantState:
        """Build from the plant's 26-vector (copied; arrays are made read-only)."""
        xv = np.array(x, dtype=float).reshape(26)
        xv.setflags(write=False)
        return cls(float(t), xv, body_state(xv[0:13]), body_state(xv[13:26]), applied)


class RelativeState(NamedTuple):
    """Chaser relative to the target, in the target's LVLH frame (true or measured).

    ``rho``/``rho_dot`` are the chaser's centre-of-mass position [m] and velocity [m/s]
    *as seen in the rotating LVLH frame* (transport theorem, ``dynamics.frames``).
    """

    t: float
    """Time [s]."""
    rho: Arr
    """Relative position [m], LVLH."""
    rho_dot: Arr
    """Relative velocity [m/s] in the rotating LVLH frame, LVLH components."""
    q_chaser_to_lvlh: Arr
    """Chaser attitude relative to LVLH: unit quaternion chaser body -> LVLH (``w >= 0``)."""
    q_target_to_lvlh: Arr
    """Target attitude relative to LVLH: unit quaternion target body -> LVLH (``w >= 0``)."""
    Om_chaser: Arr
    """Chaser angular velocity w.r.t. inertial [rad/s], chaser body frame."""
    Om_target: Arr
    """Target angular velocity w.r.t. inertial [rad/s], target body frame."""


def relative_state(
    t: float, chaser: BodyState, target: BodyState, a_target: Arr | None = None
) -> RelativeState:
    """True relative state of ``chaser`` w.r.t. ``target`` in the target's LVLH frame.

    ``a_target`` is the target's inertial acceleration [m/s^2] used for the LVLH frame's
    angular velocity (its out-of-plane part tilts the frame; ``None`` = Keplerian, see
    :func:`dynamics.frames.lvlh_angular_velocity`).
    """
    C = lvlh_rotation(target.b, target.v)
    w = lvlh_angular_velocity(target.b, target.v, a_target)
    rho = C.T @ (chaser.b - target.b)
    rho_dot = C.T @ (chaser.v - target.v) - np.cross(w, rho)
    q_l = rot_to_quat(C)
    return RelativeState(
        float(t),
        rho,
        rho_dot,
        _unit_pos(quat_mul(quat_conj(q_l), chaser.q_wxyz)),
        _unit_pos(quat_mul(quat_conj(q_l), target.q_wxyz)),
        chaser.Om.copy(),
        target.Om.copy(),
    )


def _unit_pos(q: Arr) -> Arr:
    q = q / np.linalg.norm(q)
    return -q if q[0] < 0.0 else q
