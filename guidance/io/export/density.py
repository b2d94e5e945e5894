"""Sample density of the CCSDS exports, chosen from an error bound on the consumer's side.

A CCSDS consumer does not evaluate the project's interpolant
(:meth:`~guidance.reference.Reference.sample`): it interpolates the data lines with the
method the file states. The OEM and AEM writers state a two-point Hermite interpolation
(``INTERPOLATION_DEGREE = 1``: ``degree + 1 = 2`` consecutive data lines, their values and
first derivatives, i.e. a cubic per interval; CCSDS 502.0-B-3 §5.2.3, 504.0-B-2 §4.2.3).
:func:`export_grid` resamples the reference densely enough that this reproduces the
project's interpolant within an :class:`ExportTolerance`:

* the grid splits every knot interval into ``m`` equal parts (the knots stay samples, so
  no consumer interval straddles a knot, where the project's interpolant is only C1);
* the "truth" is the project's interpolant in the reference's own frame, converted to
  inertial (:meth:`Reference.to_frame`) at the check times: the midpoints of the grid,
  where the Hermite remainder ``h^4 f''''(xi) s^2 (1 - s)^2 / 4!`` peaks (``s = 1/2``);
* the consumer's error is estimated at those midpoints with two-point Hermite
  interpolants of the exported samples: positions and velocities in Cartesian
  coordinates (what every consumer does: exact for the position), attitude in three
  charts, the rotation vector (the project's own interpolant), the quaternion components
  (normalised) and the modified Rodrigues parameters of the attitude; the largest is
  taken, because the writer does not know a consumer's chart;
* ``m`` grows until each estimate is below :data:`SAFETY` times its tolerance (the
  errors fall as ``m^-4`` for pose and ``m^-3`` for velocity, which sets each step);
* except for the velocity's float64 round-off floor: a consumer's velocity between two
  lines is the derivative of the cubic, ``1.5 (p_1 - p_0) / h - (v_0 + v_1) / 4`` at
  mid-interval, and the computed geocentric positions ``p`` (orbit plus rotated relative
  position) carry a rounding of 1-2 ulp (``eps |p|``) each, so any float64 consumer (and
  this estimate) sees a few ``eps |p| / h`` (measured 4.3 at ``h = 0.02 s``,
  ``|p| = 6.8e6 m``: 3.2e-7 m/s), which GROWS as the lines get denser. A velocity estimate
  within :data:`ROUNDOFF_FACTOR` ``eps max|p| / min h`` is accepted up to the tolerance
  itself (not SAFETY times it), since no denser grid can lower it; above the tolerance
  the export is refused naming the round-off.

The margin :data:`SAFETY` covers the chart a consumer uses. Orekit 13 interpolates
modified Rodrigues parameters after removing a constant-rate rotation; on the docking
reference its mid-sample attitude error was 4.4 times the largest estimate here (and
fell as ``m^-4`` like it), inside the factor 20. ``tests/guidance/io/test_orekit_interop.py``
checks Orekit itself against the tolerance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from dynamics.batched import log_so3, quat_mul, quat_sign_continuous, quat_to_rot, rot_to_quat
from dynamics.errors import ModelParameterError
from dynamics.hints import Arr
from dynamics.validation import check_positive
from guidance.reference.trajectory import Reference, ReferenceFrame

__all__ = [
    "ROUNDOFF_FACTOR",
    "SAFETY",
    "ExportGrid",
    "ExportTolerance",
    "export_grid",
    "hermite_mrp",
    "hermite_quaternion",
]

#: Fraction of each tolerance the estimated errors must stay below.
SAFETY = 0.05
#: The velocity's round-off floor in units of ``eps max|p| / min h`` (module docstring:
#: 1.5 x 2 positions of ~1.5 ulp each, measured 4.3; twice that for a margin).
ROUNDOFF_FACTOR = 8.0


@dataclass(frozen=True)
class ExportTolerance:
    """How closely a consumer's stated interpolation must reproduce the reference."""

    position_m: float = 1e-6
    """Position [m], inertial, anywhere between samples."""
    velocity_m_s: float = 1e-6
    """Velocity [m/s], inertial."""
    attitude_rad: float = 1e-6
    """Attitude [rad]: the angle of ``R_truth^T R_consumer``."""
    max_samples: int = 200_000
    """Largest grid accepted; a tolerance needing more raises ``ModelParameterError``."""

    def __post_init__(self) -> None:
        for name, unit in (("position_m", "m"), ("velocity_m_s", "m/s"),
                           ("attitude_rad", "rad")):  # fmt: skip
            check_positive(getattr(self, name), f"ExportTolerance.{name}", unit)
        if int(self.max_samples) < 2:
            raise ModelParameterError(
                f"ExportTolerance.max_samples = {self.max_samples!r}; at least 2 samples are "
                "needed, e.g. the default 200000"
            )

    def comment(self) -> str:
        """The tolerance as a one-line CCSDS ``COMMENT`` text."""
        return (f"position {self.position_m:g} m, velocity {self.velocity_m_s:g} m/s, "
                f"attitude {self.attitude_rad:g} rad")  # fmt: skip


@dataclass(frozen=True)
class ExportGrid:
    """The inertial reference on the export grid and the consumer errors estimated on it."""

    reference: Reference
    """The reference resampled on the grid, converted to ``INERTIAL``."""
    subdivision: int
    """``m``: equal parts per knot interval of the source reference."""
    tolerance: ExportTolerance
    """The tolerance the grid was chosen for."""
    position_m: float
    """Largest estimated position error [m] at the grid midpoints."""
    velocity_m_s: float
    """Largest estimated velocity error [m/s]."""
    attitude_rad: float
    """Largest estimated attitude error [rad] (the larger of the two charts)."""

    def as_dict(self) -> dict[str, Any]:
        """JSON-able summary for the manifest."""
        tol = self.tolerance
        return {
            "samples": len(self.reference),
            "subdivision": self.subdivision,
            "interpolation": "HERMITE, 2 samples (values and first derivatives), cubic",
            "tolerance": {"position_m": tol.position_m, "velocity_m_s": tol.velocity_m_s,
                          "attitude_rad": tol.attitude_rad},  # fmt: skip
            "estimated_error": {"position_m": self.position_m,
                                "velocity_m_s": self.velocity_m_s,
                                "attitude_rad": self.attitude_rad},  # fmt: skip
        }


def _subdivide(t: Arr, m: int) -> Arr:
    """``t`` with every interval split into ``m`` equal parts (the knots kept exactly)."""
    s = np.arange(m) / m
    inner = (t[:-1, None] + s[None, :] * np.diff(t)[:, None]).reshape(-1)
    return np.append(inner, t[-1])


def hermite_quaternion(q0: Arr, w0: Arr, q1: Arr, w1: Arr, h: Arr, s: Arr) -> Arr:
    """Two-point cubic Hermite of quaternion components, normalised (a consumer's chart).

    ``q0``, ``q1`` ``(N, 4)`` scalar-first unit quaternions (body -> inertial, same
    hemisphere), ``w0``, ``w1`` ``(N, 3)`` body rates [rad/s] at the ends, ``h`` ``(N,)``
    interval lengths [s], ``s`` ``(N,)`` in ``[0, 1]``. The end derivatives are the
    kinematics ``q' = q (0, w) / 2`` (Hamilton product).
    """
    def qdot(q: Arr, w: Arr) -> Arr:
        return 0.5 * quat_mul(q, np.column_stack((np.zeros(len(w)), w)))

    q = _hermite(q0, qdot(q0, w0), q1, qdot(q1, w1), h, s)
    return q / np.linalg.norm(q, axis=1)[:, None]


def hermite_mrp(q0: Arr, w0: Arr, q1: Arr, w1: Arr, h: Arr, s: Arr) -> Arr:
    """Two-point cubic Hermite of modified Rodrigues parameters ``p = v / (1 + w)`` of the
    attitude itself (a consumer's chart; Orekit interpolates in this family of charts).

    Same arguments as :func:`hermite_quaternion`; each pair is put in the hemisphere
    ``w_0 + w_1 >= 0`` so that ``|p| <= 1`` on it. ``p' = v'/(1 + w) - v w'/(1 + w)^2``
    with ``q' = q (0, w) / 2``. Returns the unit quaternions ``((1 - |p|^2), 2 p) / (1 + |p|^2)``.
    """
    flip = (q0[:, 0] + q1[:, 0] < 0.0)[:, None]
    q0, q1 = np.where(flip, -q0, q0), np.where(flip, -q1, q1)

    def mrp(q: Arr, w: Arr) -> tuple[Arr, Arr]:
        qw, v = q[:, :1], q[:, 1:]
        dw = -0.5 * np.sum(v * w, axis=1, keepdims=True)
        dv = 0.5 * (qw * w + np.cross(v, w))
        return v / (1 + qw), dv / (1 + qw) - v * dw / (1 + qw) ** 2

    (p0, d0), (p1, d1) = mrp(q0, w0), mrp(q1, w1)
    p = _hermite(p0, d0, p1, d1, h, s)
    n2 = np.sum(p * p, axis=1)
    return np.column_stack((1 - n2, 2 * p)) / (1 + n2)[:, None]


def _hermite(x0: Arr, d0: Arr, x1: Arr, d1: Arr, h: Arr, s: Arr) -> Arr:
    """Cubic Hermite per row: values ``x0, x1`` and derivatives ``d0, d1`` at ``s = 0, 1``."""
    s2, s3 = s * s, s * s * s
    h00, h10 = 2 * s3 - 3 * s2 + 1, s3 - 2 * s2 + s
    h01, h11 = -2 * s3 + 3 * s2, s3 - s2
    hc = h[:, None]
    return (h00[:, None] * x0 + h10[:, None] * hc * d0
            + h01[:, None] * x1 + h11[:, None] * hc * d1)  # fmt: skip


def _angle(Ra: Arr, Rb: Arr) -> Arr:
    return np.linalg.norm(log_so3(np.swapaxes(Ra, -1, -2) @ Rb), axis=1)


def _errors(ref: Reference, grid: Reference) -> tuple[float, float, float]:
    """Largest position, velocity and attitude errors at the midpoints of ``grid``."""
    mid = 0.5 * (grid.t[:-1] + grid.t[1:])
    truth = ref.resample(mid).to_frame(ReferenceFrame.INERTIAL)
    est = grid.sample(mid)
    pos = float(np.max(np.linalg.norm(est.b - truth.b, axis=1)))
    vel = float(np.max(np.linalg.norm(est.velocity - truth.velocity, axis=1)))
    q = quat_sign_continuous(rot_to_quat(grid.R))
    ends = (q[:-1], grid.Om[:-1], q[1:], grid.Om[1:], np.diff(grid.t), np.full(mid.size, 0.5))
    att = max(float(np.max(_angle(truth.R, est.R))),
              float(np.max(_angle(truth.R, quat_to_rot(hermite_quaternion(*ends))))),
              float(np.max(_angle(truth.R, quat_to_rot(hermite_mrp(*ends))))))  # fmt: skip
    return pos, vel, att


def _velocity_goal(grid: Reference, goal: float, tol: ExportTolerance) -> float:
    """The velocity goal on ``grid``: ``SAFETY`` x tolerance, or the float64 round-off
    floor ``ROUNDOFF_FACTOR eps max|p| / min h`` where that is larger, capped at the
    tolerance itself (module docstring)."""
    floor = (ROUNDOFF_FACTOR * np.finfo(float).eps * float(np.max(np.linalg.norm(grid.b, axis=1)))
             / float(np.min(np.diff(grid.t))))  # fmt: skip
    return max(goal, min(floor, tol.velocity_m_s))


def export_grid(ref: Reference, tolerance: ExportTolerance | None = None) -> ExportGrid:
    """The smallest subdivision of ``ref``'s knots meeting ``tolerance`` (module docstring).

    Returns the inertial reference on that grid with the estimated errors. Needs a
    ``target_orbit`` for a ``TARGET_LVLH`` reference (to place it in inertial space).
    Raises ``ModelParameterError`` when the tolerance would need more than
    ``tolerance.max_samples`` samples.
    """
    tol = tolerance if tolerance is not None else ExportTolerance()
    goals = np.array([tol.position_m, tol.velocity_m_s, tol.attitude_rad]) * SAFETY
    orders = np.array([4.0, 3.0, 4.0])
    names = ("position [m]", "velocity [m/s]", "attitude [rad]")
    m = 1
    prev: Arr | None = None
    while True:
        n = (len(ref) - 1) * m + 1
        if n > tol.max_samples:
            raise ModelParameterError(
                f"export_grid: meeting the tolerance ({tol.comment()}) needs more than "
                f"max_samples = {tol.max_samples} samples ({len(ref)} knots x {m}); loosen "
                "the tolerance or raise max_samples"
            )
        grid = ref.resample(_subdivide(ref.t, m)).to_frame(ReferenceFrame.INERTIAL)
        errs = np.array(_errors(ref, grid))
        over = errs > np.array([goals[0], _velocity_goal(grid, goals[1], tol), goals[2]])
        if not np.any(over):
            return ExportGrid(grid, m, tol, *(float(e) for e in errs))
        if prev is not None and np.any(over & (errs >= prev)):
            j = int(np.flatnonzero(over & (errs >= prev))[0])
            raise ModelParameterError(
                f"export_grid: the {names[j]} error {errs[j]:.3g} no longer falls with denser "
                f"samples ({m} per knot interval): it is float64 round-off, above "
                f"{SAFETY} x the tolerance ({tol.comment()}); loosen that tolerance"
            )
        prev = errs
        ratio = float(np.max(np.where(over, errs / goals, 1.0) ** (1.0 / orders)))
        m = max(m + 1, math.ceil(1.1 * m * ratio))
