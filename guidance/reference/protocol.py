"""What a tracker needs from a reference trajectory (equations.md §5), as typing Protocols.

A tracker never depends on how a reference is stored or interpolated: it asks for a
:class:`ReferenceSample` at a time ``t``. Numeric trackers call
``ReferenceSource.sample_at(t)``; continuous-time closed loops built as CasADi expressions
call ``SymbolicReferenceSource.sample_symbolic(t)`` with a symbolic ``t``. Any reference
(``guidance.reference.Reference`` through a small adapter, or
:class:`guidance.reference.analytic.AnalyticReference`) satisfies them.

Frames and units (equations.md §0): ``g_r = (R_r, b_r)`` with ``R_r`` body -> inertial and
``b_r`` [m] inertial; the body twist ``xi_r = (Om_r, nu_r)`` [rad/s, m/s] and its time
derivative ``xi_r'`` [rad/s^2, m/s^2] in the reference body frame, so that ``R_r' = R_r
Om_r^`` and ``b_r' = R_r nu_r`` (thesis eqs. 7-8); the feed-forward wrench in the reference
body frame.
"""

from __future__ import annotations

from typing import Any, NamedTuple, Protocol, runtime_checkable

import numpy as np

from dynamics.validation import as_vector, check_rotation

__all__ = [
    "ReferenceSample",
    "ReferenceSource",
    "SymbolicReferenceSource",
    "validate_sample",
]


class ReferenceSample(NamedTuple):
    """The reference at one instant (numbers or CasADi expressions)."""

    R_r: Any
    """Reference attitude, body -> inertial (3x3)."""
    b_r: Any
    """Reference position [m], inertial (3)."""
    Om_r: Any
    """Reference angular velocity [rad/s], reference body frame (3)."""
    nu_r: Any
    """Reference translational velocity [m/s], reference body frame (3)."""
    Om_r_dot: Any
    """Time derivative of ``Om_r`` [rad/s^2] (3)."""
    nu_r_dot: Any
    """Time derivative of ``nu_r`` [m/s^2] (3)."""
    force_ff: Any = None
    """Feed-forward control force [N] in the reference body frame that keeps the model on
    the reference (thesis eq. 3 solved for ``phi_c``), or None. Not used by the SE(3) law,
    which recomputes it from ``xi_r'``; see ``SE3Tracker.feedforward``."""
    moment_ff: Any = None
    """Feed-forward control moment [N m] in the reference body frame (thesis eq. 4), or
    None."""


@runtime_checkable
class ReferenceSource(Protocol):
    """A reference sampled numerically: ``sample_at(t [s]) -> ReferenceSample``."""

    def sample_at(self, t: float) -> ReferenceSample:
        """The reference at time ``t`` [s] (numpy arrays)."""
        ...


@runtime_checkable
class SymbolicReferenceSource(Protocol):
    """A reference as CasADi expressions of a symbolic time ``t`` (SX or MX scalar)."""

    def sample_symbolic(self, t: Any) -> ReferenceSample:
        """The reference at symbolic time ``t`` [s] (expressions of ``t``)."""
        ...


def validate_sample(sample: ReferenceSample, name: str = "reference sample") -> ReferenceSample:
    """Return a numeric copy of ``sample`` with every field checked.

    Raises:
        StateError: a NaN/inf entry, or ``R_r`` not a rotation matrix (tolerance 1e-6).
        DimensionError: a field of the wrong size.
    """
    R_r = check_rotation(sample.R_r, f"{name}: R_r")
    vecs = [
        as_vector(getattr(sample, f), 3, f"{name}: {f}")
        for f in ("b_r", "Om_r", "nu_r", "Om_r_dot", "nu_r_dot")
    ]
    ff = [
        None if getattr(sample, f) is None else as_vector(getattr(sample, f), 3, f"{name}: {f}")
        for f in ("force_ff", "moment_ff")
    ]
    return ReferenceSample(np.array(R_r, dtype=float), *vecs, *ff)
