"""Sample density of the CCSDS exports (guidance.io.export.density) and what it buys.

The consumer-side check is independent of the writer's estimate: the OEM/AEM are read back
with the strict readers, a two-point cubic Hermite through the file's own values and
derivatives (what INTERPOLATION_DEGREE = 1 states) is evaluated between the lines, and
compared with the project's interpolant in the reference's own frame (LVLH for the
docking-like reference here), converted to inertial. The Hermite remainder
``h^4 f''''/384`` at mid-interval (Burden & Faires, Numerical Analysis, Thm 3.9) sets the
rates of convergence checked below.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from dynamics.batched import log_so3, quat_to_rot
from dynamics.errors import ModelParameterError
from dynamics.orbits import OrbitElements
from dynamics.so3 import exp_so3
from guidance.io.export import (
    ExportTolerance,
    export_grid,
    read_aem,
    read_oem,
    write_aem,
    write_oem,
)
from guidance.io.export.density import ROUNDOFF_FACTOR, SAFETY, hermite_mrp, hermite_quaternion
from guidance.reference.trajectory import Reference, ReferenceFrame, ReferenceMetadata, TargetOrbit

EPOCH = "2025-03-01T12:00:00Z"
ELEMENTS = OrbitElements(6_778_137.0, 0.001, math.radians(51.6), 0.5, 0.0, 0.0)


def _approach(n: int = 41, T: float = 100.0) -> Reference:
    """An LVLH approach: the chaser closes from 60 m along -y with a sinusoidal weave and
    tumbles with an accelerating body rate (so neither position nor attitude is a cubic)."""
    t = np.linspace(0.0, T, n)
    b = np.column_stack((3.0 * np.sin(0.07 * t), -60.0 + 0.55 * t, 1.5 * np.cos(0.05 * t)))
    bd = np.column_stack((0.21 * np.cos(0.07 * t), np.full(n, 0.55), -0.075 * np.sin(0.05 * t)))
    axis = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    ang = 0.02 * t + 2e-4 * t**2  # about a fixed body axis: Om = (0.02 + 4e-4 t) axis
    R0 = exp_so3(np.array([0.4, 0.1, -0.7]))
    R = np.array([R0 @ exp_so3(a * axis) for a in ang])
    Om = (0.02 + 4e-4 * t)[:, None] * axis
    nu = np.einsum("kji,kj->ki", R, bd)
    return Reference.from_arrays(
        t, b, Om, nu, R=R, frame=ReferenceFrame.TARGET_LVLH,
        target_orbit=TargetOrbit(ELEMENTS), metadata=ReferenceMetadata("density", EPOCH, "C"),
    )  # fmt: skip


def _hermite(x0: np.ndarray, d0: np.ndarray, x1: np.ndarray, d1: np.ndarray, h: np.ndarray,
             s: float) -> np.ndarray:
    """Cubic Hermite basis written out (the consumer's formula, independent of the module)."""
    h00, h10, h01, h11 = (2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2,
                          s**3 - s**2)  # fmt: skip
    return h00 * x0 + h10 * h[:, None] * d0 + h01 * x1 + h11 * h[:, None] * d1


def test_oem_read_back_reproduces_the_reference_between_lines(tmp_path: Path) -> None:
    """OEM written with the default tolerance (1e-6 m, 1e-6 m/s): a two-point Hermite of the
    file's positions and velocities reproduces the LVLH reference converted to inertial at
    s = 1/4, 1/2, 3/4 of every line interval within the tolerance; the knots are lines; the
    same without resampling is off by more than the tolerance (what a consumer got before)."""
    ref = _approach()
    eph = read_oem(write_oem(tmp_path / "c.oem", ref, tolerance=ExportTolerance()))
    t = eph.seconds_since(EPOCH)
    assert len(t) > len(ref) and np.all(np.isin(np.round(ref.t, 9), np.round(t, 9)))
    assert eph.metadata["INTERPOLATION"] == "HERMITE"
    assert eph.metadata["INTERPOLATION_DEGREE"] == "1"
    assert any("export tolerance" in c for c in eph.comments)
    assert any(c.startswith(f"GM = {TargetOrbit(ELEMENTS).mu!r} m**3/s**2") for c in eph.comments)

    def worst(pos: np.ndarray, vel: np.ndarray, tt: np.ndarray) -> tuple[float, float]:
        h = np.diff(tt)
        e_p, e_v = 0.0, 0.0
        for s in (0.25, 0.5, 0.75):
            p = _hermite(pos[:-1], vel[:-1], pos[1:], vel[1:], h, s)
            truth = ref.resample(tt[:-1] + s * h).to_frame(ReferenceFrame.INERTIAL)
            e_p = max(e_p, float(np.max(np.linalg.norm(p - truth.b, axis=1))))
            # velocity: derivative of the cubic
            d00, d10 = 6 * s**2 - 6 * s, 3 * s**2 - 4 * s + 1
            d11 = 3 * s**2 - 2 * s
            v = (d00 * (pos[:-1] - pos[1:]) / h[:, None] + d10 * vel[:-1] + d11 * vel[1:])
            e_v = max(e_v, float(np.max(np.linalg.norm(v - truth.velocity, axis=1))))
        return e_p, e_v

    e_p, e_v = worst(eph.position_m, eph.velocity_m_s, t)
    assert e_p < 1e-6 and e_v < 1e-6, (e_p, e_v)
    raw = read_oem(write_oem(tmp_path / "raw.oem", ref))
    e_p0, _ = worst(raw.position_m, raw.velocity_m_s, raw.seconds_since(EPOCH))
    assert e_p0 > 1e-6 > e_p, (e_p0, e_p)


def test_aem_read_back_reproduces_the_attitude_between_lines(tmp_path: Path) -> None:
    """AEM v2 with rates: a two-point Hermite of the file's quaternions and body rates (the
    quaternion-component chart, normalised) reproduces the reference's attitude at mid-lines
    within 1e-6 rad; the v1 file (3-2-1 Euler rates) carries the same body rates."""
    ref = _approach()
    tol = ExportTolerance()
    v2 = read_aem(write_aem(tmp_path / "c.aem", ref, tolerance=tol))
    v1 = read_aem(write_aem(tmp_path / "c1.aem", ref, tolerance=tol, version="1.0"))
    assert v2.metadata["ATTITUDE_TYPE"] == "QUATERNION/ANGVEL"
    assert v1.metadata["ATTITUDE_TYPE"] == "QUATERNION/RATE"
    assert v2.rate_rad_s is not None and v1.rate_rad_s is not None
    np.testing.assert_allclose(v1.rate_rad_s, v2.rate_rad_s, rtol=0, atol=1e-15)
    t = v2.seconds_since(EPOCH)
    q, w = v2.q_wxyz, v2.rate_rad_s
    assert np.all(np.einsum("ij,ij->i", q[1:], q[:-1]) > 0)  # written sign-continuous
    mid = 0.5 * (t[:-1] + t[1:])
    truth = ref.resample(mid).to_frame(ReferenceFrame.INERTIAL)
    qm = hermite_quaternion(q[:-1], w[:-1], q[1:], w[1:], np.diff(t), np.full(mid.size, 0.5))
    err = np.linalg.norm(log_so3(np.swapaxes(truth.R, -1, -2) @ quat_to_rot(qm)), axis=1)
    assert np.max(err) < 1e-6
    # Body rates at the lines are the inertial body rates of the reference.
    at = ref.resample(t).to_frame(ReferenceFrame.INERTIAL)
    np.testing.assert_allclose(w, at.Om, rtol=0, atol=1e-15)


@pytest.mark.parametrize("chart", [hermite_quaternion, hermite_mrp])
def test_attitude_charts_converge_at_fourth_order(chart: object) -> None:
    """A rotation at constant acceleration about a fixed axis, phi(t) = a t + c t^2 / 2: a
    two-point Hermite in either consumer chart has mid-interval error O(h^4) (ratio 16 when
    h halves; >= 12 accepted), and is exact at the ends."""
    axis = np.array([1.0, 2.0, -2.0]) / 3.0
    a, c = 0.3, 0.05

    def q_of(t: np.ndarray) -> np.ndarray:
        phi = a * t + 0.5 * c * t**2
        return np.column_stack((np.cos(phi / 2), np.outer(np.sin(phi / 2), axis)))

    errs = []
    for h in (1.0, 0.5, 0.25):
        t0 = np.linspace(0.0, 8.0, 9)
        t1 = t0 + h
        w0, w1 = np.outer(a + c * t0, axis), np.outer(a + c * t1, axis)
        hh = np.full(t0.size, h)
        qm = chart(q_of(t0), w0, q_of(t1), w1, hh, np.full(t0.size, 0.5))  # type: ignore[operator]
        truth = quat_to_rot(q_of(t0 + h / 2))
        errs.append(np.max(np.linalg.norm(log_so3(np.swapaxes(truth, -1, -2)
                                                  @ quat_to_rot(qm)), axis=1)))
        ends = chart(q_of(t0), w0, q_of(t1), w1, hh, np.ones(t0.size))  # type: ignore[operator]
        np.testing.assert_allclose(np.abs(np.einsum("ij,ij->i", ends, q_of(t1))), 1.0,
                                   atol=1e-14)
    assert errs[0] / errs[1] > 12 and errs[1] / errs[2] > 12, errs


def test_grid_density_follows_the_tolerance() -> None:
    """The chosen subdivision m meets SAFETY x tolerance on every estimate, and the knot
    grid itself (m = 1) does not for this reference (the density comes from the bound);
    a looser attitude tolerance needs fewer samples, a tighter one more."""
    ref = _approach()
    g = export_grid(ref, ExportTolerance(attitude_rad=1e-7))
    assert g.attitude_rad <= SAFETY * 1e-7 and g.position_m <= SAFETY * 1e-6
    assert g.velocity_m_s <= SAFETY * 1e-6
    assert len(g.reference) == (len(ref) - 1) * g.subdivision + 1
    assert g.reference.frame is ReferenceFrame.INERTIAL
    assert g.subdivision > 1
    assert export_grid(ref, ExportTolerance(attitude_rad=1e-5)).subdivision < g.subdivision
    assert export_grid(ref, ExportTolerance(attitude_rad=1e-9)).subdivision > g.subdivision


def test_unreachable_tolerances_are_refused() -> None:
    """A tolerance below float64 round-off of geocentric positions (1e-12 m/s on ~7e6 m)
    stops with the cause; a tolerance needing more than max_samples says so; a non-positive
    tolerance is refused at construction."""
    ref = _approach()
    with pytest.raises(ModelParameterError, match="velocity .* no longer falls.*round-off"):
        export_grid(ref, ExportTolerance(velocity_m_s=1e-12, max_samples=20_000))
    with pytest.raises(ModelParameterError, match="max_samples"):
        export_grid(ref, ExportTolerance(attitude_rad=1e-12, max_samples=50))
    with pytest.raises(ModelParameterError, match="position_m"):
        ExportTolerance(position_m=0.0)


def test_v1_euler_rates_refused_near_gimbal_lock(tmp_path: Path) -> None:
    """ADM v1 QUATERNION/RATE carries 3-2-1 Euler rates: a pitch of 90 deg is refused with
    the fix (write 2.0), while 2.0 writes the same reference."""
    t = np.array([0.0, 10.0])
    R = np.tile(exp_so3(np.array([0.0, math.pi / 2, 0.0])), (2, 1, 1))
    z = np.zeros((2, 3))
    ref = Reference.from_arrays(t, np.tile([7e6, 0, 0], (2, 1)), z, z, R=R,
                                metadata=ReferenceMetadata("", EPOCH, "P90"))
    with pytest.raises(ModelParameterError, match="gimbal lock.*version '2.0'"):
        write_aem(tmp_path / "p.aem", ref, version="1.0")
    assert read_aem(write_aem(tmp_path / "p2.aem", ref)).rate_rad_s is not None
    with pytest.raises(ModelParameterError, match="MESSAGE_ID"):
        write_aem(tmp_path / "m.aem", ref, version="1.0", message_id="X")
    with pytest.raises(ModelParameterError, match="version"):
        write_aem(tmp_path / "m.aem", ref, version="3.0")


def test_dense_knots_meet_the_velocity_tolerance_at_the_round_off_floor(tmp_path: Path) -> None:
    """Knots 0.02 s apart (a refined hold) at a geocentric radius of 6.8e6 m: a consumer's
    mid-line velocity ``1.5 (p_1 - p_0) / h - (v_0 + v_1) / 4`` carries the float64 rounding
    of the positions (a few ``eps |p| / h`` ~ 3e-7 m/s), above SAFETY x 1e-6 m/s and growing
    as lines are added, so no density meets the SAFETY goal (before, the export refused).
    The export accepts the floor up to the tolerance itself: the OEM read back reproduces
    the reference between lines within 1e-6 m and 1e-6 m/s (the independent consumer check
    of the first test); the estimate lies above SAFETY x tolerance (the case is the
    floor's, so the test can fail) and within ROUNDOFF_FACTOR eps |p| / h."""
    ref = _approach(n=2001, T=40.0)  # h = 0.02 s
    grid = export_grid(ref)
    h = float(np.min(np.diff(grid.reference.t)))
    r = float(np.max(np.linalg.norm(grid.reference.b, axis=1)))
    floor = ROUNDOFF_FACTOR * np.finfo(float).eps * r / h
    assert SAFETY * 1e-6 < grid.velocity_m_s <= min(floor, 1e-6), (grid.velocity_m_s, floor)
    eph = read_oem(write_oem(tmp_path / "dense.oem", ref, tolerance=ExportTolerance()))
    t = eph.seconds_since(EPOCH)
    pos, vel = eph.position_m, eph.velocity_m_s
    hh = np.diff(t)
    truth = ref.resample(t[:-1] + 0.5 * hh).to_frame(ReferenceFrame.INERTIAL)
    p = _hermite(pos[:-1], vel[:-1], pos[1:], vel[1:], hh, 0.5)
    v = 1.5 * (pos[1:] - pos[:-1]) / hh[:, None] - 0.25 * (vel[:-1] + vel[1:])
    assert float(np.max(np.linalg.norm(p - truth.b, axis=1))) < 1e-6
    assert float(np.max(np.linalg.norm(v - truth.velocity, axis=1))) < 1e-6
