"""Controller-side minimum impulse bit and impulse quantisation of a thruster command.

A pulsed thruster delivers, over one sample of ``dt`` seconds, either nothing or an impulse
of at least its minimum impulse bit ``I_min`` [N s], in steps of its impulse quantum ``q``
[N s] (the on-time resolution times the thrust; Wertz, J. R. (ed.), *Spacecraft Attitude
Determination and Control*, Reidel 1978, §18.3: pulse-width modulation and minimum impulse
bit). The truth plant (:class:`guidance.plant.ActuatorModel`) drops or rounds a sub-bit
command on its own; a controller that knows the bit chooses what becomes of it instead:

* ``DROP``: a sub-bit impulse is not commanded (the controller's decision, the same as the
  plant's drop rule, but logged as the controller's);
* ``ACCUMULATE``: error feedback (a first-order sigma-delta modulator): the impulse not
  delivered is carried to the next sample, ``J_k = F_k dt + c_{k-1}``, delivered as
  ``Q(J_k)`` (0 below the bit, else rounded to the quantum), ``c_k = J_k - Q(J_k)``, so
  that the delivered impulse never drifts from the commanded one by more than one bit plus
  one quantum per axis, ``|sum_k (F_k dt - Q_k)| = |c_n| < I_min + q``.

Both keep every delivered impulse at 0 or at least ``I_min``, so the plant's own rule
never changes a command (its ``min_impulse`` log flags stay False). Per body axis, force and
torque alike (a torque axis takes the angular impulse bit [N m s]).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from dynamics.errors import ModelParameterError
from dynamics.hints import Arr, ParseableEnum

__all__ = ["ImpulseQuantiser", "ImpulseRule"]


class ImpulseRule(ParseableEnum, error=ModelParameterError, label="impulse rule"):
    """What the controller does with an impulse below the minimum bit."""

    NONE = "none"
    """Nothing: the command goes to the plant as computed."""
    DROP = "drop"
    """A sub-bit impulse is not commanded."""
    ACCUMULATE = "accumulate"
    """A sub-bit impulse is carried to the next sample (error feedback)."""


def _bits(values: tuple[float | None, ...], name: str) -> Arr:
    """Per-axis bits as an array (NaN: no bit on that axis)."""
    out = np.full(len(values), math.nan)
    for i, v in enumerate(values):
        if v is None:
            continue
        if isinstance(v, bool) or not isinstance(v, int | float) or not (
                math.isfinite(v) and v > 0.0):
            raise ModelParameterError(
                f"ImpulseQuantiser.{name}[{i}] = {v!r}: give a finite number > 0 [N s or "
                "N m s] or None (no bit on that axis)"
            )
        out[i] = float(v)
    return out


@dataclass
class ImpulseQuantiser:
    """Minimum bit and quantum of a 6-entry command ``[F (3) N, tau (3) N m]`` held ``dt``.

    Attributes:
        rule: :class:`ImpulseRule` (``NONE`` leaves the command untouched).
        min_bit: per axis, the minimum impulse [N s] (force) / [N m s] (torque); ``None``
            on an axis without one.
        quantum: per axis, the impulse step above the bit (same units); ``None``: continuous.
    """

    rule: ImpulseRule
    min_bit: tuple[float | None, ...] = (None,) * 6
    quantum: tuple[float | None, ...] = (None,) * 6
    _carry: Arr = field(default_factory=lambda: np.zeros(6), init=False, repr=False)
    _commanded: Arr = field(default_factory=lambda: np.zeros(6), init=False, repr=False)
    _delivered: Arr = field(default_factory=lambda: np.zeros(6), init=False, repr=False)

    def __post_init__(self) -> None:
        self.rule = ImpulseRule.parse(self.rule)
        if len(self.min_bit) != 6 or len(self.quantum) != 6:
            raise ModelParameterError(
                f"ImpulseQuantiser: min_bit and quantum need 6 entries (F x, y, z, tau x, y, "
                f"z), got {len(self.min_bit)} and {len(self.quantum)}"
            )
        self._bit = _bits(tuple(self.min_bit), "min_bit")
        self._q = _bits(tuple(self.quantum), "quantum")

    @property
    def active(self) -> bool:
        """Whether the quantiser changes anything (a rule and at least one bit or quantum)."""
        return self.rule is not ImpulseRule.NONE and bool(
            np.any(np.isfinite(self._bit)) or np.any(np.isfinite(self._q)))

    def reset(self) -> None:
        """Forget the carried impulse and the totals (a new run)."""
        self._carry = np.zeros(6)
        self._commanded = np.zeros(6)
        self._delivered = np.zeros(6)

    @property
    def carry(self) -> Arr:
        """The impulse commanded but not yet delivered, per axis [N s | N m s]."""
        return self._carry.copy()

    @property
    def totals(self) -> tuple[Arr, Arr]:
        """``(commanded, delivered)``: per axis, the sums of ``|F dt|`` asked for by the
        law and of ``|Q|`` sent to the plant since :meth:`reset` [N s | N m s]."""
        return self._commanded.copy(), self._delivered.copy()

    def apply(self, u: Arr, dt: float) -> Arr:
        """The command ``u`` (6) [N, N m] held ``dt`` [s] after the rule (module docstring).

        Raises:
            ModelParameterError: ``dt`` not a finite number > 0.
        """
        if not (math.isfinite(dt) and dt > 0.0):
            raise ModelParameterError(f"ImpulseQuantiser.apply: dt = {dt!r} s must be > 0")
        u = np.asarray(u, dtype=float).reshape(6)
        self._commanded += np.abs(u) * dt
        if not self.active:
            self._delivered += np.abs(u) * dt
            return u.copy()
        J = u * dt + (self._carry if self.rule is ImpulseRule.ACCUMULATE else 0.0)
        out = J.copy()
        q = np.isfinite(self._q)
        out[q] = np.round(J[q] / self._q[q]) * self._q[q]
        b = np.isfinite(self._bit)
        below = b & (np.abs(J) < self._bit)
        out[below] = 0.0
        # a rounded impulse just above the bit must stay at least one bit
        lift = b & ~below & (np.abs(out) < self._bit)
        out[lift] = np.sign(J[lift]) * self._bit[lift]
        if self.rule is ImpulseRule.ACCUMULATE:
            self._carry = J - out
        self._delivered += np.abs(out)
        return out / dt
