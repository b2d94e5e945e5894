"""Actuator model of the truth plant: saturation, thruster minimum impulse, misalignment.

The controller sends ``u = [phi_c (3) N, tau_c (3) N m]`` in the chaser's body frame
(thesis eqs. 3-4, equations.md §2), held constant over the sample period ``dt``
(sample-and-hold). :meth:`ActuatorModel.apply` turns it into what really acts on the body,
in this order:

1. **Refusal**: a command with NaN or inf raises :class:`NonFiniteCommandError` (the
   controller must never send one; the closed loop catches it), a wrong size raises
   ``DimensionError``. Nothing is clipped silently into a number.
2. **Per-axis saturation**: ``|phi_i| <= force_max_N[i]``, ``|tau_i| <= torque_max_Nm[i]``
   (each axis clipped independently, sign kept).
3. **Norm saturation**: if ``|phi| > force_norm_max_N`` the force is scaled down to that
   norm, direction kept (likewise for the torque).
4. **Minimum impulse bit** (per axis, body frame): a thruster pair on axis ``i`` cannot
   deliver an impulse below ``I_bit`` in one sample. With ``J_i = |phi_i| dt``:

   - ``MinImpulseRule.DROP`` (default): ``J_i < I_bit`` -> ``phi_i = 0``;
   - ``MinImpulseRule.ROUND``: ``J_i < I_bit / 2`` -> ``phi_i = 0``, and
     ``I_bit / 2 <= J_i < I_bit`` -> ``phi_i = sign(phi_i) I_bit / dt`` (the nearest of
     the two impulses the thruster can deliver, 0 and one bit).

   Impulses at or above the bit pass unchanged (pulse-width modulation is assumed to
   realise any impulse >= one bit exactly, as a force averaged over ``dt``; the pulse shape
   inside the sample is not modelled). The same rule applies to the torque with the angular
   impulse bit ``min_angular_impulse_bit_Nms``. If limits are also given, the sample
   period must be long enough for one bit at the smallest limit (``dt >= I_bit / limit``),
   otherwise :meth:`apply` raises ``ModelParameterError`` (no pulse could be realised).
5. **Misalignment** (fixed, body frame): the force actually produced is
   ``exp(theta^) phi`` for the rotation vector ``theta = force_misalignment_rad``, and a
   thrust line that misses the centre of mass by ``thrust_lever_arm_m`` adds the parasitic
   moment ``d x phi_applied`` to the torque.

6. **Faults** (:mod:`guidance.plant.actuator_faults`, from their start time on, when
   :meth:`ActuatorModel.apply` is given the sample's time): a derating scales the limits of
   steps 2-3; a stuck or failed thruster replaces one body axis' force at step 5 (before
   the misalignment).

Steps 2-4 give ``u_limited`` (what the actuator intends to deliver, known to a
flight computer); step 5 gives ``u_applied`` (what the plant integrates, unknown to it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from dynamics.batched import quat_exp, quat_to_rot
from dynamics.errors import DimensionError, ModelParameterError, StateError
from dynamics.hints import Arr, ParseableEnum
from dynamics.validation import check_positive
from guidance.plant.actuator_faults import (
    ActuatorDerating,
    ActuatorFault,
    StuckThruster,
    active_derating,
    apply_stuck,
)

__all__ = [
    "ActuatorModel",
    "ActuatorOutput",
    "MinImpulseRule",
    "NonFiniteCommandError",
]

Vec3 = tuple[float, float, float]


class NonFiniteCommandError(StateError):
    """A command given to the plant contains NaN or inf (never integrated)."""


class MinImpulseRule(ParseableEnum, error=ModelParameterError, label="min_impulse_rule"):
    """What happens to a command whose impulse over the sample is below the bit."""

    DROP = "drop"
    """Sub-bit impulses are set to zero."""
    ROUND = "round"
    """Sub-bit impulses are rounded to the nearer of 0 and one bit (ties go to the bit)."""


class ActuatorOutput(NamedTuple):
    """One actuator evaluation (body frame, ``[phi (3) N, tau (3) N m]``).

    Attributes:
        u_commanded: the command as sent by the controller.
        u_limited: after saturation and the minimum impulse bit (steps 2-4).
        u_applied: what acts on the chaser, including misalignment (step 5).
        saturated: per entry, True where a per-axis or norm limit changed the command.
        min_impulse: per entry, True where the minimum impulse rule changed it.
        dt: sample period the command is held over [s].
    """

    u_commanded: Arr
    u_limited: Arr
    u_applied: Arr
    saturated: NDArray[np.bool_]
    min_impulse: NDArray[np.bool_]
    dt: float


def _limit3(value: Any, name: str, unit: str) -> Vec3 | None:
    """``None`` or a positive scalar / 3 positive numbers, stored as a 3-tuple."""
    if value is None:
        return None
    arr = np.asarray(value, dtype=float).reshape(-1)
    if arr.size == 1:
        arr = np.repeat(arr, 3)
    if arr.size != 3:
        raise DimensionError(f"{name}: give one number or 3 (body x, y, z) [{unit}], got {value!r}")
    for i, v in enumerate(arr):
        check_positive(v, f"{name}[{i}]", unit)
    return (float(arr[0]), float(arr[1]), float(arr[2]))


def _opt_positive(value: Any, name: str, unit: str) -> float | None:
    return None if value is None else check_positive(value, name, unit)


def _vec3(value: Any, name: str, unit: str) -> Vec3:
    arr = np.asarray(value, dtype=float).reshape(-1)
    if arr.size != 3:
        raise DimensionError(f"{name}: expected 3 numbers [{unit}], got {value!r}")
    if not np.all(np.isfinite(arr)):
        raise ModelParameterError(f"{name} = {value!r} must be finite")
    return (float(arr[0]), float(arr[1]), float(arr[2]))


@dataclass(frozen=True)
class ActuatorModel:
    """Chaser actuators (module docstring gives the order of the effects). All optional:
    the default is an ideal actuator (``u_applied = u_commanded``).

    Attributes:
        force_max_N: per-axis force limit [N], body frame: one number or 3 (x, y, z).
        torque_max_Nm: per-axis torque limit [N m], body frame: one number or 3.
        force_norm_max_N: limit on ``|phi|`` [N] (direction kept).
        torque_norm_max_Nm: limit on ``|tau|`` [N m] (direction kept).
        min_impulse_bit_Ns: thruster minimum impulse bit [N s], per force axis.
        min_angular_impulse_bit_Nms: minimum angular impulse [N m s], per torque axis.
        min_impulse_rule: ``MinImpulseRule.DROP`` (default) or ``ROUND``.
        force_misalignment_rad: rotation vector [rad] from the commanded to the produced
            force direction, body frame.
        thrust_lever_arm_m: offset [m] of the thrust line from the centre of mass, body
            frame; adds ``d x phi_applied`` to the torque.
        faults: stuck thrusters and deratings, each from its start time on (module
            docstring, step 6); a derating needs the limit it lowers.
    """

    force_max_N: Any = None
    torque_max_Nm: Any = None
    force_norm_max_N: float | None = None
    torque_norm_max_Nm: float | None = None
    min_impulse_bit_Ns: float | None = None
    min_angular_impulse_bit_Nms: float | None = None
    min_impulse_rule: MinImpulseRule = MinImpulseRule.DROP
    force_misalignment_rad: Any = (0.0, 0.0, 0.0)
    thrust_lever_arm_m: Any = (0.0, 0.0, 0.0)
    faults: tuple[ActuatorFault, ...] = ()

    def __post_init__(self) -> None:
        s = object.__setattr__
        s(self, "force_max_N", _limit3(self.force_max_N, "force_max_N", "N"))
        s(self, "torque_max_Nm", _limit3(self.torque_max_Nm, "torque_max_Nm", "N m"))
        s(self, "force_norm_max_N", _opt_positive(self.force_norm_max_N, "force_norm_max_N", "N"))
        s(
            self,
            "torque_norm_max_Nm",
            _opt_positive(self.torque_norm_max_Nm, "torque_norm_max_Nm", "N m"),
        )
        s(
            self,
            "min_impulse_bit_Ns",
            _opt_positive(self.min_impulse_bit_Ns, "min_impulse_bit_Ns", "N s"),
        )
        s(
            self,
            "min_angular_impulse_bit_Nms",
            _opt_positive(self.min_angular_impulse_bit_Nms, "min_angular_impulse_bit_Nms", "N m s"),
        )
        s(self, "min_impulse_rule", MinImpulseRule.parse(self.min_impulse_rule))
        s(
            self,
            "force_misalignment_rad",
            _vec3(self.force_misalignment_rad, "force_misalignment_rad", "rad"),
        )
        s(self, "thrust_lever_arm_m", _vec3(self.thrust_lever_arm_m, "thrust_lever_arm_m", "m"))
        theta = float(np.linalg.norm(self.force_misalignment_rad))
        if theta > math.pi:
            raise ModelParameterError(
                f"force_misalignment_rad has angle {theta:.6g} rad > pi; give the rotation "
                "vector of the misalignment (a small angle, radians)"
            )
        faults = tuple(self.faults)
        for fault in faults:
            if not isinstance(fault, StuckThruster | ActuatorDerating):
                raise ModelParameterError(
                    f"ActuatorModel.faults: {fault!r} is not a StuckThruster or an "
                    "ActuatorDerating (guidance.plant.actuator_faults)"
                )
            if isinstance(fault, ActuatorDerating):
                for frac, limits, kind in (
                        (fault.force_fraction, (self.force_max_N, self.force_norm_max_N),
                         "force"),
                        (fault.torque_fraction, (self.torque_max_Nm, self.torque_norm_max_Nm),
                         "torque")):
                    if frac < 1.0 and all(v is None for v in limits):
                        raise ModelParameterError(
                            f"ActuatorModel: a {kind} derating to {frac:g} of the limit needs "
                            f"a {kind} limit; give {kind}_max or {kind}_norm_max"
                        )
        s(self, "faults", faults)

    @property
    def is_ideal(self) -> bool:
        """True when the model changes no command (no limits, bits or misalignment)."""
        return (
            self.force_max_N is None
            and self.torque_max_Nm is None
            and self.force_norm_max_N is None
            and self.torque_norm_max_Nm is None
            and self.min_impulse_bit_Ns is None
            and self.min_angular_impulse_bit_Nms is None
            and not any(self.force_misalignment_rad)
            and not any(self.thrust_lever_arm_m)
            and not self.faults
        )

    @property
    def misalignment_rotation(self) -> Arr:
        """Rotation (3x3) from the commanded to the produced force, body frame."""
        return quat_to_rot(quat_exp(np.asarray(self.force_misalignment_rad)))

    def apply(self, u_body: Any, dt: float, t: float | None = None) -> ActuatorOutput:
        """Actuator output for the command ``u_body = [phi (3) N, tau (3) N m]`` held ``dt`` s
        from plant time ``t`` [s] (the faults active at ``t`` act; ``None``: no fault).

        Raises:
            NonFiniteCommandError: ``u_body`` contains NaN or inf.
            DimensionError: ``u_body`` does not have 6 entries.
            ModelParameterError: ``dt <= 0``, or ``dt`` too short for one impulse bit at
                the per-axis limit.
        """
        dt = check_positive(dt, "dt (sample period)", "s")
        try:
            u = np.array(u_body, dtype=float).reshape(-1)
        except (TypeError, ValueError) as exc:
            raise DimensionError(
                f"u_body: expected 6 numbers [phi (N), tau (N m)], got {u_body!r}"
            ) from exc
        if u.size != 6:
            raise DimensionError(
                f"u_body: expected 6 entries [phi_c (3) N, tau_c (3) N m] in the body frame, "
                f"got shape {np.shape(u_body)}"
            )
        if not np.all(np.isfinite(u)):
            raise NonFiniteCommandError(
                f"u_body = {u} contains NaN or inf; the plant never integrates a non-finite "
                "command: fix the controller (a failed solve must fall back to a finite "
                "command, e.g. zero thrust)"
            )
        lim = u.copy()
        sat = np.zeros(6, dtype=bool)
        mib = np.zeros(6, dtype=bool)
        f_frac, t_frac = active_derating(self.faults, t)
        for k, (axis_max, norm_max, bit, name) in enumerate(
            (
                (_scaled(self.force_max_N, f_frac), _scaled(self.force_norm_max_N, f_frac),
                 self.min_impulse_bit_Ns, "force"),
                (_scaled(self.torque_max_Nm, t_frac), _scaled(self.torque_norm_max_Nm, t_frac),
                 self.min_angular_impulse_bit_Nms, "torque"),
            )
        ):
            sl = slice(3 * k, 3 * k + 3)
            v = lim[sl]
            if axis_max is not None:
                amax = np.asarray(axis_max)
                clipped = np.clip(v, -amax, amax)
                sat[sl] |= clipped != v
                v = clipped
            if norm_max is not None:
                nrm = float(np.linalg.norm(v))
                if nrm > norm_max:
                    v = v * (norm_max / nrm)
                    sat[sl] |= v != 0.0
            if bit is not None:
                caps = [c for c in (axis_max and min(axis_max), norm_max) if c is not None]
                if caps and bit / dt > min(caps) * (1.0 + 1e-12):
                    raise ModelParameterError(
                        f"dt = {dt:g} s is shorter than the minimum {name} pulse: one bit "
                        f"({bit:g}) at the {name} limit {min(caps):g} takes "
                        f"{bit / min(caps):g} s; use a longer sample period or a smaller bit"
                    )
                v, changed = _min_impulse(v, dt, bit, self.min_impulse_rule)
                mib[sl] |= changed
            lim[sl] = v
        applied = lim.copy()
        if self.faults:
            applied[0:3] = apply_stuck(self.faults, applied[0:3], t)
        if any(self.force_misalignment_rad):
            applied[0:3] = self.misalignment_rotation @ applied[0:3]
        if any(self.thrust_lever_arm_m):
            applied[3:6] = lim[3:6] + np.cross(np.asarray(self.thrust_lever_arm_m), applied[0:3])
        return ActuatorOutput(u, lim, applied, sat, mib, dt)


def _scaled(limit: Any, fraction: float) -> Any:
    """A limit (``None``, a number or a 3-tuple) times ``fraction``."""
    if limit is None or fraction == 1.0:
        return limit
    if isinstance(limit, tuple):
        return tuple(v * fraction for v in limit)
    return float(limit) * fraction


def _min_impulse(
    v: Arr, dt: float, bit: float, rule: MinImpulseRule
) -> tuple[Arr, NDArray[np.bool_]]:
    """Apply the minimum impulse rule (module docstring, step 4) to one 3-vector."""
    impulse = np.abs(v) * dt
    out = v.copy()
    below = (impulse < bit) & (v != 0.0)
    if rule is MinImpulseRule.DROP:
        out[below] = 0.0
    else:
        up = below & (impulse >= 0.5 * bit)
        out[below & ~up] = 0.0
        out[up] = np.sign(v[up]) * (bit / dt)
    return out, below
