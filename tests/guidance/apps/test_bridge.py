"""The Basilisk bridge (guidance.apps.bridge): our SE(3) tracker flying a chaser inside Basilisk.

Without Basilisk: the ``Reference`` -> ``trackers.ReferenceSample`` adapter (equations.md
§5: ``R_r`` body -> inertial, ``g_r' = g_r xi_r``) for inertial and target-LVLH references and
exported NPZ files; the stated bound's ingredients (J2 magnitude in LEO from equations.md
§3, the free response of ``z'' + k_v z' + k_x z = 0``); the TOML scenario.

With Basilisk: the chaser in LEO (point mass + J2, ``extForceTorque``) started on the
approach-and-slew reference stays within the bound derived from the tracker's disturbance
bounds (``SE3Tracker.disturbance_bounds``: ``|x| <= ||h||_1 w``, ``|x'| <= ||h'||_1 w``, the
attitude certificate), where ``w`` is the uncompensated J2 acceleration plus the reference
interpolation and zero-order-hold terms; compensating J2 removes most of the error; started
off the reference, the error follows the free response within the same bound.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from dynamics.errors import ModelParameterError, ScenarioError, StateError
from dynamics.gravity import EARTH, GravityModel
from dynamics.orbits import OrbitElements
from guidance.apps.bridge.__main__ import main
from guidance.apps.bridge.bounds import gravity_acceleration, stated_bound, transient_response
from guidance.apps.bridge.scenario import ApproachSlew, BridgeResult, BridgeScenario
from guidance.control.se3_tracker import SE3Tracker, SE3TrackerGains
from guidance.io.export import read_npz, write_npz
from guidance.reference.adapter import ReferenceAdapter, to_tracker_samples
from guidance.reference.protocol import ReferenceSource
from guidance.reference.trajectory import Reference, ReferenceFrame
from guidance.validation.basilisk_sim import BasiliskGravity, BasiliskRun, module_available

BSK_REASON = "Basilisk (PyPI bsk) not installed: pip install 'arpo-toolkit[validation]'"
needs_bsk = pytest.mark.skipif(not module_available("Basilisk"), reason=BSK_REASON)
SCENARIO = Path(__file__).resolve().parents[3] / "scenarios" / "basilisk_bridge.toml"


@pytest.fixture(scope="module")
def scen() -> BridgeScenario:
    return BridgeScenario()


@pytest.fixture(scope="module")
def inertial_ref(scen: BridgeScenario) -> Reference:
    return scen.approach.reference(scen.model(), frame=ReferenceFrame.INERTIAL)


# --------------------------------------------------------------------------- adapter


def test_adapter_is_row_zero_of_an_inertial_sample(inertial_ref: Reference) -> None:
    """Inertial reference: sample_at(t) is Reference.sample(t) row 0, fields renamed, and
    the adapter satisfies the trackers' ReferenceSource protocol."""
    ad = ReferenceAdapter(inertial_ref)
    assert isinstance(ad, ReferenceSource)
    for t in (0.0, 3.33, 20.0):
        s, b = ad.sample_at(t), inertial_ref.sample(t)
        np.testing.assert_array_equal(s.R_r, b.R[0])
        for f, name in (
            ("b_r", "b"),
            ("Om_r", "Om"),
            ("nu_r", "nu"),
            ("Om_r_dot", "Om_dot"),
            ("nu_r_dot", "nu_dot"),
            ("force_ff", "force"),
            ("moment_ff", "moment"),
        ):
            np.testing.assert_array_equal(getattr(s, f), getattr(b, name)[0])
    with pytest.raises(StateError, match="outside the reference span"):
        ad.sample_at(20.5)
    with pytest.raises(ModelParameterError, match="inertial frame"):
        to_tracker_samples(inertial_ref.to_frame(ReferenceFrame.TARGET_LVLH).sample(1.0))


def test_lvlh_reference_is_converted_exactly_at_the_knots(inertial_ref: Reference) -> None:
    """A TARGET_LVLH reference (the same motion, to_frame knot by knot) gives the inertial
    knots back at knot times (the transport theorem round trip, exact to round-off), and
    between knots agrees with the inertial interpolant to the interpolation error O(h^4)
    in position (h = 0.1 s knots)."""
    lv = inertial_ref.to_frame(ReferenceFrame.TARGET_LVLH)
    a_i, a_l = ReferenceAdapter(inertial_ref), ReferenceAdapter(lv)
    knots = inertial_ref.t[::17]
    si, sl = a_i.sample_inertial(knots), a_l.sample_inertial(knots)
    np.testing.assert_allclose(sl.R, si.R, atol=1e-14)
    np.testing.assert_allclose(sl.b, si.b, rtol=0, atol=1e-8)  # |b| = 6.9e6 m
    np.testing.assert_allclose(sl.nu, si.nu, rtol=0, atol=1e-9)
    np.testing.assert_allclose(sl.Om, si.Om, rtol=0, atol=1e-14)
    np.testing.assert_allclose(sl.nu_dot, si.nu_dot, rtol=0, atol=1e-9)
    mid = inertial_ref.t[:-1] + 0.05
    bi, bl = a_i.sample_inertial(mid), a_l.sample_inertial(mid)
    assert np.max(np.linalg.norm(bi.b - bl.b, axis=1)) < 1e-5
    # one sample, in any order, and a repeated time: the same rows
    one = a_l.sample_at(7.25)
    rows = a_l.sample_inertial(np.array([9.0, 7.25, 7.25]))
    np.testing.assert_allclose(rows.b[1], one.b_r, rtol=0, atol=1e-8)
    np.testing.assert_array_equal(rows.b[1], rows.b[2])


def test_exported_reference_drives_the_same_tracker(scen: BridgeScenario, tmp_path: Path) -> None:
    """NPZ export -> read -> adapter: the tracker's command is identical (lossless file)."""
    ref = scen.reference()
    path = write_npz(tmp_path / "ref.npz", ref)
    back = ReferenceAdapter(read_npz(path))
    tr = SE3Tracker(scen.model(), scen.gains, reference=ReferenceAdapter(ref))
    x = tr.reference_state(back.sample_at(4.0))
    x[0] += 0.3
    np.testing.assert_array_equal(tr(4.0, x), tr.with_reference(back)(4.0, x))


def test_reference_is_dynamically_consistent_and_feedforward_matches(scen: BridgeScenario) -> None:
    """The approach-and-slew reference: knots exact by AD, so its stored feed-forward equals
    the tracker's (thesis eqs. 3-4 solved for the control on the reference), and the
    residual of g_r' = g_r xi_r that Reference.consistency_error estimates from the knots
    (second-order differences, equations.md §5) is the estimator's own O(h^2): it shrinks
    4x when the knot step is halved."""
    ref = scen.approach.reference(scen.model(), frame=ReferenceFrame.INERTIAL)
    fine = ApproachSlew(knot_step_s=0.05).reference(scen.model(), frame=ReferenceFrame.INERTIAL)
    c1, c2 = ref.consistency_error(), fine.consistency_error()
    assert 3.5 < c1.Om_rad_s / c2.Om_rad_s < 4.5
    assert 3.5 < c1.nu_m_s / c2.nu_m_s < 4.5
    tr = SE3Tracker(scen.model(), scen.gains, reference=ReferenceAdapter(ref))
    for s in to_tracker_samples(ref.sample(ref.t[::40])):
        np.testing.assert_allclose(tr.feedforward(s), np.r_[s.force_ff, s.moment_ff], atol=1e-9)


# --------------------------------------------------------------------------- bound ingredients


def test_gravity_mismatch_is_the_j2_acceleration() -> None:
    """Plant J2 minus model point mass = a_J2 (equations.md §3), whose magnitude on a sphere
    of radius r is k sqrt(1 - 2 u + 5 u^2), k = (3/2) J2 mu Re^2 / r^4, u = (z / r)^2:
    between sqrt(0.8) k (u = 0.2) and 2 k (poles)."""
    rng = np.random.default_rng(5)
    r = EARTH.radius + 500e3
    pts = rng.normal(size=(200, 3))
    pts = r * pts / np.linalg.norm(pts, axis=1, keepdims=True)
    d = gravity_acceleration(pts, BasiliskGravity.J2) - gravity_acceleration(
        pts, GravityModel.POINT_MASS
    )
    k = 1.5 * EARTH.j2 * EARTH.mu * EARTH.radius**2 / r**4
    mag = np.linalg.norm(d, axis=1)
    u = (pts[:, 2] / r) ** 2
    np.testing.assert_allclose(mag, k * np.sqrt(1 - 2 * u + 5 * u**2), rtol=1e-12)
    np.testing.assert_allclose(
        gravity_acceleration(pts[:3], GravityModel.POINT_MASS),
        -EARTH.mu * pts[:3] / r**3,
        rtol=1e-14,
    )
    assert not np.any(gravity_acceleration(pts[:2], GravityModel.NONE))
    with pytest.raises(ModelParameterError, match="FULL_BODY"):
        gravity_acceleration(pts[:1], GravityModel.FULL_BODY)


def test_transient_response_solves_the_error_ode(scen: BridgeScenario) -> None:
    """z(t) = expm(A t)[z0; z0'] solves z'' + k_v z' + k_x z = 0 (second differences) and,
    at critical damping, equals e^{-w t} (z0 + t (z0' + w z0))."""
    tr = SE3Tracker(scen.model(), scen.gains)
    z0, zd0 = np.array([1.0, -0.5, 0.2]), np.array([0.1, 0.0, -0.3])
    t = np.linspace(0.0, 12.0, 1201)
    z = transient_response(tr, z0, zd0, t)
    w = math.sqrt(tr.gains.k_x)
    closed = np.exp(-w * t)[:, None] * (z0 + t[:, None] * (zd0 + w * z0))
    np.testing.assert_allclose(z, closed, atol=1e-13)
    h = t[1] - t[0]
    zdd = (z[2:] - 2 * z[1:-1] + z[:-2]) / h**2
    zd = (z[2:] - z[:-2]) / (2 * h)
    assert np.max(np.abs(zdd + tr.gains.k_v * zd + tr.gains.k_x * z[1:-1])) < 1e-4


def test_stated_bound_components(scen: BridgeScenario) -> None:
    """The bound's ingredients: the J2 term is |a_J2| along the LEO reference (within its
    range on the sphere), the reference is far more consistent in LVLH than the hold,
    and the bounds are ||h||_1 w = w / k_x, ||h'||_1 w (critical damping: 2 / (e w_n))."""
    tracker, adapter, _, _ = scen.build()
    b = stated_bound(tracker, adapter, scen.step_s, BasiliskGravity.J2, n_grid=401)
    r = EARTH.radius + 500e3
    k = 1.5 * EARTH.j2 * EARTH.mu * EARTH.radius**2 / r**4
    assert math.sqrt(0.8) * k < b.accel_gravity < 2 * k * 1.01
    assert b.accel_reference < 1e-2 * b.accel_hold
    assert b.position_m == pytest.approx(b.accel_total / tracker.gains.k_x, rel=1e-12)
    wn = math.sqrt(tracker.gains.k_x)
    assert b.velocity_mps == pytest.approx(2.0 / (math.e * wn) * b.accel_total, rel=1e-4)
    comp = stated_bound(
        SE3Tracker(scen.with_options(compensate_j2=True).model(), scen.gains, reference=adapter),
        adapter,
        scen.step_s,
        BasiliskGravity.J2,
        n_grid=401,
    )
    assert comp.accel_gravity == 0.0 and comp.position_m < 0.5 * b.position_m


# --------------------------------------------------------------------------- scenario file


def test_scenario_file_reads_with_its_documented_defaults() -> None:
    """scenarios/basilisk_bridge.toml gives the defaults of BridgeScenario (degrees and km
    converted once at the boundary)."""
    s = BridgeScenario.from_toml(SCENARIO)
    d = BridgeScenario()
    assert s.mass_kg == d.mass_kg and np.array_equal(s.inertia_kgm2, d.inertia_kgm2)
    assert s.approach.orbit.a == pytest.approx(d.approach.orbit.a)
    assert s.approach.orbit.raan == pytest.approx(0.3, abs=1e-4)
    assert s.approach.slew_rad == pytest.approx(math.radians(30.0))
    assert s.gains == d.gains and s.compensate_j2 is False
    assert s.plant_gravity is BasiliskGravity.J2 and s.reference_npz is None


def test_scenario_errors(tmp_path: Path) -> None:
    """Unknown tables/keys and bad values are ScenarioErrors naming them; the CLI exits 2."""
    bad = tmp_path / "bad.toml"
    bad.write_text("[tracker]\nomega = 1.0\n", encoding="utf-8")
    with pytest.raises(ScenarioError, match=r"unknown key\(s\) \['omega'\] in \[tracker\]"):
        BridgeScenario.from_toml(bad)
    bad.write_text("[thrusters]\nn = 4\n", encoding="utf-8")
    with pytest.raises(ScenarioError, match=r"unknown table \[thrusters\]"):
        BridgeScenario.from_toml(bad)
    bad.write_text('[basilisk]\ngravity = "moon"\n', encoding="utf-8")
    with pytest.raises(ScenarioError, match="invalid scenario value"):
        BridgeScenario.from_toml(bad)
    assert main([str(bad)]) == 2
    with pytest.raises(ModelParameterError, match="circular"):
        ApproachSlew(orbit=OrbitElements(7e6, 0.1, 0.5, 0.0, 0.0, 0.0))


def test_cli_exports_the_reference(tmp_path: Path) -> None:
    """`python -m guidance.apps.bridge FILE --export-reference PATH` writes a readable NPZ."""
    out = tmp_path / "approach.npz"
    assert main([str(SCENARIO), "--export-reference", str(out)]) == 0
    ref = read_npz(out)
    assert ref.frame is ReferenceFrame.TARGET_LVLH and ref.t_span == (0.0, 20.0)


# --------------------------------------------------------------------------- in Basilisk


@pytest.fixture(scope="module")
def flown(scen: BridgeScenario) -> BridgeResult:
    return scen.run()


@needs_bsk
def test_chaser_follows_the_reference_within_the_stated_bound(flown: BridgeResult) -> None:
    """Started on the reference, |x|, |upsilon| and |(e_R, omega)| stay below the bound for
    the whole 20 s, and the position bound is not vacuous (the error reaches > 30 % of it:
    the J2 response x -> a_J2 / k_x)."""
    w = flown.run.worst()
    b = flown.bound
    assert flown.within_bound, flown.summary()
    assert w["position_error"] <= b.position_m
    assert w["velocity_error"] <= b.velocity_mps
    assert w["attitude_state"] <= b.attitude
    assert w["position_error"] > 0.3 * b.position_m
    assert flown.run.position_error[0] < 1e-6 and flown.run.attitude_error[0] < 1e-9


@needs_bsk
def test_compensating_j2_removes_the_disturbance(scen: BridgeScenario, flown: BridgeResult) -> None:
    """With J2 in the tracker's model (cancelled exactly, dynamics.gravity = Basilisk's
    field, validation case `conventions`), the worst position error drops well below the
    J2-disturbed one and stays within its own (smaller) bound."""
    comp = scen.with_options(compensate_j2=True).run()
    assert comp.within_bound, comp.summary()
    assert comp.run.worst()["position_error"] < 0.25 * flown.run.worst()["position_error"]


@needs_bsk
def test_start_off_the_reference_follows_the_free_response(scen: BridgeScenario) -> None:
    """Started 1.2 m off (reference body frame), x(t) stays within the disturbance bound of
    the free response z'' + k_v z' + k_x z = 0 (linear error dynamics, thesis Table 3), so
    the error decays at the stated rate lambda_t = sqrt(k_x) until the J2 floor."""
    res = scen.with_options(position_offset_m=(1.0, -0.5, 0.5)).run()
    r = res.run
    tracker, _, _, _ = scen.build()
    free = transient_response(tracker, r.x_err[0], r.x_err_dot[0], r.t)
    dev = np.linalg.norm(r.x_err - free, axis=1)
    assert np.max(dev) <= res.bound.position_m
    assert r.position_error[0] == pytest.approx(math.sqrt(1.5), rel=1e-6)
    k = int(np.searchsorted(r.t, 10.0))
    assert r.position_error[k] < 0.1 * r.position_error[0]


@needs_bsk
def test_module_timing_and_guards(scen: BridgeScenario, flown: BridgeResult) -> None:
    """One command per task step, the first at t = 0 from the initial state (zero-order hold
    without delay); a tracker without reference and a run past the reference's end are
    refused."""
    from guidance.apps.bridge.basilisk_tracker import make_tracker_module, run_tracker_in_basilisk

    r = flown.run
    n_steps = round(20.0 / scen.step_s)
    assert r.command_t.shape == (n_steps + 1,) and r.command_t[0] == 0.0
    np.testing.assert_allclose(np.diff(r.command_t), scen.step_s, atol=1e-12)
    tracker, _, craft, run = scen.build()
    np.testing.assert_allclose(r.command_u[0], tracker(0.0, r.X[0]), rtol=1e-9, atol=1e-9)
    with pytest.raises(ModelParameterError, match="reference"):
        make_tracker_module(SE3Tracker(scen.model(), SE3TrackerGains(1, 2, 1, 2)))
    long = BasiliskRun(duration_s=25.0, step_s=run.step_s, sample_s=run.sample_s)
    with pytest.raises(ModelParameterError, match="after the reference's end"):
        run_tracker_in_basilisk(tracker, craft, long)
