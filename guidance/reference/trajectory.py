"""The reference trajectory the feedback trackers follow (equations.md §5, thesis eqs. 7-8).

A :class:`Reference` is a time-indexed curve on SE(3) given at knots ``t_k``:

* pose ``g_r = (R_r, b_r)``: ``R_r`` rotation body -> frame, ``b_r`` position [m];
* body velocity ``xi_r = (Om_r [rad/s], nu_r [m/s])``, body frame, with the kinematics
  ``R_r' = R_r Om_r^``, ``b_r' = R_r nu_r`` (thesis eqs. 7-8, ``g_r' = g_r xi_r``);
* body acceleration ``xi_r' = (Om_r', nu_r')`` and the feed-forward force [N] and moment
  [N m] in the body frame.

"Frame" is either the Earth-centred inertial frame (:attr:`ReferenceFrame.INERTIAL`, the
frame of :mod:`dynamics.orbits`; ``b_r`` is the chaser's geocentric position) or the
target's LVLH frame (:attr:`ReferenceFrame.TARGET_LVLH`, equations.md §0; ``b_r`` is the
chaser's position relative to the target). ``xi_r`` is always the body velocity *relative
to the frame the pose is expressed in*, so ``g_r' = g_r xi_r`` holds in either frame; a
change of frame changes ``xi_r`` and ``xi_r'`` (see :meth:`Reference.to_frame`) but not
the physical force and moment.

Interpolation (:meth:`Reference.sample`), on SO(3) x R^3, piecewise between knots
``k, k+1`` (``h = t_{k+1} - t_k``, ``s = (t - t_k) / h``):

* attitude ``R(t) = R_k exp(u(t))``, where ``u`` is the cubic Hermite polynomial with
  ``u(t_k) = 0``, ``u(t_{k+1}) = Delta_k = log(R_k^T R_{k+1})``, ``u'(t_k) = Om_k`` and
  ``u'(t_{k+1}) = J_r(Delta_k)^-1 Om_{k+1}`` (``J_r`` the right Jacobian of SO(3), since
  the body rate of ``R_k exp(u)`` is ``J_r(u) u'``). The body rate of the interpolant,
  ``Om(t) = J_r(u) u'``, equals the knot rate at both ends, so ``R(t)`` is C1 and
  ``R' = R Om^`` holds exactly along it. A constant body rate is reproduced exactly.
* position ``b(t)``: cubic Hermite with ``b'(t_k) = R_k nu_k``; ``nu(t) = R(t)^T b'(t)``.
* ``Om'``, ``nu'``, force and moment: linear in ``t`` between knots (exact at knots).

Accuracy for a smooth trajectory: pose error O(h^4), body-velocity error O(h^3),
acceleration and feed-forward error O(h^2) (measured in
``tests/guidance/reference/test_reference.py``).
``Delta_k`` is taken on the branch closest to the trapezoidal rotation
``h (Om_k + Om_{k+1}) / 2``, so knots more than ``pi`` of rotation apart are still
interpolated correctly as long as each interval turns by less than ``2 pi``.

The numerical kernels below are batched numpy versions (leading axis = sample) of
:mod:`dynamics.so3` and :mod:`dynamics.quaternion` (those evaluate one argument per call);
the tests check them against those modules.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dynamics.batched import (
    exp_so3,
    log_so3,
    mat_t_vec,
    mat_vec,
    quat_sign_continuous,
    quat_to_rot,
    right_jacobian_inv_so3,
    right_jacobian_so3,
    rot_to_quat,
)
from dynamics.errors import DimensionError, ModelParameterError, StateError
from dynamics.hints import Arr
from dynamics.validation import UNIT_TOL, as_samples, check_positive, check_rotations
from guidance.reference.metadata import ReferenceMetadata
from guidance.reference.target_orbit import TargetOrbit

__all__ = [
    "Consistency",
    "Reference",
    "ReferenceFrame",
    "ReferenceSample",
    # the types of Reference.metadata and Reference.target_orbit, re-exported
    "ReferenceMetadata",
    "TargetOrbit",
]


#: Field names of the per-knot arrays of a :class:`Reference`, in storage order.
ARRAY_FIELDS = ("t", "R", "b", "Om", "nu", "Om_dot", "nu_dot", "force", "moment")


class ReferenceFrame(enum.Enum):
    """Frame in which the pose ``g_r`` of a :class:`Reference` is expressed."""

    INERTIAL = "inertial"
    """Earth-centred inertial (the frame of :mod:`dynamics.orbits`)."""
    TARGET_LVLH = "target_lvlh"
    """Target's LVLH frame: x radial outward, y along-track, z orbit normal (equations.md §0)."""


# ---------------------------------------------------------------------------------------
# Validation helpers.
# ---------------------------------------------------------------------------------------


def _as_array(value: Any, shape: tuple[int, ...], name: str) -> Arr:
    return as_samples(value, shape, f"Reference.{name}", sample="knot")


def _check_rotations(R: Arr, tol: float) -> None:
    check_rotations(R, "Reference.R", tol, sample="knot", fix=(
        ". Re-orthonormalise (e.g. build from quaternions with "
        "Reference.from_arrays(q_wxyz=...)) or check the row/column order"))  # fmt: skip


def _check_times(t: Arr) -> None:
    if t.size < 2:
        raise DimensionError(
            f"Reference.t: at least 2 knots are needed to interpolate, got {t.size}"
        )
    dt = np.diff(t)
    bad = np.flatnonzero(dt <= 0.0)
    if bad.size:
        k = int(bad[0])
        raise StateError(
            f"Reference.t must be strictly increasing: t[{k}] = {t[k]!r} s, "
            f"t[{k + 1}] = {t[k + 1]!r} s; sort the knots and remove duplicates"
        )





# ---------------------------------------------------------------------------------------
# Result objects.
# ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Consistency:
    """Largest knot residuals of ``g_r' = g_r xi_r`` and of ``xi_r'`` (finite differences).

    See :meth:`Reference.consistency_error`. Residuals are Euclidean norms, maxima over
    the knots; a consistent reference sampled with spacing ``h`` gives values O(h^2).
    """

    Om_rad_s: float
    """``max_k |Om_fd - Om_k|`` [rad/s], ``Om_fd`` from differences of ``log(R_k^T R_j)``."""
    nu_m_s: float
    """``max_k |R_k^T b'_fd - nu_k|`` [m/s]."""
    Om_dot_rad_s2: float
    """``max_k |(Om)'_fd - Om_dot_k|`` [rad/s^2]."""
    nu_dot_m_s2: float
    """``max_k |(nu)'_fd - nu_dot_k|`` [m/s^2]."""

    @property
    def kinematic(self) -> tuple[float, float]:
        """``(Om_rad_s, nu_m_s)``: the residual of ``g_r' = g_r xi_r`` (equations.md §5)."""
        return self.Om_rad_s, self.nu_m_s


@dataclass(frozen=True, eq=False)
class _KnotArrays:
    """The arrays of a reference at ``N`` times (one row per time): pose, body velocity,
    its rate and the feed-forward; shared by :class:`Reference` (at its knots) and
    :class:`ReferenceSample` (at sample times)."""

    t: Arr
    """Times [s] after ``metadata.epoch_utc``, ``(N,)``."""
    R: Arr
    """``R_r``: rotation body -> frame, ``(N, 3, 3)``."""
    b: Arr
    """``b_r``: position [m] in frame components, ``(N, 3)``."""
    Om: Arr
    """``Om_r``: body angular velocity relative to the frame [rad/s], body frame, ``(N, 3)``."""
    nu: Arr
    """``nu_r``: body translational velocity [m/s], body frame (``b_r' = R_r nu_r``), ``(N, 3)``."""
    Om_dot: Arr
    """``Om_r'`` [rad/s^2], body frame, ``(N, 3)``."""
    nu_dot: Arr
    """``nu_r'`` [m/s^2], body frame, ``(N, 3)``."""
    force: Arr
    """Feed-forward force [N], body frame, ``(N, 3)``."""
    moment: Arr
    """Feed-forward moment [N m], body frame, ``(N, 3)``."""

    @property
    def q_wxyz(self) -> Arr:
        """Scalar-first unit quaternions of ``R`` (body -> frame), ``(N, 4)``.

        Sign-continuous along the trajectory (consecutive quaternions have a non-negative
        dot product; the first has ``w >= 0``), so they can be interpolated or plotted.
        """
        return quat_sign_continuous(rot_to_quat(self.R))

    @property
    def velocity(self) -> Arr:
        """``b_r' = R_r nu_r`` [m/s] in frame components, ``(N, 3)``."""
        return mat_vec(self.R, self.nu)

    @property
    def acceleration(self) -> Arr:
        """``b_r'' = R_r (nu_r' + Om_r x nu_r)`` [m/s^2] in frame components, ``(N, 3)``."""
        return mat_vec(self.R, self.nu_dot + np.cross(self.Om, self.nu))


@dataclass(frozen=True, eq=False)
class ReferenceSample(_KnotArrays):
    """A :class:`Reference` evaluated at arbitrary times (leading axis = sample, N)."""

    frame: ReferenceFrame
    """Frame of ``R`` and ``b``."""


# ---------------------------------------------------------------------------------------
# The reference.
# ---------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Reference(_KnotArrays):
    """Reference trajectory ``g_r(t) in SE(3)``, ``xi_r(t) in se(3)`` with feed-forward.

    Arrays have one row per knot (N >= 2) and are stored read-only. Construction validates
    shapes (``DimensionError``), finiteness, strictly increasing ``t`` and rotation matrices
    (``StateError``), and that a ``TARGET_LVLH`` reference has a :class:`TargetOrbit`
    (``ModelParameterError``). Use :meth:`from_arrays` to build from quaternions, with
    defaults for the optional arrays. Equality (``==``) is exact on every array and field.
    """

    frame: ReferenceFrame = ReferenceFrame.INERTIAL
    """Frame of the pose (see :class:`ReferenceFrame`)."""
    target_orbit: TargetOrbit | None = None
    """Target's orbit; required for ``TARGET_LVLH`` and for any change of frame."""
    metadata: ReferenceMetadata = field(default_factory=ReferenceMetadata)
    """Scenario name, epoch, chaser and target names."""
    rotation_tol: float = UNIT_TOL
    """Tolerance of the rotation-matrix check ``max|R^T R - I|``."""
    _delta: Arr = field(init=False, repr=False)
    """Per-interval rotation vectors ``Delta_k`` (derived, see module docstring)."""

    def __post_init__(self) -> None:
        if np.ndim(self.t) != 1:
            raise DimensionError(
                f"Reference.t: expected a 1-D array of knot times, got shape {np.shape(self.t)}"
            )
        t = _as_array(self.t, np.shape(self.t), "t")
        n = t.shape[0]
        object.__setattr__(self, "t", t)
        _check_times(t)
        object.__setattr__(self, "R", _as_array(self.R, (n, 3, 3), "R"))
        for name in ARRAY_FIELDS[2:]:
            object.__setattr__(self, name, _as_array(getattr(self, name), (n, 3), name))
        if not isinstance(self.frame, ReferenceFrame):
            raise ModelParameterError(
                f"Reference.frame = {self.frame!r} must be a ReferenceFrame "
                f"({', '.join(f.name for f in ReferenceFrame)})"
            )
        if self.target_orbit is not None and not isinstance(self.target_orbit, TargetOrbit):
            raise ModelParameterError(
                f"Reference.target_orbit must be a TargetOrbit or None, got "
                f"{type(self.target_orbit).__name__}"
            )
        if self.frame is ReferenceFrame.TARGET_LVLH and self.target_orbit is None:
            raise ModelParameterError(
                "a TARGET_LVLH reference needs target_orbit (the target's OrbitElements and "
                "the time they hold) so that its LVLH frame can be placed in inertial space"
            )
        if not isinstance(self.metadata, ReferenceMetadata):
            raise ModelParameterError(
                f"Reference.metadata must be a ReferenceMetadata, got "
                f"{type(self.metadata).__name__}"
            )
        tol = check_positive(self.rotation_tol, "Reference.rotation_tol")
        _check_rotations(self.R, tol)
        object.__setattr__(self, "_delta", self._interval_rotations())

    # -- construction ---------------------------------------------------------------

    @classmethod
    def from_arrays(
        cls,
        t: ArrayLike,
        b: ArrayLike,
        Om: ArrayLike,
        nu: ArrayLike,
        *,
        R: ArrayLike | None = None,
        q_wxyz: ArrayLike | None = None,
        Om_dot: ArrayLike | None = None,
        nu_dot: ArrayLike | None = None,
        force: ArrayLike | None = None,
        moment: ArrayLike | None = None,
        frame: ReferenceFrame = ReferenceFrame.INERTIAL,
        target_orbit: TargetOrbit | None = None,
        metadata: ReferenceMetadata | None = None,
        project: bool = True,
    ) -> Reference:
        """Build a reference from knot arrays (the hook for OCP results).

        Give the attitude as ``R`` ``(N, 3, 3)`` (body -> frame) or ``q_wxyz`` ``(N, 4)``
        (scalar first, body -> frame; normalised here, sign free), not both. With
        ``project`` (default) ``R`` is re-orthonormalised to round-off (nearest rotation
        through its quaternion), so exported quaternions reproduce it exactly.
        Missing ``Om_dot`` / ``nu_dot`` are estimated by second-order finite differences
        of ``Om`` / ``nu`` (:func:`numpy.gradient`); missing ``force`` / ``moment`` are zero.
        """
        tt = np.asarray(t, dtype=float).reshape(-1)
        n = tt.size
        if (R is None) == (q_wxyz is None):
            raise ModelParameterError(
                "Reference.from_arrays: give the attitude as exactly one of R (N, 3, 3) or "
                "q_wxyz (N, 4)"
            )
        if q_wxyz is not None:
            q = _as_array(q_wxyz, (n, 4), "q_wxyz")
            qn = np.linalg.norm(q, axis=1)
            bad = np.flatnonzero(np.abs(qn - 1.0) > 1e-6)
            if bad.size:
                k = int(bad[0])
                raise StateError(
                    f"Reference.from_arrays: q_wxyz[{k}] has norm {qn[k]:.9g}; unit "
                    "quaternions (w, x, y, z) are required (|norm - 1| <= 1e-6)"
                )
            R_arr = quat_to_rot(q / qn[:, None])
        else:
            R_arr = _as_array(R, (n, 3, 3), "R")
            if project:
                _check_rotations(R_arr, UNIT_TOL)
                R_arr = quat_to_rot(rot_to_quat(R_arr))
        Om_a = _as_array(Om, (n, 3), "Om")
        nu_a = _as_array(nu, (n, 3), "nu")

        def rate(x: Arr) -> Arr:
            if n < 2:
                return np.zeros_like(x)
            return np.gradient(x, tt, axis=0, edge_order=2 if n > 2 else 1)

        zeros = np.zeros((n, 3))
        return cls(
            t=tt,
            R=R_arr,
            b=np.asarray(b, dtype=float),
            Om=Om_a,
            nu=nu_a,
            Om_dot=rate(Om_a) if Om_dot is None else np.asarray(Om_dot, dtype=float),
            nu_dot=rate(nu_a) if nu_dot is None else np.asarray(nu_dot, dtype=float),
            force=zeros if force is None else np.asarray(force, dtype=float),
            moment=zeros if moment is None else np.asarray(moment, dtype=float),
            frame=frame,
            target_orbit=target_orbit,
            metadata=ReferenceMetadata() if metadata is None else metadata,
        )

    def replace(self, **changes: Any) -> Reference:
        """A copy with some fields replaced (validated again)."""
        kw = {name: getattr(self, name) for name in self._field_names()}
        kw.update(changes)
        return Reference(**kw)

    @staticmethod
    def _field_names() -> tuple[str, ...]:
        return ARRAY_FIELDS + ("frame", "target_orbit", "metadata", "rotation_tol")

    # -- basic accessors ---------------------------------------------------------------

    def __len__(self) -> int:
        return int(self.t.shape[0])

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Reference):
            return NotImplemented
        return (
            all(np.array_equal(getattr(self, n), getattr(other, n)) for n in ARRAY_FIELDS)
            and self.frame is other.frame
            and self.target_orbit == other.target_orbit
            and self.metadata == other.metadata
        )

    __hash__ = None  # type: ignore[assignment]

    def allclose(self, other: Reference, rtol: float = 1e-12, atol: float = 1e-12) -> bool:
        """Same frame, orbit and metadata, and every array equal to ``rtol``/``atol``."""
        return (
            self.frame is other.frame
            and self.target_orbit == other.target_orbit
            and self.metadata == other.metadata
            and all(
                np.shape(getattr(self, n)) == np.shape(getattr(other, n))
                and np.allclose(getattr(self, n), getattr(other, n), rtol=rtol, atol=atol)
                for n in ARRAY_FIELDS
            )
        )

    @property
    def t_span(self) -> tuple[float, float]:
        """``(t_0, t_end)`` [s]."""
        return float(self.t[0]), float(self.t[-1])

    # -- interpolation -----------------------------------------------------------------

    def _interval_rotations(self) -> Arr:
        """``Delta_k = log(R_k^T R_{k+1})`` on the branch nearest ``h (Om_k + Om_{k+1}) / 2``."""
        rel = np.swapaxes(self.R[:-1], -1, -2) @ self.R[1:]
        delta = log_so3(rel)
        h = np.diff(self.t)
        pred = 0.5 * h[:, None] * (self.Om[:-1] + self.Om[1:])
        ang = np.linalg.norm(delta, axis=1)
        axis = delta / np.where(ang > 0, ang, 1.0)[:, None]
        # Equivalent vectors are (ang + 2 pi j) axis; pick j nearest the prediction.
        j = np.round((np.einsum("ij,ij->i", pred, axis) - ang) / (2 * np.pi))
        j = np.where(ang > 1e-12, j, 0.0)
        delta = delta + (2 * np.pi * j)[:, None] * axis
        ang = np.linalg.norm(delta, axis=1)
        bad = np.flatnonzero(ang >= 1.9 * np.pi)
        if bad.size:
            k = int(bad[0])
            raise StateError(
                f"Reference: the attitude turns by {ang[k]:.3g} rad between knots {k} and "
                f"{k + 1} (t = {self.t[k]:.6g} .. {self.t[k + 1]:.6g} s); interpolation needs "
                "less than 2 pi per interval: sample the trajectory more finely"
            )
        delta.setflags(write=False)
        return delta

    def _locate(self, t: ArrayLike) -> tuple[Arr, NDArray[np.intp], Arr, Arr]:
        ts = np.atleast_1d(np.asarray(t, dtype=float))
        if ts.ndim != 1:
            raise DimensionError(f"Reference.sample: t must be a scalar or 1-D, got {ts.shape}")
        if not np.all(np.isfinite(ts)):
            raise StateError("Reference.sample: t contains NaN or inf")
        t0, t1 = self.t_span
        tol = 1e-12 * max(1.0, abs(t0), abs(t1))
        out = np.flatnonzero((ts < t0 - tol) | (ts > t1 + tol))
        if out.size:
            raise StateError(
                f"Reference.sample: t = {ts[out[0]]!r} s is outside the reference span "
                f"[{t0!r}, {t1!r}] s ({out.size} sample(s) outside); the reference does not "
                "extrapolate"
            )
        ts = np.clip(ts, t0, t1)
        k = np.clip(np.searchsorted(self.t, ts, side="right") - 1, 0, len(self) - 2)
        h = self.t[k + 1] - self.t[k]
        s = (ts - self.t[k]) / h
        return ts, k, h, s

    def sample(self, t: ArrayLike) -> ReferenceSample:
        """Evaluate the reference at times ``t`` [s] (scalar or 1-D, any order).

        Interpolation on SO(3) x R^3 (module docstring): pose O(h^4), body velocity O(h^3),
        acceleration and feed-forward O(h^2), exact at the knots. A time outside
        ``t_span`` raises ``StateError``.
        """
        ts, k, h, s = self._locate(t)
        d = self._delta[k]
        m0 = self.Om[k]
        m1 = mat_vec(right_jacobian_inv_so3(d), self.Om[k + 1])
        s2, s3 = s * s, s * s * s
        h10, h01, h11 = s3 - 2 * s2 + s, -2 * s3 + 3 * s2, s3 - s2
        d10, d01, d11 = 3 * s2 - 4 * s + 1, -6 * s2 + 6 * s, 3 * s2 - 2 * s
        hc = h[:, None]
        u = h10[:, None] * hc * m0 + h01[:, None] * d + h11[:, None] * hc * m1
        du = d10[:, None] * m0 + d01[:, None] * d / hc + d11[:, None] * m1
        R = self.R[k] @ exp_so3(u)
        Om = mat_vec(right_jacobian_so3(u), du)
        v0 = mat_vec(self.R[k], self.nu[k])
        v1 = mat_vec(self.R[k + 1], self.nu[k + 1])
        h00, d00 = 2 * s3 - 3 * s2 + 1, 6 * s2 - 6 * s
        b = (h00[:, None] * self.b[k] + h10[:, None] * hc * v0
             + h01[:, None] * self.b[k + 1] + h11[:, None] * hc * v1)
        bdot = (d00[:, None] * self.b[k] / hc + d10[:, None] * v0
                - d00[:, None] * self.b[k + 1] / hc + d11[:, None] * v1)
        nu = mat_t_vec(R, bdot)

        def lin(x: Arr) -> Arr:
            return (1 - s)[:, None] * x[k] + s[:, None] * x[k + 1]

        return ReferenceSample(
            t=ts, R=R, b=b, Om=Om, nu=nu, Om_dot=lin(self.Om_dot), nu_dot=lin(self.nu_dot),
            force=lin(self.force), moment=lin(self.moment), frame=self.frame,
        )

    def resample(self, t: ArrayLike) -> Reference:
        """A new reference with knots at ``t`` (strictly increasing, inside ``t_span``)."""
        smp = self.sample(t)
        return self.replace(
            t=smp.t, R=smp.R, b=smp.b, Om=smp.Om, nu=smp.nu, Om_dot=smp.Om_dot,
            nu_dot=smp.nu_dot, force=smp.force, moment=smp.moment,
        )

    # -- consistency -------------------------------------------------------------------

    def consistency_error(self) -> Consistency:
        """Residual of ``g_r' = g_r xi_r`` and of ``xi_r'`` at the knots (equations.md §5).

        ``g_r'`` is estimated from the knots only (not from the interpolant, which is
        consistent by construction): at knot ``k`` with two neighbours at offsets
        ``tau1, tau2`` (central where possible, one-sided at the ends),
        ``Om_fd = (tau2^2 u1 - tau1^2 u2) / (tau1 tau2 (tau2 - tau1))`` with
        ``u_i = log(R_k^T R_{k+i})``, which is second order because
        ``log(R_k^T R(t_k + tau)) = tau Om_k + tau^2 Om_k' / 2 + O(tau^3)``; the same
        difference of ``b`` gives ``b'_fd`` and ``nu_fd = R_k^T b'_fd``; and of ``Om``, ``nu``
        gives the accelerations. With two knots the differences are first order.
        """
        n = len(self)
        t = self.t
        delta = self._delta
        if n == 2:
            h = t[1] - t[0]
            om_fd = np.repeat(delta / h, 2, axis=0)
            bd = np.repeat((self.b[1:] - self.b[:-1]) / h, 2, axis=0)
            omd = np.repeat((self.Om[1:] - self.Om[:-1]) / h, 2, axis=0)
            nud = np.repeat((self.nu[1:] - self.nu[:-1]) / h, 2, axis=0)
        else:
            i1 = np.arange(n) + 1
            i2 = np.arange(n) - 1
            i1[-1], i2[-1] = n - 2, n - 3
            i2[0] = 2
            k = np.arange(n)
            tau1, tau2 = (t[i1] - t)[:, None], (t[i2] - t)[:, None]
            # u(k -> k+1) = delta_k, u(k -> k-1) = -delta_{k-1}; two-step ones via log.
            u = np.empty((n, 2, 3))
            for col, idx in ((0, i1), (1, i2)):
                fwd = idx == k + 1
                bwd = idx == k - 1
                u[fwd, col] = delta[k[fwd]]
                u[bwd, col] = -delta[k[bwd] - 1]
                other = ~(fwd | bwd)
                if np.any(other):
                    rel = np.swapaxes(self.R[k[other]], -1, -2) @ self.R[idx[other]]
                    u[other, col] = log_so3(rel)

            def diff(x1: Arr, x2: Arr) -> Arr:
                return (tau2**2 * x1 - tau1**2 * x2) / (tau1 * tau2 * (tau2 - tau1))

            om_fd = diff(u[:, 0], u[:, 1])
            bd = diff(self.b[i1] - self.b, self.b[i2] - self.b)
            omd = diff(self.Om[i1] - self.Om, self.Om[i2] - self.Om)
            nud = diff(self.nu[i1] - self.nu, self.nu[i2] - self.nu)
        nu_fd = mat_t_vec(self.R, bd)

        def worst(a: Arr, b: Arr) -> float:
            return float(np.max(np.linalg.norm(a - b, axis=1)))

        return Consistency(
            Om_rad_s=worst(om_fd, self.Om),
            nu_m_s=worst(nu_fd, self.nu),
            Om_dot_rad_s2=worst(omd, self.Om_dot),
            nu_dot_m_s2=worst(nud, self.nu_dot),
        )

    # -- frames ------------------------------------------------------------------------

    def to_frame(self, frame: ReferenceFrame) -> Reference:
        """The same trajectory expressed in ``frame`` (knot by knot; same ``t``).

        With the target's inertial ``(r_t, v_t, a_t)``, the LVLH -> inertial rotation ``C``,
        the frame rate ``w`` and ``w'`` (LVLH components; :meth:`TargetOrbit.kinematics`)
        and ``w_B = R_L^T w``:

            R_L = C^T R_I,               b_L = C^T (b_I - r_t)
            Om_L = Om_I - w_B,           Om_L' = Om_I' + Om_L x w_B - R_L^T w'
            b_L' = C^T (b_I' - v_t) - w x b_L             (transport theorem)
            b_L'' = C^T (b_I'' - a_t) - w x C^T (b_I' - v_t) - w' x b_L - w x b_L'
            nu_L = R_L^T b_L',           nu_L' = R_L^T b_L'' - Om_L x nu_L

        and the inverse map for LVLH -> inertial. Force and moment (body frame, physical)
        are unchanged. Needs :attr:`target_orbit` (``ModelParameterError`` otherwise).
        """
        if not isinstance(frame, ReferenceFrame):
            raise ModelParameterError(f"to_frame: {frame!r} is not a ReferenceFrame")
        if frame is self.frame:
            return self
        if self.target_orbit is None:
            raise ModelParameterError(
                f"to_frame({frame.name}): the reference has no target_orbit; the target's "
                "orbit is needed to relate the inertial and LVLH frames"
            )
        r_t, v_t, a_t, C, w, w_dot = self.target_orbit.kinematics(self.t)
        Ct = np.swapaxes(C, -1, -2)
        if frame is ReferenceFrame.TARGET_LVLH:
            R_I, b_I = self.R, self.b
            vel_I, acc_I = self.velocity, self.acceleration
            R = Ct @ R_I
            b = mat_vec(Ct, b_I - r_t)
            rel_v = mat_vec(Ct, vel_I - v_t)
            bd = rel_v - np.cross(w, b)
            bdd = (mat_vec(Ct, acc_I - a_t) - np.cross(w, rel_v) - np.cross(w_dot, b)
                   - np.cross(w, bd))  # fmt: skip
            w_B, wd_B = mat_t_vec(R, w), mat_t_vec(R, w_dot)
            Om = self.Om - w_B
            Om_dot = self.Om_dot + np.cross(Om, w_B) - wd_B
        else:
            R_L, b_L = self.R, self.b
            bd_L, bdd_L = self.velocity, self.acceleration
            R = C @ R_L
            b = r_t + mat_vec(C, b_L)
            w_B, wd_B = mat_t_vec(R_L, w), mat_t_vec(R_L, w_dot)
            Om = self.Om + w_B
            Om_dot = self.Om_dot - np.cross(self.Om, w_B) + wd_B
            bd = v_t + mat_vec(C, bd_L + np.cross(w, b_L))
            bdd = a_t + mat_vec(C, bdd_L + np.cross(w_dot, b_L) + 2 * np.cross(w, bd_L)
                                + np.cross(w, np.cross(w, b_L)))  # fmt: skip
        nu = mat_t_vec(R, bd)
        nu_dot = mat_t_vec(R, bdd) - np.cross(Om, nu)
        return self.replace(R=R, b=b, Om=Om, nu=nu, Om_dot=Om_dot, nu_dot=nu_dot, frame=frame)
