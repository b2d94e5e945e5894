"""Reference trajectory: interpolation on the group, consistency, frames (equations.md §5).

Truth comes from closed forms (constant twist ``g0 exp(t xi)``, equations.md §1), from an
accurately integrated torque-free tumbling body (thesis eqs. 1-8 with ``F`` fixed in the
body) and from independent models (two-body integration, exact LVLH relative motion of
``dynamics.relative_nonlinear``), never from the interpolant itself.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from dynamics import batched
from dynamics.errors import DimensionError, ModelParameterError, StateError
from dynamics.orbits import OrbitElements, elements_to_cartesian
from dynamics.relative_nonlinear import relative_acceleration
from dynamics.se3 import exp_se3
from dynamics.so3 import exp_so3
from guidance.reference.metadata import ReferenceMetadata, normalize_epoch_utc
from guidance.reference.target_orbit import TargetOrbit
from guidance.reference.trajectory import Reference, ReferenceFrame

MU = 3.986004418e14
J_BODY = np.diag([10.0, 15.0, 22.0])  # kg m^2
MASS = 50.0  # kg
F_BODY = np.array([0.4, -0.2, 0.1])  # N, fixed in the body
OM0 = np.array([0.3, 0.05, 0.2])  # rad/s: tumbling about no principal axis
T_END = 40.0


def _rot_err(Ra: np.ndarray, Rb: np.ndarray) -> np.ndarray:
    """Angle [rad] of ``Ra^T Rb`` for stacks of rotations."""
    return np.linalg.norm(batched.log_so3(np.swapaxes(Ra, -1, -2) @ Rb), axis=-1)


# ---------------------------------------------------------------------------------------
# Batched kernels against dynamics.so3 / dynamics.quaternion.
# ---------------------------------------------------------------------------------------


def _constant_twist(h: float, t_end: float = 20.0) -> tuple[Reference, np.ndarray, np.ndarray]:
    xi = np.array([0.2, -0.1, 0.35, 1.0, 0.5, -0.3])
    g0 = np.eye(4)
    g0[:3, :3] = exp_so3(np.array([0.3, -0.2, 1.0]))
    g0[:3, 3] = [10.0, -5.0, 2.0]
    t = np.arange(0.0, t_end + 1e-9, h)
    g = np.array([g0 @ exp_se3(tk * xi) for tk in t])
    n = len(t)
    Om = np.tile(xi[:3], (n, 1))
    nu = np.tile(xi[3:], (n, 1))
    ref = Reference.from_arrays(t, g[:, :3, 3], Om, nu, R=g[:, :3, :3],
                                Om_dot=np.zeros((n, 3)), nu_dot=np.zeros((n, 3)))
    return ref, g0, xi


def test_constant_twist_rotation_exact_translation_fourth_order() -> None:
    """g(t) = g0 exp(t xi) (equations.md §1): the attitude interpolant reproduces a constant
    body rate exactly (u = s h Om), the position converges at order 4 and the sampled body
    velocity equals the constant twist (Om exactly, nu at order 3)."""
    errs_b, errs_nu = [], []
    for h in (2.0, 1.0, 0.5):
        ref, g0, xi = _constant_twist(h)
        tm = ref.t[:-1] + 0.37 * h
        smp = ref.sample(tm)
        truth = np.array([g0 @ exp_se3(tk * xi) for tk in tm])
        assert np.max(_rot_err(truth[:, :3, :3], smp.R)) < 1e-13
        np.testing.assert_allclose(smp.Om, np.tile(xi[:3], (len(tm), 1)), atol=1e-14)
        errs_b.append(np.max(np.linalg.norm(smp.b - truth[:, :3, 3], axis=1)))
        errs_nu.append(np.max(np.linalg.norm(smp.nu - xi[3:], axis=1)))
    order_b = np.log2(np.array(errs_b[:-1]) / np.array(errs_b[1:]))
    order_nu = np.log2(np.array(errs_nu[:-1]) / np.array(errs_nu[1:]))
    assert errs_b[0] < 5e-3  # m, at h = 2 s with |nu| = 1.2 m/s, |Om| = 0.4 rad/s
    assert np.all((order_b > 3.7) & (order_b < 4.3)), order_b
    assert np.all((order_nu > 2.7) & (order_nu < 3.3)), order_nu


def _tumble_rhs(_t: float, x: np.ndarray) -> np.ndarray:
    """Thesis eqs. 1-2 without gravity: b' = R nu, m nu' = m nu x Om + F, J Om' = (J Om) x Om,
    with the quaternion kinematics q' = q (0, Om) / 2."""
    q, nu, Om = x[0:4], x[7:10], x[10:13]
    w, v = q[0], q[1:]
    qdot = 0.5 * np.concatenate(([-v @ Om], w * Om + np.cross(v, Om)))
    R = batched.quat_to_rot(q / np.linalg.norm(q))
    return np.concatenate(
        (qdot, R @ nu, np.cross(nu, Om) + F_BODY / MASS,
         np.linalg.solve(J_BODY, np.cross(J_BODY @ Om, Om)))
    )


@lru_cache(maxsize=1)
def _tumble_truth() -> tuple[np.ndarray, np.ndarray]:
    """Truth on a 1/8 s grid: DOP853 at rtol = atol = 1e-13."""
    t = np.arange(0.0, T_END + 1e-9, 0.125)
    x0 = np.concatenate(([1.0, 0, 0, 0], [7.0, -3.0, 1.0], [0.5, 0.2, -0.1], OM0))
    sol = solve_ivp(_tumble_rhs, (0.0, T_END), x0, method="DOP853", t_eval=t,
                    rtol=1e-13, atol=1e-13)
    assert sol.success
    return t, sol.y.T


def _tumble_reference(h: float) -> tuple[Reference, np.ndarray, np.ndarray]:
    t_all, x_all = _tumble_truth()
    step = int(round(h / 0.125))
    x = x_all[::step]
    t = t_all[::step]
    Om, nu = x[:, 10:13], x[:, 7:10]
    Om_dot = np.array([np.linalg.solve(J_BODY, np.cross(J_BODY @ o, o)) for o in Om])
    nu_dot = np.cross(nu, Om) + F_BODY / MASS
    ref = Reference.from_arrays(
        t, x[:, 4:7], Om, nu, q_wxyz=x[:, 0:4] / np.linalg.norm(x[:, 0:4], axis=1)[:, None],
        Om_dot=Om_dot, nu_dot=nu_dot, force=np.tile(F_BODY, (len(t), 1)),
    )
    return ref, t_all, x_all


def test_tumbling_body_interpolation_orders() -> None:
    """Torque-free asymmetric body with a body-fixed force (thesis eqs. 1-8), integrated at
    1e-13: between knots the attitude and position errors fall at order 4 and the body
    velocity at order 3 when the knot spacing halves (2, 1, 0.5 s); the feed-forward force
    (constant in the body) is reproduced exactly."""
    errs = {"R": [], "b": [], "Om": [], "nu": [], "Om_dot": []}
    for h in (2.0, 1.0, 0.5):
        ref, t_all, x_all = _tumble_reference(h)
        # s = 1/4 of each interval (at s = 1/2 the rate error has no O(h^3) term)
        mid = np.isclose(np.mod(t_all, h), h / 4)
        tm, xm = t_all[mid], x_all[mid]
        smp = ref.sample(tm)
        Rm = batched.quat_to_rot(xm[:, 0:4] / np.linalg.norm(xm[:, 0:4], axis=1)[:, None])
        errs["R"].append(np.max(_rot_err(Rm, smp.R)))
        errs["b"].append(np.max(np.linalg.norm(smp.b - xm[:, 4:7], axis=1)))
        errs["Om"].append(np.max(np.linalg.norm(smp.Om - xm[:, 10:13], axis=1)))
        errs["nu"].append(np.max(np.linalg.norm(smp.nu - xm[:, 7:10], axis=1)))
        Om_dot_true = np.array([np.linalg.solve(J_BODY, np.cross(J_BODY @ o, o))
                                for o in xm[:, 10:13]])
        errs["Om_dot"].append(np.max(np.linalg.norm(smp.Om_dot - Om_dot_true, axis=1)))
        np.testing.assert_allclose(smp.force, np.tile(F_BODY, (len(tm), 1)), atol=1e-15)
    orders = {k: np.log2(np.array(v[:-1]) / np.array(v[1:])) for k, v in errs.items()}
    assert errs["R"][0] < 2e-4 and errs["b"][0] < 2e-4, errs  # rad, m at h = 2 s
    for key, (lo, hi) in {"R": (3.6, 4.4), "b": (3.6, 4.4), "Om": (2.6, 3.4),
                          "nu": (2.6, 3.4), "Om_dot": (1.7, 2.3)}.items():
        assert np.all((orders[key] > lo) & (orders[key] < hi)), (key, orders[key], errs[key])


def test_sample_exact_at_knots_and_c1_across_them() -> None:
    """At the knots the interpolant returns the knot data; just before an interior knot the
    rate tends to the knot rate (the interpolant is C1, module docstring)."""
    ref, _, _ = _tumble_reference(1.0)
    smp = ref.sample(ref.t)
    assert np.max(_rot_err(ref.R, smp.R)) < 1e-14
    np.testing.assert_allclose(smp.b, ref.b, atol=1e-12)
    np.testing.assert_allclose(smp.Om, ref.Om, atol=1e-14)
    np.testing.assert_allclose(smp.nu, ref.nu, atol=1e-13)
    left = ref.sample(ref.t[1:-1] - 1e-7)
    np.testing.assert_allclose(left.Om, ref.Om[1:-1], atol=1e-7)
    np.testing.assert_allclose(left.nu, ref.nu[1:-1], atol=1e-7)
    single = ref.sample(3.5)
    assert single.R.shape == (1, 3, 3)


def test_fast_spin_more_than_pi_between_knots() -> None:
    """A constant spin of 4 rad per knot interval (more than pi) is still interpolated
    exactly (the branch of log nearest h Om is used); more than 2 pi per interval is refused."""
    Om = np.array([0.0, 2.0, 0.0])
    t = np.arange(0.0, 10.1, 2.0)
    R = np.array([exp_so3(tk * Om) for tk in t])
    n = len(t)
    ref = Reference.from_arrays(t, np.zeros((n, 3)), np.tile(Om, (n, 1)), np.zeros((n, 3)), R=R)
    tm = np.linspace(0.0, 10.0, 41)
    truth = np.array([exp_so3(tk * Om) for tk in tm])
    assert np.max(_rot_err(truth, ref.sample(tm).R)) < 1e-12
    q = ref.q_wxyz
    assert np.all(np.einsum("ij,ij->i", q[1:], q[:-1]) >= 0)
    np.testing.assert_allclose(batched.quat_to_rot(q), ref.R, atol=1e-15)
    t_coarse = np.arange(0.0, 10.1, 3.5)
    R_coarse = np.array([exp_so3(tk * Om) for tk in t_coarse])
    m = len(t_coarse)
    with pytest.raises(StateError, match="less than 2 pi"):
        Reference.from_arrays(t_coarse, np.zeros((m, 3)), np.tile(Om, (m, 1)),
                              np.zeros((m, 3)), R=R_coarse)


# ---------------------------------------------------------------------------------------
# Consistency of g' = g xi (equations.md §5).
# ---------------------------------------------------------------------------------------


def test_consistency_error_small_second_order_and_detects_errors() -> None:
    """For the integrated tumbling body the knot residual of g' = g xi is O(h^2) (about 4x
    smaller per halving); a wrong sign of Om, or nu given in inertial instead of body
    components, gives residuals of the size of the rates themselves."""
    res = []
    for h in (1.0, 0.5):
        ref, _, _ = _tumble_reference(h)
        res.append(ref.consistency_error())
    om_ratio = res[0].Om_rad_s / res[1].Om_rad_s
    nu_ratio = res[0].nu_m_s / res[1].nu_m_s
    assert res[1].Om_rad_s < 2e-3 and res[1].nu_m_s < 2e-3, res
    assert 3.0 < om_ratio < 5.0 and 3.0 < nu_ratio < 5.0, (om_ratio, nu_ratio)
    assert res[1].Om_dot_rad_s2 < 1e-3 and res[1].nu_dot_m_s2 < 5e-3, res
    ref = _tumble_reference(0.5)[0]
    wrong_sign = ref.replace(Om=-ref.Om)
    assert wrong_sign.consistency_error().Om_rad_s > 1.5 * np.min(np.linalg.norm(ref.Om, axis=1))
    inertial_nu = ref.replace(nu=ref.velocity)
    assert inertial_nu.consistency_error().nu_m_s > 0.1


# ---------------------------------------------------------------------------------------
# Frames.
# ---------------------------------------------------------------------------------------

ELEMENTS = OrbitElements(a=6_878_137.0, e=0.05, i=math.radians(51.6), raan=0.4, argp=1.1,
                         nu=0.3)


def _two_body(t: np.ndarray, r0: np.ndarray, v0: np.ndarray) -> np.ndarray:
    def rhs(_t: float, x: np.ndarray) -> np.ndarray:
        r = x[:3]
        return np.concatenate((x[3:], -MU * r / np.linalg.norm(r) ** 3))

    sol = solve_ivp(rhs, (t[0], t[-1]), np.concatenate((r0, v0)), method="DOP853",
                    t_eval=t, rtol=1e-13, atol=1e-9)
    assert sol.success
    return np.asarray(sol.y.T)


def test_rest_in_lvlh_origin_is_keplerian_in_inertial() -> None:
    """A body at rest at the LVLH origin (aligned with LVLH) is the target itself: in
    inertial it follows the two-body orbit (integrated independently), with velocity v_t,
    acceleration -mu b / |b|^3 and body rate (0, 0, |h| / r^2) (equations.md §0, §4)."""
    t = np.linspace(0.0, 1500.0, 151)
    n = len(t)
    z = np.zeros((n, 3))
    lvlh = Reference.from_arrays(
        t, z, z, z, q_wxyz=np.tile([1.0, 0, 0, 0], (n, 1)), Om_dot=z, nu_dot=z,
        frame=ReferenceFrame.TARGET_LVLH, target_orbit=TargetOrbit(ELEMENTS, 0.0, MU),
    )
    inertial = lvlh.to_frame(ReferenceFrame.INERTIAL)
    r0, v0 = elements_to_cartesian(ELEMENTS, MU)
    truth = _two_body(t, r0, v0)
    np.testing.assert_allclose(inertial.b, truth[:, :3], rtol=0, atol=1e-4)
    np.testing.assert_allclose(inertial.velocity, truth[:, 3:], rtol=0, atol=1e-7)
    acc = inertial.acceleration
    grav = -MU * inertial.b / np.linalg.norm(inertial.b, axis=1)[:, None] ** 3
    np.testing.assert_allclose(acc, grav, rtol=0, atol=1e-12 * 9.0)
    h = np.linalg.norm(np.cross(truth[:, :3], truth[:, 3:]), axis=1)
    rate = h / np.linalg.norm(truth[:, :3], axis=1) ** 2
    np.testing.assert_allclose(inertial.Om[:, 2], rate, rtol=1e-10)
    np.testing.assert_allclose(inertial.Om[:, :2], 0.0, atol=1e-15)
    # Knot differences are second order: on this 10 s grid the one-sided end difference
    # errs by (2 h^2 / 6) |b'''| ~ 0.4 m/s (|b'''| ~ n^2 v); halving h divides it by 4.
    c = inertial.consistency_error()
    c_half = lvlh.resample(np.linspace(0.0, 1500.0, 301)).to_frame(
        ReferenceFrame.INERTIAL).consistency_error()
    assert c.Om_rad_s < 1e-8 and c.nu_m_s < 0.5, c
    assert 3.5 < c.nu_m_s / c_half.nu_m_s < 4.5, (c, c_half)


def _lvlh_tumbler(h: float = 0.5, t_elements: float = 0.0) -> Reference:
    """The integrated tumbler, read as a curve in the target's LVLH frame (consistent)."""
    ref, _, _ = _tumble_reference(h)
    return ref.replace(frame=ReferenceFrame.TARGET_LVLH,
                       target_orbit=TargetOrbit(ELEMENTS, t_elements, MU),
                       metadata=ReferenceMetadata("tumble", "2025-03-01T12:00:00Z", "chaser"))


def test_lvlh_inertial_round_trip_and_consistency_preserved() -> None:
    """LVLH -> inertial -> LVLH returns the knots to round-off of the inertial magnitudes;
    the inertial curve is still consistent: its knot residuals of g' = g xi and of xi' fall
    4x per halving of h (second-order differences, equations.md §5), as they would not if
    the transformed xi, xi' did not belong to the transformed pose."""
    lvlh = _lvlh_tumbler(t_elements=-300.0)
    inertial = lvlh.to_frame(ReferenceFrame.INERTIAL)
    back = inertial.to_frame(ReferenceFrame.TARGET_LVLH)
    assert back.frame is ReferenceFrame.TARGET_LVLH
    assert np.max(_rot_err(back.R, lvlh.R)) < 1e-14
    for name, tol in (("b", 5e-8), ("Om", 1e-15), ("nu", 5e-11), ("Om_dot", 1e-15),
                      ("nu_dot", 1e-11)):  # |nu_dot_I| ~ |Om x nu_I| ~ 3e3 m/s^2
        np.testing.assert_allclose(getattr(back, name), getattr(lvlh, name), rtol=0, atol=tol)
    np.testing.assert_array_equal(inertial.force, lvlh.force)
    assert lvlh.to_frame(ReferenceFrame.TARGET_LVLH) is lvlh
    coarse = _lvlh_tumbler(h=1.0, t_elements=-300.0).to_frame(ReferenceFrame.INERTIAL)
    c1, c2 = coarse.consistency_error(), inertial.consistency_error()
    for key in ("Om_rad_s", "nu_m_s", "Om_dot_rad_s2", "nu_dot_m_s2"):
        ratio = getattr(c1, key) / getattr(c2, key)
        assert 3.0 < ratio < 5.0, (key, c1, c2)
    assert c2.Om_rad_s < 2 * lvlh.consistency_error().Om_rad_s + 1e-9
    assert c2.nu_m_s < 2e-3, c2


def test_free_chaser_in_lvlh_obeys_exact_relative_motion() -> None:
    """A chaser on its own Keplerian orbit, converted to the target's LVLH frame, has the
    relative acceleration of the exact nonlinear LVLH equations (dynamics.relative_nonlinear,
    Alfriend eq. 4.12): an independent check of the b'' transformation."""
    t = np.linspace(0.0, 600.0, 61)
    el_c = OrbitElements(ELEMENTS.a + 300.0, 0.0502, ELEMENTS.i + 1e-4, 0.4, 1.1, 0.3 - 2e-5)
    r0, v0 = elements_to_cartesian(el_c, MU)
    x = _two_body(t, r0, v0)
    n = len(t)
    R = np.tile(np.eye(3), (n, 1, 1))
    acc = -MU * x[:, :3] / np.linalg.norm(x[:, :3], axis=1)[:, None] ** 3
    inertial = Reference.from_arrays(
        t, x[:, :3], np.zeros((n, 3)), x[:, 3:], R=R, Om_dot=np.zeros((n, 3)), nu_dot=acc,
        target_orbit=TargetOrbit(ELEMENTS, 0.0, MU),
    )
    lvlh = inertial.to_frame(ReferenceFrame.TARGET_LVLH)
    r_t, v_t, _, _, w, w_dot = TargetOrbit(ELEMENTS, 0.0, MU).kinematics(t)
    for k in range(n):
        expected = np.asarray(relative_acceleration(
            lvlh.b[k], lvlh.velocity[k], float(np.linalg.norm(r_t[k])), w[k, 2], w_dot[k, 2],
            MU)).reshape(3)
        np.testing.assert_allclose(lvlh.acceleration[k], expected, rtol=0, atol=1e-9)
    assert np.max(np.linalg.norm(lvlh.b, axis=1)) < 5e3  # a proximity orbit, metres


# ---------------------------------------------------------------------------------------
# Metadata, accessors and bad input.
# ---------------------------------------------------------------------------------------


def test_epoch_normalisation() -> None:
    """ISO-8601 UTC epochs are normalised to a trailing Z; offsets and bad dates refused."""
    assert normalize_epoch_utc("2025-03-01T12:00:00") == "2025-03-01T12:00:00Z"
    assert normalize_epoch_utc("2025-03-01T12:00:00.250+00:00") == "2025-03-01T12:00:00.250Z"
    with pytest.raises(ModelParameterError, match="UTC offset"):
        normalize_epoch_utc("2025-03-01T12:00:00+02:00")
    with pytest.raises(ModelParameterError, match="not a valid calendar"):
        normalize_epoch_utc("2025-02-30T12:00:00Z")
    with pytest.raises(ModelParameterError, match="ISO-8601"):
        ReferenceMetadata(epoch_utc="1 March 2025")


def test_from_arrays_estimates_rates_and_checks_quaternions() -> None:
    """Missing Om_dot/nu_dot come from second-order differences of Om, nu (error O(h^2));
    non-unit quaternions and attitude given twice are refused."""
    ref, _, _ = _tumble_reference(0.5)
    est = Reference.from_arrays(ref.t, ref.b, ref.Om, ref.nu, R=ref.R)
    assert np.max(np.abs(est.Om_dot - ref.Om_dot)) < 1e-3
    np.testing.assert_array_equal(est.force, 0.0)
    n = len(ref)
    with pytest.raises(StateError, match="unit"):
        Reference.from_arrays(ref.t, ref.b, ref.Om, ref.nu, q_wxyz=2 * ref.q_wxyz)
    with pytest.raises(ModelParameterError, match="exactly one"):
        Reference.from_arrays(ref.t, ref.b, ref.Om, ref.nu, R=ref.R, q_wxyz=ref.q_wxyz)
    with pytest.raises(DimensionError, match=rf"expected shape \({n}, 3\)"):
        Reference.from_arrays(ref.t, ref.b[:, :2], ref.Om, ref.nu, R=ref.R)


def test_bad_input_named_errors() -> None:
    """Non-monotonic t, non-rotation R, NaN, too few knots, sampling outside the span and an
    LVLH reference without the target's orbit raise the project's exceptions."""
    ref, _, _ = _tumble_reference(1.0)
    t_bad = ref.t.copy()
    t_bad[5] = t_bad[4]
    with pytest.raises(StateError, match="strictly increasing"):
        ref.replace(t=t_bad)
    R_bad = ref.R.copy()
    R_bad[3] = R_bad[3] * 1.01
    with pytest.raises(StateError, match=r"R\[3\] is not a rotation matrix"):
        ref.replace(R=R_bad)
    R_refl = ref.R.copy()
    R_refl[2] = -R_refl[2]
    with pytest.raises(StateError, match="det R"):
        ref.replace(R=R_refl)
    nu_nan = ref.nu.copy()
    nu_nan[7, 1] = np.nan
    with pytest.raises(StateError, match="NaN or inf at knot 7"):
        ref.replace(nu=nu_nan)
    with pytest.raises(DimensionError, match="at least 2 knots"):
        Reference.from_arrays([0.0], np.zeros((1, 3)), np.zeros((1, 3)), np.zeros((1, 3)),
                              R=np.eye(3)[None])
    with pytest.raises(StateError, match="outside the reference span"):
        ref.sample([0.0, T_END + 0.1])
    with pytest.raises(StateError, match="outside the reference span"):
        ref.sample(-1e-3)
    with pytest.raises(ModelParameterError, match="needs target_orbit"):
        ref.replace(frame=ReferenceFrame.TARGET_LVLH)
    with pytest.raises(ModelParameterError, match="no target_orbit"):
        ref.to_frame(ReferenceFrame.TARGET_LVLH)


def test_equality_is_exact_and_arrays_read_only() -> None:
    """== compares every array exactly; stored arrays cannot be modified in place."""
    ref, _, _ = _tumble_reference(1.0)
    same = ref.replace()
    assert same == ref and same is not ref
    moved = ref.replace(b=ref.b + 1e-12)
    assert moved != ref and moved.allclose(ref, rtol=0, atol=1e-11)
    with pytest.raises(ValueError, match="read-only"):
        ref.b[0, 0] = 1.0
